"""Display names, colours and plotting order of the algorithms (from the registry
:mod:`pdrl.algorithms`), the environments and the reference controllers."""

from __future__ import annotations

from pdrl.algorithms import ALGORITHMS

ENV_TITLES = {"pde_model": "PDE Model", "heat_invader": "Heat Invader"}

REFERENCE_LABELS = {
    "zero": "zero action",
    "best_constant": "best constant",
    "proportional": "proportional",
    "bptt": "BPTT reference",
}
"""Legend and table names of the reference controllers, in drawing order."""

REFERENCE_STYLES = {
    "zero": {"color": "0.55", "ls": "--"},
    "best_constant": {"color": "0.4", "ls": "-."},
    "proportional": {"color": "0.25", "ls": ":"},
    "bptt": {"color": "0.1", "ls": "-"},
}
"""Horizontal reference lines: grey tones (the agents are coloured), one line style each."""


def algo_label(algo: str) -> str:
    """The registry's label of ``algo`` (the paper's name for its three), or ``algo`` itself
    for an algorithm the registry lacks."""
    entry = ALGORITHMS.get(algo)
    return algo if entry is None else entry.label


def algo_color(algo: str) -> str | None:
    """The registry's colour of ``algo`` (``None``: matplotlib's next)."""
    entry = ALGORITHMS.get(algo)
    return None if entry is None else entry.color


def env_title(env: str) -> str:
    """Human-readable environment name ("PDE Model"), or ``env`` itself if unknown."""
    return ENV_TITLES.get(env, env)


def reference_label(key: str) -> str:
    """Display name of a reference score key ("zero" -> "zero action"), or the key itself."""
    return REFERENCE_LABELS.get(key, key)


def algo_sort_key(algo: str) -> tuple[int, str]:
    """Sort the algorithms in the registry's order, then any other algorithm by name."""
    order = list(ALGORITHMS)
    return (order.index(algo) if algo in order else len(order), algo)
