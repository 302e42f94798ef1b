"""Config validation: bad inputs fail at start-up, before any training, naming key, value and
what is allowed.

Most rows go through the real compose path in-process (``hydra.compose`` of ``conf/`` with the
overrides a user would type, then :func:`pdrl.config.validate_config`, exactly what
``python -m pdrl.run`` does before it builds anything); a few go through a subprocess of
``python -m pdrl.run``. "Fast" is asserted as "before training" (no metrics, status or
checkpoint in the run folder), never on wall time.
"""

import re
from dataclasses import dataclass

import pytest
import torch
from hydra.errors import HydraException
from robust_run import Child, cli, compose

from pdrl.config import ConfigError, validate_config

HEAT = ("env=heat_invader", "action_dim=25")


@dataclass(frozen=True)
class Bad:
    """One bad input: ``overrides`` (on top of the tiny run's) must fail with a message that
    contains ``key`` and ``value`` (literally) and matches ``allowed`` (a regex)."""

    overrides: tuple[str, ...]
    key: str
    value: str
    allowed: str

    @property
    def id(self) -> str:
        return " ".join(self.overrides)


def _no_gpu_device() -> tuple[str, str]:
    """A CUDA device this machine does not have, and what the message must say is allowed."""
    if not torch.cuda.is_available():
        return "cuda", r"no CUDA GPU .*use device=cpu"
    return f"cuda:{torch.cuda.device_count()}", rf"only {torch.cuda.device_count()} GPU"


NO_GPU, NO_GPU_ALLOWED = _no_gpu_device()

BAD = [
    # ---- top level: types, negatives, zero, choices
    Bad(("action_dim=abc",), "action_dim", "'abc'", r"integer"),
    Bad(("action_dim=2.5",), "action_dim", "2.5", r"integer"),
    Bad(("action_dim=true",), "action_dim", "True", r"integer"),
    Bad(("action_dim=0",), "action_dim", "0", r">= 1"),
    Bad(("action_dim=-4",), "action_dim", "-4", r">= 1"),
    Bad(("action_dim=17",), "action_dim", "17", r"square action_dim d\*d"),  # pde_model: d*d
    Bad((*HEAT[:1], "action_dim=53"), "action_dim", "53", r"at most 50 rows and 50 columns"),
    Bad(("seed=-1",), "seed", "-1", r">= 0"),
    Bad(("seed=1.5",), "seed", "1.5", r"integer"),
    Bad((f"device={NO_GPU}",), "device", NO_GPU, NO_GPU_ALLOWED),
    Bad(("device=tpu",), "device", "'tpu'", r"cpu, cuda, cuda:N .* or mps"),
    Bad(("num_threads=0",), "num_threads", "0", r">= 1"),
    # ---- trainer counts
    Bad(("train.episodes=0",), "train.episodes", "0", r">= 1"),
    Bad(("train.episodes=ten",), "train.episodes", "'ten'", r"integer"),
    Bad(("train.num_envs=0",), "train.num_envs", "0", r">= 1"),
    Bad(("train.eval_every=-1",), "train.eval_every", "-1", r">= 0"),
    Bad(("train.eval_episodes=0",), "train.eval_episodes", "0", r">= 1"),
    Bad(("train.checkpoint_every=0",), "train.checkpoint_every", "0", r">= 1"),
    Bad(("train.progress=maybe",), "train.progress", "'maybe'", r"true or false"),
    # ---- algorithm hyper-parameters
    # Hydra: an unknown group option (the available ones are listed)
    Bad(("algo=sac",), "algo", "sac", r"ddpg\s+ddpg_ad\s+ddpg_sep\s+td3\s+td3_ad"),
    Bad(("algo.batch_size=0",), "algo.batch_size", "0", r">= 1"),
    Bad(("algo.buffer_size=8",), "algo.buffer_size", "8", r">= 16"),  # smaller than a batch
    Bad(("algo.actor_lr=-0.001",), "algo.actor_lr", "-0.001", r"finite number > 0"),
    Bad(("algo.critic_lr=nan",), "algo.critic_lr", "nan", r"finite number > 0"),
    Bad(("algo.critic_lr=inf",), "algo.critic_lr", "inf", r"finite number > 0"),
    Bad(("algo.gamma=1.0",), "algo.gamma", "1.0", r">= 0.0 and < 1.0"),
    Bad(("algo.tau=0",), "algo.tau", "0", r"> 0.0 and <= 1.0"),
    Bad(("algo.updates_per_step=0",), "algo.updates_per_step", "0", r"> 0"),
    Bad(("algo.warmup_episodes=10",), "algo.warmup_episodes", "10", r"< train.episodes=10"),
    Bad(("algo.noise.kind=pink",), "algo.noise.kind", "'pink'", r"\['gaussian', 'ou'\]"),
    Bad(("algo.noise.sigma_init=-0.1",), "algo.noise.sigma_init", "-0.1", r">= 0"),
    Bad(("algo.noise.sigma_end=0.9",), "algo.noise.sigma_end", "0.9", r"<= 0.5"),
    Bad(("algo=ddpg_sep", "algo.sep_hidden=0"), "algo.sep_hidden", "0", r">= 1"),
    Bad(
        ("algo=ddpg_ad", "algo.descriptor_features=polar"),
        "algo.descriptor_features",
        "'polar'",
        r"\['raw', 'fourier'\]",
    ),
    # ---- model, logger
    Bad(("model.encoder=transformer",), "model.encoder", "'transformer'", r"'mlp', 'cnn'"),
    Bad(("model.hidden=0",), "model.hidden", "0", r">= 1"),
    Bad(("logger=wandb", "logger.mode=cloud"), "logger.mode", "'cloud'", r"'offline', 'online'"),
    Bad(("logger=tensorboard",), "logger", "tensorboard", r"csv\s+none\s+wandb"),  # Hydra
    # ---- env names and physical constants (checked by the env itself)
    Bad(("env=heat_equation",), "env", "heat_equation", r"heat_invader\s+pde_model"),  # Hydra
    Bad(("env.dt=0",), "dt", "0", r"> 0"),
    Bad(("env.dt=-0.25",), "dt", "-0.25", r"> 0"),
    Bad(("env.dt=abc",), "dt", "'abc'", r"a number"),
    Bad(("env.diffusivity=nan",), "diffusivity", "nan", r"finite"),
    Bad(("env.horizon=0",), "horizon", "0", r">= 1"),
    Bad(("env.grid_size=0",), "grid_size", "0", r">= 1"),
    Bad(("env.action_cost=-1",), "action_cost", "-1", r">= 0"),
    Bad(("env.bump_margin=0.5",), "bump_margin", "0.5", r">= 0 and < 0.5"),
    Bad(("env.adapter=spline",), "adapter", "'spline'", r"'partition', 'gaussian'"),
    # the user typed env.solver_method: "method must be one of" names the solver's argument
    Bad(("env.solver_method=rk4",), "solver_method", "'rk4'", r"'exponential', 'euler'"),
    Bad((*HEAT, "env.fan_peak_speed=0"), "fan_peak_speed", "0", r"> 0"),
    Bad((*HEAT, "env.max_invaders=0"), "max_invaders", "0", r">= 1"),
    Bad((*HEAT, "env.min_invaders=3"), "min_invaders", "3", r"max_invaders=2 must be >="),
    # explicit Euler needs ~dt * 4 kappa / dx^2 sub-steps per env step: dt=1e6 would hang the
    # run (millions of sub-steps per step); the solver must state and enforce a limit
    Bad(("env.solver_method=euler", "env.dt=1e6"), "dt", "1000000.0", r"sub-?steps"),
    # ---- unknown keys
    Bad(("+train.episode=5",), "train.episode", "unknown", r"python -m pdrl.config"),
    Bad(("+env.speed=2",), "speed", "unknown", r"allowed: \(.*'diffusivity'"),
    # Hydra refuses an override of a key that is not in the config, before pdrl runs
    Bad(("train.episode=5",), "train.episode", "=5", r"To append to your config use \+"),
]


