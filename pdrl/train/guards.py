"""Run guards: raise on non-finite numbers, naming what and where; SIGTERM becomes a clean stop."""

from __future__ import annotations

import contextlib
import signal
from types import FrameType

import torch
from tensordict import TensorDictBase


class Divergence(FloatingPointError):
    """A field, reward or loss went non-finite; the message names what and where.

    (A non-finite action is caught by :class:`~pdrl.train.components.PopulationPolicy`, which
    marks the member failed without raising.)
    """


def _count_bad(t: torch.Tensor) -> int:
    return int((~torch.isfinite(t)).sum())


def check_batch(batch: TensorDictBase, episode: int) -> None:
    """Raise :class:`Divergence` if the collected episode holds a non-finite field or reward."""
    for key in (("next", "observation"), ("next", "reward")):
        value = batch.get(key)
        flat = value.reshape(*batch.shape, -1)
        bad_steps = (~torch.isfinite(flat)).any(-1).reshape(-1, batch.shape[-1]).any(0)
        if bad_steps.any():
            step = int(bad_steps.nonzero()[0]) + 1
            raise Divergence(
                f"non-finite {'/'.join(key)} at episode {episode}, step {step}: "
                f"{_count_bad(value)} NaN/inf entries"
            )


def check_losses(losses: dict[str, torch.Tensor], episode: int, update: int) -> None:
    """Raise :class:`Divergence` naming the first non-finite loss (scalar tensors)."""
    for name, value in losses.items():
        value = value.detach()
        if not bool(torch.isfinite(value).all()):
            raise Divergence(
                f"non-finite {name} at episode {episode}, update {update}: {float(value)}"
            )


class StopFlag:
    """Installs handlers so SIGTERM (and SIGINT) request a stop at the next episode boundary.

    A second signal while a stop is pending raises ``KeyboardInterrupt`` at once. The old
    handlers are restored by :meth:`restore` (use as a context manager).
    """

    SIGNALS = (signal.SIGTERM, signal.SIGINT)

    def __init__(self) -> None:
        self.signum: int | None = None
        self._old: dict[int, object] = {}

    def __enter__(self) -> StopFlag:
        for sig in self.SIGNALS:
            with contextlib.suppress(ValueError):  # not the main thread: leave signals alone
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old.clear()

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt(f"second signal {signal.Signals(signum).name}")
        self.signum = signum

    @property
    def requested(self) -> bool:
        return self.signum is not None

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name if self.signum is not None else ""
