"""The run config's schema: typed dataclasses, one field per setting, documented beside it.

A setting is declared once, with :func:`setting`: its type (the annotation), its documentation
(``doc``, shown by ``python -m pdrl.config``), its check and, for optional keys, its default.
The values a run uses by default live in ``conf/`` (one yaml default per setting); a field
with a code default is one a config may leave out. :func:`parse` reads a nested mapping into
a dataclass, checking every value with :mod:`pdrl.validation` (one wording: key, value, what
is allowed) and collecting unknown keys. Cross-field rules live in the dataclass's
``__post_init__``. The algorithms' own dataclasses extend :class:`AlgoConfig` in
:mod:`pdrl.algorithms`. Importing this module does not import torch.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from pdrl import validation as v
from pdrl.names import CRITIC_KINDS, ENCODER_KINDS, NOISE_KINDS


class ConfigError(ValueError):
    """A config value is invalid; the message names the key, the value and what is allowed."""


Check = Callable[[str, Any], Any]
"""``check(key, value) -> value``: raises :class:`pdrl.validation.InvalidValue` if bad."""


def setting(doc: str, check: Check | None = None, **field_kwargs: Any) -> Any:
    """A schema field: ``doc`` (one line, units included), ``check`` (see :data:`Check`),
    ``group`` (a nested dataclass, for a config group) or ``actor=True`` (a network size that
    the algorithm's actor builder reads), and ``default`` for an optional key."""
    meta = {"doc": doc, "check": check}
    for key in ("group", "actor"):
        if key in field_kwargs:
            meta[key] = field_kwargs.pop(key)
    return field(metadata=meta, **field_kwargs)


def integer(low: int | None = None) -> Check:
    return lambda key, value: v.check_int(key, value, low=low)


def number(**bounds: float) -> Check:
    """Finite number within ``gt``/``ge``/``lt``/``le`` bounds."""
    return lambda key, value: v.check_number(key, value, **bounds)


def choice(allowed: tuple[str, ...]) -> Check:
    return lambda key, value: v.check_choice(key, value, allowed)


def boolean() -> Check:
    return v.check_bool


def text(key: str, value: Any) -> str:
    """A non-empty string."""
    if not isinstance(value, str) or not value:
        raise v.InvalidValue(key, value, "must be a non-empty string")
    return value


def optional(check: Check) -> Check:
    """``None`` or what ``check`` accepts."""
    return lambda key, value: None if value is None else check(key, value)


@dataclass(frozen=True, kw_only=True)
class NoiseConfig:
    """Exploration noise, in units of the action half-range, annealed linearly."""

    kind: str = setting(
        "gaussian | ou (Ornstein-Uhlenbeck, restarts each episode)", choice(NOISE_KINDS)
    )
    sigma_init: float = setting("noise scale at the first learning episode", number(ge=0.0))
    sigma_end: float = setting("noise scale after the anneal (<= sigma_init)", number(ge=0.0))
    anneal_episodes: int = setting(
        "episodes (after warm-up) from sigma_init to sigma_end", integer(1)
    )
    ou_theta: float = setting("OU mean reversion (DDPG's)", number(gt=0.0))
    ou_dt: float = setting("OU time step", number(gt=0.0))
    correlation_length: float = setting(
        "gaussian only: correlation length over the actuator centres (unit square); "
        "0 = i.i.d. per actuator",
        number(ge=0.0),
    )

    def __post_init__(self) -> None:
        if self.sigma_end > self.sigma_init:
            raise v.InvalidValue(
                "algo.noise.sigma_end",
                self.sigma_end,
                f"must be a finite number >= 0.0 and <= {self.sigma_init} (algo.noise.sigma_init)",
            )
        if self.correlation_length > 0 and self.kind != "gaussian":
            raise ConfigError(
                f"algo.noise.correlation_length={self.correlation_length!r} is invalid with "
                f"algo.noise.kind={self.kind!r}: spatially correlated noise is Gaussian only "
                "(use 0 with ou)"
            )


@dataclass(frozen=True, kw_only=True)
class AlgoConfig:
    """DDPG's hyper-parameters, shared by every algorithm (Lillicrap et al. 2016's values in
    ``conf/algo/ddpg.yaml``; the per-env ones in ``conf/agent_defaults/``)."""

    name: str = setting("the algorithm (pdrl.algorithms.ALGORITHMS)")
    actor_lr: float = setting("actor Adam learning rate", number(gt=0.0))
    critic_lr: float = setting("critic Adam learning rate", number(gt=0.0))
    gamma: float = setting("discount", number(ge=0.0, lt=1.0))
    tau: float = setting("soft target update rate per update", number(gt=0.0, le=1.0))
    batch_size: int = setting("transitions per minibatch", integer(1))
    buffer_size: int = setting(
        "replay capacity in transitions (storage = min(this, the run's transitions))", integer(1)
    )
    updates_per_step: float = setting("gradient updates per env step", number(gt=0.0))
    warmup_episodes: int = setting("episodes of uniform random actions before learning", integer(0))
    reward_scale: float = setting(
        "the loss sees reward * reward_scale (metrics keep the env's)", number(gt=0.0)
    )
    noise: NoiseConfig = setting("exploration noise", group=NoiseConfig)

    def __post_init__(self) -> None:
        if self.buffer_size < self.batch_size:
            raise v.InvalidValue(
                "algo.buffer_size",
                self.buffer_size,
                f"must be an integer >= {self.batch_size} (algo.batch_size)",
            )

    def actor_settings(self) -> dict[str, Any]:
        """The fields marked ``actor=True``: what the actor builder reads besides the model."""
        return {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if f.metadata.get("actor")
        }


@dataclass(frozen=True, kw_only=True)
class ModelConfig:
    """Network sizes shared by every actor and critic (ours; the paper gives none)."""

    encoder: str = setting(
        "auto (mlp for <= 32x32 fields, else cnn) | mlp | cnn", choice(ENCODER_KINDS)
    )
    hidden: int = setting("encoder width h, also the critic's hidden width", integer(1))
    encoder_layers: int = setting("depth of the MLP encoder", integer(1))
    head_hidden: int = setting("first head layer of the joint and descriptor actors", integer(1))
    critic: str = setting(
        "field: Q on [T, A(u), T A(u)], shared across space | concat: DDPG's", choice(CRITIC_KINDS)
    )
    critic_channels: int = setting("feature channels of the field critic", integer(1))
    initial_action: float | None = setting(
        "the action every actor starts near (action units, strictly inside the env's bounds); "
        "null = the mid-action",
        optional(number()),
        default=None,
    )


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """The training loop."""

    episodes: int = setting("training episodes (the paper: 200 of 50 steps)", integer(1))
    num_envs: int = setting(
        "parallel envs per member; a metrics row = one episode of each", integer(1)
    )
    eval_every: int = setting(
        "deterministic evaluation every N episodes and at the end; 0 = never", integer(0)
    )
    eval_episodes: int = setting("fixed-seed evaluation episodes (one batch)", integer(1))
    eval_seed: int = setting("the evaluation episodes' seed (the same for every run)", integer(0))
    checkpoint_every: int = setting("episodes between checkpoints", integer(1))
    progress: bool = setting("tqdm bar over episodes", boolean())
    member_batching: str = setting(
        "a population's networks: loop | vmap (one torch.func.vmap over stacked weights) | "
        "auto (vmap on cuda where the algorithm supports it)",
        choice(("auto", "loop", "vmap")),
        default="auto",
    )
    restart: bool = setting(
        "start the run over instead of resuming it (deletes its metrics)", boolean(), default=False
    )
    eval_frames: bool = setting(
        "each evaluation: <run dir>/eval_frame.png + a dashboard image", boolean(), default=True
    )


def _tags(key: str, value: Any) -> list[str]:
    if not isinstance(value, list | tuple) or not all(isinstance(t, str) for t in value):
        raise v.InvalidValue(key, value, "must be a list of strings")
    return list(value)


@dataclass(frozen=True, kw_only=True)
class LoggerConfig:
    """Where metrics go besides ``metrics.csv`` (the wandb keys apply to ``name=wandb``)."""

    name: str = setting("wandb | csv | none", choice(("wandb", "csv", "none")))
    mode: str = setting("wandb mode", choice(("offline", "online", "disabled")), default="offline")
    project: str = setting("wandb project", text, default="pdrl")
    group: str = setting("wandb group (one per env, k and algorithm)", text, default="pdrl")
    entity: str | None = setting("wandb entity", optional(text), default=None)
    job_type: str | None = setting("wandb job type", optional(text), default=None)
    tags: list[str] = setting("wandb tags", _tags, default_factory=list)


def parse(cls: type, node: Any, prefix: str = "", unknown: list[str] | None = None) -> Any:
    """``node`` (a mapping) as a ``cls`` instance, every field checked under its dotted key
    (``prefix`` + name). Keys ``cls`` lacks go to ``unknown`` (raised if ``None``)."""
    group = prefix[:-1] or cls.__name__
    if not isinstance(node, Mapping):
        raise v.InvalidValue(group, node, "must be a config group (a mapping)")
    found: list[str] = [] if unknown is None else unknown
    names = {f.name for f in dataclasses.fields(cls)}
    found.extend(f"{prefix}{k}" for k in node if k not in names)
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        key = prefix + f.name
        if f.name not in node:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(f"config key {key} is missing")
            continue
        value, sub, check = node[f.name], f.metadata.get("group"), f.metadata.get("check")
        if sub is not None:
            values[f.name] = parse(sub, value, key + ".", found)
        else:
            values[f.name] = check(key, value) if check is not None else value
    if unknown is None and found:
        raise unknown_keys(found)
    return cls(**values)


def unknown_keys(keys: list[str]) -> ConfigError:
    return ConfigError(
        f"unknown config key(s) {sorted(keys)}: not used by pdrl (check the spelling; "
        "`python -m pdrl.config` lists the allowed keys)"
    )


def describe(cls: type, prefix: str = "") -> list[tuple[str, str, str]]:
    """``(key, type, doc)`` of every setting of ``cls``, nested groups flattened."""
    rows: list[tuple[str, str, str]] = []
    for f in dataclasses.fields(cls):
        sub = f.metadata.get("group")
        if sub is not None:
            rows.extend(describe(sub, f"{prefix}{f.name}."))
        else:
            rows.append((prefix + f.name, str(f.type), f.metadata.get("doc", "")))
    return rows
