"""The solver's differentiable path: the same step as the fast path, and exact gradients."""

import pytest
import torch
from pde_helpers import F64, random_wall_tangent_flow, smooth_field

from pdrl.pde import ConvectionDiffusionSolver, Grid

GRID = Grid(6, 5)  # 5 x 6 cells: rows and columns differ, so a transposed basis would show
CASES = [
    (method, bc, flow)
    for method in ("exponential", "euler")
    for bc in ("dirichlet", "neumann")
    for flow in (False, True)
]


def make_solver(method: str, bc: str, flow: bool) -> ConvectionDiffusionSolver:
    # peak 2 at dt 0.2: several advection sub-steps per half step, so the sweep loop is covered
    velocity = random_wall_tangent_flow(GRID, seed=3, peak=2.0) if flow else None
    return ConvectionDiffusionSolver(
        GRID, 0.05, 0.2, bc, velocity=velocity, method=method, dtype=F64
    )


def inputs(flow: bool) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
    """``T (3, H, W)``, ``source (3, H, W)`` and the fan scale ``(3,)`` (or ``None``)."""
    scale = torch.tensor([0.0, 0.4, 1.0], dtype=F64) if flow else None
    return smooth_field(GRID, 0, (3,)), smooth_field(GRID, 1, (3,)), scale


@pytest.mark.parametrize(("method", "bc", "flow"), CASES)
def test_differentiable_path_equals_fast_path(method, bc, flow):
    solver = make_solver(method, bc, flow)
    if flow:
        assert solver.substeps >= 4
    T, source, scale = inputs(flow)
    with torch.no_grad():
        fast = solver(T, source, scale)
        fast_shared = solver(T, source[0], scale)
    grad = solver(T.requires_grad_(), source, scale)
    grad_shared = solver(T, source[0].requires_grad_(), scale)
    assert grad.requires_grad and grad_shared.requires_grad
    torch.testing.assert_close(grad, fast, rtol=0, atol=1e-12)
    torch.testing.assert_close(grad_shared, fast_shared, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("method", "bc", "flow"), CASES)
def test_gradients_match_finite_differences(method, bc, flow):
    solver = make_solver(method, bc, flow)
    T, source, scale = inputs(flow)
    T.requires_grad_()
    source.requires_grad_()
    assert torch.autograd.gradcheck(lambda t, s: solver(t, s, scale), (T, source))
    if flow:  # keep the scale inside [0, 1] under the finite-difference perturbation
        scale = torch.tensor([0.3, 0.6, 0.9], dtype=F64, requires_grad=True)
        assert torch.autograd.gradcheck(lambda v: solver(T, source, v), (scale,))


def test_no_grad_inputs_take_the_fast_path():
    solver = make_solver("exponential", "neumann", True)
    T, source, scale = inputs(True)
    assert not solver(T, source, scale).requires_grad  # grad mode on, no input requires grad
    with torch.no_grad():
        assert not solver(T.requires_grad_(), source, scale).requires_grad


def test_non_finite_output_is_reported_on_the_differentiable_path():
    solver = make_solver("euler", "dirichlet", False)
    T, source, _ = inputs(False)
    T[0, 0, 0] = float("nan")
    with pytest.raises(FloatingPointError, match="T"):
        solver(T.requires_grad_(), source)
