"""Display names and plotting order of the paper's algorithms and environments."""

from __future__ import annotations

ALGO_LABELS = {
    "ddpg": "DDPG",
    "ddpg_sep": "DDPG with Separate NN",
    "ddpg_ad": "DDPG with Action Descriptors",
}
"""Legend labels used in the paper's Figures 1 and 2, in plotting order."""

ALGO_COLORS = {"ddpg": "tab:blue", "ddpg_sep": "tab:orange", "ddpg_ad": "tab:green"}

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
    """The paper's name for ``algo``, or ``algo`` itself for an algorithm it does not have."""
    return ALGO_LABELS.get(algo, algo)


def env_title(env: str) -> str:
    """Human-readable environment name ("PDE Model"), or ``env`` itself if unknown."""
    return ENV_TITLES.get(env, env)


def reference_label(key: str) -> str:
    """Display name of a reference score key ("zero" -> "zero action"), or the key itself."""
    return REFERENCE_LABELS.get(key, key)


def algo_sort_key(algo: str) -> tuple[int, str]:
    """Sort the paper's algorithms in its order, then any other algorithm by name."""
    order = list(ALGO_LABELS)
    return (order.index(algo) if algo in order else len(order), algo)
