"""Side by side with FiPy (the paper's solver) on the Heat Invader equation.

Both solve ``dT/dt = 0.01 lap T - div(v T) + S`` on 50 x 50 cells with insulated walls, the
circulation fan on (peak 0.5) and the moving Gaussian invader (amplitude 3, width 0.12, speed
0.1), held piecewise constant over each step, from ``T = 0`` to ``t = 3``.  FiPy uses the same
spatial scheme (``UpwindConvectionTerm``, 5-point diffusion) with implicit Euler; pdrl's
exponential method is exact in time for diffusion, so the remaining difference is FiPy's
first-order time error and must halve with FiPy's step.
"""

import heat_invader_fipy as hi
import numpy as np
import pytest
import torch

from pdrl.pde import ConvectionDiffusionSolver

HORIZON = 3.0
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning:fipy.*")


def _pdrl(dt: float) -> np.ndarray:
    solver = ConvectionDiffusionSolver(
        hi.grid(), hi.DIFFUSIVITY, dt, "neumann", hi.fan(), dtype=torch.float64
    )
    T = torch.zeros(hi.grid().shape, dtype=torch.float64)
    fan_on = torch.tensor(1.0, dtype=torch.float64)
    for k in range(round(HORIZON / dt)):
        T = solver(T, hi.source_midpoint(k, dt), fan_on)
    return T.numpy()


def _fipy(dt: float) -> np.ndarray:
    sim = hi.FipyHeatInvader("upwind")
    for k in range(round(HORIZON / dt)):
        sim.step(hi.source_midpoint(k, dt).numpy(), dt)
    return sim.field()


def test_matches_fipy_within_two_percent() -> None:
    ours = {dt: _pdrl(dt) for dt in (0.02, 0.01)}
    diff = {dt: np.linalg.norm(_fipy(dt) - ours[dt]) / np.linalg.norm(ours[dt]) for dt in ours}
    assert diff[0.01] <= 0.02, diff  # measured 0.35 %
    assert 1.7 <= diff[0.02] / diff[0.01] <= 2.3, diff  # FiPy's O(dt) error: halves with dt
    assert np.linalg.norm(ours[0.01]) > 1.0  # the invader has heated the room (not a 0 == 0 test)
