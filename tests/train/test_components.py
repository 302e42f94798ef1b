"""Pieces of the pipeline checked in isolation: the population's DDPG update against TorchRL's
DDPGLoss, the per-member replay and its chunked sampling, the run folder."""

from __future__ import annotations

import errno
import math
import os

import pytest
import torch
from tensordict import TensorDict
from torchrl.objectives import DDPGLoss, ValueEstimators
from train_helpers import TINY, compose_config

from pdrl.config import validate_config
from pdrl.train.components import (
    REPLAY_KEYS,
    PopulationPolicy,
    PopulationReplay,
    build_population,
    make_learner,
)
from pdrl.train.learners.base import SAMPLE_CHUNK
from pdrl.train.rundir import METRICS_HEADER, RunFolder, atomic_write_bytes


def test_metrics_truncation_keeps_checkpointed_rows_and_drops_torn_lines(tmp_path):
    folder = RunFolder(tmp_path)
    for e in range(1, 5):
        folder.append_metrics({"episode": e, "env_steps": 10 * e, "mean_reward": -0.5})
    with open(folder.metrics, "a") as f:
        f.write("5,50,-0.4")  # a kill in the middle of a line
    folder.truncate_metrics(3)
    lines = folder.metrics.read_text().splitlines()
    assert lines[0] == ",".join(METRICS_HEADER)
    assert [line.split(",")[0] for line in lines[1:]] == ["1", "2", "3"]
    assert lines[1] == "1,10,-0.5" + "," * (len(METRICS_HEADER) - 3)  # absent values: empty


def _filled(*overrides: str):
    """A population with one random-action episode per member in its replay."""
    spec = validate_config(compose_config(*TINY, *overrides))
    pop = build_population(spec)
    policy = PopulationPolicy(pop, mode="random")
    with torch.no_grad():
        rollout = pop.env.rollout(spec.horizon, policy, break_when_any_done=False)
    flat = rollout.select(*REPLAY_KEYS).reshape(pop.size, -1)
    pop.replay.extend({key: flat.get(key) for key in REPLAY_KEYS})
    return spec, pop


@pytest.mark.filterwarnings("ignore:No target network updater")  # the targets are ours here
def test_population_losses_equal_torchrl_ddpg_loss():
    """The written-out update is DDPGLoss with TD(0): same critic and actor losses, and the
    same gradients, on the same batch with the same networks."""
    spec, pop = _filled("algo=ddpg_ad", "population=2", "algo.reward_scale=3.0")
    upd = make_learner(spec, pop)
    batch = next(upd.samples(1))
    i = 1
    loss = DDPGLoss(pop.actors[i], pop.critics[i], delay_actor=True, delay_value=True)
    loss.make_value_estimator(ValueEstimators.TD0, gamma=spec.algo.gamma)
    n = batch["action"].shape[1]
    desc = pop.descriptors.expand(n, *pop.descriptors.shape)
    td = TensorDict(
        {
            "observation": batch["observation"][i],
            "action": batch["action"][i],
            "action_descriptors": desc,
            "next": {
                "observation": batch[("next", "observation")][i],
                "action_descriptors": desc,
                "reward": batch[("next", "reward")][i],
                "terminated": batch[("next", "terminated")][i],
                "done": batch[("next", "terminated")][i],
            },
        },
        [n],
    )
    expected = loss(td)
    value, actor = upd._member_losses(i, batch)
    torch.testing.assert_close(value, expected["loss_value"])
    torch.testing.assert_close(actor, expected["loss_actor"])
    params = [*pop.actors[i].parameters(), *pop.critics[i].parameters()]
    mine = torch.autograd.grad(value + actor, params)
    theirs = torch.autograd.grad(expected["loss_value"] + expected["loss_actor"], params)
    for a, b in zip(mine, theirs, strict=True):
        torch.testing.assert_close(a, b)


def test_chunked_replay_sampling_gives_per_member_minibatches():
    spec, pop = _filled("algo=ddpg", "population=3")
    n = SAMPLE_CHUNK + 3  # one full chunk and a partial one
    batches = list(make_learner(spec, pop).samples(n))
    assert len(batches) == n
    b = spec.algo.batch_size
    assert all(x["action"].shape == (3, b, spec.action_dim) for x in batches)
    assert all(x[("next", "reward")].shape == (3, b, 1) for x in batches)
    critic, actor = make_learner(spec, pop).update(2, episode=1)
    assert len(critic) == len(actor) == 3 and all(math.isfinite(c) for c in critic)


def test_replay_ring_keeps_the_newest_transitions():
    replay = PopulationReplay(members=2, capacity=5, device="cpu")
    for start in (0, 3, 6):
        values = torch.arange(start, start + 3, dtype=torch.float32)
        replay.extend({"x": torch.stack([values, -values]).unsqueeze(-1)})
    assert len(replay) == 5
    assert sorted(replay.data["x"][0, :, 0].tolist()) == [4.0, 5.0, 6.0, 7.0, 8.0]
    torch.testing.assert_close(replay.data["x"][1], -replay.data["x"][0])
    drawn = replay.sample([torch.Generator().manual_seed(0)] * 2, 50)["x"]
    assert set(drawn[0, :, 0].tolist()) <= {4.0, 5.0, 6.0, 7.0, 8.0}


def test_a_failing_write_names_the_file(tmp_path, monkeypatch):
    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    folder = RunFolder(tmp_path)
    folder.append_metrics({"episode": 1, "env_steps": 10, "mean_reward": -0.5})
    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError, match=f"No space left on device: '{folder.metrics}'"):
        folder.append_metrics({"episode": 2, "env_steps": 20, "mean_reward": -0.4})
    with pytest.raises(OSError, match=f"No space left on device: '{folder.checkpoint}.tmp'"):
        atomic_write_bytes(folder.checkpoint, b"x")
