"""Synthetic run folders in the run-folder contract's format, for the analysis tests."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest
import yaml

HEADER = (
    "episode,env_steps,mean_reward,eval_mean_reward,critic_loss,actor_loss,noise_sigma,wall_time_s"
)
"""The metrics.csv header of runs written before the credit-assignment columns."""


def write_run(
    root: Path,
    env: str,
    action_dim: int,
    algo: str,
    seed: int,
    rewards: Sequence[float],
    *,
    state: str = "completed",
    total: int | None = None,
    evals: dict[int, float] | None = None,
    diagnostics: dict[int, tuple[float, float]] | None = None,
    references: dict | None = None,
) -> Path:
    """Write ``<root>/<env>/k<k>/<algo>/seed<s>/`` with config.yaml, metrics.csv, status.json.

    ``rewards[i]`` is episode ``i + 1``'s mean reward; ``total`` defaults to len(rewards);
    ``evals`` maps episode -> eval reward (other episodes get an empty eval cell). Without
    ``diagnostics`` the metrics have the header of runs from before the credit columns
    (:data:`HEADER`); with it (episode -> (credit_corr, action_corr)) the current one.
    ``references``: the content of ``references.json`` (``env`` and ``action_dim`` added),
    none written if ``None``.
    """
    run_dir = root / env / f"k{action_dim}" / algo / f"seed{seed}"
    run_dir.mkdir(parents=True)
    config = {"env": {"name": env}, "action_dim": action_dim, "algo": {"name": algo}, "seed": seed}
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config))
    lines = [HEADER if diagnostics is None else HEADER + ",credit_corr,action_corr"]
    for i, r in enumerate(rewards, start=1):
        ev = "" if evals is None or i not in evals else repr(evals[i])
        line = f"{i},{50 * i},{r!r},{ev},0.1,-0.2,0.3,{0.01 * i}"
        if diagnostics is not None:
            line += ",{!r},{!r}".format(*diagnostics[i]) if i in diagnostics else ",,"
        lines.append(line)
    (run_dir / "metrics.csv").write_text("\n".join(lines) + "\n")
    if references is not None:
        doc = {"env": env, "action_dim": action_dim, **references}
        (run_dir / "references.json").write_text(json.dumps(doc))
    total = len(rewards) if total is None else total
    status = {"state": state, "episode": len(rewards), "total_episodes": total, "message": ""}
    (run_dir / "status.json").write_text(json.dumps(status))
    return run_dir


@pytest.fixture
def metrics_header() -> str:
    """A metrics.csv header line (of runs written before the credit-assignment columns)."""
    return HEADER


@pytest.fixture
def make_run(tmp_path: Path) -> Callable[..., Path]:
    """``make_run(env, k, algo, seed, rewards, root=tmp_path, **kw)``: see ``write_run``."""

    def make(*args, root: Path = tmp_path, **kwargs) -> Path:
        return write_run(root, *args, **kwargs)

    return make
