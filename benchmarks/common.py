"""Shared set-up of the training benchmarks: a run's spec from Hydra overrides, its population
and learner, and filling a population's replay with collected episodes (the pieces
``python -m pdrl.run`` uses); and the PASS/FAIL line of a benchmark's checks."""

from __future__ import annotations

import time

import torch

from pdrl.config import RunSpec, compose_spec
from pdrl.train.components import (
    REPLAY_KEYS,
    Population,
    PopulationPolicy,
    build_population,
    make_learner,
)
from pdrl.train.learners.base import Learner


def run_spec(*overrides: str) -> RunSpec:
    """The validated spec of ``python -m pdrl.run <overrides>``, without a dashboard logger."""
    return compose_spec(*overrides, "logger=none")


def build(spec: RunSpec) -> tuple[Population, Learner]:
    """The run's population and its algorithm's learner (as the trainer builds them)."""
    pop = build_population(spec)
    return pop, make_learner(spec, pop)


def collect(pop: Population, policy: PopulationPolicy, steps: int) -> float:
    """Roll ``steps`` env steps of every member into the replay; returns the rollout's seconds."""
    t0 = time.perf_counter()
    with torch.no_grad():
        batch = pop.env.rollout(steps, policy, break_when_any_done=False)
    seconds = time.perf_counter() - t0
    flat = batch.select(*REPLAY_KEYS).reshape(pop.size, -1)
    pop.replay.extend({key: flat.get(key) for key in REPLAY_KEYS})
    return seconds


def check(passed: bool, line: str) -> bool:
    """Print ``line`` followed by PASS or FAIL; returns ``passed`` (for ``ok &= check(...)``)."""
    print(f"{line} {'PASS' if passed else 'FAIL'}")
    return passed
