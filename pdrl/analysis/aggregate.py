"""Average runs over seeds: per-episode learning curves and a final-performance table.

Standard error convention: ``s.e. = std(x, ddof=1) / sqrt(n)`` over the ``n`` seeds that
have a value. With ``n = 1`` the sample standard deviation is undefined, so the s.e. is NaN
(not 0): a plot draws no band and a table prints ``n/a``, instead of claiming certainty.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from pdrl.analysis.runs import CellKey, Run


@dataclass(frozen=True)
class Curve:
    """Seed-averaged learning curve of one (env, action_dim, algo) cell.

    Arrays have shape ``(E,)``, ``E`` = the longest run's episode count: ``episodes`` are
    1-based episode numbers, ``mean``/``se`` the mean over seeds and its standard error
    (NaN where ``n < 2``), ``n`` how many seeds have that episode.
    """

    env: str
    action_dim: int
    algo: str
    episodes: np.ndarray
    mean: np.ndarray
    se: np.ndarray
    n: np.ndarray
    seeds: tuple[int, ...]


@dataclass(frozen=True)
class FinalPerformance:
    """Mean ± s.e. over seeds of each seed's average over episodes ``first..last``.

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


def seed_matrix(runs: list[Run], column: str = "mean_reward") -> np.ndarray:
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


def learning_curves(runs: Iterable[Run], column: str = "mean_reward") -> dict[CellKey, Curve]:
    """Per-episode mean over seeds and its s.e., for every cell that has episodes."""
    curves = {}
    for (env, k, algo), cell_runs in group_by_cell(runs).items():
        values = seed_matrix(cell_runs, column)
        if values.shape[1] == 0:
            continue
        mean, se, n = mean_and_se(values)
        episodes = np.arange(1, values.shape[1] + 1)
        seeds = tuple(r.seed for r in cell_runs)
        curves[(env, k, algo)] = Curve(env, k, algo, episodes, mean, se, n, seeds)
    return curves


def final_performance(
    runs: Iterable[Run], last: int = 20, column: str = "mean_reward"
) -> list[FinalPerformance]:
    """Final performance per cell: each seed's mean over the cell's last ``last`` episodes.

    The window is the last ``last`` episodes of the cell's longest run (all episodes if it
    is shorter); only seeds that have every episode of the window count, so a seed stopped
    early is never averaged over a different window than the others.
    """
    if isinstance(last, bool) or not isinstance(last, int) or last < 1:
        raise ValueError(f"last must be a positive int (episodes), got {last!r}")
    rows = []
    for (env, k, algo), cell_runs in group_by_cell(runs).items():
        values = seed_matrix(cell_runs, column)
        length = values.shape[1]
        if length == 0:
            continue
        window = values[:, max(0, length - last) :]
        full = ~np.isnan(window).any(axis=1)
        per_seed = window[full].mean(axis=1)
        mean, se, n = mean_and_se(per_seed[:, None])
        seeds = tuple(r.seed for r, ok in zip(cell_runs, full, strict=True) if ok)
        first = max(0, length - last) + 1
        times = [_run_time(r) for r, ok in zip(cell_runs, full, strict=True) if ok]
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
                first,
                length,
                run_time,
            )
        )
    return rows


def _run_time(run: Run) -> float:
    """Wall-clock seconds the run has trained (its last ``wall_time_s``), NaN if unknown."""
    times = run.metrics.get("wall_time_s")
    return float(times[-1]) if times is not None and len(times) else float("nan")
