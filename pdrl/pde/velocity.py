"""Face-centred (MAC) velocity fields and their conservative upwind advection stencil."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from pdrl.pde.grid import Grid
from pdrl.pde.stencil import CENTRE, EAST, NORTH, SOUTH, WEST
from pdrl.validation import check_number


@dataclass(frozen=True)
class FaceVelocity:
    """A velocity field on cell faces (length units per time unit).

    Args:
        u: ``(..., H, W+1)`` x-velocity on the vertical faces; ``u[..., i, j]`` sits at
            ``x = j dx``, between cells ``(i, j-1)`` and ``(i, j)``.
        v: ``(..., H+1, W)`` y-velocity on the horizontal faces; ``v[..., i, j]`` sits at
            ``y = i dy``, between cells ``(i-1, j)`` and ``(i, j)``.

    The walls are impermeable: the wall-normal components (``u[..., 0]``, ``u[..., -1]``,
    ``v[..., 0, :]``, ``v[..., -1, :]``) must be exactly zero.
    """

    u: torch.Tensor
    v: torch.Tensor

    def __post_init__(self) -> None:
        u, v = self.u, self.v
        if not isinstance(u, torch.Tensor) or not isinstance(v, torch.Tensor):
            raise TypeError(f"FaceVelocity: u and v must be tensors, got {type(u)}, {type(v)}")
        if u.dim() < 2 or v.dim() < 2:
            raise ValueError(
                f"FaceVelocity: u (..., H, W+1) and v (..., H+1, W) need >= 2 dims, "
                f"got u {tuple(u.shape)}, v {tuple(v.shape)}"
            )
        h, w = u.shape[-2], v.shape[-1]
        if u.shape[-1] != w + 1 or v.shape[-2] != h + 1 or u.shape[:-2] != v.shape[:-2]:
            raise ValueError(
                f"FaceVelocity: need u (..., H, W+1) and v (..., H+1, W) with the same leading "
                f"dims, got u {tuple(u.shape)}, v {tuple(v.shape)}"
            )
        if u.dtype != v.dtype or u.device != v.device:
            raise ValueError(
                f"FaceVelocity: u and v must share dtype and device, got {u.dtype}/{u.device} "
                f"and {v.dtype}/{v.device}"
            )
        walls = torch.cat([u[..., 0], u[..., -1], v[..., 0, :], v[..., -1, :]], dim=-1)
        if bool((walls != 0).any()):
            raise ValueError(
                "FaceVelocity: walls are impermeable, so u[..., 0], u[..., -1], v[..., 0, :] and "
                f"v[..., -1, :] must be 0; max |wall-normal velocity| = {walls.abs().max():.3g}"
            )

    @property
    def shape(self) -> tuple[int, int]:
        """The cell-field shape ``(H, W)`` this velocity belongs to."""
        return (self.u.shape[-2], self.v.shape[-1])

    def to(
        self, device: torch.device | str | None = None, dtype: torch.dtype | None = None
    ) -> FaceVelocity:
        """A copy on ``device`` with ``dtype`` (unchanged where ``None``)."""
        return FaceVelocity(self.u.to(device=device, dtype=dtype), self.v.to(device, dtype))

    def divergence(self, grid: Grid) -> torch.Tensor:
        """The discrete divergence ``(..., H, W)`` (1/time): net outflow per unit cell area."""
        self.check_grid(grid)
        du = (self.u[..., :, 1:] - self.u[..., :, :-1]) / grid.dx
        dv = (self.v[..., 1:, :] - self.v[..., :-1, :]) / grid.dy
        return du + dv

    def max_abs(self) -> torch.Tensor:
        """The largest face speed ``max(|u|, |v|)`` as a 0-dim tensor."""
        return torch.maximum(self.u.abs().max(), self.v.abs().max())

    def check_grid(self, grid: Grid) -> None:
        """Raise ``ValueError`` unless this velocity lives on ``grid``."""
        if self.shape != grid.shape:
            raise ValueError(
                f"velocity is for a field of shape (H, W) = {self.shape}, grid has {grid.shape}"
            )


def circulation_velocity(
    grid: Grid,
    peak_speed: float,
    device: torch.device | str | None = None,
    dtype: torch.dtype | None = None,
) -> FaceVelocity:
    """A single-vortex circulation with no flow through the walls.

    The stream function ``psi = sin(pi x / lx) sin(pi y / ly)`` is sampled at the cell corners
    (exactly 0 on the walls) and ``u = d psi / dy``, ``v = -d psi / dx`` are taken as corner
    differences, so the discrete divergence is zero up to rounding and the wall-normal face
    velocities are exactly zero.  The field is scaled so ``max |face velocity| == peak_speed``
    (the flow turns anticlockwise for ``peak_speed > 0``).

    Args:
        grid: the grid.
        peak_speed: largest face speed (length / time), > 0.
        device, dtype: of the returned tensors (default CPU, float32).
    """
    peak_speed = check_number("peak_speed", peak_speed, gt=0)
    ny, nx = grid.shape
    xc = torch.sin(math.pi * torch.arange(nx + 1, dtype=torch.float64) / nx)
    yc = torch.sin(math.pi * torch.arange(ny + 1, dtype=torch.float64) / ny)
    xc[[0, -1]] = 0.0
    yc[[0, -1]] = 0.0
    psi = yc[:, None] * xc[None, :]  # (H+1, W+1) at the corners
    u = (psi[1:, :] - psi[:-1, :]) / grid.dy  # (H, W+1)
    v = -(psi[:, 1:] - psi[:, :-1]) / grid.dx  # (H+1, W)
    scale = peak_speed / float(FaceVelocity(u, v).max_abs())
    dtype = torch.float32 if dtype is None else dtype
    return FaceVelocity((u * scale).to(device, dtype), (v * scale).to(device, dtype))


def advection_stencil(velocity: FaceVelocity, grid: Grid) -> torch.Tensor:
    """The stencil ``(..., 5, H, W)`` (1/time) of first-order upwind ``-div(v T)``.

    Face fluxes are ``F = u+ T_upwind-left + u- T_right`` (``u+ = max(u, 0)``,
    ``u- = min(u, 0)``) and the cell update is the flux difference over the cell size, so
    ``sum(L T) = 0`` exactly (conservative).  ``-c_C`` is the cell's outflow rate; forward Euler
    with step ``h`` keeps ``T`` within its bounds iff ``h * max(-c_C) <= 1``.
    """
    velocity.check_grid(grid)
    u, v = velocity.u, velocity.v
    u_w, u_e = u[..., :, :-1], u[..., :, 1:]
    v_s, v_n = v[..., :-1, :], v[..., 1:, :]
    coeffs = torch.empty(*u.shape[:-2], 5, *grid.shape, dtype=u.dtype, device=u.device)
    coeffs[..., CENTRE, :, :] = (u_w.clamp(max=0) - u_e.clamp(min=0)) / grid.dx + (
        v_s.clamp(max=0) - v_n.clamp(min=0)
    ) / grid.dy
    coeffs[..., WEST, :, :] = u_w.clamp(min=0) / grid.dx
    coeffs[..., EAST, :, :] = -u_e.clamp(max=0) / grid.dx
    coeffs[..., SOUTH, :, :] = v_s.clamp(min=0) / grid.dy
    coeffs[..., NORTH, :, :] = -v_n.clamp(max=0) / grid.dy
    return coeffs
