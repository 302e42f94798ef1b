"""Batched finite-volume PDE numerics on ``(..., H, W)`` fields (imports only torch and the
standard-library checks of :mod:`pdrl.validation`).

Public API: :class:`Grid`, :func:`laplacian`, :func:`upwind_advection_rhs`,
:class:`FaceVelocity`, :func:`circulation_velocity`, :class:`ConvectionDiffusionSolver`,
:func:`check_finite`.
"""

from pdrl.pde.grid import Grid
from pdrl.pde.operators import laplacian, upwind_advection_rhs
from pdrl.pde.solver import ConvectionDiffusionSolver
from pdrl.pde.validation import check_finite
from pdrl.pde.velocity import FaceVelocity, circulation_velocity

__all__ = [
    "ConvectionDiffusionSolver",
    "FaceVelocity",
    "Grid",
    "check_finite",
    "circulation_velocity",
    "laplacian",
    "upwind_advection_rhs",
]
