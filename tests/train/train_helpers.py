"""Helpers for the training tests: compose configs with Hydra, run tiny trainings in-process."""

from __future__ import annotations

import csv
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from pdrl.config import validate_config
from pdrl.train import Trainer, TrainResult

CONF = Path(__file__).resolve().parents[2] / "conf"

# A run of a few seconds: PDE Model on a 2x2 grid, 10-step episodes, no dashboard.
TINY = (
    "env=pde_model",
    "action_dim=4",
    "env.horizon=10",
    "train.episodes=5",
    "train.eval_every=2",
    "train.eval_episodes=2",
    "train.progress=false",
    "logger=none",
    "algo.batch_size=16",
    "algo.warmup_episodes=1",
    "model.hidden=16",
    "model.head_hidden=8",
)


def compose_config(*overrides: str) -> dict:
    """The resolved config for ``overrides`` (what ``python -m pdrl.run`` would see)."""
    with initialize_config_dir(str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=list(overrides))
    return OmegaConf.to_container(cfg, resolve=True)


def train(run_dir: Path, *overrides: str) -> TrainResult:
    """Compose, validate and train into ``run_dir`` in this process."""
    config = compose_config(*TINY, *overrides)
    return Trainer(validate_config(config), run_dir, config).run()


def read_metrics(run_dir: Path) -> list[dict[str, str]]:
    with open(run_dir / "metrics.csv", newline="") as f:
        return list(csv.DictReader(f))


def curve(run_dir: Path) -> list[tuple[str, ...]]:
    """metrics.csv rows without the wall-clock column (the only non-reproducible one)."""
    return [tuple(v for k, v in row.items() if k != "wall_time_s") for row in read_metrics(run_dir)]


def actor_weights(run_dir: Path) -> dict[str, torch.Tensor]:
    return torch.load(run_dir / "actor.pt", weights_only=True)["state_dict"]
