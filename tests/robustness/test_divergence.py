"""Divergence: a non-finite field, action or loss stops the run with a message naming what went
non-finite and where, marks the folder failed, and keeps every row written before.

The NaNs are injected in-process at episode 3 of a tiny run (episode 1 is the random warm-up):
into the env's temperature field as the solver reads it, into the actor's weights, or into the
critic's weights, by wrapping the real components (nothing is stubbed out). One more case goes
through the CLI with an env constant that makes the reward overflow.
"""

import math
import re

import pytest
import torch
from robust_run import EPISODES, Child, cli, curve, metrics_rows, status, train_in_process

import pdrl.train.trainer as trainer_module
from pdrl.train.learners.base import Learner

HORIZON = 10  # env.horizon of the tiny runs
UPDATES_PER_EPISODE = 10  # updates_per_step (1.0) x horizon


def poison_field(pop) -> None:
    """The training env's field turns NaN as the solver reads it at episode 3, step 4."""
    solver = pop.env.solver
    real_forward = solver.forward
    calls = {"n": 0}

    def forward(T, source=None, velocity_scale=None):
        calls["n"] += 1
        if calls["n"] == 2 * HORIZON + 4:
            T = torch.full_like(T, math.nan)
        return real_forward(T, source, velocity_scale)

    solver.forward = forward


def poison_after_episode_2(params_of):
    """Wrap ``Learner.update``: after episode 2, fill ``params_of(pop)`` with NaN."""
    real_update = Learner.update

    def update(self, n, episode):
        out = real_update(self, n, episode)
        if episode == 2:
            with torch.no_grad():
                for p in params_of(self.pop):
                    p.fill_(math.nan)
        return out

    return update


CASES = {
    "field": (r"episode 3, step 4: T contains \d+ non-finite", None),
    "action": (
        r"non-finite action at episode 3, step 1",
        poison_after_episode_2(lambda pop: pop.actors[0].parameters()),
    ),
    "loss": (
        rf"non-finite critic loss at episode 3, update {UPDATES_PER_EPISODE + 1}",
        poison_after_episode_2(lambda pop: pop.critics[0].parameters()),
    ),
}


@pytest.mark.parametrize("what", sorted(CASES))
def test_injected_nan_fails_the_run_naming_what_and_where(what, baseline, tmp_path, monkeypatch):
    pattern, update = CASES[what]
    if update is None:
        real_build = trainer_module.build_population

        def build(spec):
            pop = real_build(spec)
            poison_field(pop)
            return pop

        monkeypatch.setattr(trainer_module, "build_population", build)
    else:
        monkeypatch.setattr(Learner, "update", update)
    run = tmp_path / "run"
    result = train_in_process(run)
    assert result.state == "failed", result
    assert result.exit_code == trainer_module.EXIT_FAILED
    assert result.episodes == 2
    state = status(run)
    assert state["state"] == "failed" and state["episode"] == 2, state
    assert state["total_episodes"] == EPISODES
    for message in (result.message, state["message"]):
        assert re.search(pattern, message), message
    # everything written before the NaN is kept, and it is what an unpoisoned run wrote
    assert [int(r["episode"]) for r in metrics_rows(run)] == [1, 2]
    assert curve(run) == curve(baseline)[:2]
    assert not (run / "actor.pt").exists()  # a failed run publishes no "final" policy


def test_overflowing_field_through_the_cli(tmp_path):
    run = tmp_path / "run"
    child = Child(cli(run, "env.bump_amplitude=1e30"), tmp_path / "run.log")
    rc = child.wait()
    out = child.output()
    assert rc == trainer_module.EXIT_FAILED, out
    assert "run failed: non-finite next/reward at episode 1, step 1" in out, out
    state = status(run)
    assert state["state"] == "failed" and "next/reward" in state["message"], state
    assert state["episode"] == 0
