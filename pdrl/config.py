"""Validate a composed run config before any work and turn it into a typed :class:`RunSpec`.

Every user-facing key is checked against its type and range or choices; a bad one raises
:class:`ConfigError` (a ``ValueError``) whose message names the key, the value and what is
allowed. Unknown keys (typos such as ``+train.episode=5``) are errors too. The env's own
constants and ``action_dim`` are checked by the env itself: :func:`validate_config` builds
one env (a few milliseconds) and re-raises its complaint with the env name attached. The
whole check takes well under a second. Importing this module does not import torch: every
check that needs it (the device, the env) comes after the pure-Python ones, so a bad value
of those is reported before torch is loaded.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from omegaconf import OmegaConf

from pdrl.names import (
    ALGO_NAMES,
    CRITIC_KINDS,
    DESCRIPTOR_FEATURES,
    ENCODER_KINDS,
    ENV_NAMES,
    NOISE_KINDS,
)

if TYPE_CHECKING:
    from pdrl.agents import ModelConfig

LOGGER_NAMES = ("wandb", "csv", "none")
MEMBER_BATCHING = ("auto", "loop", "vmap")
MAX_SEED = 2**63 - 1  # torch.manual_seed's largest seed that every member's RNG accepts
WANDB_MODES = ("offline", "online", "disabled")


def seed_dir(seed: int, population: int) -> str:
    """The run dir's last part (resolver ``pdrl_seed_dir`` of ``conf/config.yaml``):
    ``/seed<s>`` for a single run, empty for a population (its members are ``seed<s>/`` below)."""
    return f"/seed{seed}" if int(population) == 1 else ""


OmegaConf.register_new_resolver("pdrl_seed_dir", seed_dir, replace=True)


class ConfigError(ValueError):
    """A config value is invalid; the message names the key, the value and what is allowed."""


@dataclass(frozen=True)
class NoiseSpec:
    kind: str
    sigma_init: float
    sigma_end: float
    anneal_episodes: int
    ou_theta: float
    ou_dt: float
    correlation_length: float


@dataclass(frozen=True)
class AlgoSpec:
    """DDPG hyper-parameters (defaults: Lillicrap et al. 2016, see ``conf/algo/ddpg.yaml``)."""

    name: str
    actor_lr: float
    critic_lr: float
    gamma: float
    tau: float
    batch_size: int
    buffer_size: int
    updates_per_step: float
    warmup_episodes: int
    reward_scale: float
    noise: NoiseSpec


@dataclass(frozen=True)
class TrainSpec:
    episodes: int
    num_envs: int
    eval_every: int
    eval_episodes: int
    eval_seed: int
    checkpoint_every: int
    progress: bool
    member_batching: str = "loop"  # resolved: loop | vmap (see conf/config.yaml)
    restart: bool = False  # start over a run folder that cannot be resumed
    eval_frames: bool = True  # a picture of each evaluation (run folder and dashboard)


@dataclass(frozen=True)
class RunSpec:
    """Everything a training run needs, validated. ``env_constants`` = ``env`` minus ``name``."""

    env_name: str
    env_constants: dict[str, Any]
    action_dim: int
    seed: int
    device: str
    num_threads: int | None
    model: ModelConfig
    algo: AlgoSpec
    train: TrainSpec
    logger: dict[str, Any] = field(default_factory=dict)
    horizon: int = 50
    plot: bool = True  # pdrl.run plots the learning curve after training
    population: int = 1  # members (seeds seed .. seed + population - 1) trained in one process

    @property
    def seeds(self) -> list[int]:
        """The seeds of the population's members, in order."""
        return list(range(self.seed, self.seed + self.population))


_MISSING = object()


