"""Random smooth source fields: sums of Gaussian bumps, and straight paths reflected at walls."""

from __future__ import annotations

import torch
from torch import Tensor


def gaussian_bumps(
    x: Tensor,
    y: Tensor,
    centres: Tensor,
    amplitudes: Tensor,
    widths: Tensor | float,
    add_to: Tensor | None = None,
) -> Tensor:
    """Sum of isotropic Gaussian bumps ``sum_m a_m exp(-|z - c_m|^2 / (2 w_m^2))`` on a grid.

    Args:
        x: ``(W,)`` cell-centre x coordinates; y: ``(H,)`` cell-centre y coordinates.
        centres: ``(n, m, 2)`` bump centres ``(x, y)``; amplitudes: ``(n, m)``;
            widths: ``(n, m)`` or broadcastable (standard deviation, same units as ``x``).
        add_to: optional ``(n, H, W)`` field the bumps are added to, in place (fused into the
            product).

    Returns:
        ``(n, H, W)``: a new field, or ``add_to`` itself plus the bumps; computed separably
        (``exp`` on ``H + W`` points per bump, then one batched ``(H, m) @ (m, W)`` product).
    """
    widths = torch.as_tensor(widths, dtype=x.dtype, device=x.device).expand_as(amplitudes)
    inv = 1.0 / (2.0 * widths.square()).unsqueeze(-1)
    gx = torch.exp(-(x - centres[..., 0:1]).square() * inv)  # (n, m, W)
    gy = torch.exp(-(y - centres[..., 1:2]).square() * inv)  # (n, m, H)
    gy = (gy * amplitudes.unsqueeze(-1)).transpose(-2, -1)  # (n, H, m)
    return torch.bmm(gy, gx) if add_to is None else add_to.baddbmm_(gy, gx)


def reflect_unit(s: Tensor) -> Tensor:
    """Fold a straight path into ``[0, 1]`` with mirror reflections at 0 and 1 (a triangle
    wave, identity on ``[0, 1]``): the position of a point moving at constant velocity between
    two reflecting walls."""
    return 1.0 - (1.0 - torch.remainder(s, 2.0)).abs()
