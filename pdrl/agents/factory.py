"""Build the TensorDict actor and critic of an algorithm from plain settings and env specs."""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import Bounded

from pdrl.agents.actors import DDPGActor, DescriptorActor, SeparateActor
from pdrl.agents.critic import ConcatCritic, FieldCritic
from pdrl.agents.encoders import make_encoder
from pdrl.names import CRITIC_KINDS
from pdrl.schema import ModelConfig

OBS_KEY = "observation"
DESCRIPTOR_KEY = "action_descriptors"
ACTION_KEY = "action"
VALUE_KEY = "state_action_value"


def action_bounds(action_spec: Bounded) -> tuple[torch.Tensor, torch.Tensor]:
    """``(low, high)`` of shape ``(k,)`` from a (possibly batched) ``Bounded`` action spec."""
    k = action_spec.shape[-1]
    low = action_spec.space.low.reshape(-1, k)[0].detach().cpu().float()
    high = action_spec.space.high.reshape(-1, k)[0].detach().cpu().float()
    return low, high


def _joint(encoder, k, low, high, model: ModelConfig, start, descriptor_dim) -> nn.Module:
    return DDPGActor(encoder, k, model.head_hidden, low, high, start)


def _separate(encoder, k, low, high, model: ModelConfig, start, descriptor_dim, *, sep_hidden):
    return SeparateActor(encoder, k, sep_hidden, low, high, start)


def _descriptor(
    encoder,
    k,
    low,
    high,
    model: ModelConfig,
    start,
    descriptor_dim,
    *,
    descriptor_features,
    fourier_freqs,
    local_channels,
):
    return DescriptorActor(
        encoder,
        descriptor_dim,
        model.head_hidden,
        low,
        high,
        descriptor_features,
        fourier_freqs,
        local_channels or None,
        start,
    )


ACTORS = {"joint": _joint, "separate": _separate, "descriptor": _descriptor}
"""Actor kind (:attr:`pdrl.algorithms.Algorithm.actor`) -> builder ``(encoder, k, low, high,
model, initial_action, descriptor_dim, **settings) -> nn.Module``; ``settings`` are the
algorithm config's ``actor=True`` fields."""


def make_actor(
    kind: str,
    field_shape: tuple[int, int],
    action_spec: Bounded,
    model: ModelConfig,
    descriptor_dim: int = 2,
    **settings: object,
) -> TensorDictModule:
    """The deterministic policy of actor ``kind`` (:data:`ACTORS`) as a ``TensorDictModule``
    writing ``"action"``; ``settings``: the algorithm's actor settings
    (:meth:`pdrl.schema.AlgoConfig.actor_settings`).

    The ``descriptor`` actor also reads ``"action_descriptors"`` and so works for any number
    of descriptors; the others read ``"observation"`` only.
    """
    if kind not in ACTORS:
        raise ValueError(f"actor kind {kind!r} is not one of {list(ACTORS)}")
    low, high = action_bounds(action_spec)
    k = action_spec.shape[-1]
    encoder = make_encoder(model.encoder, field_shape, model.hidden, model.encoder_layers)
    build = ACTORS[kind]
    net = build(encoder, k, low, high, model, model.initial_action, descriptor_dim, **settings)
    in_keys = [OBS_KEY, DESCRIPTOR_KEY] if kind == "descriptor" else [OBS_KEY]
    return TensorDictModule(net, in_keys=in_keys, out_keys=[ACTION_KEY])


def make_critic(
    field_shape: tuple[int, int],
    action_spec: Bounded,
    model: ModelConfig,
    action_field: nn.Module | None = None,
) -> TensorDictModule:
    """``Q(x, u)`` as a ``TensorDictModule`` writing ``"state_action_value"`` ``(*B, 1)``.

    ``action_field``: the env's adapter ``(N, k) -> (N, H, W)``, required by the ``field``
    critic (which keeps a copy).
    """
    if model.critic not in CRITIC_KINDS:
        raise ValueError(f"model.critic={model.critic!r} is not one of {CRITIC_KINDS}")
    low, high = action_bounds(action_spec)
    if model.critic == "field":
        if action_field is None:
            raise ValueError("model.critic='field' needs the env's adapter as action_field")
        net = FieldCritic(field_shape, action_field, low, high, model.critic_channels, model.hidden)
    else:
        encoder = make_encoder(model.encoder, field_shape, model.hidden, model.encoder_layers)
        net = ConcatCritic(encoder, action_spec.shape[-1], model.hidden, low, high)
    return TensorDictModule(net, in_keys=[OBS_KEY, ACTION_KEY], out_keys=[VALUE_KEY])
