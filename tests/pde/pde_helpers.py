"""Helpers shared by the PDE verification tests (a plain module, not a conftest)."""

import math

import numpy as np
import torch

from pdrl.pde import FaceVelocity, Grid

F64 = torch.float64


def observed_order(sizes: list[float], errors: list[float]) -> float:
    """Least-squares slope of ``log(error)`` against ``log(size)`` (the order of accuracy)."""
    return float(np.polyfit(np.log(sizes), np.log(errors), 1)[0])


def rel_l2(a: torch.Tensor, b: torch.Tensor) -> float:
    """``||a - b|| / ||b||``."""
    return float((a - b).norm() / b.norm())


def random_wall_tangent_flow(grid: Grid, seed: int, peak: float = 0.5) -> FaceVelocity:
    """A random discretely divergence-free flow with no flow through the walls.

    A random stream function on the cell corners, zero on the walls, differenced like
    :func:`pdrl.pde.circulation_velocity`, scaled to ``max |face velocity| = peak``.
    """
    gen = torch.Generator().manual_seed(seed)
    psi = torch.zeros(grid.ny + 1, grid.nx + 1, dtype=F64)
    psi[1:-1, 1:-1] = torch.randn(grid.ny - 1, grid.nx - 1, generator=gen, dtype=F64)
    u = (psi[1:, :] - psi[:-1, :]) / grid.dy
    v = -(psi[:, 1:] - psi[:, :-1]) / grid.dx
    scale = peak / max(float(u.abs().max()), float(v.abs().max()))
    return FaceVelocity(u * scale, v * scale)


def smooth_field(grid: Grid, seed: int, batch: tuple[int, ...] = ()) -> torch.Tensor:
    """A smooth random field ``(*batch, H, W)`` (a few random Gaussian bumps), float64."""
    gen = torch.Generator().manual_seed(seed)
    xy = grid.cell_centres(dtype=F64)
    out = torch.zeros(*batch, *grid.shape, dtype=F64)
    for _ in range(4):
        centre = torch.rand(*batch, 1, 1, 2, generator=gen, dtype=F64)
        amp = torch.randn(*batch, 1, 1, generator=gen, dtype=F64)
        out = out + amp * torch.exp(-((xy - centre) ** 2).sum(-1) / (2 * 0.15**2))
    return out


def mode(grid: Grid, bc: str, p: int, q: int) -> tuple[torch.Tensor, float, float]:
    """Mode ``(p, q)`` at the cell centres, its discrete and its continuous Laplacian eigenvalue.

    Dirichlet: ``sin(p pi x) sin(q pi y)`` (p, q >= 1); Neumann: ``cos(p pi x) cos(q pi y)``.
    """
    xy = grid.cell_centres(dtype=F64)
    f = torch.sin if bc == "dirichlet" else torch.cos
    field = f(p * math.pi * xy[..., 0] / grid.lx) * f(q * math.pi * xy[..., 1] / grid.ly)
    discrete = (
        -(4 / grid.dx**2) * math.sin(p * math.pi / (2 * grid.nx)) ** 2
        - (4 / grid.dy**2) * math.sin(q * math.pi / (2 * grid.ny)) ** 2
    )
    continuous = -((p * math.pi / grid.lx) ** 2) - (q * math.pi / grid.ly) ** 2
    return field, discrete, continuous
