"""Finiteness check of fields (scalar arguments are checked by :mod:`pdrl.validation`)."""

from __future__ import annotations

import torch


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
