"""Annealed exploration noise added to the actor's action (TorchRL modules)."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import AdditiveGaussianModule, OrnsteinUhlenbeckProcessModule

NOISE_KINDS = ("gaussian", "ou")


@dataclass(frozen=True)
class NoiseConfig:
    """Exploration noise, in units of the action half-range ``(high - low) / 2``.

    ``sigma`` falls linearly from ``sigma_init`` to ``sigma_end`` over ``anneal_frames`` env
    frames, then stays. ``gaussian``: i.i.d. ``N(0, (sigma * half_range)^2)`` per action dim
    and step. ``ou``: ``sigma`` times an Ornstein-Uhlenbeck process
    (``theta``, ``dt``, diffusion ``half_range``) that restarts at each episode (needs the
    ``InitTracker`` transform's ``is_init`` key). The noisy action is clipped to the bounds.
    ``correlation_length`` (Gaussian only; normalised length, 0 = i.i.d.): the noise of
    actuators ``i, j`` has correlation ``exp(-|c_i - c_j|^2 / (2 l^2))`` over their centres
    ``c`` (:class:`SpatialGaussianModule`), so it does not average out over space.
    """

    kind: str = "gaussian"
    sigma_init: float = 0.5
    sigma_end: float = 0.05
    anneal_frames: int = 2500
    ou_theta: float = 0.15
    ou_dt: float = 0.01
    correlation_length: float = 0.0


class SpatialGaussianModule(AdditiveGaussianModule):
    """TorchRL's annealed additive Gaussian noise, correlated across actuators.

    ``noise = sigma * std * (L eps)`` with ``eps ~ N(0, I_k)`` from torch's global RNG (as the
    parent draws it) and ``L`` the Cholesky factor of the correlation matrix
    ``exp(-|c_i - c_j|^2 / (2 l^2))`` of the actuator centres ``c`` ``(k, 2)``: each actuator's
    noise keeps the parent's marginal standard deviation. Annealing (``step``), ``sigma`` and
    the state dict are the parent's.
    """

    def __init__(self, action_spec: Bounded, centres: torch.Tensor, length: float, **kw) -> None:
        super().__init__(action_spec, **kw)
        if not length > 0:
            raise ValueError(f"noise.correlation_length must be > 0 here, got {length!r}")
        c = torch.as_tensor(centres, dtype=torch.float64)
        corr = torch.exp(-torch.cdist(c, c).square() / (2.0 * length**2))
        factor = torch.linalg.cholesky(corr + 1e-6 * torch.eye(len(c), dtype=torch.float64))
        factor = factor / factor.norm(dim=1, keepdim=True)  # unit variance per actuator
        self.register_buffer("mixing", factor.T.to(torch.float32).contiguous())  # eps @ L^T

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if exploration_type() in (ExplorationType.RANDOM, None):
            action = tensordict.get(self.action_key)
            eps = torch.randn(action.shape, device=action.device) @ self.mixing
            noisy = action + eps * (self.std * self.sigma)
            tensordict.set(self.action_key, self.spec[self.action_key].project(noisy))
        return tensordict


def make_exploration(
    noise: NoiseConfig, action_spec: Bounded, centres: torch.Tensor | None = None
) -> TensorDictModuleBase:
    """Build the noise module for the unbatched action ``spec`` (shape ``(k,)``);
    ``centres`` ``(k, 2)``: the actuator centres, needed when ``noise.correlation_length > 0``."""
    if noise.kind not in NOISE_KINDS:
        raise ValueError(f"noise.kind={noise.kind!r} is not one of {NOISE_KINDS}")
    half_range = float(((action_spec.space.high - action_spec.space.low) / 2).max())
    steps = max(1, int(noise.anneal_frames))
    if noise.correlation_length > 0:
        if noise.kind != "gaussian" or centres is None:
            raise ValueError(
                f"noise.correlation_length={noise.correlation_length!r} needs noise.kind="
                f"'gaussian' and the actuator centres, got kind={noise.kind!r}"
            )
        return SpatialGaussianModule(
            action_spec,
            centres,
            noise.correlation_length,
            sigma_init=float(noise.sigma_init),
            sigma_end=float(noise.sigma_end),
            annealing_num_steps=steps,
            std=half_range,
        )
    if noise.kind == "gaussian":
        return AdditiveGaussianModule(
            action_spec,
            sigma_init=float(noise.sigma_init),
            sigma_end=float(noise.sigma_end),
            annealing_num_steps=steps,
            std=half_range,
        )
    return OrnsteinUhlenbeckProcessModule(
        action_spec,
        eps_init=float(noise.sigma_init),
        eps_end=float(noise.sigma_end),
        annealing_num_steps=steps,
        theta=float(noise.ou_theta),
        sigma=half_range,
        dt=float(noise.ou_dt),
    )


def noise_sigma(module: TensorDictModuleBase) -> float:
    """The module's current noise scale (``sigma`` of the Gaussian, ``eps`` of the OU)."""
    value = module.sigma if isinstance(module, AdditiveGaussianModule) else module.eps
    return float(torch.as_tensor(value))
