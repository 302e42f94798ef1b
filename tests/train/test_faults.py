"""Divergence and logging faults: a NaN anywhere stops the run with a precise message and a
``failed`` status, keeping what was written; a broken dashboard never stops training."""

from __future__ import annotations

import errno
import json
import os
import warnings

import pytest
import torch
from train_helpers import read_metrics, train

import pdrl.train.loggers as loggers_mod
from pdrl.train.learners.base import Learner
from pdrl.train.rundir import RunFolder


def _status(run_dir):
    return json.loads((run_dir / "status.json").read_text())


def _assert_failed(run_dir, result, message, rows):
    assert (result.state, result.exit_code) == ("failed", 1)
    status = _status(run_dir)
    assert status["state"] == "failed"
    assert message in status["message"], status["message"]
    assert [int(r["episode"]) for r in read_metrics(run_dir)] == list(range(1, rows + 1))
    assert (run_dir / "checkpoint.pt").exists()  # everything written so far is kept


def test_nan_actor_weights_stop_at_the_first_bad_action(tmp_path, monkeypatch):
    original = Learner.update

    def update(self, n, episode):
        out = original(self, n, episode)
        if episode == 3:
            with torch.no_grad():
                next(self.pop.actors[0].parameters()).fill_(float("nan"))
        return out

    monkeypatch.setattr(Learner, "update", update)
    result = train(tmp_path)
    _assert_failed(tmp_path, result, "non-finite action at episode 4, step 1", rows=3)


def test_non_finite_field_from_the_solver_names_episode_and_step(tmp_path, monkeypatch):
    import pdrl.train.components as comp

    build = comp.build_population

    def build_with_bad_solver(spec):
        pop = build(spec)
        solver, calls = pop.env.solver, {"n": 0}
        forward = solver.forward

        def exploding(*args, **kwargs):
            calls["n"] += 1
            if calls["n"] == 2 * spec.horizon + 7:  # episode 3, step 7
                raise FloatingPointError("non-finite temperature field T after the solver step")
            return forward(*args, **kwargs)

        solver.forward = exploding
        return pop

    monkeypatch.setattr("pdrl.train.trainer.build_population", build_with_bad_solver)
    result = train(tmp_path)
    _assert_failed(tmp_path, result, "at episode 3, step 7: non-finite temperature field T", rows=2)


def test_nan_reward_is_caught_before_it_reaches_the_replay(tmp_path, monkeypatch):
    import pdrl.train.components as comp

    build = comp.build_population

    def build_with_bad_reward(spec):
        # the training env's own steps only (the reference controllers run other envs)
        pop = build(spec)
        advance, calls = pop.env._advance, {"n": 0}

        def bad_reward(u, source):
            field, reward = advance(u, source)
            calls["n"] += 1
            if calls["n"] == 10 + 10:  # episode 2, last step: no later action sees it
                reward = torch.full_like(reward, float("nan"))
            return field, reward

        pop.env._advance = bad_reward
        return pop

    monkeypatch.setattr("pdrl.train.trainer.build_population", build_with_bad_reward)
    result = train(tmp_path, "train.eval_every=0")
    _assert_failed(tmp_path, result, "non-finite next/reward at episode 2, step 10", rows=1)


@pytest.mark.filterwarnings("error::UserWarning")  # e.g. float() of a loss requiring grad
def test_nan_loss_names_the_loss_episode_and_update(tmp_path, monkeypatch):
    original = Learner.samples

    def poisoned(self, n):
        for batch in original(self, n):
            if self.updates >= 13:  # episode 3 (10 updates per episode after warm-up)
                batch = dict(batch)
                batch["next", "reward"] = torch.full_like(batch["next", "reward"], float("nan"))
            yield batch

    monkeypatch.setattr(Learner, "samples", poisoned)
    result = train(tmp_path)
    _assert_failed(tmp_path, result, "non-finite critic loss at episode 3, update 14", rows=2)


def test_wandb_that_fails_to_start_falls_back_to_csv(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("no network")

    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setattr("torchrl.record.loggers.wandb.WandbLogger", broken)
    with pytest.warns(UserWarning, match="wandb failed to start .*no network.*CSV"):
        result = train(tmp_path, "logger=wandb")
    assert result.state == "completed"
    assert list((tmp_path / "logs").rglob("mean_reward.csv"))


def test_logger_failing_mid_run_switches_to_csv(tmp_path, monkeypatch):
    class Flaky:
        """A dashboard backend that loses its network after 5 scalars."""

        calls = 0

        def log_scalar(self, name, value, step=None):
            Flaky.calls += 1
            if Flaky.calls > 5:
                raise ConnectionError("network lost")

    def make(cfg, run_dir, exp_name, config):
        return loggers_mod.ScalarLogger(Flaky(), run_dir, exp_name)

    monkeypatch.setattr("pdrl.train.trainer.make_logger", make)
    with pytest.warns(UserWarning, match="Flaky failed .*network lost.*training continues"):
        result = train(tmp_path)
    assert result.state == "completed"
    assert len(read_metrics(tmp_path)) == 5
    assert list((tmp_path / "logs").rglob("mean_reward.csv"))


def test_unwritable_run_folder_is_reported_before_training(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(OSError, match=f"run folder {blocker / 'run'} is not writable"):
        train(blocker / "run")
    assert not RunFolder(blocker / "run").metrics.exists()


def test_wandb_logger_runs_with_wandb_disabled(tmp_path, monkeypatch):
    monkeypatch.setenv("WANDB_MODE", "disabled")  # never touches the network or the disk
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message="wandb failed")  # wandb really ran
        result = train(tmp_path, "logger=wandb")
    assert result.state == "completed"
    assert not (tmp_path / "logs").exists()


def _fill_disk_after_metrics_rows(monkeypatch, rows: int, status_too: bool = False) -> None:
    """Every fsync fails with ENOSPC once ``rows`` metrics rows are written (``status_too``:
    status.json writes fail as well, as on a really full disk)."""
    real_fsync, write_status = os.fsync, RunFolder.write_status

    def fsync(fd):
        if os.readlink(f"/proc/self/fd/{fd}").endswith("metrics.csv"):
            fsync.rows += 1
        if fsync.rows > rows:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_fsync(fd)

    def status(self, *args, **kwargs):
        if fsync.rows > rows:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.status))
        write_status(self, *args, **kwargs)

    fsync.rows = 0
    monkeypatch.setattr(os, "fsync", fsync)
    if status_too:
        monkeypatch.setattr(RunFolder, "write_status", status)


def test_disk_full_mid_run_names_the_file_and_marks_the_run_failed(tmp_path, monkeypatch):
    _fill_disk_after_metrics_rows(monkeypatch, rows=3)
    metrics = tmp_path / "metrics.csv"
    with pytest.raises(OSError, match=f"No space left on device: '{metrics}'"):
        train(tmp_path)
    status = _status(tmp_path)
    assert (status["state"], status["episode"]) == ("failed", 3)
    assert f"No space left on device: '{metrics}'" in status["message"]


def test_disk_full_that_blocks_the_status_too_is_said_on_stderr(tmp_path, monkeypatch, capsys):
    _fill_disk_after_metrics_rows(monkeypatch, rows=3, status_too=True)
    with pytest.raises(OSError, match="No space left on device"):
        train(tmp_path)
    err = capsys.readouterr().err
    assert f"could not mark the run failed in {tmp_path / 'status.json'}" in err
    assert _status(tmp_path)["state"] == "running"
