"""Average runs over seeds: per-episode learning curves and a final-performance table.

Standard error convention: ``s.e. = std(x, ddof=1) / sqrt(n)`` over the ``n`` seeds that
have a value. With ``n = 1`` the sample standard deviation is undefined, so the s.e. is NaN
(not 0): a plot draws no band and a table prints ``n/a``, instead of claiming certainty.

Two metrics are averaged: :data:`TRAIN_METRIC` (every training episode, with exploration
noise) and :data:`EVAL_METRIC` (the deterministic policy on fixed evaluation episodes, logged
only every few episodes and NaN in between). Curves and final windows only use the episodes
where some seed logged the metric, so both go through the same code; so do the evaluation's
credit-assignment diagnostics (:data:`DIAGNOSTIC_METRICS`).

Reference controllers are averaged per panel (env, action_dim) by :func:`panel_references`.
"""

from __future__ import annotations

import warnings
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from pdrl.analysis.runs import (
    BPTT_KEY,
    REFERENCE_KEYS,
    RUN_REFERENCE_KEYS,
    CellKey,
    PanelKey,
    References,
    Run,
)
from pdrl.validation import check_int

TRAIN_METRIC = "mean_reward"
"""metrics.csv column of the training episodes' mean reward per step (the paper's y axis)."""
EVAL_METRIC = "eval_mean_reward"
"""metrics.csv column of the deterministic evaluation's mean reward per step (NaN if none)."""
DIAGNOSTIC_METRICS = ("credit_corr", "action_corr")
"""metrics.csv columns of the evaluation's credit-assignment diagnostics (absent in old runs):
mean over states of the correlation across actuators of dQ/du_i (resp. u_i) with -Tbar_i."""
REFERENCE_RTOL = 1e-6
"""Reference scores of one panel that differ by more than this (relative) trigger a warning."""


@dataclass(frozen=True)
class Curve:
    """Seed-averaged learning curve of one (env, action_dim, algo) cell.

    Arrays have shape ``(E,)``, one entry per episode where at least one seed logged
    ``metric`` (every episode of the longest run for the training metric, the evaluated
    episodes for the evaluation metric): ``episodes`` are 1-based episode numbers,
    ``mean``/``se`` the mean over seeds and its standard error (NaN where ``n < 2``), ``n``
    how many seeds have a value there. ``smooth`` is the trailing moving-average window (in
    episodes) applied to each seed before averaging; 1 means none.
    """

    env: str
    action_dim: int
    algo: str
    episodes: np.ndarray
    mean: np.ndarray
    se: np.ndarray
    n: np.ndarray
    seeds: tuple[int, ...]
    metric: str
    smooth: int


@dataclass(frozen=True)
class FinalPerformance:
    """Mean ± s.e. over seeds of each seed's average of ``metric`` over its final window.

    The window is the cell's last logged episodes of ``metric``, from ``first_episode`` to
    ``last_episode`` (1-based; for the evaluation metric these are evaluated episodes).
    ``run_time_s``: mean over those seeds of the run's wall-clock training time (the
    ``wall_time_s`` of its last episode, seconds; NaN when the column is absent).
    """

    env: str
    action_dim: int
    algo: str
    mean: float
    se: float
    n_seeds: int
    seeds: tuple[int, ...]
    first_episode: int
    last_episode: int
    run_time_s: float
    metric: str


