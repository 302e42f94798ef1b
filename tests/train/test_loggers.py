"""The wandb logger gets the config's identity keys (wandb itself runs in disabled mode)."""

from __future__ import annotations

import pytest

from pdrl.train.loggers import make_logger


@pytest.mark.parametrize(("job_type", "expected"), [(None, "smoke"), ("fig1", "fig1")])
def test_wandb_job_type_comes_from_the_config_else_the_environment(
    tmp_path, monkeypatch, job_type, expected
):
    monkeypatch.setenv("WANDB_MODE", "disabled")
    monkeypatch.setenv("WANDB_JOB_TYPE", "smoke")  # what a sweep's hydra.job.env_set sets
    cfg = {"name": "wandb", "project": "pdrl", "group": "g", "mode": "offline"}
    logger = make_logger({**cfg, "job_type": job_type}, tmp_path, "exp", {"seed": 0})
    try:
        assert logger.backend.experiment.job_type == expected
    finally:
        logger.close()
