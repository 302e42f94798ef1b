"""Validate a composed run config before any work and turn it into a typed :class:`RunSpec`.

The schema is the dataclasses of :mod:`pdrl.schema` and :mod:`pdrl.algorithms` (each setting
declared and documented once, beside its field; ``python -m pdrl.config`` prints them all).
Every key is checked against its type and range or choices; a bad one raises
:class:`ConfigError` (a ``ValueError``) whose message names the key, the value and what is
allowed. Unknown keys (typos such as ``+train.episode=5``) are errors too. The env's own
constants and ``action_dim`` are checked by the env itself: :func:`validate_config` builds
one env and re-raises its complaint with the env name attached. Importing this module does
not import torch: every check that needs it (the device, the env) comes after the pure-Python
ones, so a bad value of those is reported before torch is loaded.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from pdrl import validation
from pdrl.algorithms import ALGORITHMS, Algorithm, algorithm
from pdrl.names import ENV_NAMES
from pdrl.schema import (
    AlgoConfig,
    ConfigError,
    LoggerConfig,
    ModelConfig,
    TrainConfig,
    boolean,
    describe,
    integer,
    optional,
    parse,
    setting,
    unknown_keys,
)

MAX_SEED = 2**63 - 1  # torch.manual_seed's largest seed that every member's RNG accepts


def seed_dir(seed: int, population: int) -> str:
    """The run dir's last part (resolver ``pdrl_seed_dir`` of ``conf/config.yaml``):
    ``/seed<s>`` for a single run, empty for a population (its members are ``seed<s>/`` below)."""
    return f"/seed{seed}" if int(population) == 1 else ""


OmegaConf.register_new_resolver("pdrl_seed_dir", seed_dir, replace=True)


@dataclass(frozen=True, kw_only=True)
class TopLevel:
    """The top-level settings (the groups ``env``, ``algo``, ``model``, ``train`` and
    ``logger`` have their own dataclasses)."""

    action_dim: int = setting(
        "k: pde_model d*d (36, 100, 256); heat_invader 25, 50, 100, 200", integer(1)
    )
    seed: int = setting(
        "seeds networks, noise, replay sampling and the training episodes", integer(0)
    )
    population: int = setting(
        "train seeds seed .. seed+population-1 as one batched process; member s writes "
        "<run dir>/seed<s>/",
        integer(1),
        default=1,
    )
    device: str = setting("cpu | cuda | cuda:N | mps (checked once torch is loaded)")
    num_threads: int | None = setting(
        "torch intra-op threads (null = torch's default)", optional(integer(1)), default=None
    )
    plot: bool = setting(
        "write <run dir>/learning_curve.png after training", boolean(), default=True
    )

    def __post_init__(self) -> None:
        if self.seed + self.population - 1 > MAX_SEED:
            raise ConfigError(
                f"seed={self.seed!r} is invalid with population={self.population}: the seeds "
                f"seed .. seed + population - 1 must be integers in [0, {MAX_SEED}]"
            )


GROUPS = {"model": ModelConfig, "train": TrainConfig, "logger": LoggerConfig}


@dataclass(frozen=True)
class RunSpec:
    """Everything a training run needs, validated. ``env_constants`` = ``env`` minus ``name``;
    ``train.member_batching`` is resolved (``loop`` | ``vmap``); ``logger`` is the
    :class:`~pdrl.schema.LoggerConfig` as a dict."""

    env_name: str
    env_constants: dict[str, Any]
    action_dim: int
    seed: int
    device: str
    num_threads: int | None
    model: ModelConfig
    algo: AlgoConfig
    train: TrainConfig
    logger: dict[str, Any]
    horizon: int
    plot: bool = True
    population: int = 1

    @property
    def algorithm(self) -> Algorithm:
        """The registry entry of ``algo.name``."""
        return algorithm(self.algo.name)

    @property
    def seeds(self) -> list[int]:
        """The seeds of the population's members, in order."""
        return list(range(self.seed, self.seed + self.population))


def _device(device: object) -> str:
    """:func:`pdrl.envs.base.check_device` as a :class:`ConfigError`."""
    from pdrl.envs.base import check_device

    try:
        return check_device(device)
    except ValueError as err:
        raise ConfigError(str(err)) from None


def _env_horizon(
    name: str, constants: dict[str, Any], action_dim: int, initial_action: float | None
) -> int:
    """Build the env once (it checks its constants and ``action_dim``); returns its horizon
    and checks ``model.initial_action`` against its action bounds."""
    from pdrl.envs import make_env

    try:
        env = make_env(name, action_dim, num_envs=1, device="cpu", seed=0, **constants)
    except (ValueError, TypeError) as err:
        raise ConfigError(f"env={name} with action_dim={action_dim}: {err}") from None
    horizon = int(env.horizon)
    low, high = env.ACTION_LOW, env.ACTION_HIGH
    env.close()
    if initial_action is not None and not low < initial_action < high:
        raise ConfigError(
            f"model.initial_action={initial_action!r} is invalid: must lie strictly inside "
            f"{name}'s action bounds ({low}, {high})"
        )
    return horizon


