"""ConvectionDiffusionSolver against mathematics: exact decay rates and orders of accuracy."""

import math

import pytest
import torch
from pde_helpers import F64, mode, observed_order, rel_l2, smooth_field

from pdrl.pde import (
    ConvectionDiffusionSolver,
    FaceVelocity,
    Grid,
    circulation_velocity,
    laplacian,
    upwind_advection_rhs,
)

BCS = ["dirichlet", "neumann"]
ON = torch.tensor(1.0, dtype=F64)


def semi_discrete_exact(
    grid: Grid,
    bc: str,
    kappa: float,
    vel: FaceVelocity | None,
    T0: torch.Tensor,
    source: torch.Tensor,
    t: float,
) -> torch.Tensor:
    """``T(t)`` of ``dT/dt = M T + S`` (the same space discretisation, exact in time).

    ``M = kappa L + A`` is assembled by applying the public operators to unit fields, and the
    constant source is carried by the augmented matrix ``[[M, S], [0, 0]]``.
    """
    n = grid.nx * grid.ny
    units = torch.eye(n, dtype=F64).view(n, *grid.shape)
    columns = kappa * laplacian(units, grid, bc)
    if vel is not None:
        columns = columns + upwind_advection_rhs(units, vel, grid)
    aug = torch.zeros(n + 1, n + 1, dtype=F64)
    aug[:n, :n] = columns.reshape(n, n).T
    aug[:n, n] = source.reshape(n)
    state = torch.cat([T0.reshape(n), torch.ones(1, dtype=F64)])
    return (torch.linalg.matrix_exp(t * aug) @ state)[:n].view(grid.shape)


@pytest.mark.parametrize("bc", BCS)
def test_exponential_mode_decays_at_the_exact_discrete_rate(bc: str) -> None:
    grid = Grid(32, 24, lx=1.5)
    kappa, dt, steps = 0.05, 0.1, 5
    field, lam, _ = mode(grid, bc, 2, 3)
    vel = circulation_velocity(grid, 0.5, dtype=F64)
    solver = ConvectionDiffusionSolver(grid, kappa, dt, bc, vel, dtype=F64)
    plain, fan_off = field, field
    for _ in range(steps):
        plain = solver(plain)
        fan_off = solver(fan_off, None, torch.zeros((), dtype=F64))
    expected = field * math.exp(kappa * lam * dt * steps)
    assert rel_l2(plain, expected) <= 1e-4  # measured ~1e-14
    assert rel_l2(fan_off, expected) <= 1e-4  # scale 0: the A steps are the identity


@pytest.mark.parametrize("bc", BCS)
def test_euler_mode_decays_at_its_discrete_rate_and_the_exact_rate(bc: str) -> None:
    grid = Grid(32, 32)
    kappa, dt, steps = 0.01, 0.1, 3
    field, lam, _ = mode(grid, bc, 1, 1)
    solver = ConvectionDiffusionSolver(
        grid, kappa, dt, bc, method="euler", dtype=F64, cfl_safety=0.25
    )
    T = field
    for _ in range(steps):
        T = solver(T)
    amplification = (1 + solver.step_size * kappa * lam) ** (solver.substeps * steps)
    assert rel_l2(T, field * amplification) <= 1e-12  # the mode is an eigenvector of each step
    assert rel_l2(T, field * math.exp(kappa * lam * dt * steps)) <= 1e-4  # O(h) time error


@pytest.mark.parametrize("method", ["exponential", "euler"])
@pytest.mark.parametrize(("bc", "p", "q"), [("dirichlet", 1, 1), ("neumann", 1, 2)])
def test_diffusion_converges_at_second_order_in_space(method: str, bc: str, p: int, q: int) -> None:
    """Against the continuous solution ``mode * exp(-kappa pi^2 (p^2 + q^2) t)``."""
    kappa, t = 0.1, 0.5
    sizes, errors = [], []
    for n in (8, 16, 32, 64):
        grid = Grid(n, n)
        field, _, lam = mode(grid, bc, p, q)
        solver = ConvectionDiffusionSolver(grid, kappa, t, bc, method=method, dtype=F64)
        sizes.append(1 / n)
        errors.append(rel_l2(solver(field), field * math.exp(kappa * lam * t)))
    assert 1.9 <= observed_order(sizes, errors) <= 2.1, errors


