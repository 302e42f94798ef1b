"""The training pipeline: a seed population (one member = one run) of agents, resumable."""

from pdrl.train.trainer import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    Trainer,
    TrainResult,
    training_episode_seed,
)

__all__ = ["EXIT_FAILED", "EXIT_INTERRUPTED", "TrainResult", "Trainer", "training_episode_seed"]
