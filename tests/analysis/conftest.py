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
) -> Path:
    """Write ``<root>/<env>/k<k>/<algo>/seed<s>/`` with config.yaml, metrics.csv, status.json.

    ``rewards[i]`` is episode ``i + 1``'s mean reward; ``total`` defaults to len(rewards);
    ``evals`` maps episode -> eval reward (other episodes get an empty eval cell).
    """
    run_dir = root / env / f"k{action_dim}" / algo / f"seed{seed}"
    run_dir.mkdir(parents=True)
    config = {"env": {"name": env}, "action_dim": action_dim, "algo": {"name": algo}, "seed": seed}
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config))
    lines = [HEADER]
    for i, r in enumerate(rewards, start=1):
        ev = "" if evals is None or i not in evals else repr(evals[i])
        lines.append(f"{i},{50 * i},{r!r},{ev},0.1,-0.2,0.3,{0.01 * i}")
    (run_dir / "metrics.csv").write_text("\n".join(lines) + "\n")
    total = len(rewards) if total is None else total
    status = {"state": state, "episode": len(rewards), "total_episodes": total, "message": ""}
    (run_dir / "status.json").write_text(json.dumps(status))
    return run_dir


@pytest.fixture
def metrics_header() -> str:
    """The contract's metrics.csv header line."""
    return HEADER


@pytest.fixture
def make_run(tmp_path: Path) -> Callable[..., Path]:
    """``make_run(env, k, algo, seed, rewards, root=tmp_path, **kw)``: see ``write_run``."""

    def make(*args, root: Path = tmp_path, **kwargs) -> Path:
        return write_run(root, *args, **kwargs)

    return make
