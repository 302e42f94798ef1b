"""Validate every job of a multirun before the first one starts (a Hydra callback).

``conf/config.yaml`` registers :class:`ValidateSweep` in ``hydra.callbacks``. When Hydra
starts a multirun (``python -m pdrl.run -m ...``), the callback expands the sweep exactly as
Hydra's basic sweeper will (``hydra.sweeper.params`` plus the command line), composes and
validates (:func:`pdrl.config.validate_config`) every job's config, and if any is bad prints
one ``error:`` line per bad job and exits 2, before the sweep folder or any run folder exists.
"""

from __future__ import annotations

import itertools
import sys
from typing import Any

from hydra import compose
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Glob
from hydra.errors import HydraException
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from pdrl.algorithms import ALGO_NAMES
from pdrl.config import ConfigError, validate_config
from pdrl.names import ENV_NAMES

EXIT_BAD_INPUT = 2


def one_line(err: BaseException) -> str:
    """``err`` as one line: its message (and an OmegaConf cause's), whitespace collapsed."""
    text = str(err).split("Config search path:")[0]  # Hydra's list of its config folders
    if isinstance(err.__cause__, OmegaConfBaseException):
        text += f" ({err.__cause__})"
    return " ".join(text.split())


GROUP_OPTIONS = {"env": ENV_NAMES, "algo": ALGO_NAMES}
"""The options of the config groups a ``glob(...)`` sweep may range over (``conf/env``,
``conf/algo``: the registries' names)."""


def sweep_choices(lines: list[str]) -> dict[str, list[str]]:
    """Each key's values in the override ``lines`` (later lines win for a key), as Hydra's
    basic sweeper expands them: a sweep (``a,b``, ``range(...)``, ``glob(...)`` over a config
    group's options) gives its values, a plain override its one value."""
    choices: dict[str, list[str]] = {}
    for override in OverridesParser.create().parse_overrides(lines):
        key = override.get_key_element()
        value = override.value()
        if isinstance(value, Glob):
            choices[key] = value.filter(list(GROUP_OPTIONS.get(key.lstrip("+~"), ())))
        elif override.is_sweep_override():
            choices[key] = list(override.sweep_string_iterator())
        else:
            choices[key] = [override.get_value_element_as_str()]
    return choices


def sweep_jobs(config: DictConfig) -> list[list[str]]:
    """The override list of every job Hydra's basic sweeper launches for ``config``, in its
    order: ``hydra.sweeper.params`` then the command line (which wins for a key in both),
    each sweep override expanded, the cartesian product of all."""
    params = config.hydra.sweeper.get("params") or {}
    lines = [f"{k}={v}" for k, v in params.items()]
    lines += list(OmegaConf.to_container(config.hydra.overrides.task, resolve=False))
    choices = [[f"{k}={v}" for v in values] for k, values in sweep_choices(lines).items()]
    return [list(job) for job in itertools.product(*choices)]


class ValidateSweep(Callback):
    """Fail a multirun with exit status 2 before it starts if any of its jobs is invalid."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        try:
            jobs = sweep_jobs(config)
        except HydraException:
            return  # Hydra's own sweeper reports a sweep it cannot parse
        name = kwargs.get("config_name") or "config"
        bad = []
        for number, overrides in enumerate(jobs):
            try:
                cfg = compose(name, overrides=overrides)
                validate_config(OmegaConf.to_container(cfg, resolve=True))
            except (ConfigError, HydraException, OmegaConfBaseException, TypeError) as err:
                bad.append(f"error: sweep job #{number} ({' '.join(overrides)}): {one_line(err)}")
        if bad:
            print("\n".join(bad), file=sys.stderr)
            print(
                f"error: {len(bad)} of {len(jobs)} sweep jobs are invalid; nothing was started",
                file=sys.stderr,
            )
            sys.exit(EXIT_BAD_INPUT)
