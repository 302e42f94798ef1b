"""Shared set-up of the training benchmarks: a run's spec from Hydra overrides, and filling a
population's replay with collected episodes (the pieces ``python -m pdrl.run`` uses)."""

from __future__ import annotations

import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from pdrl.config import RunSpec, validate_config
from pdrl.train.components import REPLAY_KEYS, Population, PopulationPolicy

CONF = Path(__file__).resolve().parents[1] / "conf"


def run_spec(*overrides: str) -> RunSpec:
    """The validated spec of ``python -m pdrl.run <overrides>``, without a dashboard logger."""
    with initialize_config_dir(str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=[*overrides, "logger=none"])
    return validate_config(OmegaConf.to_container(cfg, resolve=True))


def collect(pop: Population, policy: PopulationPolicy, steps: int) -> float:
    """Roll ``steps`` env steps of every member into the replay; returns the rollout's seconds."""
    t0 = time.perf_counter()
    with torch.no_grad():
        batch = pop.env.rollout(steps, policy, break_when_any_done=False)
    seconds = time.perf_counter() - t0
    flat = batch.select(*REPLAY_KEYS).reshape(pop.size, -1)
    pop.replay.extend({key: flat.get(key) for key in REPLAY_KEYS})
    return seconds
