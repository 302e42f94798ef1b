"""``python -m pdrl.run`` end to end: real SIGKILL / SIGTERM and restart, exit codes."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from train_helpers import TINY, actor_weights, curve, read_metrics, train

ROOT = Path(__file__).resolve().parents[2]
EPISODES = 40
ENV = os.environ | {"WANDB_MODE": "disabled", "HYDRA_FULL_ERROR": "1", "PYTHONPATH": str(ROOT)}


def _cmd(run_dir: Path, *extra: str) -> list[str]:
    args = [*TINY, f"train.episodes={EPISODES}", f"hydra.run.dir={run_dir}", *extra]
    return [sys.executable, "-m", "pdrl.run", *args]


def _run(run_dir: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        _cmd(run_dir, *extra), cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=300
    )


def _start_and_signal(run_dir: Path, sig: int, after_episode: int) -> subprocess.Popen:
    """Start a run and send ``sig`` once its status reports ``after_episode`` episodes."""
    proc = subprocess.Popen(
        _cmd(run_dir),
        cwd=ROOT,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    status = run_dir / "status.json"
    deadline = time.monotonic() + 200
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            if json.loads(status.read_text())["episode"] >= after_episode:
                break
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.005)
    proc.send_signal(sig)
    proc.wait(timeout=120)
    return proc


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("cli_reference")
    assert train(run_dir, f"train.episodes={EPISODES}").state == "completed"
    return run_dir


@pytest.mark.slow
def test_sigkill_at_a_random_point_then_restart_matches_uninterrupted(reference, tmp_path):
    rng = random.Random(os.getpid())
    after = rng.randint(2, EPISODES - 5)
    proc = _start_and_signal(tmp_path, signal.SIGKILL, after)
    assert proc.returncode == -signal.SIGKILL, proc.stdout.read()
    killed_at = len(read_metrics(tmp_path))
    assert killed_at < EPISODES
    done = _run(tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "resumed from checkpoint" in done.stdout
    assert [int(r["episode"]) for r in read_metrics(tmp_path)] == list(range(1, EPISODES + 1))
    assert curve(tmp_path) == curve(reference), f"killed after episode {killed_at}"
    ref = actor_weights(reference)
    assert all((v == ref[k]).all() for k, v in actor_weights(tmp_path).items())


@pytest.mark.slow
def test_sigterm_writes_a_final_checkpoint_and_exits_143(reference, tmp_path):
    proc = _start_and_signal(tmp_path, signal.SIGTERM, 3)
    out = proc.stdout.read()
    assert proc.returncode == 143, out
    status = json.loads((tmp_path / "status.json").read_text())
    assert status["state"] == "running"
    assert "stopped by SIGTERM after episode" in status["message"]
    import torch

    ckpt = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    assert ckpt["progress"]["episode"] == status["episode"] == len(read_metrics(tmp_path))
    done = _run(tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    assert curve(tmp_path) == curve(reference)
    again = _run(tmp_path)
    assert again.returncode == 0 and "already complete" in again.stdout
    assert "plot:" in again.stdout


def test_bad_config_exits_2_with_the_message_and_no_run_folder_files(tmp_path):
    proc = _run(tmp_path, "algo.actor_lr=-1")
    assert proc.returncode == 2
    assert "algo.actor_lr=-1 is invalid: must be a finite number > 0" in proc.stderr
    assert not (tmp_path / "metrics.csv").exists()


def test_plot_false_skips_the_plot_and_the_run_folder_is_printed_once(tmp_path):
    proc = _run(tmp_path, "train.episodes=3", "plot=false")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count("run folder:") == 1, proc.stdout
    assert "plot:" not in proc.stdout and not (tmp_path / "learning_curve.png").exists()
    assert json.loads((tmp_path / "status.json").read_text())["state"] == "completed"


def test_a_second_process_on_the_run_folder_exits_2_naming_the_holder(tmp_path):
    """The first writer holds the folder's lock (here: a process that takes it and waits)."""
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD_LOCK, str(tmp_path)],
        cwd=ROOT,
        env=ENV,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        proc = _run(tmp_path)
        assert proc.returncode == 2, proc.stderr
        lines = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
        assert len(lines) == 1 and f"in use by another process (pid {holder.pid})" in lines[0]
        assert not (tmp_path / "metrics.csv").exists()
    finally:
        holder.kill()
        holder.wait()
    assert _run(tmp_path).returncode == 0  # the OS released the killed holder's lock


HOLD_LOCK = """
import sys, time
from pdrl.train.rundir import RunFolder
RunFolder(sys.argv[1]).lock()
print("locked", flush=True)
time.sleep(300)
"""


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("seed=100000000000000000000", "seed="),
        ("action_dim=0", "action_dim="),
        ("algo.gamma=2", "algo.gamma="),
    ],
)
def test_a_bad_key_is_reported_before_torch_is_imported(tmp_path, override, key):
    """The CLI fails fast: the pure-Python checks run before torch, torchrl or wandb load
    (Python's import log shows no torch), with exit 2 and one line naming the key."""
    cmd = [sys.executable, "-X", "importtime", "-m", "pdrl.run", override]
    cmd.append(f"hydra.run.dir={tmp_path / 'run'}")
    proc = subprocess.run(cmd, cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and errors[0].startswith(f"error: {key}")
    imported = {line.rsplit("|", 1)[-1].strip() for line in proc.stderr.splitlines() if "|" in line}
    assert "hydra" in imported and not {"torch", "torchrl", "wandb"} & imported


@pytest.mark.parametrize("env", ["pde_model", "heat_invader"])
@pytest.mark.parametrize("algo", ["td3", "td3_ad"])
def test_td3_algorithms_train_through_the_cli(algo, env, tmp_path):
    extra = ("env=heat_invader", "action_dim=25") if env == "heat_invader" else ()
    done = _run(tmp_path, f"algo={algo}", "train.episodes=3", *extra)
    assert done.returncode == 0, done.stdout + done.stderr
    rows = read_metrics(tmp_path)
    assert len(rows) == 3 and rows[-1]["critic_loss"] and rows[-1]["actor_loss"]
    config = (tmp_path / "config.yaml").read_text()
    assert f"name: {algo}\n" in config and "policy_delay: 2" in config
