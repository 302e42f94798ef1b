"""The Heat Invader test problem (paper eq. 1, DESIGN.md constants) and its FiPy reference.

Shared by ``tests/pde/test_fipy.py`` and ``benchmarks/bench_pde.py`` (not a test module).
FiPy (the paper's solver) is a dev dependency: cell-centred finite volumes on the same
50 x 50 grid, implicit Euler in time, no-flux walls by default.
"""

import numpy as np
import torch

from pdrl.pde import FaceVelocity, Grid, circulation_velocity

N_CELLS = 50
DIFFUSIVITY = 0.01  # 1 / Pe
PEAK_SPEED = 0.5  # fan, max |face velocity|
ENV_DT = 0.1
AMPLITUDE = 3.0  # invader source peak, heat / time
WIDTH = 0.12  # invader Gaussian standard deviation
START = (0.3, 0.35)
DIRECTION = (0.6, 0.8)  # unit vector
SPEED = 0.1  # invader speed


def grid() -> Grid:
    return Grid(N_CELLS, N_CELLS)


def fan(dtype: torch.dtype = torch.float64) -> FaceVelocity:
    return circulation_velocity(grid(), PEAK_SPEED, dtype=dtype)


def invader_centre(t: float) -> tuple[float, float]:
    """Straight path at ``SPEED``, reflected at the walls of the unit square."""

    def reflect(s: float) -> float:
        s = s % 2.0
        return s if s <= 1.0 else 2.0 - s

    return tuple(reflect(p + SPEED * d * t) for p, d in zip(START, DIRECTION, strict=True))


def invader_source(t: float, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """The Gaussian invader at time ``t`` on the cell centres, ``(H, W)``."""
    xy = grid().cell_centres(dtype=torch.float64)
    cx, cy = invader_centre(t)
    r2 = (xy[..., 0] - cx) ** 2 + (xy[..., 1] - cy) ** 2
    return (AMPLITUDE * torch.exp(-r2 / (2 * WIDTH**2))).to(dtype)


class FipyHeatInvader:
    """FiPy's solution of ``dT/dt = kappa lap T - div(v T) + S`` with insulated walls.

    Args:
        convection: ``"upwind"`` (``UpwindConvectionTerm``, the same spatial scheme as pdrl) or
            ``"powerlaw"`` (``PowerLawConvectionTerm``, FiPy's default convection scheme).
        fan_on: whether the circulation airflow is on.
    """

    def __init__(self, convection: str = "upwind", fan_on: bool = True) -> None:
        import fipy

        g = grid()
        self.mesh = fipy.Grid2D(nx=g.nx, ny=g.ny, dx=g.dx, dy=g.dy)
        self.T = fipy.CellVariable(mesh=self.mesh, value=0.0)
        self.source = fipy.CellVariable(mesh=self.mesh, value=0.0)
        vel = fan()
        scale = 1.0 if fan_on else 0.0
        # FiPy's Grid2D numbers horizontal faces (our v, row-major) first, then vertical (our u).
        normal = np.concatenate([vel.v.numpy().ravel(), vel.u.numpy().ravel()]) * scale
        is_vertical = np.arange(normal.size) >= vel.v.numel()
        velocity = np.stack(
            [np.where(is_vertical, normal, 0.0), np.where(is_vertical, 0.0, normal)]
        )
        face_velocity = fipy.FaceVariable(mesh=self.mesh, rank=1, value=velocity)
        term = {"upwind": fipy.UpwindConvectionTerm, "powerlaw": fipy.PowerLawConvectionTerm}
        self.equation = fipy.TransientTerm() == (
            fipy.DiffusionTerm(coeff=DIFFUSIVITY)
            - term[convection](coeff=face_velocity)
            + self.source
        )

    def step(self, source: np.ndarray, dt: float) -> None:
        """Advance by ``dt`` with the source field ``(H, W)`` held constant."""
        self.source.setValue(np.asarray(source).ravel())
        self.equation.solve(var=self.T, dt=dt)

    def field(self) -> np.ndarray:
        """The temperature ``(H, W)``."""
        return np.asarray(self.T.value).reshape(grid().shape).copy()


def source_midpoint(step: int, dt: float, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """The invader source held over step ``step`` (``[step dt, (step+1) dt]``), at its midpoint."""
    return invader_source((step + 0.5) * dt, dtype)
