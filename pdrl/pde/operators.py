"""Stateless spatial operators on batched fields ``(..., H, W)``."""

import torch

from pdrl.pde.grid import Grid
from pdrl.pde.stencil import apply_stencil, laplacian_stencil
from pdrl.pde.velocity import FaceVelocity, advection_stencil


def _check_field(T: torch.Tensor, grid: Grid, name: str = "T") -> None:
    if not isinstance(T, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(T).__name__}")
    if T.dim() < 2 or tuple(T.shape[-2:]) != grid.shape:
        raise ValueError(
            f"{name} must have shape (..., H, W) = (..., {grid.ny}, {grid.nx}), "
            f"got {tuple(T.shape)}"
        )


def laplacian(T: torch.Tensor, grid: Grid, bc: str) -> torch.Tensor:
    """The 5-point Laplacian of ``T (..., H, W)`` (units of ``T`` / length^2).

    ``bc`` is ``"dirichlet"`` (``T = 0`` on the wall faces, antisymmetric ghost cells) or
    ``"neumann"`` (zero flux through the walls, symmetric ghost cells).
    """
    _check_field(T, grid)
    return apply_stencil(T, laplacian_stencil(grid, bc, T.device, T.dtype))


def upwind_advection_rhs(T: torch.Tensor, velocity: FaceVelocity, grid: Grid) -> torch.Tensor:
    """First-order upwind ``-div(v T)`` of ``T (..., H, W)`` (units of ``T`` / time).

    Conservative (the cell terms sum to zero exactly) with no flow through the walls.  The
    velocity's leading dims broadcast against ``T``'s.
    """
    _check_field(T, grid)
    return apply_stencil(T, advection_stencil(velocity.to(T.device, T.dtype), grid))
