"""Entry point: ``python -m pdrl.run env=heat_invader action_dim=200 algo=ddpg_ad seed=3``.

Composes the Hydra config, validates it (:mod:`pdrl.config`), trains into the Hydra job dir
(``runs/<env>/k<action_dim>/<algo>/seed<seed>``: rerunning the same command resumes or, for a
finished run, says so), then plots the run's learning curve (unless ``plot=false``).
``population=N`` trains the seeds ``seed .. seed+N-1`` in one process, each into
``runs/<env>/k<action_dim>/<algo>/seed<s>/`` (see :mod:`pdrl.train.trainer`), and plots their
mean. Exit
status (single run): 0 done, 1 diverged, 2 bad config, a run folder in use by another
process or that cannot be resumed exactly (``train.restart=true`` starts it over), or an
unwritable run folder (at start-up,
including Hydra's own composition and run-dir creation, or mid-run, e.g. disk full), 143
stopped by SIGTERM (resumable). Every exit-2 failure prints one ``error: ...`` line on stderr
(``HYDRA_FULL_ERROR=1`` adds the traceback). In a multirun (``-m``) a diverged or interrupted
run is recorded in its folder and the sweep goes on.
"""

from __future__ import annotations

import os
import sys
import traceback
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.errors import HydraException
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from pdrl.config import ConfigError, validate_config
from pdrl.errors import RunFolderInUse, Unresumable, unwritable_message
from pdrl.sweep_check import one_line

EXIT_BAD_INPUT = 2
BAD_INPUT = (
    HydraException,
    OmegaConfBaseException,
    ConfigError,
    OSError,
    RunFolderInUse,
    Unresumable,
)


def _plot(run_dir: Path, seeds: list[int]) -> None:
    """Each run's learning curve; for a population also the members' mean +- s.e. figure and
    summary table (``<run dir>/figures/``)."""
    from pdrl.analysis.plot import plot_run, plot_sweep

    folders = [run_dir] if len(seeds) == 1 else [run_dir / f"seed{s}" for s in seeds]
    for folder in folders:
        try:
            print(f"plot: {plot_run(folder)}")
        except ValueError as err:  # RunLoadError: nothing to plot yet
            print(f"no plot: {err}")
    if len(seeds) > 1:
        try:
            print(f"figures: {run_dir / 'figures'} ({len(plot_sweep(run_dir))} files)")
        except ValueError as err:  # RunLoadError: an unreadable references file
            print(f"no population figure: {err}")


def _one_line(err: BaseException) -> str:
    """``err`` as one line (:func:`pdrl.sweep_check.one_line`); an ``OSError`` naming a file
    (Hydra creating the run dir or writing ``.hydra/``) as such."""
    if isinstance(err, OSError) and err.filename is not None:
        return unwritable_message(err.filename, err)
    return one_line(err)


@hydra.main(config_path="../conf", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    multirun = HydraConfig.get().mode == RunMode.MULTIRUN
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    config = OmegaConf.to_container(cfg, resolve=True)
    try:
        spec = validate_config(config)
        import torch  # after the config is known good: a bad key answers without it

        from pdrl.train import Trainer

        if spec.num_threads is not None:
            torch.set_num_threads(spec.num_threads)
        result = Trainer(spec, run_dir, config).run()
    except (ConfigError, OSError, RunFolderInUse, Unresumable) as err:
        if multirun:
            raise
        print(f"error: {_one_line(err)}", file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)
    print(f"run folder: {run_dir}")
    if spec.plot and result.state != "interrupted":  # a pre-empted job should exit at once
        _plot(run_dir, spec.seeds)
    if result.exit_code and not multirun:
        sys.exit(result.exit_code)


def cli() -> None:
    """:func:`main`, with the failures Hydra meets before ``main`` runs (an unknown config
    group option, a bad override, a run dir it cannot create) exiting 2 with one line.

    Hydra would print them itself and exit 1, which reads as "diverged"; with
    ``HYDRA_FULL_ERROR`` set it raises them instead, so they reach this function. Any other
    exception propagates with its full traceback (exit 1).
    """
    full_error = os.environ.get("HYDRA_FULL_ERROR") == "1"  # what Hydra itself tests
    os.environ["HYDRA_FULL_ERROR"] = "1"
    try:
        main()
    except BAD_INPUT as err:
        if full_error:
            traceback.print_exc()
        print(f"error: {_one_line(err)}", file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)


if __name__ == "__main__":
    cli()