def test_dirichlet_steady_state_converges_at_second_order() -> None:
    """``-lap T = S`` with ``T* = x(1-x) y(1-y)``: the wall closure where ``T'' != 0``."""
    sizes, errors = [], []
    for n in (8, 16, 32, 64):
        grid = Grid(n, n)
        xy = grid.cell_centres(dtype=F64)
        gx, gy = xy[..., 0] * (1 - xy[..., 0]), xy[..., 1] * (1 - xy[..., 1])
        exact, source = gx * gy, 2 * (gx + gy)
        solver = ConvectionDiffusionSolver(grid, 1.0, 50.0, "dirichlet", dtype=F64)
        sizes.append(1 / n)
        errors.append(rel_l2(solver(torch.zeros_like(exact), source), exact))
    assert 1.9 <= observed_order(sizes, errors) <= 2.1, errors


@pytest.mark.parametrize("method", ["exponential", "euler"])
def test_advection_diffusion_converges_at_first_order(method: str) -> None:
    """Manufactured steady ``T* = sin(pi x) sin(2 pi y)`` with the continuous circulation:
    ``S = -kappa lap T* + v . grad T*``; the error after ``t = 0.5`` is upwind's ``O(h)``."""
    kappa, dt, steps = 0.01, 0.02, 25
    sizes, errors = [], []
    for n in (16, 32, 64, 128):
        grid = Grid(n, n)
        xy = grid.cell_centres(dtype=F64)
        x, y = math.pi * xy[..., 0], math.pi * xy[..., 1]
        exact = torch.sin(x) * torch.sin(2 * y)
        u, v = 0.5 * torch.sin(x) * torch.cos(y), -0.5 * torch.cos(x) * torch.sin(y)
        grad_x = math.pi * torch.cos(x) * torch.sin(2 * y)
        grad_y = 2 * math.pi * torch.sin(x) * torch.cos(2 * y)
        source = kappa * 5 * math.pi**2 * exact + u * grad_x + v * grad_y
        vel = circulation_velocity(grid, 0.5, dtype=F64)
        solver = ConvectionDiffusionSolver(grid, kappa, dt, "dirichlet", vel, method, F64)
        T = exact
        for _ in range(steps):
            T = solver(T, source, ON)
        sizes.append(1 / n)
        errors.append(rel_l2(T, exact))
    assert 0.85 <= observed_order(sizes, errors) <= 1.15, errors


@pytest.mark.parametrize("bc", BCS)
def test_exponential_without_flow_is_exact_in_time(bc: str) -> None:
    """One step of any ``dt`` equals the matrix exponential of the semi-discrete system."""
    grid = Grid(12, 10)
    T0, source = smooth_field(grid, 0), smooth_field(grid, 1)
    solver = ConvectionDiffusionSolver(grid, 0.05, 0.7, bc, dtype=F64)
    exact = semi_discrete_exact(grid, bc, 0.05, None, T0, source, 0.7)
    assert rel_l2(solver(T0, source), exact) <= 1e-12


@pytest.mark.parametrize("method", ["exponential", "euler"])
def test_time_refinement_is_first_order(method: str) -> None:
    """With flow, against the exact-in-time semi-discrete solution at ``t = 0.4``.

    Euler: refine the sub-step ``h`` (``cfl_safety``); exponential: refine the env ``dt``
    (Strang splitting is O(dt^2), the forward-Euler advection steps O(h) dominate).
    """
    grid = Grid(16, 16)
    kappa, horizon = 0.02, 0.4
    vel = circulation_velocity(grid, 0.5, dtype=F64)
    T0, source = smooth_field(grid, 2), smooth_field(grid, 3)
    exact = semi_discrete_exact(grid, "neumann", kappa, vel, T0, source, horizon)
    sizes, errors = [], []
    for level in range(4):
        safety, dt = (0.8 / 2**level, horizon) if method == "euler" else (0.9, 0.1 / 2**level)
        solver = ConvectionDiffusionSolver(
            grid, kappa, dt, "neumann", vel, method, F64, cfl_safety=safety
        )
        T = T0
        for _ in range(round(horizon / dt)):
            T = solver(T, source, ON)
        sizes.append(solver.step_size)
        errors.append(rel_l2(T, exact))
    assert 0.9 <= observed_order(sizes, errors) <= 1.1, errors
