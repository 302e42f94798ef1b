"""pdrl environments: the paper's PDE Model and Heat Invader domains as batched TorchRL envs,
also registered as Gymnasium environments (:mod:`pdrl.envs.gym`)."""

from __future__ import annotations

import dataclasses

import torch

from pdrl.envs.actuators import Layout
from pdrl.envs.base import EnvParams, FieldControlEnv
from pdrl.envs.heat_invader import HeatInvaderEnv, HeatInvaderParams
from pdrl.envs.pde_model import PDEModelEnv, PDEModelParams
from pdrl.names import ENV_NAMES

ENVS: dict[str, type[FieldControlEnv]] = {"pde_model": PDEModelEnv, "heat_invader": HeatInvaderEnv}
assert tuple(ENVS) == ENV_NAMES


def env_constants(name: str) -> tuple[str, ...]:
    """Names of the constants of env ``name``: the fields of its parameters class
    (``ENVS[name].Params``), which ``make_env`` accepts as keyword overrides."""
    if name not in ENVS:
        raise ValueError(f"unknown env name {name!r}; allowed: {ENV_NAMES}")
    return tuple(f.name for f in dataclasses.fields(ENVS[name].Params))


def make_params(name: str, **constants) -> EnvParams:
    """The parameters object of env ``name`` with ``constants`` overriding its defaults; an
    unknown key raises ``TypeError`` listing the allowed ones (:func:`env_constants`)."""
    allowed = env_constants(name)
    unknown = sorted(set(constants) - set(allowed))
    if unknown:
        raise TypeError(f"unknown constant(s) {unknown} for env {name!r}; allowed: {allowed}")
    return ENVS[name].Params(**constants)


def make_env(
    name: str,
    action_dim: int,
    num_envs: int = 1,
    device: torch.device | str = "cpu",
    seed: int | None = None,
    *,
    layout: Layout | None = None,
    first_env_index: int = 0,
    **constants,
) -> FieldControlEnv:
    """Build env ``name`` (one of :data:`ENV_NAMES`) with ``action_dim`` actuators.

    ``constants`` override the env's defaults (the fields of its parameters class, see
    :func:`env_constants` and ``conf/env/<name>.yaml``); an unknown key raises ``TypeError``
    listing the allowed ones. ``layout`` and ``first_env_index`` are passed to the env (see
    :class:`~pdrl.envs.base.FieldControlEnv`).
    """
    params = make_params(name, **constants)
    return ENVS[name](
        action_dim,
        num_envs,
        device,
        seed,
        params=params,
        layout=layout,
        first_env_index=first_env_index,
    )


from pdrl.envs.gym import GYM_IDS, register_envs  # noqa: E402 - needs make_env

register_envs()  # gymnasium.make("pdrl/HeatInvader-v0", action_dim=...) and make_vec

__all__ = [
    "ENVS",
    "ENV_NAMES",
    "GYM_IDS",
    "EnvParams",
    "HeatInvaderEnv",
    "HeatInvaderParams",
    "PDEModelEnv",
    "PDEModelParams",
    "env_constants",
    "make_env",
    "make_params",
]
