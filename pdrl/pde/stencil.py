"""Five-point stencils with spatially varying coefficients on ``(..., H, W)`` fields.

A stencil is one tensor ``(..., 5, H, W)`` of coefficients ``[centre, west, east, south, north]``:
``(L T)[i, j] = c_C T[i, j] + c_W T[i, j-1] + c_E T[i, j+1] + c_S T[i-1, j] + c_N T[i+1, j]``.
Neighbour coefficients that would reach outside the domain must be zero (boundary conditions
are folded into ``c_C``), so stencils add and scale linearly: ``a * S1 + b * S2`` is the stencil of
``a L1 + b L2``.  West/east are along ``x`` (axis -1), south/north along ``y`` (axis -2).
"""

from __future__ import annotations

import torch

from pdrl.pde.grid import Grid
from pdrl.validation import check_choice

BOUNDARY_CONDITIONS = ("dirichlet", "neumann")
CENTRE, WEST, EAST, SOUTH, NORTH = range(5)


# (stencil index, row offset, column offset) of each neighbour term
NEIGHBOURS = ((WEST, 0, -1), (EAST, 0, 1), (SOUTH, -1, 0), (NORTH, 1, 0))
Box = tuple[int, int, int, int]  # rows [r0, r1) x columns [c0, c1) of the output


def apply_stencil(
    T: torch.Tensor,
    coeffs: torch.Tensor,
    out: torch.Tensor | None = None,
    support: tuple[Box | None, ...] | None = None,
) -> torch.Tensor:
    """Apply the stencil ``coeffs (..., 5, H, W)`` to ``T (..., H, W)`` (leading dims broadcast).

    The fields are processed as flat ``(..., H*W)`` rows, so every neighbour term is one
    contiguous shifted slice (long vectorised loops); a west/east shift that wraps into the
    next row meets a zero coefficient, which the stencil's wall convention guarantees.

    Args:
        out: optional contiguous result tensor (the broadcast shape, not aliasing ``T``).
        support: optional, from :func:`stencil_support`: for each neighbour (west, east, south,
            north) the box outside which its coefficient is zero (``None``: zero everywhere), so
            the work is skipped there.  Default: the whole field.
    """
    h, w = T.shape[-2:]
    flat_T = T.reshape(*T.shape[:-2], h * w)
    flat_c = coeffs.reshape(*coeffs.shape[:-2], h * w)
    out = torch.mul(coeffs[..., CENTRE, :, :], T, out=out)
    flat_out = out.view(*out.shape[:-2], h * w)
    for k, start, stop, shift in flat_ranges((h, w), support):
        flat_out[..., start:stop].addcmul_(
            flat_c[..., k, start:stop], flat_T[..., start + shift : stop + shift]
        )
    return out


def flat_ranges(
    shape: tuple[int, int], support: tuple[Box | None, ...] | None = None
) -> list[tuple[int, int, int, int]]:
    """``(k, start, stop, shift)`` per neighbour: ``out[start:stop] += c_k * T[start + shift:...]``.

    Ranges index the flat ``H*W`` field; ``support`` (from :func:`stencil_support`) limits each
    neighbour to the span of its box (``None`` boxes are dropped; default: the whole field).
    """
    h, w = shape
    ranges = []
    for (k, dr, dc), box in zip(NEIGHBOURS, support or ((0, h, 0, w),) * 4, strict=True):
        if box is None:
            continue
        shift = dr * w + dc
        start = max(box[0] * w + box[2], -shift)
        stop = min((box[1] - 1) * w + box[3], h * w - shift)
        ranges.append((k, start, stop, shift))
    return ranges


def stencil_support(coeffs: torch.Tensor) -> tuple[Box | None, ...]:
    """Bounding boxes of the non-zero neighbour coefficients of an unbatched ``(5, H, W)``."""
    boxes: list[Box | None] = []
    for k, _, _ in NEIGHBOURS:
        rows = coeffs[k].ne(0).any(dim=1).nonzero().flatten().tolist()
        cols = coeffs[k].ne(0).any(dim=0).nonzero().flatten().tolist()
        boxes.append((rows[0], rows[-1] + 1, cols[0], cols[-1] + 1) if rows else None)
    return tuple(boxes)


def laplacian_stencil(
    grid: Grid,
    bc: str,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.float64,
) -> torch.Tensor:
    """The 5-point Laplacian ``(5, H, W)`` (units 1/length^2) with wall conditions folded in.

    Walls sit on the outer cell faces.  ``"neumann"`` (zero flux) uses the ghost value
    ``T_ghost = T_inside``; ``"dirichlet"`` (``T = 0`` on the wall face) uses the antisymmetric
    ghost ``T_ghost = -T_inside``, i.e. the linear interpolant is 0 at the face.  The resulting
    1-D matrices are diagonalised exactly by the DCT-II (Neumann) and DST-II (Dirichlet) bases,
    see :func:`pdrl.pde.spectral.laplacian_eigenbasis_1d`.
    """
    check_choice("bc", bc, BOUNDARY_CONDITIONS)
    ny, nx = grid.shape
    ghost = 1.0 if bc == "neumann" else -1.0
    c = torch.zeros(5, ny, nx, dtype=torch.float64)
    ax, ay = 1.0 / grid.dx**2, 1.0 / grid.dy**2
    c[CENTRE] = -2.0 * (ax + ay)
    c[WEST, :, 1:] = ax
    c[EAST, :, :-1] = ax
    c[SOUTH, 1:, :] = ay
    c[NORTH, :-1, :] = ay
    c[CENTRE, :, 0] += ghost * ax
    c[CENTRE, :, -1] += ghost * ax
    c[CENTRE, 0, :] += ghost * ay
    c[CENTRE, -1, :] += ghost * ay
    return c.to(device=device, dtype=dtype)
