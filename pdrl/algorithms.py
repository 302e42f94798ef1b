"""The algorithm registry: a name maps to its config, its actor, its learner and its label.

Adding an algorithm is one :class:`Algorithm` entry here (with its config dataclass if it has
settings of its own), one learner module under :mod:`pdrl.train.learners` if its loss is new,
and one ``conf/algo/<name>.yaml``. Nothing else compares algorithm names: the config
validation, the actor factory, the trainer, the evaluation and the plots ask this table.
Importing this module does not import torch (the CLI checks ``algo.name`` before it loads
torch); the learner is imported when a run builds it.

The actors (``actor``, :data:`pdrl.agents.factory.ACTORS`): ``joint`` (DDPG's ``pi(x) ->
R^k``), ``separate`` (``k`` head networks on a shared encoder, the paper's "separate NN") and
``descriptor`` (the paper's ``pi(x, c) -> R`` at each actuator centre ``c``; runs on any
number of actuators).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from pdrl import validation as v
from pdrl.names import DESCRIPTOR_FEATURES
from pdrl.schema import AlgoConfig, choice, integer, number, setting


@dataclass(frozen=True, kw_only=True)
class SeparateConfig(AlgoConfig):
    """DDPG with a separate head network per action dimension (paper sec. 6)."""

    sep_hidden: int = setting("hidden width of each of the k head networks", integer(1), actor=True)


@dataclass(frozen=True, kw_only=True)
class DescriptorConfig(AlgoConfig):
    """DDPG with action descriptors (paper Algorithm 1)."""

    descriptor_features: str = setting(
        "raw: c itself (the paper) | fourier: [c, sin(pi n c), cos(pi n c)]",
        choice(DESCRIPTOR_FEATURES),
        actor=True,
    )
    fourier_freqs: int = setting(
        "n = 1..fourier_freqs for fourier features", integer(1), actor=True
    )
    local_channels: int = setting(
        "channels of the field features read at each c; 0 = the paper's head",
        integer(0),
        actor=True,
    )


@dataclass(frozen=True, kw_only=True)
class TD3Config(AlgoConfig):
    """TD3 (Fujimoto et al. 2018): twin critics, target policy smoothing, delayed actor and
    target updates. ``policy_noise`` and ``noise_clip`` are in units of the action half-range."""

    policy_noise: float = setting("std of the target policy smoothing noise", number(ge=0.0))
    noise_clip: float = setting("the smoothing noise is clipped to +-noise_clip", number(ge=0.0))
    policy_delay: int = setting("critic updates per actor and target update", integer(1))


@dataclass(frozen=True, kw_only=True)
class TD3DescriptorConfig(TD3Config, DescriptorConfig):
    """TD3 with the action-descriptor actor."""


@dataclass(frozen=True)
class Algorithm:
    """A registry entry. ``learner``: ``module:Class`` under :mod:`pdrl.train.learners`;
    ``critics``: critics per member (TD3's twins: 2); ``batchings``: the
    ``train.member_batching`` values its learner supports (the first is ``auto``'s CPU
    choice, the last its CUDA one)."""

    name: str
    label: str
    color: str
    config: type[AlgoConfig]
    actor: str
    learner: str
    critics: int = 1
    batchings: tuple[str, ...] = ("loop", "vmap")

    @property
    def reads_descriptors(self) -> bool:
        """The actor reads ``action_descriptors``, so it runs on any actuator layout."""
        return self.actor == "descriptor"

    def learner_class(self) -> type:
        module, cls = self.learner.split(":")
        return getattr(importlib.import_module(f"pdrl.train.learners.{module}"), cls)


ALGORITHMS: dict[str, Algorithm] = {
    a.name: a
    for a in (
        Algorithm("ddpg", "DDPG", "tab:blue", AlgoConfig, "joint", "ddpg:DDPGLearner"),
        Algorithm(
            "ddpg_sep",
            "DDPG with Separate NN",
            "tab:orange",
            SeparateConfig,
            "separate",
            "ddpg:DDPGLearner",
        ),
        Algorithm(
            "ddpg_ad",
            "DDPG with Action Descriptors",
            "tab:green",
            DescriptorConfig,
            "descriptor",
            "ddpg:DDPGLearner",
        ),
        Algorithm("td3", "TD3", "tab:red", TD3Config, "joint", "td3:TD3Learner", 2, ("loop",)),
        Algorithm(
            "td3_ad",
            "TD3 with Action Descriptors",
            "tab:purple",
            TD3DescriptorConfig,
            "descriptor",
            "td3:TD3Learner",
            2,
            ("loop",),
        ),
    )
}
"""Every algorithm, in plotting order (the paper's three first)."""

ALGO_NAMES = tuple(ALGORITHMS)


def algorithm(name: object, key: str = "algo.name") -> Algorithm:
    """The entry of ``name`` (:class:`pdrl.validation.InvalidValue` naming ``key`` if none)."""
    return ALGORITHMS[v.check_choice(key, name, ALGO_NAMES)]