def trailing_average(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average along the last axis (episodes), ignoring NaN.

    Entry ``j`` becomes the mean of the non-NaN entries ``j - window + 1 .. j`` (fewer at the
    start, where the window is cut short); it stays NaN where ``values[..., j]`` is NaN.
    ``window = 1`` returns a copy. ``values``: any shape ``(..., E)``; returns the same shape.
    """
    check_int("window", window, low=1)
    values = np.asarray(values, dtype=np.float64)
    present = ~np.isnan(values)
    sums = np.cumsum(np.where(present, values, 0.0), axis=-1)
    counts = np.cumsum(present, axis=-1)

    def lagged(c: np.ndarray) -> np.ndarray:
        out = np.zeros_like(c)
        out[..., window:] = c[..., : max(c.shape[-1] - window, 0)]
        return out

    total, count = sums - lagged(sums), counts - lagged(counts)
    return np.where(present, total / np.maximum(count, 1), np.nan)


def mean_and_se(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Column-wise mean, standard error and count over the non-NaN entries of ``values``.

    Args:
        values: ``(S, E)`` array, one row per seed, NaN where a seed has no value.
    Returns:
        ``(mean, se, n)``, each ``(E,)``; mean is NaN where ``n = 0``, se where ``n < 2``.
    """
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 2:
        raise ValueError(f"values must be 2-D (seeds, episodes), got shape {values.shape}")
    present = ~np.isnan(values)
    n = present.sum(axis=0)
    filled = np.where(present, values, 0.0)
    mean = np.divide(filled.sum(axis=0), n, out=np.full(n.shape, np.nan), where=n > 0)
    sq_dev = np.where(present, (values - mean) ** 2, 0.0).sum(axis=0)
    var = np.divide(sq_dev, n - 1, out=np.full(n.shape, np.nan), where=n > 1)
    se = np.sqrt(var) / np.sqrt(np.maximum(n, 1))
    return mean, se, n


def seed_matrix(runs: list[Run], column: str = TRAIN_METRIC) -> np.ndarray:
    """Stack one column of several runs into ``(S, E)``, NaN-padded to the longest run.

    A run without that column contributes a row of NaN.
    """
    length = max((r.n_episodes for r in runs), default=0)
    out = np.full((len(runs), length), np.nan)
    for i, run in enumerate(runs):
        if column in run.metrics:
            out[i, : run.n_episodes] = run.metrics[column]
    return out


def group_by_cell(runs: Iterable[Run]) -> dict[CellKey, list[Run]]:
    """Runs grouped by (env, action_dim, algo), keys and seeds in sorted order."""
    cells: dict[CellKey, list[Run]] = defaultdict(list)
    for run in runs:
        cells[run.cell].append(run)
    return {key: sorted(cells[key], key=lambda r: r.seed) for key in sorted(cells)}


def learning_curves(
    runs: Iterable[Run], column: str = TRAIN_METRIC, smooth: int = 1
) -> dict[CellKey, Curve]:
    """Per-episode mean over seeds and its s.e., for every cell that logged ``column``.

    With ``smooth = N > 1`` each seed's values are first replaced by their trailing moving
    average over ``N`` episodes (:func:`trailing_average`); the mean and s.e. over seeds are
    taken of the smoothed values. Episodes where no seed logged ``column`` are left out.
    """
    check_int("smooth", smooth, low=1)
    curves = {}
    for (env, k, algo), cell_runs in group_by_cell(runs).items():
        values = trailing_average(seed_matrix(cell_runs, column), smooth)
        logged = ~np.isnan(values).all(axis=0)
        if not logged.any():
            continue
        mean, se, n = mean_and_se(values[:, logged])
        episodes = np.flatnonzero(logged) + 1
        seeds = tuple(r.seed for r in cell_runs)
        curves[(env, k, algo)] = Curve(env, k, algo, episodes, mean, se, n, seeds, column, smooth)
    return curves


def final_performance(
    runs: Iterable[Run], last: int = 20, column: str = TRAIN_METRIC
) -> list[FinalPerformance]:
    """Final performance per cell: each seed's mean of ``column`` over the final window.

    The window is the cell's last ``last`` episodes where some seed logged ``column`` (all of
    them if fewer): for the training metric the last ``last`` episodes of the longest run,
    for the evaluation metric its last ``last`` evaluations. Only seeds that have a value at
    every episode of the window count, so a seed stopped early is never averaged over a
    different window than the others.
    """
    check_int("last", last, low=1)
    rows = []
    for (env, k, algo), cell_runs in group_by_cell(runs).items():
        values = seed_matrix(cell_runs, column)
        logged = np.flatnonzero(~np.isnan(values).all(axis=0))
        if logged.size == 0:
            continue
        columns = logged[-last:]
        window = values[:, columns]
        full = ~np.isnan(window).any(axis=1)
        per_seed = window[full].mean(axis=1)
        mean, se, n = mean_and_se(per_seed[:, None])
        kept = [r for r, ok in zip(cell_runs, full, strict=True) if ok]
        seeds = tuple(r.seed for r in kept)
        times = [_run_time(r) for r in kept]
        run_time = float(np.nanmean(times)) if np.isfinite(times).any() else float("nan")
        rows.append(
            FinalPerformance(
                env,
                k,
                algo,
                float(mean[0]),
                float(se[0]),
                int(n[0]),
                seeds,
                int(columns[0]) + 1,
                int(columns[-1]) + 1,
                run_time,
                column,
            )
        )
    return rows


def _run_time(run: Run) -> float:
    """Process seconds spent on the run: its last ``wall_time_s`` (the training process's
    wall-clock time) over the members of its population, which share that process; NaN if
    unknown."""
    times = run.metrics.get("wall_time_s")
    if times is None or not len(times):
        return float("nan")
    return float(times[-1]) / run.population


def panel_references(
    runs: Iterable[Run], extra: Iterable[References] = ()
) -> dict[PanelKey, dict[str, float]]:
    """Reference scores per panel (env, action_dim): key of :data:`REFERENCE_KEYS` -> value.

    The zero / best constant / proportional scores are the mean over the panel's runs that
    have a ``references.json`` (every algorithm and seed scores the same evaluation episodes,
    so they agree; a ``UserWarning`` names a panel where they differ by more than
    :data:`REFERENCE_RTOL`, e.g. runs with different ``train.eval_episodes``). ``extra``
    records (BPTT files) give the ``bptt`` score, averaged over files, and fill in the other
    scores of a panel whose runs have none; a warning says when a file was scored on other
    evaluation episodes than the runs.
    """
    from_runs: dict[PanelKey, list[References]] = defaultdict(list)
    for run in runs:
        if run.references is not None:
            from_runs[(run.env, run.action_dim)].append(run.references)
    from_files: dict[PanelKey, list[References]] = defaultdict(list)
    for record in extra:
        from_files[record.panel].append(record)
    out: dict[PanelKey, dict[str, float]] = {}
    for panel in sorted(set(from_runs) | set(from_files)):
        values = _mean_references(panel, from_runs.get(panel, []), RUN_REFERENCE_KEYS, True)
        files = from_files.get(panel, [])
        for key, value in _mean_references(panel, files, REFERENCE_KEYS, False).items():
            values.setdefault(key, value)
        _check_episodes(panel, from_runs.get(panel, []), files)
        if values:
            out[panel] = {k: values[k] for k in REFERENCE_KEYS if k in values}
    return out


def _mean_references(
    panel: PanelKey, records: list[References], keys: Iterable[str], warn: bool
) -> dict[str, float]:
    """Mean over ``records`` of each key they have; warns (if ``warn``) when they differ."""
    out = {}
    for key in keys:
        values = np.array([r.values[key] for r in records if key in r.values])
        if not values.size:
            continue
        mean = float(values.mean())
        spread = float(values.max() - values.min())
        if warn and key != BPTT_KEY and spread > REFERENCE_RTOL * max(abs(mean), 1e-12):
            warnings.warn(
                f"{panel[0]} k={panel[1]}: reference {key!r} differs between runs "
                f"({values.min():.6g} .. {values.max():.6g} over {values.size} runs; different "
                "evaluation episodes?); drawing their mean",
                stacklevel=3,
            )
        out[key] = mean
    return out


def _check_episodes(panel: PanelKey, runs: list[References], files: list[References]) -> None:
    """Warn about a reference file scored on other evaluation episodes than the runs."""
    ours = {(r.eval_episodes, r.eval_seed) for r in runs}
    if len(ours) != 1:
        return
    ((episodes, seed),) = ours
    for f in files:
        theirs = (f.eval_episodes, f.eval_seed)
        known = [
            (a, b) for a, b in zip(theirs, (episodes, seed), strict=True) if None not in (a, b)
        ]
        if any(a != b for a, b in known):
            warnings.warn(
                f"{panel[0]} k={panel[1]}: {f.source} was scored on {theirs[0]} evaluation "
                f"episodes of seed {theirs[1]}, the runs on {episodes} of seed {seed}",
                stacklevel=3,
            )
