"""Logging and disk faults: wandb never kills training; an unwritable or full run folder is
reported at start-up, before any training, with its path; a disk that fills mid-run loses
nothing already written and the run resumes once space is back.

No test touches the network: the "unreachable wandb server" is a closed loopback port.
Tests run as root, for whom ``chmod`` does not make a folder read-only, so "not writable" is
made with a run dir whose parent is a regular file (``mkdir`` fails with ``ENOTDIR`` for
everyone); a full disk is ``os.fsync`` failing with ``ENOSPC`` (in-process).
"""

import errno
import os

import pytest
import wandb
from robust_run import EPISODES, Child, cli, curve, status, train_in_process
from torchrl.record.loggers.wandb import WandbLogger

import pdrl.train.trainer as trainer_module

FAKE_API_KEY = "0" * 40
CLOSED_LOOPBACK_URL = "http://127.0.0.1:9"  # the discard port: connection refused, instantly


def scalar_rows(run, name: str) -> list[str]:
    """Lines of the TorchRL CSV fallback file of scalar ``name`` (any experiment folder)."""
    files = sorted((run / "logs").glob(f"*/scalars/{name}.csv"))
    assert files, f"no CSV fallback for {name} under {run / 'logs'}"
    return files[0].read_text().splitlines()


def forbid_training(monkeypatch) -> None:
    def build(spec):
        raise AssertionError("training started although the run folder is unusable")

    monkeypatch.setattr(trainer_module, "build_population", build)


# ---------------------------------------------------------------- wandb


def test_wandb_failing_to_start_falls_back_to_csv(baseline, tmp_path, monkeypatch):
    def init(*args, **kwargs):
        raise wandb.errors.CommError("simulated: network is unreachable")

    monkeypatch.setattr(wandb, "init", init)
    run = tmp_path / "run"
    with pytest.warns(UserWarning, match=r"wandb failed to start \(CommError: simulated"):
        result = train_in_process(run, "logger=wandb")
    assert result.state == "completed", result.message
    assert curve(run) == curve(baseline)  # the dashboard has no say in the numbers
    assert len(scalar_rows(run, "mean_reward")) == EPISODES


def test_wandb_losing_the_network_mid_run_falls_back_to_csv(baseline, tmp_path, monkeypatch):
    real_log_scalar = WandbLogger.log_scalar

    def log_scalar(self, name, value, step=None):
        if step is not None and step >= 4:
            raise ConnectionError("simulated: connection reset by peer")
        return real_log_scalar(self, name, value, step=step)

    monkeypatch.setattr(WandbLogger, "log_scalar", log_scalar)
    run = tmp_path / "run"
    with pytest.warns(UserWarning, match=r"failed \(ConnectionError: simulated.*continues"):
        result = train_in_process(run, "logger=wandb")
    assert result.state == "completed", result.message
    assert curve(run) == curve(baseline)
    assert len(scalar_rows(run, "mean_reward")) == EPISODES - 3  # episodes 4..10 in the CSV


def test_unreachable_wandb_server_in_online_mode_does_not_stop_the_cli(baseline, tmp_path):
    run = tmp_path / "run"
    child = Child(
        cli(run, "logger=wandb", "logger.mode=online"),
        tmp_path / "run.log",
        WANDB_MODE="online",
        WANDB_BASE_URL=CLOSED_LOOPBACK_URL,
        WANDB_API_KEY=FAKE_API_KEY,
        WANDB_INIT_TIMEOUT="5",
        WANDB_ERROR_REPORTING="false",
        WANDB_DISABLE_GIT="true",
    )
    rc = child.wait()
    out = child.output()
    assert rc == 0, out
    assert "wandb failed to start" in out, out
    assert status(run)["state"] == "completed"
    assert curve(run) == curve(baseline)


# ---------------------------------------------------------------- run folder


def test_unwritable_run_folder_is_reported_before_training_in_process(tmp_path, monkeypatch):
    parent = tmp_path / "a_file"
    parent.write_text("not a folder")
    run = parent / "run"
    forbid_training(monkeypatch)
    with pytest.raises(OSError, match=rf"run folder {run} is not writable"):
        train_in_process(run)


def test_full_disk_is_reported_before_training(tmp_path, monkeypatch):
    def fsync(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", fsync)
    forbid_training(monkeypatch)
    run = tmp_path / "run"
    with pytest.raises(OSError, match=rf"run folder {run} is not writable \(No space left"):
        train_in_process(run)
    assert not (run / "metrics.csv").exists() and not (run / "checkpoint.pt").exists()


def test_disk_filling_mid_run_keeps_what_was_written_and_resumes(baseline, tmp_path, monkeypatch):
    real_fsync = os.fsync
    appends = {"n": 0}

    def fsync(fd):  # the 4th metrics row is the first write that finds the disk full
        if os.readlink(f"/proc/self/fd/{fd}").endswith("metrics.csv"):
            appends["n"] += 1
        if appends["n"] >= 4:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    run = tmp_path / "run"
    with pytest.raises(OSError, match="No space left on device"):
        train_in_process(run)
    rows = curve(run)
    assert len(rows) >= 3 and rows == curve(baseline)[: len(rows)]  # nothing torn or lost
    monkeypatch.setattr(os, "fsync", real_fsync)  # space is back: rerun the same command
    result = train_in_process(run)
    assert result.state == "completed", result.message
    assert curve(run) == curve(baseline)


def test_unwritable_run_folder_is_reported_by_the_cli_before_training(tmp_path):
    parent = tmp_path / "a_file"
    parent.write_text("not a folder")
    run = parent / "run"
    child = Child(cli(run), tmp_path / "run.log")
    rc = child.wait()
    out = child.output()
    assert rc != 0, out
    assert str(run) in out, out  # the message names the path
    assert not run.exists(), out  # it cannot exist: nothing was trained or written
    # pdrl/run.py documents exit status 2 for "bad config or unwritable run folder"
    # (1 means "diverged"); a scheduler needs the two apart
    assert rc == 2, f"exit status {rc} for an unwritable run folder, documented: 2\n{out}"
