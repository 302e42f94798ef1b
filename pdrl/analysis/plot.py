"""Draw the paper's figures from a sweep, and one run's learning curve.

    python -m pdrl.analysis.plot <sweep dir> [--out DIR] [--last 20] [--include-incomplete]
    python -m pdrl.analysis.plot --latest sweeps        # the newest sweep under sweeps/

writes into ``<sweep dir>/figures/`` (or ``--out``): ``fig_<env>.png`` and ``.pdf`` (one
panel per action dimension, one curve per algorithm: mean reward per episode over seeds with
a shaded ± 1 standard error band, as in Figures 1 and 2 of Pan et al. 2018), plus
``summary.md``, ``summary.csv`` and ``excluded.csv`` (see :mod:`pdrl.analysis.report`).

Only matplotlib's object-oriented API with the Agg canvas is used (no pyplot), so plotting
works headless and never changes the caller's matplotlib backend.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from pdrl.analysis.aggregate import Curve, final_performance, learning_curves
from pdrl.analysis.labels import ALGO_COLORS, algo_label, algo_sort_key, env_title
from pdrl.analysis.report import write_summary
from pdrl.analysis.runs import (
    RunLoadError,
    latest_sweep,
    load_sweep,
    parse_metrics,
    read_config,
)

MAX_COLUMNS = 4
PANEL_SIZE = (4.2, 3.4)  # inches per panel


def _new_figure(n_panels: int) -> tuple[Figure, list]:
    """A figure with ``n_panels`` axes in rows of at most MAX_COLUMNS, Agg canvas attached."""
    ncols = min(n_panels, MAX_COLUMNS)
    nrows = math.ceil(n_panels / ncols)
    fig = Figure(figsize=(PANEL_SIZE[0] * ncols, PANEL_SIZE[1] * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, list(axes[:n_panels])


def plot_env(curves: list[Curve]) -> Figure:
    """One environment's figure: a panel per action dimension, a curve per algorithm."""
    if not curves or len({c.env for c in curves}) != 1:
        raise ValueError(f"curves must be non-empty and share one env, got {len(curves)}")
    env = env_title(curves[0].env)
    dims = sorted({c.action_dim for c in curves})
    fig, axes = _new_figure(len(dims))
    for i, (ax, k) in enumerate(zip(axes, dims, strict=True)):
        panel = sorted(
            (c for c in curves if c.action_dim == k), key=lambda c: algo_sort_key(c.algo)
        )
        for c in panel:
            color = ALGO_COLORS.get(c.algo)
            label = f"{algo_label(c.algo)} (n={int(c.n.max())})"
            (line,) = ax.plot(c.episodes, c.mean, label=label, color=color, lw=1.5)
            band = np.isfinite(c.se)
            ax.fill_between(
                c.episodes,
                c.mean - c.se,
                c.mean + c.se,
                where=band,
                color=line.get_color(),
                alpha=0.25,
                lw=0,
            )
        ax.set_title(f"({chr(ord('a') + i)}) {env}: action dimension = {k}", fontsize=10)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("Number of Episodes")
        ax.set_ylabel("Mean Reward Per Episode")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small", loc="lower right")
    return fig


def plot_sweep(
    sweep_dir: str | os.PathLike,
    out_dir: str | os.PathLike | None = None,
    *,
    last: int = 20,
    include_incomplete: bool = False,
) -> list[Path]:
    """Figures and summary tables for one sweep (see the module docstring); returns paths.

    Bad runs never stop it: they are left out and listed in ``summary.md``. With no usable
    run it still writes the summary (and no figure).
    """
    sweep = load_sweep(sweep_dir)
    out = Path(out_dir) if out_dir is not None else sweep.root / "figures"
    runs = sweep.usable(include_incomplete)
    curves = learning_curves(runs)
    written = write_summary(
        sweep,
        final_performance(runs, last=last),
        out,
        include_incomplete=include_incomplete,
        last=last,
    )
    for env in sorted({c.env for c in curves.values()}):
        fig = plot_env([c for c in curves.values() if c.env == env])
        for suffix in (".png", ".pdf"):
            path = out / f"fig_{env}{suffix}"
            fig.savefig(path, dpi=150)
            written.append(path)
    return written


def plot_run(run_dir: str | os.PathLike) -> Path:
    """Plot one run's train (and eval, where present) mean reward per episode.

    Writes ``<run_dir>/learning_curve.png`` and returns its path. Needs ``metrics.csv``;
    ``config.yaml`` only adds a title.

    Raises:
        RunLoadError: ``metrics.csv`` is missing or does not parse.
    """
    run_dir = Path(run_dir)
    try:
        text = (run_dir / "metrics.csv").read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise RunLoadError(f"{run_dir}: metrics.csv unreadable: {err}") from None
    metrics, _ = parse_metrics(text)
    fig, (ax,) = _new_figure(1)
    ax.plot(metrics["episode"], metrics["mean_reward"], label="train", lw=1.5)
    if "eval_mean_reward" in metrics:
        evaluated = np.isfinite(metrics["eval_mean_reward"])
        if evaluated.any():
            ep, val = metrics["episode"][evaluated], metrics["eval_mean_reward"][evaluated]
            ax.plot(ep, val, "o-", label="eval (no noise)", ms=3, lw=1)
    ax.set_title(_run_title(run_dir))
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("Episode")
    ax.set_ylabel("Mean Reward Per Step")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    path = run_dir / "learning_curve.png"
    fig.savefig(path, dpi=120)
    return path


def _run_title(run_dir: Path) -> str:
    """``"Heat Invader, k=100, DDPG with Action Descriptors, seed 3"`` or the folder name."""
    try:
        cfg = read_config(run_dir)
        env, algo = cfg["env"]["name"], cfg["algo"]["name"]
        return f"{env_title(env)}, k={cfg['action_dim']}, {algo_label(algo)}, seed {cfg['seed']}"
    except (RunLoadError, KeyError, TypeError):
        return run_dir.name


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status (1 when no run could be plotted)."""
    parser = argparse.ArgumentParser(prog="python -m pdrl.analysis.plot", description=__doc__)
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("sweep_dir", nargs="?", help="a sweep folder (Hydra's sweep dir)")
    where.add_argument("--latest", metavar="DIR", help="use the newest sweep folder in DIR")
    parser.add_argument("--out", help="output folder (default: <sweep dir>/figures)")
    parser.add_argument("--last", type=int, default=20, help="episodes in the final average")
    parser.add_argument(
        "--include-incomplete",
        action="store_true",
        help="also average runs that are still running or stopped early (not failed ones)",
    )
    args = parser.parse_args(argv)
    if args.last < 1:
        parser.error(f"--last must be a positive number of episodes, got {args.last}")
    try:
        sweep_dir = latest_sweep(args.latest) if args.latest else Path(args.sweep_dir)
        written = plot_sweep(
            sweep_dir, args.out, last=args.last, include_incomplete=args.include_incomplete
        )
    except FileNotFoundError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    for path in written:
        print(path)
    if not any(p.suffix == ".png" for p in written):
        print(f"error: no usable run under {sweep_dir}; see {written[0]}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
