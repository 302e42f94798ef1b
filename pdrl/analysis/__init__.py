"""Read a sweep's run folders from disk, average seeds, and draw the paper's figures.

``runs`` loads run folders (never crashing on a bad one), ``aggregate`` averages seeds with
standard errors, ``report`` writes the summary tables, ``plot`` draws the figures (and is the
``python -m pdrl.analysis.plot`` command). This package only reads files; it never imports
the training code.
"""

from pdrl.analysis.aggregate import (
    Curve,
    FinalPerformance,
    final_performance,
    learning_curves,
    mean_and_se,
    panel_references,
)
from pdrl.analysis.runs import (
    References,
    Run,
    RunLoadError,
    Skipped,
    Sweep,
    latest_sweep,
    load_run,
    load_sweep,
)

__all__ = [
    "Curve",
    "FinalPerformance",
    "References",
    "Run",
    "RunLoadError",
    "Skipped",
    "Sweep",
    "final_performance",
    "latest_sweep",
    "learning_curves",
    "load_run",
    "load_sweep",
    "mean_and_se",
    "panel_references",
]
