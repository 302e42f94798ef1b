"""Build the TensorDict actor and critic of an algorithm from plain settings and env specs."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import Bounded

from pdrl.agents.actors import DDPGActor, DescriptorActor, SeparateActor
from pdrl.agents.critic import ConcatCritic, FieldCritic
from pdrl.agents.encoders import make_encoder
from pdrl.names import ALGO_NAMES, CRITIC_KINDS

OBS_KEY = "observation"
DESCRIPTOR_KEY = "action_descriptors"
ACTION_KEY = "action"
VALUE_KEY = "state_action_value"


@dataclass(frozen=True)
class ModelConfig:
    """Network sizes shared by the three actors and the critic (ours; the paper gives none).

    ``hidden`` (h): encoder width, also the critic's hidden width; ``encoder_layers``: MLP
    encoder depth; ``head_hidden`` (m): first head layer of ``ddpg``/``ddpg_ad``;
    ``sep_hidden``: hidden width of each of ``ddpg_sep``'s ``k`` head networks;
    ``descriptor_features``: ``raw`` (the paper's ``c``) or ``fourier`` features of ``c``;
    ``critic``: one of :data:`CRITIC_KINDS` (``field``: on ``[T, A(u), T A(u)]``; ``concat``:
    DDPG's);
    ``critic_channels``: feature channels of the field critic; ``local_channels``: channels of
    ``ddpg_ad``'s local read-out of the field at each descriptor (0 = none, the paper's head);
    ``initial_action``: the action every actor starts near (action units; ``None`` = mid).
    """

    encoder: str = "auto"
    hidden: int = 128
    encoder_layers: int = 2
    head_hidden: int = 32
    sep_hidden: int = 8
    descriptor_features: str = "raw"
    fourier_freqs: int = 4
    critic: str = "field"
    critic_channels: int = 16
    local_channels: int = 8
    initial_action: float | None = None


def action_bounds(action_spec: Bounded) -> tuple[torch.Tensor, torch.Tensor]:
    """``(low, high)`` of shape ``(k,)`` from a (possibly batched) ``Bounded`` action spec."""
    k = action_spec.shape[-1]
    low = action_spec.space.low.reshape(-1, k)[0].detach().cpu().float()
    high = action_spec.space.high.reshape(-1, k)[0].detach().cpu().float()
    return low, high


def make_actor(
    algo: str,
    field_shape: tuple[int, int],
    action_spec: Bounded,
    model: ModelConfig,
    descriptor_dim: int = 2,
) -> TensorDictModule:
    """The deterministic policy of ``algo`` as a ``TensorDictModule`` writing ``"action"``.

    ``ddpg``/``ddpg_sep`` read ``"observation"``; ``ddpg_ad`` also reads
    ``"action_descriptors"`` and so works for any number of descriptors.
    """
    if algo not in ALGO_NAMES:
        raise ValueError(f"algo.name={algo!r} is not one of {ALGO_NAMES}")
    low, high = action_bounds(action_spec)
    k = action_spec.shape[-1]
    encoder = make_encoder(model.encoder, field_shape, model.hidden, model.encoder_layers)
    start = model.initial_action
    if algo == "ddpg":
        net = DDPGActor(encoder, k, model.head_hidden, low, high, start)
    elif algo == "ddpg_sep":
        net = SeparateActor(encoder, k, model.sep_hidden, low, high, start)
    else:
        net = DescriptorActor(
            encoder,
            descriptor_dim,
            model.head_hidden,
            low,
            high,
            model.descriptor_features,
            model.fourier_freqs,
            model.local_channels or None,
            start,
        )
        return TensorDictModule(net, in_keys=[OBS_KEY, DESCRIPTOR_KEY], out_keys=[ACTION_KEY])
    return TensorDictModule(net, in_keys=[OBS_KEY], out_keys=[ACTION_KEY])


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
