"""Argument checks shared by the numerics: every error names the argument, value and range."""

import math

import torch


def require_positive(name: str, value: object) -> float:
    """Return ``value`` as a float if it is a finite real number > 0, else raise ``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    if value <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def require_choice(name: str, value: object, allowed: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``allowed``, else raise ``ValueError``."""
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
    return value  # type: ignore[return-value]


def check_finite(tensor: torch.Tensor, name: str) -> torch.Tensor:
    """Return ``tensor`` unchanged if all its entries are finite, else raise ``FloatingPointError``.

    The message names the field, counts the bad entries and gives the first bad index.  On CUDA
    this synchronises the device once (it reads one boolean back).
    """
    finite = torch.isfinite(tensor)
    if not bool(finite.all()):
        bad = (~finite).nonzero()
        raise FloatingPointError(
            f"{name} contains {bad.shape[0]} non-finite value(s) (NaN or inf) out of "
            f"{tensor.numel()}; first at index {tuple(bad[0].tolist())}"
        )
    return tensor
