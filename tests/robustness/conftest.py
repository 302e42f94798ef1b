"""Shared fixtures of the robustness tests: one uninterrupted tiny run to compare against."""

from pathlib import Path

import pytest
from robust_run import run_cli, status


@pytest.fixture(scope="session")
def baseline(tmp_path_factory) -> Path:
    """An uninterrupted tiny run (CLI, seed 0, a checkpoint every episode), finished."""
    run_dir = tmp_path_factory.mktemp("baseline") / "run"
    rc, out = run_cli(run_dir)
    assert rc == 0, out
    assert status(run_dir)["state"] == "completed", out
    return run_dir
