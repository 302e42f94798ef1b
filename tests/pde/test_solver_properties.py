"""Structural properties: heat conservation, maximum principle, batch independence, precision."""

import pytest
import torch
from pde_helpers import F64, random_wall_tangent_flow, rel_l2, smooth_field

import pdrl.pde.solver as solver_module
from pdrl.pde import ConvectionDiffusionSolver, Grid, circulation_velocity

METHODS = solver_module.METHODS
DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("flow", ["circulation", "random"])
def test_insulated_room_conserves_heat_over_1000_steps(method: str, flow: str) -> None:
    grid = Grid(20, 16)
    vel = (
        circulation_velocity(grid, 0.5, dtype=F64)
        if flow == "circulation"
        else random_wall_tangent_flow(grid, seed=7)
    )
    solver = ConvectionDiffusionSolver(grid, 0.01, 0.1, "neumann", vel, method, F64)
    T = smooth_field(grid, 0) + 2.0
    heat0 = float(T.sum())
    fan = torch.tensor([1.0, 0.0, 1.0], dtype=F64)
    T = T.expand(3, *grid.shape)
    for step in range(1000):
        T = solver(T, None, fan)
        if step == 9:
            assert float((T[0] - T[1]).abs().max()) > 1e-2  # the flow does act
    drift = (T.sum(dim=(-2, -1)) - heat0).abs().max() / abs(heat0)
    assert float(drift) <= 1e-6  # measured 2e-14 (exponential), 3e-13 (euler)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("bc", ["dirichlet", "neumann"])
def test_maximum_principle(method: str, bc: str) -> None:
    """Without sources no new extrema: ``min T0 <= T <= max T0`` (and 0 joins for Dirichlet)."""
    grid = Grid(24, 24)
    vel = random_wall_tangent_flow(grid, seed=3)
    solver = ConvectionDiffusionSolver(grid, 0.002, 0.1, bc, vel, method, F64)
    gen = torch.Generator().manual_seed(0)
    T = torch.rand(4, *grid.shape, generator=gen, dtype=F64) + 0.5  # rough, in [0.5, 1.5]
    lo, hi = float(T.min()), float(T.max())
    if bc == "dirichlet":
        lo, hi = min(lo, 0.0), max(hi, 0.0)
    fan = torch.tensor([1.0, 1.0, 0.0, 0.5], dtype=F64)
    for _ in range(50):
        T = solver(T, None, fan)
        assert float(T.min()) >= lo - 1e-12 and float(T.max()) <= hi + 1e-12
    assert float(T.max() - T.min()) < 0.9 * (hi - lo)  # extrema did shrink


@pytest.mark.parametrize("method", METHODS)
def test_batch_elements_are_independent(method: str) -> None:
    grid = Grid(18, 14)
    vel = circulation_velocity(grid, 0.5, dtype=F64)
    solver = ConvectionDiffusionSolver(grid, 0.01, 0.1, "neumann", vel, method, F64)
    T, source = smooth_field(grid, 1, (2, 3)), smooth_field(grid, 2, (2, 3))
    fan = torch.tensor([[1.0, 0.0, 0.3], [0.0, 1.0, 1.0]], dtype=F64)
    batched = solver(T, source, fan)
    for i in range(2):
        for j in range(3):
            alone = solver(T[i, j], source[i, j], fan[i, j])
            assert torch.allclose(batched[i, j], alone, rtol=0, atol=1e-13)


def test_cpu_chunks_equal_the_whole_batch(monkeypatch: pytest.MonkeyPatch) -> None:
    """The exponential method steps the batch in cache-sized chunks: boundaries change nothing."""
    grid = Grid(12, 10)
    vel = circulation_velocity(grid, 0.5, dtype=F64)
    solver = ConvectionDiffusionSolver(grid, 0.01, 0.1, "neumann", vel, dtype=F64)
    T, source = smooth_field(grid, 8, (5,)), smooth_field(grid, 9, (5,))
    fan = torch.tensor([1.0, 0.0, 0.5, 1.0, 1.0], dtype=F64)
    cases = [(source, fan), (source[0], fan), (source, None), (None, fan)]
    whole = [solver(T, s, f) for s, f in cases]
    two_envs = -(-2 * grid.nx * grid.ny * T.element_size() // torch.get_num_threads())  # ceil
    monkeypatch.setattr(solver_module, "CPU_CHUNK_BYTES", two_envs)  # chunks of 2, 2, 1 envs
    chunks = []
    step_chunk = solver._step_chunk
    monkeypatch.setattr(
        solver, "_step_chunk", lambda T, *a: chunks.append(len(T)) or step_chunk(T, *a)
    )
    for (s, f), expected in zip(cases, whole, strict=True):
        assert torch.allclose(solver(T, s, f), expected, rtol=0, atol=1e-14)
    assert chunks == [2, 2, 1] * len(cases)


@pytest.mark.parametrize("method", METHODS)
def test_zero_scale_equals_no_flow(method: str) -> None:
    """Scale 0 takes the no-flow path's result (exponential: the exact one of a no-flow solver;
    Euler: the same sub-steps, whose count the full velocity fixed)."""
    grid = Grid(16, 16)
    vel = circulation_velocity(grid, 0.5, dtype=F64)
    with_flow = ConvectionDiffusionSolver(grid, 0.01, 0.1, "dirichlet", vel, method, F64)
    T, source = smooth_field(grid, 4), smooth_field(grid, 5)
    expected = with_flow(T, source)
    assert rel_l2(with_flow(T, source, torch.zeros((), dtype=F64)), expected) <= 1e-12
    if method == "exponential":
        no_flow = ConvectionDiffusionSolver(grid, 0.01, 0.1, "dirichlet", None, method, F64)
        assert rel_l2(no_flow(T, source), expected) <= 1e-14


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("method", METHODS)
def test_float32_agrees_with_float64(method: str, device: str) -> None:
    grid = Grid(50, 50)
    vel = circulation_velocity(grid, 0.5)
    solvers = {
        dtype: ConvectionDiffusionSolver(grid, 0.01, 0.1, "neumann", vel, method, dtype).to(device)
        for dtype in (torch.float32, F64)
    }
    T, source = smooth_field(grid, 6, (4,)).to(device), smooth_field(grid, 7, (4,)).to(device)
    fan = torch.tensor([1.0, 0.0, 1.0, 1.0], device=device)
    out = {}
    for dtype, solver in solvers.items():
        x = T.to(dtype)
        for _ in range(20):
            x = solver(x, source.to(dtype), fan)
        out[dtype] = x
    assert rel_l2(out[torch.float32].double(), out[F64]) <= 1e-5
