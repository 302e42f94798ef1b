"""Five-point stencils with spatially varying coefficients on ``(..., H, W)`` fields.

A stencil is one tensor ``(..., 5, H, W)`` of coefficients ``[centre, west, east, south, north]``:
``(L T)[i, j] = c_C T[i, j] + c_W T[i, j-1] + c_E T[i, j+1] + c_S T[i-1, j] + c_N T[i+1, j]``.
Neighbour coefficients that would reach outside the domain are zero (boundary conditions are
folded into ``c_C``), so stencils add and scale linearly: ``a * S1 + b * S2`` is the stencil of
``a L1 + b L2``.  West/east are along ``x`` (axis -1), south/north along ``y`` (axis -2).
"""

import torch

from pdrl.pde.grid import Grid
from pdrl.pde.validation import require_choice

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

    Args:
        out: optional result tensor (the broadcast shape, not aliasing ``T``), written in place.
        support: optional, from :func:`stencil_support`: for each neighbour (west, east, south,
            north) the box outside which its coefficient is zero (``None``: zero everywhere), so
            the work is skipped there.  Default: each neighbour's whole valid range.
    """
    out = torch.mul(coeffs[..., CENTRE, :, :], T, out=out)
    h, w = T.shape[-2:]
    for (k, dr, dc), box in zip(NEIGHBOURS, support or (None,) * 4, strict=True):
        if support is None:  # the rows/columns that have this neighbour
            box = (max(0, -dr), h - max(0, dr), max(0, -dc), w - max(0, dc))
        elif box is None:
            continue
        r0, r1, c0, c1 = box
        out[..., r0:r1, c0:c1].addcmul_(
            coeffs[..., k, r0:r1, c0:c1], T[..., r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        )
    return out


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
    require_choice("bc", bc, BOUNDARY_CONDITIONS)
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
