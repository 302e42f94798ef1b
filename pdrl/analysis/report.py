"""Write a sweep's final-performance tables and its list of left-out runs (Markdown and CSV).

``summary.csv`` has one row per (cell, metric): the training metric's rows first, then the
evaluation metric's, told apart by the last column ``metric``.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from pathlib import Path

from pdrl.analysis.aggregate import FinalPerformance
from pdrl.analysis.labels import algo_label, algo_sort_key, env_title
from pdrl.analysis.runs import Skipped, Sweep

SUMMARY_COLUMNS = (
    "env",
    "action_dim",
    "algo",
    "label",
    "n_seeds",
    "mean",
    "se",
    "first_episode",
    "last_episode",
    "run_time_s",
    "seeds",
    "metric",
)


def format_mean_se(mean: float, se: float) -> str:
    """``"-0.2345 ± 0.0031"``; ``"n/a"`` for an undefined s.e. (one seed)."""
    if math.isnan(mean):
        return "n/a"
    return f"{mean:.4g} ± {'n/a' if math.isnan(se) else f'{se:.2g}'}"


def final_table_markdown(rows: list[FinalPerformance]) -> str:
    """One Markdown row per (env, action_dim), one column per algorithm; best mean in bold.

    Each cell reads ``mean ± s.e. (n=seeds)``; higher reward is better.
    """
    return _pivot_markdown(rows, lambda c: f"{format_mean_se(c.mean, c.se)} (n={c.n_seeds})", True)


def format_duration(seconds: float) -> str:
    """``"42 s"``, ``"3.5 min"``, ``"2.1 h"``; ``"n/a"`` for NaN."""
    if math.isnan(seconds):
        return "n/a"
    if seconds < 100:
        return f"{seconds:.2g} s"
    if seconds < 6000:
        return f"{seconds / 60:.2g} min"
    return f"{seconds / 3600:.2g} h"


def run_time_markdown(rows: list[FinalPerformance]) -> str:
    """Mean wall-clock training time per run, pivoted like the final table."""
    return _pivot_markdown(rows, lambda c: format_duration(c.run_time_s), False)


def _pivot_markdown(
    rows: list[FinalPerformance], text: Callable[[FinalPerformance], str], bold_best: bool
) -> str:
    """Rows (env, action_dim) x columns (algorithm) of ``text(cell)``; "—" where absent."""
    algos = sorted({r.algo for r in rows}, key=algo_sort_key)
    by_row: dict[tuple[str, int], dict[str, FinalPerformance]] = {}
    for r in rows:
        by_row.setdefault((r.env, r.action_dim), {})[r.algo] = r
    lines = [
        "| env | action dim | " + " | ".join(algo_label(a) for a in algos) + " |",
        "|---|---:|" + "---:|" * len(algos),
    ]
    for (env, k), cells in sorted(by_row.items()):
        best = max((c.mean for c in cells.values() if not math.isnan(c.mean)), default=None)
        texts = []
        for algo in algos:
            c = cells.get(algo)
            if c is None:
                texts.append("—")
            elif bold_best and c.mean == best and len(cells) > 1:
                texts.append(f"**{text(c)}**")
            else:
                texts.append(text(c))
        lines.append(f"| {env_title(env)} | {k} | " + " | ".join(texts) + " |")
    return "\n".join(lines) + "\n"


def excluded_markdown(excluded: list[Skipped], root: Path) -> str:
    """Markdown table of runs left out of the aggregate, paths relative to ``root``."""
    if not excluded:
        return "None: every run folder is complete and was used.\n"
    lines = ["| run | reason |", "|---|---|"]
    for s in excluded:
        reason = s.reason.replace("|", "\\|").replace("\n", " ")
        lines.append(f"| `{_relative(s.path, root)}` | {reason} |")
    return "\n".join(lines) + "\n"


def _relative(path: Path, root: Path) -> str:
    """``path`` relative to ``root`` when inside it, else as given."""
    try:
        return str(path.relative_to(root)) or "."
    except ValueError:
        return str(path)


def _window_text(rows: list[FinalPerformance]) -> str:
    """The final windows of ``rows`` as ``"181–200"`` (several joined by commas), or "none"."""
    windows = sorted({(r.first_episode, r.last_episode) for r in rows})
    return ", ".join(f"{a}–{b}" for a, b in windows) or "none"


def write_summary(
    sweep: Sweep,
    rows: list[FinalPerformance],
    eval_rows: list[FinalPerformance],
    out_dir: Path,
    *,
    include_incomplete: bool,
    last: int,
    last_evals: int,
) -> list[Path]:
    """Write ``summary.md``, ``summary.csv`` (final tables) and ``excluded.csv`` into out_dir.

    ``rows``: final performance of the training metric over the last ``last`` episodes;
    ``eval_rows``: of the evaluation metric over the last ``last_evals`` evaluations.
    Returns the written paths.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    excluded = sweep.excluded(include_incomplete)
    used = sweep.usable(include_incomplete)
    counts = (
        f"{len(sweep.runs) + len(sweep.skipped)} run folders: {len(used)} used, "
        f"{len(sweep.runs) - len(used)} incomplete or failed, {len(sweep.skipped)} unreadable; "
        f"{len(sweep.missing)} expected but missing"
    )
    policy = "unfinished non-failed runs included" if include_incomplete else "complete runs only"
    total_s = sum(r.run_time_s * r.n_seeds for r in rows if not math.isnan(r.run_time_s))
    eval_table = final_table_markdown(eval_rows) if eval_rows else "No run logged evaluations.\n"
    md = out_dir / "summary.md"
    md.write_text(
        f"# Sweep summary: `{sweep.root}`\n\n{counts} ({policy}).\n\n"
        f"## Final performance (training episodes)\n\nMean ± standard error over seeds of "
        f"each seed's mean reward per step over the last {last} training episodes, with "
        f"exploration noise (here episodes {_window_text(rows)}; n = seeds; s.e. n/a for one "
        f"seed; best per row in bold).\n\n{final_table_markdown(rows)}\n"
        f"## Final performance (deterministic evaluation)\n\nMean ± standard error over seeds "
        f"of each seed's mean of its last {last_evals} evaluations (`eval_mean_reward`: mean "
        f"reward per step of the policy without noise on the same fixed evaluation episodes; "
        f"here the evaluations after episodes {_window_text(eval_rows)}; only seeds with all "
        f"of them count).\n\n{eval_table}\n"
        f"## Training time\n\nMean wall-clock time per run; {format_duration(total_s)} of "
        f"run time in all for the runs above.\n\n{run_time_markdown(rows)}\n"
        f"## Runs left out\n\n{excluded_markdown(excluded, sweep.root)}"
    )
    summary_csv = out_dir / "summary.csv"
    with summary_csv.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(SUMMARY_COLUMNS)
        for r in rows + eval_rows:
            seeds = " ".join(map(str, r.seeds))
            writer.writerow(
                [r.env, r.action_dim, r.algo, algo_label(r.algo), r.n_seeds, r.mean, r.se]
                + [r.first_episode, r.last_episode, r.run_time_s, seeds, r.metric]
            )
    excluded_csv = out_dir / "excluded.csv"
    with excluded_csv.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["run", "reason"])
        writer.writerows([_relative(s.path, sweep.root), s.reason] for s in excluded)
    return [md, summary_csv, excluded_csv]
