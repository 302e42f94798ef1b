"""Bad input fails early with an error naming the argument, the value and what is allowed."""

import pytest
import torch

from pdrl.pde import ConvectionDiffusionSolver, FaceVelocity, Grid, circulation_velocity

GRID = Grid(8, 6)


def make(**overrides: object) -> ConvectionDiffusionSolver:
    kwargs: dict = {"grid": GRID, "diffusivity": 0.01, "dt": 0.1, "bc": "neumann"}
    kwargs.update(overrides)
    return ConvectionDiffusionSolver(**kwargs)


@pytest.mark.parametrize(
    ("overrides", "pattern"),
    [
        ({"dt": 0.0}, r"^dt=0\.0 is invalid: must be a finite number > 0$"),
        ({"dt": -0.1}, r"^dt=-0\.1 is invalid: must be a finite number > 0$"),
        ({"dt": float("nan")}, r"^dt=nan is invalid: must be a finite number > 0$"),
        ({"diffusivity": 0}, r"^diffusivity=0 is invalid: must be a finite number > 0$"),
        ({"diffusivity": -1.0}, r"^diffusivity=-1\.0 is invalid: must be a finite number > 0$"),
        ({"bc": "periodic"}, r"^bc='periodic' is invalid: allowed values are \['dirichlet', 'neum"),
        ({"method": "rk4"}, r"^method='rk4' is invalid: allowed values are \['exponential', 'eu"),
        ({"dtype": torch.float16}, r"^dtype=torch\.float16 is invalid: allowed .*float32.*float64"),
        (
            {"cfl_safety": 1.5},
            r"^cfl_safety=1\.5 is invalid: must be a finite number > 0 and <= 1$",
        ),
        ({"velocity": circulation_velocity(Grid(8, 7), 0.5)}, r"velocity .*\(7, 8\).*\(6, 8\)"),
    ],
)
def test_bad_constructor_arguments(overrides: dict, pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        make(**overrides)


def test_bad_grid_and_velocity() -> None:
    with pytest.raises(ValueError, match=r"^nx=0 is invalid: must be an integer >= 1$"):
        Grid(0, 5)
    with pytest.raises(ValueError, match=r"^lx=-1 is invalid: must be a finite number > 0$"):
        Grid(4, 4, lx=-1)
    with pytest.raises(ValueError, match=r"^peak_speed=0 is invalid: must be a finite number > 0$"):
        circulation_velocity(GRID, 0)
    with pytest.raises(ValueError, match=r"u \(\.\.\., H, W\+1\) and v \(\.\.\., H\+1, W\)"):
        FaceVelocity(torch.zeros(6, 8), torch.zeros(7, 8))
    u = torch.zeros(6, 9)
    u[2, 0] = 0.3
    with pytest.raises(ValueError, match=r"impermeable.*0\.3"):
        FaceVelocity(u, torch.zeros(7, 8))
    with pytest.raises(TypeError, match=r"grid must be a pdrl.pde.Grid"):
        make(grid=(8, 6))


def test_bad_forward_arguments() -> None:
    solver = make(velocity=circulation_velocity(GRID, 0.5))
    T = torch.zeros(3, 6, 8)
    with pytest.raises(
        ValueError, match=r"T must have shape \(\.\.\., H, W\) = \(\.\.\., 6, 8\), got \(3, 8, 6\)"
    ):
        solver(torch.zeros(3, 8, 6))
    with pytest.raises(
        ValueError, match=r"source must be broadcastable to T's shape \(3, 6, 8\), got \(2, 6, 8\)"
    ):
        solver(T, torch.zeros(2, 6, 8))
    with pytest.raises(
        TypeError, match=r"T must be torch.float32 on cpu like the solver, got torch.float64"
    ):
        solver(T.double())
    with pytest.raises(
        ValueError,
        match=r"velocity_scale must be broadcastable to T's batch shape \(3,\), got \(2,\)",
    ):
        solver(T, None, torch.ones(2))
    with pytest.raises(ValueError, match=r"velocity_scale must lie in \[0, 1\].*\[0, 2\]"):
        solver(T, None, torch.tensor([0.0, 1.0, 2.0]))
    with pytest.raises(
        ValueError, match=r"velocity_scale was given but the solver has no velocity"
    ):
        make()(T, None, torch.ones(3))


def test_non_finite_fields_name_the_argument() -> None:
    solver = make(velocity=circulation_velocity(GRID, 0.5))
    T = torch.zeros(2, 6, 8)
    bad = T.clone()
    bad[1, 2, 3] = float("nan")
    with pytest.raises(FloatingPointError, match=r"^T contains 1 non-finite .*\(1, 2, 3\)"):
        solver(bad)
    with pytest.raises(FloatingPointError, match=r"^source contains 1 non-finite"):
        solver(T, bad, torch.ones(2))
    huge = torch.full((6, 8), 3.3e38)
    with pytest.raises(FloatingPointError, match=r"^T_next .*from finite T and source"):
        solver(huge, huge)


@pytest.mark.parametrize("method", ["exponential", "euler"])
def test_max_substeps_caps_the_cfl_sub_steps_and_names_the_largest_dt(method: str) -> None:
    vel = circulation_velocity(GRID, 0.5)
    assert make(velocity=vel, method=method).substeps <= 10_000  # the default is generous
    with pytest.raises(ValueError, match=r"dt=5\.0 would need (\d+) sub-steps") as info:
        make(velocity=vel, method=method, dt=5.0, max_substeps=6)
    message = str(info.value)
    needed = int(message.split(" would need ")[1].split()[0])
    assert needed > 6 and "max_substeps=6" in message
    largest = float(message.split("the largest allowed dt is ")[1].split()[0])
    assert make(velocity=vel, method=method, dt=largest, max_substeps=6).substeps <= 6
    with pytest.raises(ValueError, match=r"would need \d+ sub-steps"):
        make(velocity=vel, method=method, dt=1.01 * largest, max_substeps=6)


def test_max_substeps_argument() -> None:
    # exact diffusion needs no sub-steps, whatever dt
    assert make(dt=1e6, max_substeps=1).substeps == 1
    for bad in (0, 2.5, True, "10"):
        with pytest.raises(
            ValueError, match=r"^max_substeps=.* is invalid: must be an integer >= 1"
        ):
            make(max_substeps=bad)
