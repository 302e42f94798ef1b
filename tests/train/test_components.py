"""Pieces of the pipeline checked in isolation: the fused target update, the run folder."""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives import DDPGLoss, SoftUpdate

from pdrl.train.components import FusedSoftUpdate
from pdrl.train.rundir import METRICS_HEADER, RunFolder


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
    assert lines[1] == "1,10,-0.5,,,,,"  # empty cells for absent values