class _Reader:
    """Reads dotted keys from a nested dict, checks them, and remembers which were read."""

    def __init__(self, cfg: Mapping[str, Any]) -> None:
        self.cfg = cfg
        self.read: set[str] = set()

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        node: Any = self.cfg
        for part in key.split("."):
            if not isinstance(node, Mapping) or part not in node:
                if default is not _MISSING:
                    self.read.add(key)
                    return default
                raise ConfigError(f"config key {key} is missing")
            node = node[part]
        self.read.add(key)
        return node

    def int(self, key: str, low: int | None = None, default: Any = _MISSING) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}={value!r} is invalid: expected an integer")
        if low is not None and value < low:
            raise ConfigError(f"{key}={value!r} is invalid: must be an integer >= {low}")
        return value

    def float(
        self,
        key: str,
        *,
        gt: float | None = None,
        ge: float | None = None,
        lt: float | None = None,
        le: float | None = None,
        default: Any = _MISSING,
    ) -> float:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{key}={value!r} is invalid: expected a number")
        value = float(value)
        bounds = [
            (gt, lambda v, b: v > b, "> {}"),
            (ge, lambda v, b: v >= b, ">= {}"),
            (lt, lambda v, b: v < b, "< {}"),
            (le, lambda v, b: v <= b, "<= {}"),
        ]
        allowed = " and ".join(t.format(b) for b, _, t in bounds if b is not None)
        if not math.isfinite(value) or not all(
            ok(value, b) for b, ok, _ in bounds if b is not None
        ):
            suffix = f" {allowed}" if allowed else ""
            raise ConfigError(f"{key}={value!r} is invalid: must be a finite number{suffix}")
        return value

    def choice(self, key: str, allowed: tuple[str, ...], default: Any = _MISSING) -> str:
        value = self.raw(key, default)
        if value not in allowed:
            raise ConfigError(f"{key}={value!r} is invalid: allowed values are {list(allowed)}")
        return value

    def bool(self, key: str, default: Any = _MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise ConfigError(f"{key}={value!r} is invalid: expected true or false")
        return value

    def str(self, key: str, default: Any = _MISSING, optional: bool = False) -> str | None:
        value = self.raw(key, default)
        if value is None and optional:
            return None
        if not isinstance(value, str) or not value:
            raise ConfigError(f"{key}={value!r} is invalid: expected a non-empty string")
        return value

    def unknown_keys(self, skip: tuple[str, ...]) -> list[str]:
        found: list[str] = []

        def walk(node: Any, prefix: str) -> None:
            for k, v in node.items():
                key = f"{prefix}{k}"
                if key in skip or key in self.read:
                    continue
                if isinstance(v, Mapping) and any(r.startswith(key + ".") for r in self.read):
                    walk(v, key + ".")
                else:
                    found.append(key)

        walk(self.cfg, "")
        return found


def _device(device: object) -> str:
    """:func:`pdrl.envs.base.check_device` as a :class:`ConfigError`."""
    from pdrl.envs.base import check_device

    try:
        return check_device(device)
    except ValueError as err:
        raise ConfigError(str(err)) from None


def _algo(r: _Reader) -> tuple[AlgoSpec, dict[str, Any]]:
    name = r.choice("algo.name", ALGO_NAMES)
    noise_kind = r.choice("algo.noise.kind", NOISE_KINDS)
    sigma_init = r.float("algo.noise.sigma_init", ge=0.0)
    noise = NoiseSpec(
        kind=noise_kind,
        sigma_init=sigma_init,
        sigma_end=r.float("algo.noise.sigma_end", ge=0.0, le=sigma_init),
        anneal_episodes=r.int("algo.noise.anneal_episodes", low=1),
        ou_theta=r.float("algo.noise.ou_theta", gt=0.0),
        ou_dt=r.float("algo.noise.ou_dt", gt=0.0),
        correlation_length=r.float("algo.noise.correlation_length", ge=0.0),
    )
    if noise.correlation_length > 0 and noise_kind != "gaussian":
        raise ConfigError(
            f"algo.noise.correlation_length={noise.correlation_length!r} is invalid with "
            f"algo.noise.kind={noise_kind!r}: spatially correlated noise is Gaussian only "
            "(use 0 with ou)"
        )
    batch_size = r.int("algo.batch_size", low=1)
    spec = AlgoSpec(
        name=name,
        actor_lr=r.float("algo.actor_lr", gt=0.0),
        critic_lr=r.float("algo.critic_lr", gt=0.0),
        gamma=r.float("algo.gamma", ge=0.0, lt=1.0),
        tau=r.float("algo.tau", gt=0.0, le=1.0),
        batch_size=batch_size,
        buffer_size=r.int("algo.buffer_size", low=batch_size),
        updates_per_step=r.float("algo.updates_per_step", gt=0.0),
        warmup_episodes=r.int("algo.warmup_episodes", low=0),
        reward_scale=r.float("algo.reward_scale", gt=0.0),
        noise=noise,
    )
    extra: dict[str, Any] = {}
    if name == "ddpg_sep":
        extra["sep_hidden"] = r.int("algo.sep_hidden", low=1)
    if name == "ddpg_ad":
        extra["descriptor_features"] = r.choice("algo.descriptor_features", DESCRIPTOR_FEATURES)
        extra["fourier_freqs"] = r.int("algo.fourier_freqs", low=1)
        extra["local_channels"] = r.int("algo.local_channels", low=0)
    return spec, extra


def _logger(r: _Reader) -> dict[str, Any]:
    name = r.choice("logger.name", LOGGER_NAMES)
    out: dict[str, Any] = {"name": name}
    if name == "wandb":
        out["mode"] = r.choice("logger.mode", WANDB_MODES)
        out["project"] = r.str("logger.project")
        out["group"] = r.str("logger.group")
        out["entity"] = r.str("logger.entity", default=None, optional=True)
        out["job_type"] = r.str("logger.job_type", default=None, optional=True)
        tags = r.raw("logger.tags", default=[])
        if not isinstance(tags, list | tuple) or not all(isinstance(t, str) for t in tags):
            raise ConfigError(f"logger.tags={tags!r} is invalid: expected a list of strings")
        out["tags"] = list(tags)
    return out


def _env_keys(r: _Reader) -> tuple[str, dict[str, Any]]:
    """``env.name`` and the env's constants (checked by the env itself, :func:`_env_horizon`)."""
    env_cfg = r.raw("env")
    if not isinstance(env_cfg, Mapping):
        raise ConfigError(f"env={env_cfg!r} is invalid: expected an env config group")
    name = r.choice("env.name", ENV_NAMES)
    r.read.add("env")
    return name, {k: v for k, v in env_cfg.items() if k != "name"}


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


def _initial_action(r: _Reader) -> float | None:
    """``model.initial_action``: ``null`` or a number (checked against the env's action bounds
    in :func:`_env`)."""
    if r.raw("model.initial_action", default=None) is None:
        return None
    return r.float("model.initial_action")


def _member_batching(r: _Reader, device: object) -> str:
    """``train.member_batching`` resolved: ``auto`` is ``vmap`` on CUDA, else ``loop``
    (``device`` as configured, checked later)."""
    value = r.choice("train.member_batching", MEMBER_BATCHING, default="auto")
    if value == "auto":
        return "vmap" if str(device).split(":")[0] == "cuda" else "loop"
    return value


def validate_config(cfg: Mapping[str, Any]) -> RunSpec:
    """Check a resolved config (plain nested dict, e.g. ``OmegaConf.to_container``).

    Raises :class:`ConfigError` on the first bad key; returns the typed :class:`RunSpec`.
    """
    r = _Reader(cfg)
    action_dim = r.int("action_dim", low=1)
    population = r.int("population", low=1, default=1)
    seed = r.int("seed", low=0)
    if seed + population - 1 > MAX_SEED:
        raise ConfigError(
            f"seed={seed!r} is invalid with population={population}: the seeds seed .. "
            f"seed + population - 1 must be integers in [0, {MAX_SEED}]"
        )
    device = r.raw("device")  # checked last (needs torch)
    threads = r.raw("num_threads", default=None)
    if threads is not None:
        threads = r.int("num_threads", low=1)
    algo, extra = _algo(r)
    model = dict(
        encoder=r.choice("model.encoder", ENCODER_KINDS),
        hidden=r.int("model.hidden", low=1),
        encoder_layers=r.int("model.encoder_layers", low=1),
        head_hidden=r.int("model.head_hidden", low=1),
        critic=r.choice("model.critic", CRITIC_KINDS),
        critic_channels=r.int("model.critic_channels", low=1),
        initial_action=_initial_action(r),
        **extra,
    )
    episodes = r.int("train.episodes", low=1)
    train = TrainSpec(
        episodes=episodes,
        num_envs=r.int("train.num_envs", low=1),
        eval_every=r.int("train.eval_every", low=0),
        eval_episodes=r.int("train.eval_episodes", low=1),
        eval_seed=r.int("train.eval_seed", low=0),
        checkpoint_every=r.int("train.checkpoint_every", low=1),
        progress=r.bool("train.progress"),
        member_batching=_member_batching(r, device),
        restart=r.bool("train.restart", default=False),
        eval_frames=r.bool("train.eval_frames", default=True),
    )
    if algo.warmup_episodes >= episodes:
        raise ConfigError(
            f"algo.warmup_episodes={algo.warmup_episodes} is invalid: must be < "
            f"train.episodes={episodes}, else no episode trains"
        )
    logger = _logger(r)
    plot = r.bool("plot", default=True)
    env_name, constants = _env_keys(r)
    unknown = r.unknown_keys(skip=("hydra",))
    if unknown:
        raise ConfigError(
            f"unknown config key(s) {unknown}: not used by pdrl (check the spelling; "
            "see conf/config.yaml and conf/algo/*.yaml for the allowed keys)"
        )
    # the checks that need torch: the device, then the env itself
    from pdrl.agents import ModelConfig

    device = _device(device)
    horizon = _env_horizon(env_name, constants, action_dim, model["initial_action"])
    return RunSpec(
        env_name=env_name,
        env_constants=constants,
        action_dim=action_dim,
        seed=seed,
        device=device,
        num_threads=threads,
        model=ModelConfig(**model),
        algo=algo,
        train=train,
        logger=logger,
        horizon=horizon,
        plot=plot,
        population=population,
    )
