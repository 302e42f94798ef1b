"""Helpers of the fault tests: tiny training runs through the real CLI or in-process.

A tiny run is ``pde_model`` with ``action_dim=16`` (a 4x4 grid), 10-step episodes, a few
episodes, 16-unit networks and a 1000-transition buffer: each episode takes ~0.1 s, so a run's
cost is dominated by the interpreter start (~3-7 s on a shared 2-core machine).
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch

REPO = Path(__file__).resolve().parents[2]
STALL_SCRIPT = Path(__file__).with_name("stall_run.py")
EPISODES = 10
TINY = (
    "env=pde_model",
    "action_dim=16",
    "algo=ddpg",
    "logger=none",
    "seed=0",
    "env.horizon=10",
    f"train.episodes={EPISODES}",
    "train.progress=false",
    "train.eval_every=4",
    "train.eval_episodes=2",
    "train.checkpoint_every=1",
    "model.hidden=16",
    "model.head_hidden=16",
    "algo.batch_size=16",
    "algo.buffer_size=1000",
    "algo.noise.anneal_episodes=4",
    "algo.warmup_episodes=1",
)
WALL_COLUMNS = ("wall_time_s",)  # the only non-deterministic metrics column (contract header)
PROCESS_TIMEOUT_S = 180


def overrides(*extra: str) -> list[str]:
    """:data:`TINY` with ``extra`` overrides replacing (or adding to) its keys."""
    keys = {e.split("=", 1)[0].lstrip("+") for e in extra}
    return [o for o in TINY if o.split("=", 1)[0] not in keys] + list(extra)


def cli(run_dir: Path, *extra: str, stall: bool = False) -> list[str]:
    """The command line of a tiny run into ``run_dir`` (``stall``: via :data:`STALL_SCRIPT`)."""
    entry = [str(STALL_SCRIPT)] if stall else ["-m", "pdrl.run"]
    return [sys.executable, *entry, *overrides(*extra), f"hydra.run.dir={run_dir}"]


def child_env(**extra: str) -> dict[str, str]:
    """The environment of a child run: repo importable, wandb off unless overridden."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    env.setdefault("WANDB_MODE", "disabled")
    env.update(extra)
    return env


class Child:
    """A training run in a subprocess; stdout+stderr go to ``log`` (no pipe to fill up)."""

    def __init__(self, cmd: Sequence[str], log: Path, **env: str) -> None:
        self.cmd, self.log = list(cmd), log
        self._out = open(log, "ab")  # noqa: SIM115 - closed in wait()
        self._start = self._out.tell()
        self._out.write(f"\n$ {' '.join(self.cmd)}\n".encode())
        self._out.flush()
        self.proc = subprocess.Popen(
            self.cmd, cwd=REPO, env=child_env(**env), stdout=self._out, stderr=subprocess.STDOUT
        )

    def output(self) -> str:
        """What this process printed so far (the log may hold earlier processes' output)."""
        if not self._out.closed:
            self._out.flush()
        with open(self.log, "rb") as f:
            f.seek(self._start)
            return f.read().decode(errors="replace")

    def wait(self, timeout: float = PROCESS_TIMEOUT_S) -> int:
        try:
            rc = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"run did not finish in {timeout} s:\n{self.output()}") from None
        finally:
            self._out.close()
        return rc

    def wait_until(self, what: str, ready: Callable[[], bool], timeout: float = 120) -> None:
        """Poll ``ready`` every 5 ms; fail (with the log) if the process exits first."""
        deadline = time.monotonic() + timeout
        while not ready():
            if self.proc.poll() is not None:
                raise AssertionError(
                    f"run exited ({self.proc.returncode}) before {what}:\n{self.output()}"
                )
            if time.monotonic() > deadline:
                self.proc.kill()
                raise AssertionError(f"timed out waiting for {what}:\n{self.output()}")
            time.sleep(0.005)

    def kill(self) -> int:
        """SIGKILL (what an OOM killer or a hard pre-emption does) and reap."""
        self.proc.kill()
        return self.wait()


def run_cli(run_dir: Path, *extra: str, log: Path | None = None, **env: str) -> tuple[int, str]:
    """Run a tiny training to its end; ``(exit code, combined output)``."""
    child = Child(cli(run_dir, *extra), log or run_dir.with_name(run_dir.name + ".log"), **env)
    rc = child.wait()
    return rc, child.output()


def metrics_rows(run_dir: Path) -> list[dict[str, str]]:
    """``metrics.csv`` as a list of rows (``[]`` if absent)."""
    path = run_dir / "metrics.csv"
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def curve(run_dir: Path) -> list[tuple[str, ...]]:
    """The metrics rows as exact strings, without the wall-time column(s)."""
    return [
        tuple(v for k, v in row.items() if k not in WALL_COLUMNS) for row in metrics_rows(run_dir)
    ]


def actor_weights(run_dir: Path) -> dict[str, torch.Tensor]:
    """The final actor's ``state_dict`` from ``actor.pt``."""
    payload = torch.load(run_dir / "actor.pt", map_location="cpu", weights_only=True)
    return payload["state_dict"]


def same_weights(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> bool:
    """Bitwise equality of two state dicts."""
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def compose(*extra: str) -> dict[str, Any]:
    """The resolved config a ``python -m pdrl.run <overrides>`` would get, as a plain dict."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from omegaconf import OmegaConf

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = hydra_compose(config_name="config", overrides=overrides(*extra))
    return OmegaConf.to_container(cfg, resolve=True)


def train_in_process(run_dir: Path, *extra: str):
    """Validate and train a tiny config in this process; the :class:`TrainResult`."""
    from pdrl.config import validate_config
    from pdrl.train import Trainer

    config = compose(*extra)
    spec = validate_config(config)
    threads = torch.get_num_threads()
    if spec.num_threads is not None:  # as pdrl.run does
        torch.set_num_threads(spec.num_threads)
    try:
        return Trainer(spec, run_dir, config).run()
    finally:
        torch.set_num_threads(threads)


def status(run_dir: Path) -> dict[str, Any]:
    return json.loads((run_dir / "status.json").read_text())


def checkpoint_episode(path: Path) -> int:
    return int(torch.load(path, map_location="cpu", weights_only=True)["progress"]["episode"])
