"""Draw the paper's figures from a sweep, and one run's learning curve.

    python -m pdrl.analysis.plot <sweep dir> [--out DIR] [--metric both] [--smooth 1]
        [--last 20] [--last-evals 3] [--include-incomplete] [--references FILE ...]
    python -m pdrl.analysis.plot --latest sweeps        # the newest sweep under sweeps/

writes into ``<sweep dir>/figures/`` (or ``--out``):

- ``fig_<env>.png`` and ``.pdf`` (``--metric mean_reward`` or ``both``): one panel per action
  dimension, one curve per algorithm: the training episodes' mean reward per step, mean over
  seeds with a shaded ± 1 standard error band, as in Figures 1 and 2 of Pan et al. 2018.
  ``--smooth N`` first replaces each seed's curve by its trailing moving average over ``N``
  episodes, then averages over seeds (the y label says so).
- ``fig_<env>_eval.png`` and ``.pdf`` (``--metric eval_mean_reward`` or ``both``): the same
  layout for the deterministic evaluation, drawn with markers at the evaluated episodes only.
- ``summary.md``, ``summary.csv`` and ``excluded.csv`` (see :mod:`pdrl.analysis.report`).

Every panel also draws the reference controllers as horizontal grey lines, one line style
each: "zero action", "best constant" and "proportional" from the runs' ``references.json``
(mean reward per step on the runs' evaluation episodes, averaged over the panel's runs; a
warning if they differ), and "BPTT reference" from BPTT summary files (``python -m pdrl.bptt
... --out FILE``: JSON with ``env``, ``action_dim`` and ``bptt``) found as
``<sweep dir>/references/*.json`` or ``references*.json`` anywhere in the sweep, or named with
``--references FILE ...``. A panel without references draws none.

Only matplotlib's object-oriented API with the Agg canvas is used (no pyplot), so plotting
works headless and never changes the caller's matplotlib backend.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from pdrl.analysis.aggregate import (
    DIAGNOSTIC_METRICS,
    EVAL_METRIC,
    TRAIN_METRIC,
    Curve,
    final_performance,
    learning_curves,
    panel_references,
)
from pdrl.analysis.labels import (
    REFERENCE_STYLES,
    algo_color,
    algo_label,
    algo_sort_key,
    env_title,
    reference_label,
)
from pdrl.analysis.report import write_summary
from pdrl.analysis.runs import (
    REFERENCE_KEYS,
    REFERENCES_FILE,
    PanelKey,
    References,
    RunLoadError,
    Sweep,
    find_reference_files,
    latest_sweep,
    load_sweep,
    parse_metrics,
    read_config,
    read_reference_file,
    read_run_references,
)
from pdrl.validation import check_choice, check_int

MAX_COLUMNS = 4
PANEL_SIZE = (4.2, 4.8)  # inches per panel, legend below it included
METRIC_CHOICES = {"mean_reward": (TRAIN_METRIC,), "eval_mean_reward": (EVAL_METRIC,)}
METRIC_CHOICES["both"] = METRIC_CHOICES["mean_reward"] + METRIC_CHOICES["eval_mean_reward"]
"""``--metric`` value -> the metrics.csv columns drawn, each in its own figure."""
FIGURE_SUFFIX = {TRAIN_METRIC: "", EVAL_METRIC: "_eval"}
REWARD_LABEL = "Mean reward per step"
"""The y label of every reward plot: ``mean_reward`` (a training episode) and
``eval_mean_reward`` (the evaluation episodes) are mean rewards per env step."""
EPISODE_LABEL = "Number of Episodes"
"""The x label of every learning curve (training episodes so far)."""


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


def y_label(curve: Curve) -> str:
    """The y axis label of ``curve``'s metric, naming the smoothing window if any."""
    base = {
        TRAIN_METRIC: f"{REWARD_LABEL}\n(training episodes)",
        EVAL_METRIC: f"{REWARD_LABEL}\n(deterministic evaluation)",
    }.get(curve.metric, curve.metric)
    if curve.smooth > 1:
        return f"{base}\n(moving average over {curve.smooth} episodes)"
    return base


