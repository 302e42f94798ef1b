"""Write a sweep's final-performance tables and its list of left-out runs (Markdown and CSV).

``summary.csv`` has one row per (cell, metric): the training metric's rows first, then the
evaluation metric's, told apart by the column ``metric``. After it come the cell's
credit-assignment diagnostics (``credit_corr``, ``action_corr`` and their s.e., over the
last evaluations; empty for runs that did not log them) and its panel's reference scores
(``reference_zero``, ``reference_best_constant``, ``reference_proportional``,
``reference_bptt``; mean reward per step on the evaluation episodes, empty where unknown),
the same in both of a cell's rows. In ``summary.md`` the reference scores are extra columns
of the final-performance tables, beside the algorithms.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Mapping
from pathlib import Path

from pdrl.analysis.aggregate import DIAGNOSTIC_METRICS, FinalPerformance
from pdrl.analysis.labels import algo_label, algo_sort_key, env_title, reference_label
from pdrl.analysis.runs import REFERENCE_KEYS, PanelKey, Skipped, Sweep

ReferenceTable = Mapping[PanelKey, Mapping[str, float]]
"""(env, action_dim) -> reference key -> mean reward per step (see ``panel_references``)."""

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
    *(name for metric in DIAGNOSTIC_METRICS for name in (metric, f"{metric}_se")),
    *(f"reference_{key}" for key in REFERENCE_KEYS),
)


def format_mean_se(mean: float, se: float) -> str:
    """``"-0.2345 ± 0.0031"``; ``"n/a"`` for an undefined s.e. (one seed)."""
    if math.isnan(mean):
        return "n/a"
    return f"{mean:.4g} ± {'n/a' if math.isnan(se) else f'{se:.2g}'}"


def final_table_markdown(
    rows: list[FinalPerformance], references: ReferenceTable | None = None
) -> str:
    """One Markdown row per (env, action_dim), one column per algorithm; best mean in bold.

    Each cell reads ``mean ± s.e. (n=seeds)``; higher reward is better. With ``references``,
    one more column per reference controller any row has (zero action, best constant,
    proportional, BPTT reference), after the algorithms ("—" where a row lacks it).
    """
    return _pivot_markdown(
        rows, lambda c: f"{format_mean_se(c.mean, c.se)} (n={c.n_seeds})", True, references
    )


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
    rows: list[FinalPerformance],
    text: Callable[[FinalPerformance], str],
    bold_best: bool,
    references: ReferenceTable | None = None,
) -> str:
    """Rows (env, action_dim) x columns (algorithm, then reference) of ``text(cell)`` and the
    reference scores; "—" where absent. Bold marks the best algorithm, never a reference."""
    algos = sorted({r.algo for r in rows}, key=algo_sort_key)
    by_row: dict[tuple[str, int], dict[str, FinalPerformance]] = {}
    for r in rows:
        by_row.setdefault((r.env, r.action_dim), {})[r.algo] = r
    references = references or {}
    ref_keys = [k for k in REFERENCE_KEYS if any(k in references.get(p, {}) for p in by_row)]
    names = [algo_label(a) for a in algos] + [reference_label(k) for k in ref_keys]
    lines = [
        "| env | action dim | " + " | ".join(names) + " |",
        "|---|---:|" + "---:|" * len(names),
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
        panel_refs = references.get((env, k), {})
        texts += [f"{panel_refs[r]:.4g}" if r in panel_refs else "—" for r in ref_keys]
        lines.append(f"| {env_title(env)} | {k} | " + " | ".join(texts) + " |")
    return "\n".join(lines) + "\n"


def diagnostics_markdown(diagnostics: Mapping[str, list[FinalPerformance]], last_evals: int) -> str:
    """The credit-assignment section's body: one pivot table per diagnostic metric."""
    present = {m: rows for m, rows in diagnostics.items() if rows}
    if not present:
        return "No run logged credit-assignment diagnostics (runs from before they existed).\n"
    intro = (
        f"Mean ± standard error over seeds of each seed's mean over its last {last_evals} "
        "evaluations. `credit_corr`: the mean over the evaluation states of the correlation "
        "across actuators between the critic's dQ/du_i at the policy's action and -Tbar_i "
        "(minus the mean temperature of actuator i's region); `action_corr`: the same for the "
        "action u_i. Near 1: the critic (policy) puts the action where the heat is; near 0: no "
        "spatial credit assignment.\n"
    )
    tables = [
        f"\n### `{m}`\n\n"
        + _pivot_markdown(rows, lambda c: f"{format_mean_se(c.mean, c.se)} (n={c.n_seeds})", False)
        for m, rows in present.items()
    ]
    return intro + "".join(tables)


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
    references: ReferenceTable | None = None,
    diagnostics: Mapping[str, list[FinalPerformance]] | None = None,
) -> list[Path]:
    """Write ``summary.md``, ``summary.csv`` (final tables) and ``excluded.csv`` into out_dir.

    ``rows``: final performance of the training metric over the last ``last`` episodes;
    ``eval_rows``: of the evaluation metric over the last ``last_evals`` evaluations;
    ``references``: reference scores per panel; ``diagnostics``: metric of
    :data:`~pdrl.analysis.aggregate.DIAGNOSTIC_METRICS` -> its final performance rows.
    Returns the written paths.
    """
    references = references or {}
    diagnostics = diagnostics or {}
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
    eval_table = (
        final_table_markdown(eval_rows, references) if eval_rows else "No run logged evaluations.\n"
    )
    ref_note = (
        " Reference controllers (zero action, best constant, proportional; BPTT reference "
        "where a file gives it) are the mean reward per step of those controllers on the runs' "
        "evaluation episodes, without learning or noise."
        if references
        else ""
    )
    md = out_dir / "summary.md"
    md.write_text(
        f"# Sweep summary: `{sweep.root}`\n\n{counts} ({policy}).\n\n"
        f"## Final performance (training episodes)\n\nMean ± standard error over seeds of "
        f"each seed's mean reward per step over the last {last} training episodes, with "
        f"exploration noise (here episodes {_window_text(rows)}; n = seeds; s.e. n/a for one "
        f"seed; best agent per row in bold).{ref_note}\n\n"
        f"{final_table_markdown(rows, references)}\n"
        f"## Final performance (deterministic evaluation)\n\nMean ± standard error over seeds "
        f"of each seed's mean of its last {last_evals} evaluations (`eval_mean_reward`: mean "
        f"reward per step of the policy without noise on the same fixed evaluation episodes; "
        f"here the evaluations after episodes {_window_text(eval_rows)}; only seeds with all "
        f"of them count).{ref_note}\n\n{eval_table}\n"
        f"## Credit assignment (deterministic evaluation)\n\n"
        f"{diagnostics_markdown(diagnostics, last_evals)}\n"
        f"## Training time\n\nMean process time per run (the wall-clock time of the process "
        f"that trained it, divided among the members of its seed population); "
        f"{format_duration(total_s)} of process time in all for the runs above.\n\n"
        f"{run_time_markdown(rows)}\n"
        f"## Runs left out\n\n{excluded_markdown(excluded, sweep.root)}"
    )
    summary_csv = out_dir / "summary.csv"
    with summary_csv.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(SUMMARY_COLUMNS)
        diag = {(m, d.env, d.action_dim, d.algo): d for m, ds in diagnostics.items() for d in ds}
        for r in rows + eval_rows:
            seeds = " ".join(map(str, r.seeds))
            extra = []
            for m in DIAGNOSTIC_METRICS:
                d = diag.get((m, r.env, r.action_dim, r.algo))
                extra += ["", ""] if d is None else [d.mean, d.se]
            panel_refs = references.get((r.env, r.action_dim), {})
            extra += [panel_refs.get(k, "") for k in REFERENCE_KEYS]
            writer.writerow(
                [r.env, r.action_dim, r.algo, algo_label(r.algo), r.n_seeds, r.mean, r.se]
                + [r.first_episode, r.last_episode, r.run_time_s, seeds, r.metric]
                + extra
            )
    excluded_csv = out_dir / "excluded.csv"
    with excluded_csv.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["run", "reason"])
        writer.writerows([_relative(s.path, sweep.root), s.reason] for s in excluded)
    return [md, summary_csv, excluded_csv]
