"""Scalar loggers for dashboards: wandb (offline by default), TorchRL CSV, or none.

``metrics.csv`` in the run folder is the record of a run and is written whatever the logger;
the logger mirrors it to a dashboard. What the trainer logs, at step = episode: the episode's
``metrics.csv`` row without ``episode`` and without its empty cells (env steps, rewards,
losses, noise scale, wall time and, at evaluations, the evaluation reward and the
credit-assignment diagnostics), plus the throughput ``env_steps_per_s`` and, once learning
has started, ``updates_per_s``; at step 0 of a fresh run, the reference controllers' scores
(``reference/<name>``); on wandb only, with ``train.eval_frames``, the evaluation frame image
(``eval/frame``). A logger never stops training: if wandb fails to start, or raises later
(network lost), a warning is printed and logging continues to CSV files under
``<run dir>/logs``.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from torchrl.record.loggers import CSVLogger, Logger


class ScalarLogger:
    """Logs ``{name: value}`` at a step to a TorchRL logger, falling back to CSV on error."""

    def __init__(self, backend: Logger | None, run_dir: Path, exp_name: str) -> None:
        self.backend = backend
        self.run_dir = run_dir
        self.exp_name = exp_name

    def _fallback(self, err: Exception) -> None:
        warnings.warn(
            f"logger {type(self.backend).__name__} failed ({type(err).__name__}: {err}); "
            f"training continues, scalars now go to {self.run_dir / 'logs'}",
            stacklevel=2,
        )
        self.backend = CSVLogger(self.exp_name, log_dir=str(self.run_dir / "logs"))

    def log(self, scalars: Mapping[str, float], step: int) -> None:
        if self.backend is None:
            return
        try:
            for name, value in scalars.items():
                self.backend.log_scalar(name, float(value), step=step)
        except Exception as err:  # noqa: BLE001 - a dashboard must never kill a run
            if isinstance(self.backend, CSVLogger):
                raise
            self._fallback(err)
            self.log(scalars, step)

    def log_image(self, name: str, image, step: int) -> None:
        """Log an RGB ``(H, W, 3)`` uint8 array as a ``wandb.Image`` (other backends keep no
        images: the run folder has the picture). A failure warns and is otherwise ignored."""
        experiment = getattr(self.backend, "experiment", None)
        if experiment is None or isinstance(self.backend, CSVLogger):
            return
        try:
            import wandb

            experiment.log({name: wandb.Image(image)}, step=step)
        except Exception as err:  # noqa: BLE001 - a dashboard must never kill a run
            warnings.warn(f"image {name} not logged ({type(err).__name__}: {err})", stacklevel=2)

    def close(self) -> None:
        experiment = getattr(self.backend, "experiment", None)
        finish = getattr(experiment, "finish", None)
        if callable(finish):
            try:
                finish()
            except Exception as err:  # noqa: BLE001
                warnings.warn(f"wandb finish failed: {err}", stacklevel=2)


def prune_csv_mirrors(run_dir: Path, last_step: int) -> None:
    """Drop the rows after ``last_step`` from the CSV logger's files under ``<run_dir>/logs``
    (``<exp>/scalars/<name>.csv``, lines ``step,value``), so a resumed run that recomputes
    episodes does not log them twice. Call before the logger opens the files."""
    for path in sorted(Path(run_dir).glob("logs/*/scalars/*.csv")):
        lines = path.read_text().splitlines(keepends=True)
        kept = [
            line
            for line in lines
            if line.split(",", 1)[0].isdigit() and int(line.split(",", 1)[0]) <= last_step
        ]
        if len(kept) != len(lines):
            path.write_text("".join(kept))


def wandb_run_id(run_dir: Path) -> str:
    """A stable id per run folder, so a resumed run appends to the same wandb run."""
    return hashlib.sha1(str(run_dir.resolve()).encode()).hexdigest()[:16]


def make_logger(
    logger_cfg: Mapping[str, Any], run_dir: Path, exp_name: str, config: dict
) -> ScalarLogger:
    """Build the logger named ``logger_cfg["name"]`` (``wandb`` | ``csv`` | ``none``).

    wandb: ``project``, ``group``, ``mode`` (``offline`` | ``online`` | ``disabled``; the
    ``WANDB_MODE=disabled`` environment variable wins, so tests never start wandb), optional
    ``entity``, ``job_type`` (``None``: the ``WANDB_JOB_TYPE`` environment variable, else
    wandb's default) and ``tags``; files under ``<run dir>/wandb``, the resolved ``config``
    attached (it holds the seed).
    """
    name = logger_cfg["name"]
    if name == "none":
        return ScalarLogger(None, run_dir, exp_name)
    if name == "csv":
        return ScalarLogger(CSVLogger(exp_name, log_dir=str(run_dir / "logs")), run_dir, exp_name)
    mode = "disabled" if os.environ.get("WANDB_MODE") == "disabled" else logger_cfg["mode"]
    # read here, not left to wandb: wandb reads its environment once per process, so a later
    # run in the same process (a sweep worker, a test) would miss a changed WANDB_JOB_TYPE
    job_type = logger_cfg.get("job_type") or os.environ.get("WANDB_JOB_TYPE")
    try:
        from torchrl.record.loggers.wandb import WandbLogger

        backend = WandbLogger(
            exp_name=exp_name,
            offline=False,  # True would overwrite WANDB_MODE process-wide; pass mode instead
            save_dir=str(run_dir),
            id=wandb_run_id(run_dir),
            project=logger_cfg["project"],
            log_env_packages=False,  # else it overwrites config["env"]
            group=logger_cfg["group"],
            entity=logger_cfg.get("entity"),
            job_type=job_type,
            tags=list(logger_cfg.get("tags") or []),
            mode=mode,
            config=config,
            reinit="create_new",  # a population logs one wandb run per member, in one process
        )
    except Exception as err:  # noqa: BLE001 - wandb import/init/network failures
        warnings.warn(
            f"wandb failed to start ({type(err).__name__}: {err}); "
            f"continuing with CSV logs in {run_dir / 'logs'}",
            stacklevel=2,
        )
        backend = CSVLogger(exp_name, log_dir=str(run_dir / "logs"))
    return ScalarLogger(backend, run_dir, exp_name)
