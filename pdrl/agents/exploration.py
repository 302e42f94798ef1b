"""Annealed exploration noise added to the actor's action (TorchRL modules)."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Bounded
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
    """

    kind: str = "gaussian"
    sigma_init: float = 0.5
    sigma_end: float = 0.05
    anneal_frames: int = 2500
    ou_theta: float = 0.15
    ou_dt: float = 0.01


def make_exploration(noise: NoiseConfig, action_spec: Bounded) -> TensorDictModuleBase:
    """Build the noise module for the unbatched action ``spec`` (shape ``(k,)``)."""
    if noise.kind not in NOISE_KINDS:
        raise ValueError(f"noise.kind={noise.kind!r} is not one of {NOISE_KINDS}")
    half_range = float(((action_spec.space.high - action_spec.space.low) / 2).max())
    steps = max(1, int(noise.anneal_frames))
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