def draw_references(ax, values: Mapping[str, float]) -> list:
    """Horizontal lines on ``ax`` at each reference score in ``values`` (keys of
    :data:`~pdrl.analysis.runs.REFERENCE_KEYS`), labelled for the legend; returns the lines."""
    return [
        ax.axhline(values[key], label=reference_label(key), lw=1.2, **REFERENCE_STYLES[key])
        for key in REFERENCE_KEYS
        if key in values
    ]


def plot_env(
    curves: list[Curve], references: Mapping[PanelKey, Mapping[str, float]] | None = None
) -> Figure:
    """One environment's figure: a panel per action dimension, a curve per algorithm.

    Each curve is drawn at its own ``episodes`` only (for the evaluation metric, the
    evaluated ones, with markers), with a ± 1 s.e. band where the s.e. is defined.
    ``references``: (env, action_dim) -> reference scores (see :func:`sweep_references`),
    drawn as horizontal lines in their panel.
    """
    kinds = {(c.env, c.metric, c.smooth) for c in curves}
    if len(kinds) != 1:
        raise ValueError(
            f"curves must be non-empty and share one (env, metric, smooth), got {sorted(kinds)}"
        )
    env = env_title(curves[0].env)
    style = {"marker": "o", "ms": 3} if curves[0].metric == EVAL_METRIC else {}
    dims = sorted({c.action_dim for c in curves})
    fig, axes = _new_figure(len(dims))
    for i, (ax, k) in enumerate(zip(axes, dims, strict=True)):
        panel = sorted(
            (c for c in curves if c.action_dim == k), key=lambda c: algo_sort_key(c.algo)
        )
        for c in panel:
            color = algo_color(c.algo)
            label = f"{algo_label(c.algo)} (n={int(c.n.max())})"
            (line,) = ax.plot(c.episodes, c.mean, label=label, color=color, lw=1.5, **style)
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
        draw_references(ax, (references or {}).get((curves[0].env, k), {}))
        ax.set_title(f"({chr(ord('a') + i)}) {env}: action dimension = {k}", fontsize=10)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel(EPISODE_LABEL)
        ax.set_ylabel(y_label(panel[0]))
        ax.grid(alpha=0.3)
        # below the panel: inside, seven entries hide the curves wherever they go
        ax.legend(fontsize="small", loc="upper center", bbox_to_anchor=(0.5, -0.17))
    return fig


def sweep_references(
    sweep: Sweep, files: Iterable[str | os.PathLike] = ()
) -> dict[PanelKey, dict[str, float]]:
    """Reference scores per panel of ``sweep`` (see the module docstring).

    The runs' ``references.json`` (every loaded run, finished or not: they are scored at the
    start) and the BPTT files found in the sweep or named in ``files`` (each read once). A
    found file that does not parse is skipped with a warning; a named one raises.

    Raises:
        RunLoadError: a file of ``files`` cannot be read or holds a malformed record.
    """
    records: list[References] = []
    seen: set[Path] = set()
    for path in find_reference_files(sweep.root):
        seen.add(path.resolve())
        try:
            records += read_reference_file(path)
        except RunLoadError as err:
            warnings.warn(f"reference file skipped: {err}", stacklevel=2)
    for path in map(Path, files):
        if path.resolve() in seen:
            continue
        seen.add(path.resolve())
        found = read_reference_file(path)
        if not found:
            warnings.warn(f"{path} holds no BPTT reference (env, action_dim, bptt)", stacklevel=2)
        records += found
    return panel_references(sweep.runs, records)


