"""pdrl environments: the paper's PDE Model and Heat Invader domains as batched TorchRL envs,
also registered as Gymnasium environments (:mod:`pdrl.envs.gym`)."""

from __future__ import annotations

import inspect

import torch

from pdrl.envs.base import FieldControlEnv
from pdrl.envs.heat_invader import HeatInvaderEnv
from pdrl.envs.pde_model import PDEModelEnv
from pdrl.names import ENV_NAMES

ENVS: dict[str, type[FieldControlEnv]] = {"pde_model": PDEModelEnv, "heat_invader": HeatInvaderEnv}
assert tuple(ENVS) == ENV_NAMES


def env_constants(name: str) -> tuple[str, ...]:
    """Names of the keyword constants ``make_env`` accepts as overrides for env ``name``."""
    if name not in ENVS:
        raise ValueError(f"unknown env name {name!r}; allowed: {ENV_NAMES}")
    params = inspect.signature(ENVS[name].__init__).parameters.values()
    return tuple(p.name for p in params if p.kind is inspect.Parameter.KEYWORD_ONLY)


def make_env(
    name: str,
    action_dim: int,
    num_envs: int = 1,
    device: torch.device | str = "cpu",
    seed: int | None = None,
    **overrides,
) -> FieldControlEnv:
    """Build env ``name`` (one of :data:`ENV_NAMES`) with ``action_dim`` actuators.

    ``overrides`` are the env's keyword constants (see :func:`env_constants` and
    ``conf/env/<name>.yaml``); an unknown key raises ``TypeError`` listing the allowed ones.
    """
    allowed = env_constants(name)
    unknown = sorted(set(overrides) - set(allowed))
    if unknown:
        raise TypeError(f"unknown constant(s) {unknown} for env {name!r}; allowed: {allowed}")
    return ENVS[name](action_dim, num_envs, device, seed, **overrides)


from pdrl.envs.gym import GYM_IDS, register_envs  # noqa: E402 - needs make_env

register_envs()  # gymnasium.make("pdrl/HeatInvader-v0", action_dim=...) and make_vec

__all__ = [
    "ENVS",
    "ENV_NAMES",
    "GYM_IDS",
    "HeatInvaderEnv",
    "PDEModelEnv",
    "env_constants",
    "make_env",
]
