"""Batched integrator of ``dT/dt = kappa lap(T) - div(s v T) + S`` over one env step ``dt``."""

import math

import torch
from torch import nn

from pdrl.pde.grid import Grid
from pdrl.pde.spectral import laplacian_eigenbasis_1d, phi1, propagator_1d
from pdrl.pde.stencil import (
    BOUNDARY_CONDITIONS,
    CENTRE,
    apply_stencil,
    laplacian_stencil,
    stencil_support,
)
from pdrl.pde.validation import check_finite, require_choice, require_positive
from pdrl.pde.velocity import FaceVelocity, advection_stencil

METHODS = ("exponential", "euler")
DTYPES = (torch.float32, torch.float64)


class ConvectionDiffusionSolver(nn.Module):
    """Advance ``T`` by one step ``dt`` of ``dT/dt = kappa lap(T) - div(s v T) + S``.

    Space: cell-centred finite volumes on ``grid``, 5-point Laplacian with the walls of ``bc``
    (``"dirichlet"``: ``T = 0`` on the wall faces; ``"neumann"``: zero flux), conservative
    first-order upwind advection with no flow through the walls.  ``S`` (per unit time) is held
    constant over ``dt``; ``s`` is a per-batch-element velocity scale in ``[0, 1]`` (the fan).

    Time, ``method="exponential"`` (default): diffusion plus source is integrated exactly in the
    discrete sine/cosine eigenbasis, ``T^ <- exp(lam t) T^ + t phi1(lam t) S^``, applied in
    physical space as ``E_y T E_x + G_t`` (``E = exp(t L_1d)`` dense and symmetric, ``G_t`` the
    exact response to the constant source, computed once per call).  Without flow (no
    ``velocity`` or ``velocity_scale=None``) that is one exact step of ``dt``.  With flow, Strang
    splitting ``D(dt/2) A(h)^n D(dt/2)``: ``D`` = exact diffusion + source, ``A(h)`` = one
    forward-Euler upwind advection step of ``h = dt / n``, ``n = substeps`` the smallest integer
    with ``h * max_cell_outflow_rate <= cfl_safety`` (the positivity limit of upwind Euler; 3 for
    the Heat Invader).  With a scale of 0 the ``A`` steps are the identity and the result is the
    exact ``D(dt)``.  The time error is dominated by the first-order advection steps (Heat
    Invader, 30 env steps: 0.7 % relative L2 against a converged solution).

    Time, ``method="euler"`` (reference): explicit forward Euler of the whole operator with
    ``n`` steps, ``h * max_cells(kappa |L_CC| + outflow_rate) <= cfl_safety`` (for a square grid
    away from Dirichlet walls this is ``h (4 kappa / dx^2 + |u|/dx + |v|/dy) <= cfl_safety``),
    which keeps the scheme monotone (maximum principle) and stable.

    All constant matrices are registered buffers, so ``.to(device)`` moves them.  ``forward``
    makes no host-device synchronisation except the finiteness check of the output (one boolean
    per call; switch it off with ``check_output=False`` and call :func:`check_finite` yourself).

    Args:
        grid: the grid.
        diffusivity: ``kappa`` (length^2 / time), > 0 (``1/Pe`` for the Heat Invader).
        dt: the env time step (time), > 0.
        bc: ``"dirichlet"`` or ``"neumann"``.
        velocity: the full-fan airflow, unbatched ``FaceVelocity`` (``u (H, W+1)``,
            ``v (H+1, W)``), or ``None`` for pure diffusion.
        method: ``"exponential"`` or ``"euler"``.
        dtype: ``torch.float32`` or ``torch.float64`` (buffers and accepted fields).
        device: where the buffers live.
        cfl_safety: the fraction of the positivity limit used per sub-step, in ``(0, 1]``.
        check_output: raise ``FloatingPointError`` if the output is non-finite.
    """

    def __init__(
        self,
        grid: Grid,
        diffusivity: float,
        dt: float,
        bc: str,
        velocity: FaceVelocity | None = None,
        method: str = "exponential",
        dtype: torch.dtype = torch.float32,
        device: torch.device | str | None = None,
        cfl_safety: float = 0.9,
        check_output: bool = True,
    ) -> None:
        super().__init__()
        if not isinstance(grid, Grid):
            raise TypeError(f"grid must be a pdrl.pde.Grid, got {type(grid).__name__}")
        self.grid = grid
        self.diffusivity = require_positive("diffusivity", diffusivity)
        self.dt = require_positive("dt", dt)
        self.bc = require_choice("bc", bc, BOUNDARY_CONDITIONS)
        self.method = require_choice("method", method, METHODS)
        if dtype not in DTYPES:
            raise ValueError(f"dtype must be one of {DTYPES}, got {dtype!r}")
        self.cfl_safety = require_positive("cfl_safety", cfl_safety)
        if self.cfl_safety > 1:
            raise ValueError(f"cfl_safety must be in (0, 1], got {cfl_safety!r}")
        self.check_output = bool(check_output)
        if velocity is not None:
            if not isinstance(velocity, FaceVelocity):
                raise TypeError(f"velocity must be a FaceVelocity, got {type(velocity).__name__}")
            if velocity.u.dim() != 2:
                raise ValueError(
                    f"velocity must be unbatched (u (H, W+1)), got u {tuple(velocity.u.shape)}"
                )
            velocity.check_grid(grid)
            advection = advection_stencil(velocity.to("cpu", torch.float64), grid)
        else:
            advection = None
        outflow_rate = 0.0 if advection is None else float(-advection[CENTRE].min())
        # upwind neighbours are zero where the flow leaves a cell: skip those bands
        self._advection_support = None if advection is None else stencil_support(advection)
        laplacian = self.diffusivity * laplacian_stencil(grid, bc)

        def buffer(name: str, value: torch.Tensor | None) -> None:
            value = None if value is None else value.to(device=device, dtype=dtype).contiguous()
            self.register_buffer(name, value)

        if self.method == "exponential":
            self.substeps = max(1, math.ceil(self.dt * outflow_rate / self.cfl_safety))
            self.step_size = self.dt / self.substeps
            ny, nx = grid.shape
            basis_x, lam_x = laplacian_eigenbasis_1d(nx, grid.dx, bc)
            basis_y, lam_y = laplacian_eigenbasis_1d(ny, grid.dy, bc)
            lam_x, lam_y = self.diffusivity * lam_x, self.diffusivity * lam_y
            lam = lam_y[:, None] + lam_x[None, :]
            buffer("basis_x", basis_x)
            buffer("basis_y", basis_y)
            buffer("basis_x_t", basis_x.T)
            buffer("basis_y_t", basis_y.T)
            for tag, time in (("dt", self.dt), ("half", 0.5 * self.dt)):
                buffer(f"prop_x_{tag}", propagator_1d(basis_x, lam_x, time))
                buffer(f"prop_y_{tag}", propagator_1d(basis_y, lam_y, time))
                buffer(f"source_gain_{tag}", time * phi1(time * lam))
            buffer("advection", advection)
        else:
            rate = -laplacian[CENTRE]
            if advection is not None:
                rate = rate - advection[CENTRE]
            self.substeps = max(1, math.ceil(self.dt * float(rate.max()) / self.cfl_safety))
            self.step_size = self.dt / self.substeps
            still = self.step_size * laplacian
            still[CENTRE] += 1.0
            buffer("still_coeffs", still)
            buffer("flow_coeffs", None if advection is None else self.step_size * advection)

    @property
    def _reference(self) -> torch.Tensor:
        return self.basis_x if self.method == "exponential" else self.still_coeffs

    @property
    def has_velocity(self) -> bool:
        """Whether the solver was built with an airflow."""
        return (self.advection if self.method == "exponential" else self.flow_coeffs) is not None

    def extra_repr(self) -> str:
        return (
            f"grid={self.grid}, diffusivity={self.diffusivity}, dt={self.dt}, bc={self.bc!r}, "
            f"method={self.method!r}, substeps={self.substeps}, velocity={self.has_velocity}"
        )

    def forward(
        self,
        T: torch.Tensor,
        source: torch.Tensor | None = None,
        velocity_scale: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Advance ``T`` by ``dt``.

        Args:
            T: ``(..., H, W)`` temperature, the solver's dtype and device.
            source: ``S``, broadcastable to ``T`` (per unit time, constant over ``dt``), or
                ``None`` for no source.
            velocity_scale: per-element velocity factor in ``[0, 1]`` (e.g. the fan's 0/1
                switch), broadcastable to ``T.shape[:-2]``; ``None`` means no flow.  Values are
                range-checked on CPU only (a check on CUDA would synchronise).

        Returns:
            ``T_next (..., H, W)``, same dtype and device as ``T``.
        """
        scale = self._check_inputs(T, source, velocity_scale)
        if self.method == "exponential":
            out = self._exponential(T, source, scale)
        else:
            out = self._euler(T, source, scale)
        if self.check_output and not bool(torch.isfinite(out.sum())):
            check_finite(T, "T")
            if source is not None:
                check_finite(source, "source")
            check_finite(out, "T_next (solver output from finite T and source)")
        return out

    def _check_inputs(
        self, T: torch.Tensor, source: torch.Tensor | None, velocity_scale: torch.Tensor | None
    ) -> torch.Tensor | None:
        """Validate the fields; return the scale reshaped to ``(..., 1, 1)`` or ``None``."""
        ref = self._reference
        for name, field in (("T", T), ("source", source)):
            if field is None and name == "source":
                continue
            if not isinstance(field, torch.Tensor):
                raise TypeError(f"{name} must be a torch.Tensor, got {type(field).__name__}")
            if field.dtype != ref.dtype or field.device != ref.device:
                raise TypeError(
                    f"{name} must be {ref.dtype} on {ref.device} like the solver, "
                    f"got {field.dtype} on {field.device}"
                )
        if T.dim() < 2 or tuple(T.shape[-2:]) != self.grid.shape:
            raise ValueError(
                f"T must have shape (..., H, W) = (..., {self.grid.ny}, {self.grid.nx}), "
                f"got {tuple(T.shape)}"
            )
        if source is not None and _broadcast_shape(source.shape, T.shape) != T.shape:
            raise ValueError(
                f"source must be broadcastable to T's shape {tuple(T.shape)}, "
                f"got {tuple(source.shape)}"
            )
        if velocity_scale is None:
            return None
        if not self.has_velocity:
            raise ValueError("velocity_scale was given but the solver has no velocity (None)")
        if not isinstance(velocity_scale, torch.Tensor):
            raise TypeError(
                f"velocity_scale must be a tensor or None, got {type(velocity_scale).__name__}"
            )
        batch = T.shape[:-2]
        if _broadcast_shape(velocity_scale.shape, batch) != batch:
            raise ValueError(
                f"velocity_scale must be broadcastable to T's batch shape {tuple(batch)}, "
                f"got {tuple(velocity_scale.shape)}"
            )
        scale = velocity_scale.to(device=ref.device, dtype=ref.dtype)
        if scale.device.type == "cpu" and bool(((scale < 0) | (scale > 1)).any()):
            raise ValueError(
                f"velocity_scale must lie in [0, 1] (the CFL sub-steps assume at most the full "
                f"velocity), got values in [{scale.min():.3g}, {scale.max():.3g}]"
            )
        return scale[..., None, None]

    def _exponential(
        self, T: torch.Tensor, source: torch.Tensor | None, scale: torch.Tensor | None
    ) -> torch.Tensor:
        tag = "dt" if scale is None else "half"
        gain = None if source is None else self._source_response(source, tag)
        T = self._diffuse(T, tag, gain)
        if scale is None:
            return T
        step = self.step_size * scale
        work = torch.empty_like(T)
        for _ in range(self.substeps):
            apply_stencil(T, self.advection, out=work, support=self._advection_support)
            T.addcmul_(step, work)
        return self._diffuse(T, tag, gain)

    def _diffuse(self, T: torch.Tensor, tag: str, gain: torch.Tensor | None) -> torch.Tensor:
        """``E_y T E_x + G``: exact diffusion (and source response ``G``) over one split."""
        rows = torch.matmul(getattr(self, f"prop_y_{tag}"), T).view(-1, self.grid.nx)
        out = (rows @ getattr(self, f"prop_x_{tag}")).view(T.shape)
        return out if gain is None else out.add_(gain)

    def _source_response(self, source: torch.Tensor, tag: str) -> torch.Tensor:
        """``G = V_y (gain * (V_y^T S V_x)) V_x^T``: the exact response to ``S`` over the step."""
        nx = self.grid.nx
        spectral = torch.matmul(self.basis_y_t, source).view(-1, nx) @ self.basis_x
        spectral = spectral.view(source.shape).mul_(getattr(self, f"source_gain_{tag}"))
        physical = torch.matmul(self.basis_y, spectral).view(-1, nx) @ self.basis_x_t
        return physical.view(source.shape)

    def _euler(
        self, T: torch.Tensor, source: torch.Tensor | None, scale: torch.Tensor | None
    ) -> torch.Tensor:
        coeffs = self.still_coeffs
        if scale is not None:
            coeffs = torch.addcmul(coeffs, scale[..., None, :, :], self.flow_coeffs)
        step_source = None if source is None else self.step_size * source
        for _ in range(self.substeps):
            T = apply_stencil(T, coeffs)
            if step_source is not None:
                T.add_(step_source)
        return T


def _broadcast_shape(a: torch.Size, b: torch.Size) -> torch.Size | None:
    try:
        return torch.broadcast_shapes(a, b)
    except RuntimeError:
        return None