def plot_sweep(
    sweep_dir: str | os.PathLike,
    out_dir: str | os.PathLike | None = None,
    *,
    last: int = 20,
    last_evals: int = 3,
    include_incomplete: bool = False,
    metric: str = "both",
    smooth: int = 1,
    references: Iterable[str | os.PathLike] = (),
) -> list[Path]:
    """Figures and summary tables for one sweep (see the module docstring); returns paths.

    ``metric`` picks the figures (a key of :data:`METRIC_CHOICES`); ``smooth`` is the
    training curves' moving-average window in episodes (1 = none). The summary always
    holds both metrics (and the credit-assignment diagnostics of the runs that logged
    them). Bad runs never stop it: they are left out and listed in ``summary.md``. A metric
    no usable run logged gets no figure; with no usable run it still writes the summary.
    ``references``: BPTT reference files to add to those found in the sweep (a file that
    cannot be read raises ``RunLoadError`` before anything is written).
    """
    check_choice("metric", metric, sorted(METRIC_CHOICES))
    for name, value in (("smooth", smooth), ("last", last), ("last_evals", last_evals)):
        check_int(name, value, low=1)
    sweep = load_sweep(sweep_dir)
    refs = sweep_references(sweep, references)
    out = Path(out_dir) if out_dir is not None else sweep.root / "figures"
    runs = sweep.usable(include_incomplete)
    written = write_summary(
        sweep,
        final_performance(runs, last=last, column=TRAIN_METRIC),
        final_performance(runs, last=last_evals, column=EVAL_METRIC),
        out,
        include_incomplete=include_incomplete,
        last=last,
        last_evals=last_evals,
        references=refs,
        diagnostics={c: final_performance(runs, last_evals, c) for c in DIAGNOSTIC_METRICS},
    )
    for column in METRIC_CHOICES[metric]:
        curves = learning_curves(runs, column, smooth if column == TRAIN_METRIC else 1)
        for env in sorted({c.env for c in curves.values()}):
            fig = plot_env([c for c in curves.values() if c.env == env], refs)
            for suffix in (".png", ".pdf"):
                path = out / f"fig_{env}{FIGURE_SUFFIX[column]}{suffix}"
                fig.savefig(path, dpi=150)
                written.append(path)
    return written


def plot_run(run_dir: str | os.PathLike) -> Path:
    """Plot one run's mean reward per step of each training episode (and of each evaluation).

    Writes ``<run_dir>/learning_curve.png`` and returns its path. Needs ``metrics.csv``;
    ``config.yaml`` only adds a title, ``references.json`` the reference controllers' lines
    (an unreadable one is skipped with a warning).

    Raises:
        RunLoadError: ``metrics.csv`` is missing or does not parse.
    """
    run_dir = Path(run_dir)
    try:
        text = (run_dir / "metrics.csv").read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise RunLoadError(f"{run_dir}: metrics.csv unreadable: {err}") from None
    metrics, _ = parse_metrics(text)
    pairs = _eval_pairs(run_dir)
    fig, axes = _new_figure(1 if pairs is None else 2)
    ax = axes[0]
    ax.plot(metrics["episode"], metrics["mean_reward"], label="train", lw=1.5)
    if "eval_mean_reward" in metrics:
        evaluated = np.isfinite(metrics["eval_mean_reward"])
        if evaluated.any():
            ep, val = metrics["episode"][evaluated], metrics["eval_mean_reward"][evaluated]
            ax.plot(ep, val, "o-", label="eval (no noise)", ms=3, lw=1)
    if (run_dir / REFERENCES_FILE).exists():
        try:
            draw_references(ax, read_run_references(run_dir).values)
        except RunLoadError as err:
            warnings.warn(f"no reference lines: {err}", stacklevel=2)
    ax.set_title(_run_title(run_dir), fontsize=10)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(EPISODE_LABEL)
    ax.set_ylabel(REWARD_LABEL)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    if pairs is not None:
        draw_action_map(axes[1], *pairs)
    path = run_dir / "learning_curve.png"
    fig.savefig(path, dpi=120)
    return path


