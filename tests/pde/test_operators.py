"""The spatial operators against mathematics: eigen-structure, conservation, consistency order."""

import math

import pytest
import torch
from pde_helpers import F64, mode, observed_order, random_wall_tangent_flow, smooth_field

from pdrl.pde import Grid, circulation_velocity, laplacian, upwind_advection_rhs
from pdrl.pde.spectral import laplacian_eigenbasis_1d
from pdrl.pde.stencil import apply_stencil, stencil_support
from pdrl.pde.velocity import advection_stencil

BCS = ["dirichlet", "neumann"]


@pytest.mark.parametrize("bc", BCS)
def test_eigenbasis_diagonalises_the_1d_stencil(bc: str) -> None:
    n, d = 9, 0.37
    basis, lam = laplacian_eigenbasis_1d(n, d, bc)
    assert torch.allclose(basis.T @ basis, torch.eye(n, dtype=F64), atol=1e-14)
    grid = Grid(n, 1, lx=n * d, ly=1.0)
    # the y direction of a 1-cell grid contributes -4 (Dirichlet) or 0 (Neumann) per unit dy^2
    shift = (-4.0 if bc == "dirichlet" else 0.0) * torch.eye(n, dtype=F64)
    matrix = laplacian(torch.eye(n, dtype=F64)[:, None, :], grid, bc)[:, 0, :].T - shift
    assert torch.allclose(basis @ torch.diag(lam) @ basis.T, matrix, atol=1e-12)


@pytest.mark.parametrize("bc", BCS)
def test_modes_are_exact_discrete_eigenfunctions(bc: str) -> None:
    grid = Grid(24, 18, lx=1.5)
    for p, q in [(1, 1), (3, 2), (7, 5)]:
        field, discrete, _ = mode(grid, bc, p, q)
        assert torch.allclose(laplacian(field, grid, bc), discrete * field, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_upwind_advection_is_conservative_and_preserves_constants(seed: int) -> None:
    grid = Grid(20, 15)
    vel = random_wall_tangent_flow(grid, seed)
    assert float(vel.divergence(grid).abs().max()) < 1e-10
    T = smooth_field(grid, seed, (3,))
    rhs = upwind_advection_rhs(T, vel, grid)
    assert float(rhs.sum(dim=(-2, -1)).abs().max()) < 1e-11 * float(rhs.abs().sum())
    # div-free flow: a uniform field stays uniform
    assert (
        float(upwind_advection_rhs(torch.ones(grid.shape, dtype=F64), vel, grid).abs().max())
        < 1e-10
    )


def test_upwind_advection_is_first_order_consistent() -> None:
    """Against the analytic ``-v . grad T`` of the continuous circulation (interior cells)."""
    sizes, errors = [], []
    for n in (16, 32, 64, 128):
        grid = Grid(n, n)
        vel = circulation_velocity(grid, 0.5, dtype=F64)
        xy = grid.cell_centres(dtype=F64)
        x, y = xy[..., 0], xy[..., 1]
        T = torch.cos(math.pi * x) * torch.sin(2 * math.pi * y) + x**2
        u = 0.5 * torch.sin(math.pi * x) * torch.cos(math.pi * y)  # psi_y, peak 0.5
        v = -0.5 * torch.cos(math.pi * x) * torch.sin(math.pi * y)  # -psi_x
        dTdx = -math.pi * torch.sin(math.pi * x) * torch.sin(2 * math.pi * y) + 2 * x
        dTdy = 2 * math.pi * torch.cos(math.pi * x) * torch.cos(2 * math.pi * y)
        exact = -(u * dTdx + v * dTdy)
        error = upwind_advection_rhs(T, vel, grid) - exact
        sizes.append(1 / n)
        errors.append(float(error.abs().mean()))
    assert 0.9 <= observed_order(sizes, errors) <= 1.1, errors


def test_laplacian_is_second_order_consistent_in_the_interior() -> None:
    sizes, errors = [], []
    for n in (16, 32, 64, 128):
        grid = Grid(n, n)
        xy = grid.cell_centres(dtype=F64)
        x, y = xy[..., 0], xy[..., 1]
        T = torch.exp(x) * torch.sin(2 * y)
        exact = -3 * T
        error = (laplacian(T, grid, "neumann") - exact)[1:-1, 1:-1]
        sizes.append(1 / n)
        errors.append(float(error.abs().max()))
    assert 1.9 <= observed_order(sizes, errors) <= 2.1, errors


@pytest.mark.parametrize("flow", ["circulation", "random"])
def test_stencil_support_skips_only_zero_coefficients(flow: str) -> None:
    grid = Grid(13, 11)
    vel = (
        circulation_velocity(grid, 0.5, dtype=F64)
        if flow == "circulation"
        else random_wall_tangent_flow(grid, seed=5)
    )
    coeffs = advection_stencil(vel, grid)
    T = smooth_field(grid, 3, (2,))
    full = apply_stencil(T, coeffs)
    assert torch.equal(apply_stencil(T, coeffs, support=stencil_support(coeffs)), full)
    assert torch.equal(full, upwind_advection_rhs(T, vel, grid))
