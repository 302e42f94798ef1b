"""The public pdrl.pde API: shapes, dtypes, devices and buffers (the contract the envs rely on)."""

import ast
import sys
from pathlib import Path

import pytest
import torch

from pdrl.pde import (
    ConvectionDiffusionSolver,
    FaceVelocity,
    Grid,
    check_finite,
    circulation_velocity,
    laplacian,
    upwind_advection_rhs,
)

DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


def test_grid_geometry() -> None:
    grid = Grid(5, 4, lx=2.0)
    assert grid.shape == (4, 5)
    assert (grid.dx, grid.dy) == (0.4, 0.25)
    xy = grid.cell_centres(dtype=torch.float64)
    assert xy.shape == (4, 5, 2)
    assert xy[0, 0].tolist() == pytest.approx([0.2, 0.125])
    assert xy[-1, -1].tolist() == pytest.approx([1.8, 0.875])


def test_circulation_velocity_is_divergence_free_and_wall_tangent() -> None:
    grid = Grid(50, 40)
    vel = circulation_velocity(grid, 0.5, dtype=torch.float64)
    assert vel.u.shape == (40, 51) and vel.v.shape == (41, 50)
    assert float(vel.max_abs()) == pytest.approx(0.5, rel=1e-12)
    assert float(vel.divergence(grid).abs().max()) < 1e-12
    assert vel.u[:, [0, -1]].abs().max() == 0 and vel.v[[0, -1], :].abs().max() == 0


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("method", ["exponential", "euler"])
def test_solver_shapes_dtypes_devices(device: str, dtype: torch.dtype, method: str) -> None:
    grid = Grid(12, 10)
    vel = circulation_velocity(grid, 0.5)
    solver = ConvectionDiffusionSolver(grid, 0.01, 0.1, "neumann", vel, method=method, dtype=dtype)
    solver = solver.to(device)
    assert solver.substeps >= 1
    assert all(b.device.type == device and b.dtype == dtype for b in solver.buffers())
    T = torch.rand(3, 2, 10, 12, dtype=dtype, device=device)
    source = torch.rand(10, 12, dtype=dtype, device=device)
    scale = torch.tensor([1.0, 0.0, 1.0], dtype=dtype, device=device)[:, None]
    out = solver(T, source, scale)
    assert out.shape == T.shape and out.dtype == dtype and out.device.type == device
    assert solver(T[0, 0], source).shape == (10, 12)


def test_operators_shapes() -> None:
    grid = Grid(6, 5)
    T = torch.rand(2, 5, 6)
    assert laplacian(T, grid, "dirichlet").shape == (2, 5, 6)
    vel = FaceVelocity(torch.zeros(5, 7), torch.zeros(6, 6))
    assert upwind_advection_rhs(T, vel, grid).abs().max() == 0


def test_check_finite_names_field() -> None:
    x = torch.zeros(3, 3)
    assert check_finite(x, "x") is x
    x[1, 2] = float("nan")
    with pytest.raises(FloatingPointError, match=r"my_field .*\(1, 2\)"):
        check_finite(x, "my_field")


def test_pde_imports_only_torch_and_the_validation_leaf() -> None:
    """The layering rule: pdrl.pde depends on torch, the standard library, itself and
    pdrl.validation only (never on the envs, the agents or the training code)."""
    allowed = {"torch", "pdrl.pde", "pdrl.validation", "__future__"}
    for path in (Path(__file__).parents[2] / "pdrl" / "pde").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            for name in names:
                ok = name.split(".")[0] in sys.stdlib_module_names or any(
                    name == a or name.startswith(a + ".") for a in allowed
                )
                assert ok, f"{path.name} imports {name}"