def _eval_pairs(run_dir: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """``(region_temp, action)`` of the run's last evaluation (``eval_pairs.npz``), or None."""
    try:
        with np.load(run_dir / "eval_pairs.npz") as data:
            return data["region_temp"].astype(float), data["action"].astype(float)
    except (OSError, KeyError, ValueError):
        return None


def draw_action_map(ax, region_temp: np.ndarray, action: np.ndarray) -> None:
    """A 2D histogram (log counts) of (actuator region temperature, action there) over the
    evaluation's states and actuators: a spatial controller draws a slope (cooling where it
    is hot), an action that ignores the field a horizontal band."""
    x, y = region_temp.ravel(), action.ravel()
    _, _, _, image = ax.hist2d(x, y, bins=40, cmin=1, norm="log", cmap="viridis")
    ax.figure.colorbar(image, ax=ax, label="count (states x actuators)")
    ax.set_xlabel("mean temperature of the actuator's region")
    ax.set_ylabel("action u")
    ax.set_title("Last evaluation: action vs temperature", fontsize=10)


def _run_title(run_dir: Path) -> str:
    """``"Heat Invader, k=100, seed 3"`` over ``"DDPG with Action Descriptors"`` (two lines, so
    the title fits the panel) or the folder name."""
    try:
        cfg = read_config(run_dir)
        env, algo = cfg["env"]["name"], cfg["algo"]["name"]
        return f"{env_title(env)}, k={cfg['action_dim']}, seed {cfg['seed']}\n{algo_label(algo)}"
    except (RunLoadError, KeyError, TypeError):
        return run_dir.name


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status (1 when no run could be plotted)."""
    parser = argparse.ArgumentParser(prog="python -m pdrl.analysis.plot", description=__doc__)
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("sweep_dir", nargs="?", help="a sweep folder (Hydra's sweep dir)")
    where.add_argument("--latest", metavar="DIR", help="use the newest sweep folder in DIR")
    parser.add_argument("--out", help="output folder (default: <sweep dir>/figures)")
    parser.add_argument(
        "--metric",
        choices=list(METRIC_CHOICES),
        default="both",
        help="figures to draw: training episodes, deterministic evaluation, or both",
    )
    parser.add_argument(
        "--smooth",
        type=int,
        default=1,
        metavar="N",
        help="trailing moving average of each seed's training curve over N episodes, "
        "before averaging over seeds (default 1 = none)",
    )
    parser.add_argument("--last", type=int, default=20, help="episodes in the final average")
    parser.add_argument(
        "--last-evals", type=int, default=3, help="evaluations in the final evaluation average"
    )
    parser.add_argument(
        "--include-incomplete",
        action="store_true",
        help="also average runs that are still running or stopped early (not failed ones)",
    )
    parser.add_argument(
        "--references",
        nargs="+",
        action="extend",
        default=[],
        metavar="FILE",
        help="BPTT reference files (JSON with env, action_dim, bptt; `python -m pdrl.bptt "
        "--out FILE`) to draw besides those found in the sweep",
    )
    args = parser.parse_args(argv)
    for flag, value, unit in (
        ("--smooth", args.smooth, "episodes (1 = none)"),
        ("--last", args.last, "episodes"),
        ("--last-evals", args.last_evals, "evaluations"),
    ):
        if value < 1:
            parser.error(f"{flag} must be a positive number of {unit}, got {value}")
    try:
        sweep_dir = latest_sweep(args.latest) if args.latest else Path(args.sweep_dir)
        written = plot_sweep(
            sweep_dir,
            args.out,
            last=args.last,
            last_evals=args.last_evals,
            include_incomplete=args.include_incomplete,
            metric=args.metric,
            smooth=args.smooth,
            references=args.references,
        )
    except (FileNotFoundError, RunLoadError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    for path in written:
        print(path)
    drawn = {p.stem for p in written if p.suffix == ".png"}
    if not drawn:
        metrics = " or ".join(METRIC_CHOICES[args.metric])
        print(
            f"error: no usable run with {metrics} under {sweep_dir}; see {written[0]}",
            file=sys.stderr,
        )
        return 1
    if args.metric == "both" and not any(stem.endswith("_eval") for stem in drawn):
        print(f"note: no usable run logged {EVAL_METRIC}; no evaluation figure", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