def _member_batching(train: TrainConfig, algo: Algorithm, device: object) -> TrainConfig:
    """``train.member_batching`` resolved: ``auto`` is the algorithm's CUDA choice on CUDA
    (``vmap`` where supported), else ``loop``; a value the algorithm's learner lacks is an
    error."""
    value = train.member_batching
    if value == "auto":
        cuda = str(device).split(":")[0] == "cuda"
        value = algo.batchings[-1] if cuda else algo.batchings[0]
    elif value not in algo.batchings:
        raise ConfigError(
            f"train.member_batching={value!r} is invalid with algo.name={algo.name!r}: its "
            f"learner supports {list(algo.batchings)}"
        )
    return dataclasses.replace(train, member_batching=value)


def _validate(cfg: Mapping[str, Any]) -> RunSpec:
    unknown: list[str] = []
    scalars = {k: v for k, v in cfg.items() if k not in (*GROUPS, "env", "algo", "hydra")}
    top = parse(TopLevel, scalars, "", unknown)
    algo_node = cfg.get("algo")
    if not isinstance(algo_node, Mapping):
        raise ConfigError(f"algo={algo_node!r} is invalid: must be an algo config group")
    entry = algorithm(algo_node.get("name"))
    algo = parse(entry.config, algo_node, "algo.", unknown)
    groups = {key: parse(cls, cfg.get(key, {}), f"{key}.", unknown) for key, cls in GROUPS.items()}
    train = groups["train"]
    if algo.warmup_episodes >= train.episodes:
        raise ConfigError(
            f"algo.warmup_episodes={algo.warmup_episodes} is invalid: must be < "
            f"train.episodes={train.episodes}, else no episode trains"
        )
    env_node = cfg.get("env")
    if not isinstance(env_node, Mapping):
        raise ConfigError(f"env={env_node!r} is invalid: must be an env config group")
    env_name = validation.check_choice("env.name", env_node.get("name"), ENV_NAMES)
    if unknown:
        raise unknown_keys(unknown)
    # the checks that need torch: the device, then the env itself
    device = _device(top.device)
    model = groups["model"]
    constants = {k: v for k, v in env_node.items() if k != "name"}
    return RunSpec(
        env_name=env_name,
        env_constants=constants,
        action_dim=top.action_dim,
        seed=top.seed,
        device=device,
        num_threads=top.num_threads,
        model=model,
        algo=algo,
        train=_member_batching(train, entry, top.device),
        logger=dataclasses.asdict(groups["logger"]),
        horizon=_env_horizon(env_name, constants, top.action_dim, model.initial_action),
        plot=top.plot,
        population=top.population,
    )


def validate_config(cfg: Mapping[str, Any]) -> RunSpec:
    """Check a resolved config (plain nested dict, e.g. ``OmegaConf.to_container``).

    Raises :class:`ConfigError` on the first bad key; returns the typed :class:`RunSpec`.
    """
    try:
        return _validate(cfg)
    except ConfigError:
        raise
    except validation.InvalidValue as err:
        raise ConfigError(str(err)) from None


CONF_DIR = Path(__file__).resolve().parents[1] / "conf"
"""The Hydra config tree that ``python -m pdrl.run`` composes."""


def compose_spec(*overrides: str) -> RunSpec:
    """The validated spec of ``conf/`` with ``overrides`` (what ``python -m pdrl.run
    overrides...`` would train), for tools that need the training defaults."""
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=list(overrides))
    return validate_config(OmegaConf.to_container(cfg, resolve=True))


def schema_table() -> list[tuple[str, str, str]]:
    """``(key, type, doc)`` of every setting: the top level, the groups, then each
    algorithm's own settings (``algo.*`` of its config dataclass). The ``env.*`` constants
    are the fields of the env's parameters dataclass (:mod:`pdrl.envs`)."""
    rows = describe(TopLevel)
    for key, cls in GROUPS.items():
        rows += describe(cls, f"{key}.")
    seen: set[str] = set()
    for entry in ALGORITHMS.values():
        for key, kind, doc in describe(entry.config, "algo."):
            if key not in seen:
                seen.add(key)
                rows.append((key, kind, doc))
    return rows


if __name__ == "__main__":  # python -m pdrl.config: the schema as a table
    for key, kind, doc in schema_table():
        print(f"{key:32s} {kind:14s} {doc}")
    print(
        f"{'env.*':32s} {'':14s} the env's constants: PDEModelParams, HeatInvaderParams (pdrl/envs)"
    )
