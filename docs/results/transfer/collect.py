"""The zero-shot transfer table of docs/results/transfer.md, from run folders.

    python docs/results/transfer/collect.py TRAINED_K100_CELL SWEEP [SWEEP ...]

``TRAINED_K100_CELL``: the ``<env>/k100/ddpg_ad`` folder of the runs trained at k=100 (their
``seed*/actor.pt``); ``SWEEP``: sweeps holding ``ddpg_ad``, ``ddpg`` and ``ddpg_sep`` runs
trained at each k (the first sweep that has a cell is used). Every actor is scored with
``pdrl.evaluate`` on its run's evaluation episodes (the same 5 episodes for every run and
layout): the k=100 actors zero-shot at k = 25, 50, 200 and on a jittered k=100 layout (sigma
0.03, layout seed 0), the sweeps' actors on the layout they were trained on. Prints one
markdown table: mean +- s.e. over seeds.
"""

from __future__ import annotations

import contextlib
import io
import sys
from pathlib import Path

import numpy as np

from pdrl.evaluate import main as evaluate


def score(run_dir: Path, *flags: str) -> dict[str, float]:
    with contextlib.redirect_stdout(io.StringIO()):
        return evaluate([str(run_dir), *flags])


def mean_se(values: list[float]) -> str:
    v = np.asarray(values)
    se = v.std(ddof=1) / np.sqrt(len(v)) if len(v) > 1 else float("nan")
    return f"{v.mean():.4f} ± {se:.4f} (n={len(v)})"


def main(k100_cell: Path, sweeps: list[Path]) -> None:
    k100_runs = sorted(p.parent for p in k100_cell.glob("seed*/actor.pt"))
    env = k100_cell.parent.parent.name
    print(
        "| layout | ddpg_ad trained at k=100, zero-shot | trained at this layout: ddpg_ad | "
        "ddpg | ddpg_sep | zero | best constant | proportional |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for label, flags, k in [
        ("k=25", ("--action-dim", "25"), 25),
        ("k=50", ("--action-dim", "50"), 50),
        ("k=100 (trained)", (), 100),
        ("k=100 jittered (sigma 0.03)", ("--jitter", "0.03"), None),
        ("k=200", ("--action-dim", "200"), 200),
    ]:
        transfer = [score(run, *flags) for run in k100_runs]
        refs = transfer[0]
        cells = [mean_se([t["actor"] for t in transfer])]
        for algo in ("ddpg_ad", "ddpg", "ddpg_sep"):
            cell = f"{env}/k{k}/{algo}"
            found = [sorted(p.parent for p in (s / cell).glob("seed*/actor.pt")) for s in sweeps]
            runs = next((r for r in found if r), [])
            cells.append(mean_se([score(r)["actor"] for r in runs]) if k and runs else "-")
        best = next(v for name, v in refs.items() if name.startswith("best constant"))
        ref_cells = [f"{refs['zero action']:.4f}", f"{best:.4f}", f"{refs['proportional']:.4f}"]
        print(f"| {label} | " + " | ".join(cells + ref_cells) + " |")


if __name__ == "__main__":
    main(Path(sys.argv[1]), [Path(a) for a in sys.argv[2:]])