def validation_error(overrides: tuple[str, ...]) -> str:
    """The error message composing + validating ``overrides`` gives (fails if none)."""
    try:
        validate_config(compose(*overrides))
    except (ConfigError, HydraException) as err:
        return str(err)
    raise AssertionError(f"{overrides} was accepted")


def check_message(bad: Bad, message: str) -> None:
    assert bad.key in message, f"key {bad.key!r} not named in: {message}"
    assert bad.value in message, f"value {bad.value!r} not named in: {message}"
    assert re.search(bad.allowed, message), f"allowed /{bad.allowed}/ not stated in: {message}"


def test_the_table_is_big_enough_and_each_row_is_bad_alone():
    assert len(BAD) >= 25
    assert len({b.id for b in BAD}) == len(BAD)
    validate_config(compose())  # the base config itself is good


@pytest.mark.parametrize("bad", BAD, ids=[b.id for b in BAD])
def test_bad_input_is_rejected_naming_key_value_and_allowed(bad):
    check_message(bad, validation_error(bad.overrides))


# a few rows end to end: pdrl's own checks (device, unknown key, env constant) and Hydra's
CLI_IDS = {f"device={NO_GPU}", "+train.episode=5", "env.dt=-0.25", "env=heat_equation"}
CLI_ROWS = [b for b in BAD if b.id in CLI_IDS]


@pytest.mark.parametrize("bad", CLI_ROWS, ids=[b.id for b in CLI_ROWS])
def test_bad_input_through_the_cli_fails_before_training(bad, tmp_path):
    run = tmp_path / "run"
    child = Child(cli(run, *bad.overrides), tmp_path / "run.log")
    rc = child.wait()
    out = child.output()
    check_message(bad, out)
    for name in ("metrics.csv", "status.json", "checkpoint.pt", "config.yaml", "replay"):
        assert not (run / name).exists(), f"{name} written although the config is bad:\n{out}"
    # pdrl/run.py documents exit status 2 for a bad config (1 is "diverged")
    assert rc == 2, f"exit status {rc} for a bad config, documented: 2\n{out}"
