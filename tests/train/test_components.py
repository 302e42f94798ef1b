"""Pieces of the pipeline checked in isolation: the fused target update, the chunked replay
sampling, the run folder."""

from __future__ import annotations

import errno
import os
import warnings

import pytest
import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives import DDPGLoss, SoftUpdate
from train_helpers import TINY, compose_config

from pdrl.config import validate_config
from pdrl.train.components import (
    REPLAY_KEYS,
    SAMPLE_CHUNK,
    DDPGUpdater,
    FusedSoftUpdate,
    build_components,
)
from pdrl.train.rundir import METRICS_HEADER, RunFolder, atomic_write_bytes


def _loss(seed: int) -> DDPGLoss:
    torch.manual_seed(seed)
    actor = TensorDictModule(nn.Linear(3, 2), ["observation"], ["action"])

    class Q(nn.Module):
        def __init__(self):
            super().__init__()
            self.net = nn.Linear(5, 1)

        def forward(self, obs, act):
            return self.net(torch.cat([obs, act], -1))

    critic = TensorDictModule(Q(), ["observation", "action"], ["state_action_value"])
    return DDPGLoss(actor, critic, delay_actor=True, delay_value=True)


def test_fused_soft_update_is_bitwise_torchrl_soft_update():
    losses = [_loss(0), _loss(0)]
    updaters = [SoftUpdate(losses[0], tau=0.05), FusedSoftUpdate(losses[1], tau=0.05)]
    for step in range(5):
        for loss, updater in zip(losses, updaters, strict=True):
            with torch.no_grad():  # move the online nets, as an optimiser step would
                for p in loss.actor_network_params.values(True, True):
                    p.add_(0.1 * (step + 1))
                for p in loss.value_network_params.values(True, True):
                    p.mul_(0.9)
            updater.step()
    a, b = (loss.state_dict() for loss in losses)
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not torch.equal(
        a["target_actor_network_params.module.weight"], a["actor_network_params.module.weight"]
    )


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


def test_chunked_replay_sampling_gives_batch_size_minibatches_without_warnings():
    spec = validate_config(compose_config(*TINY, "algo=ddpg"))
    torch.manual_seed(0)
    parts = build_components(spec)
    with torch.no_grad():
        rollout = parts.env.rollout(spec.horizon, parts.policy, break_when_any_done=False)
    parts.replay.extend(rollout.reshape(-1).select(*REPLAY_KEYS))
    n = SAMPLE_CHUNK + 3  # one full chunk and a partial one
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # e.g. TorchRL's batch-size conflict
        batches = list(DDPGUpdater(parts)._samples(n))
        DDPGUpdater(parts).update(2, episode=1)
    assert [b.shape for b in batches] == [torch.Size([spec.algo.batch_size])] * n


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
