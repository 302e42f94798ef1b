"""pdrl: reinforcement learning for PDE control with function-valued actions (Pan et al., 2018)."""

__version__ = "0.1.0"
