"""Helpers for the agent tests: small networks, fixed actor settings and noise configs.

``ModelConfig``, ``NoiseConfig`` and the algorithm configs have no code defaults (the values a
run trains with are in ``conf/``); these fill every required field with small values, and a
test overrides only what it is about.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from torchrl.data import Bounded

from pdrl.agents import ModelConfig, NoiseConfig, make_actor
from pdrl.algorithms import ALGORITHMS
from pdrl.config import compose_spec

SMALL_MODEL: dict[str, Any] = {
    "encoder": "auto",
    "hidden": 16,
    "encoder_layers": 2,
    "head_hidden": 8,
    "critic": "field",
    "critic_channels": 4,
    "initial_action": None,
}

#: Fixed small settings of each actor kind (the ``actor=True`` fields of its algorithm config).
ACTOR_SETTINGS: dict[str, dict[str, Any]] = {
    "joint": {},
    "separate": {"sep_hidden": 4},
    "descriptor": {"descriptor_features": "raw", "fourier_freqs": 4, "local_channels": 8},
}

NOISE: dict[str, Any] = dataclasses.asdict(compose_spec("logger=none").algo.noise)
"""The noise settings a run trains with (``conf/algo/ddpg.yaml``)."""


def small_model(**overrides: Any) -> ModelConfig:
    """A :class:`ModelConfig` of small networks, ``overrides`` applied."""
    return ModelConfig(**{**SMALL_MODEL, **overrides})


def actor_kind(name: str) -> str:
    """The actor kind of algorithm ``name`` (an actor kind is returned as it is)."""
    return ALGORITHMS[name].actor if name in ALGORITHMS else name


def actor_settings(name: str, **overrides: Any) -> dict[str, Any]:
    """The fixed small settings of the actor of ``name`` (algorithm or kind), ``overrides``
    (settings of that kind only) applied."""
    settings = ACTOR_SETTINGS[actor_kind(name)]
    unknown = set(overrides) - set(settings)
    if unknown:
        raise KeyError(f"the {actor_kind(name)} actor has no settings {sorted(unknown)}")
    return {**settings, **overrides}


def small_actor(
    name: str,
    field_shape: tuple[int, int],
    action_spec: Bounded,
    model: ModelConfig | None = None,
    **overrides: Any,
):
    """The actor of algorithm (or actor kind) ``name`` with small settings."""
    kind = actor_kind(name)
    model = small_model() if model is None else model
    return make_actor(kind, field_shape, action_spec, model, **actor_settings(kind, **overrides))


def noise_config(**overrides: Any) -> NoiseConfig:
    """A :class:`NoiseConfig` with :data:`NOISE`'s values, ``overrides`` applied."""
    return NoiseConfig(**{**NOISE, **overrides})
