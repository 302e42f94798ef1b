"""The training pipeline: TorchRL collector -> replay -> DDPG loss -> target update, resumable."""

from pdrl.train.trainer import EXIT_FAILED, EXIT_INTERRUPTED, Trainer, TrainResult, episode_seed

__all__ = ["EXIT_FAILED", "EXIT_INTERRUPTED", "TrainResult", "Trainer", "episode_seed"]
