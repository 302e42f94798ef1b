"""Entry point: ``python -m pdrl.run env=heat_invader action_dim=200 algo=ddpg_ad seed=3``.

Composes the Hydra config, validates it (:mod:`pdrl.config`), trains into the Hydra job dir
(``runs/<env>/k<action_dim>/<algo>/seed<seed>``: rerunning the same command resumes or, for a
finished run, says so), then plots the run's learning curve. Exit status (single run): 0 done,
1 diverged, 2 bad config or unwritable run folder, 143 stopped by SIGTERM (resumable).
In a multirun (``-m``) a diverged or interrupted run is recorded in its folder and the sweep
goes on.
"""

from __future__ import annotations

import sys
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from pdrl.config import ConfigError, validate_config
from pdrl.train import Trainer

EXIT_BAD_INPUT = 2


def _plot(run_dir: Path) -> None:
    from pdrl.analysis.plot import plot_run

    try:
        print(f"plot: {plot_run(run_dir)}")
    except ValueError as err:  # RunLoadError: nothing to plot yet
        print(f"no plot: {err}")


@hydra.main(config_path="../conf", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    multirun = HydraConfig.get().mode == RunMode.MULTIRUN
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    config = OmegaConf.to_container(cfg, resolve=True)
    try:
        spec = validate_config(config)
        if spec.num_threads is not None:
            torch.set_num_threads(spec.num_threads)
        result = Trainer(spec, run_dir, config).run()
    except (ConfigError, OSError) as err:
        if multirun:
            raise
        print(f"error: {err}", file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)
    print(f"run folder: {run_dir}")
    _plot(run_dir)
    if result.exit_code and not multirun:
        sys.exit(result.exit_code)


if __name__ == "__main__":
    main()
