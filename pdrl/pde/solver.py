"""Batched integrator of ``dT/dt = kappa lap(T) - div(s v T) + S`` over one env step ``dt``."""

from __future__ import annotations

import math

import torch
from torch import nn

from pdrl.pde.grid import Grid
from pdrl.pde.spectral import drop_negligible, laplacian_eigenbasis_1d, phi1
from pdrl.pde.stencil import (
    BOUNDARY_CONDITIONS,
    CENTRE,
    apply_stencil,
    flat_ranges,
    laplacian_stencil,
    stencil_support,
)
from pdrl.pde.validation import check_finite
from pdrl.pde.velocity import FaceVelocity, advection_stencil
from pdrl.validation import check_choice, check_int, check_number

METHODS = ("exponential", "euler")
DTYPES = (torch.float32, torch.float64)
# CPU: bytes per field, chunk and thread (64 envs at 50 x 50 float32), so that a chunk's few work
# fields stay in a core's L2 cache (benchmarks/bench_pde.py times the batch sizes)
CPU_CHUNK_BYTES = 640 * 1024


class ConvectionDiffusionSolver(nn.Module):
    """Advance ``T`` by one step ``dt`` of ``dT/dt = kappa lap(T) - div(s v T) + S``.

    Space: cell-centred finite volumes on ``grid``, 5-point Laplacian with the walls of ``bc``
    (``"dirichlet"``: ``T = 0`` on the wall faces; ``"neumann"``: zero flux), conservative
    first-order upwind advection with no flow through the walls.  ``S`` (per unit time) is held
    constant over ``dt``; ``s`` is a per-batch-element velocity scale in ``[0, 1]`` (the fan).

    Time, ``method="exponential"`` (default): diffusion plus source, ``D(t)``, is integrated
    exactly in the discrete sine/cosine eigenbasis ``V``: ``T^ = V_y^T T V_x``,
    ``T^ <- exp(lam t) T^ + t phi1(lam t) S^``, ``T = V_y T^ V_x^T``.  That is three 2-D
    transforms (``T`` and ``S`` forward, one inverse; each two dense ``n x n`` products per
    field; ``exp(lam t)`` is separable, so it is folded into ``T``'s forward bases).  A source
    shared by the whole batch (one ``(H, W)`` field) is transformed once per call.  Without flow
    (no ``velocity`` or ``velocity_scale=None``) one step is the exact ``D(dt)``.  With flow,
    Strang splitting ``A(dt/2) D(dt) A(dt/2)`` (symmetric, so the splitting error is second
    order): each ``A(dt/2)`` is ``substeps / 2`` forward-Euler upwind advection steps of
    ``h = step_size = dt / substeps``, the fewest with ``h * max_cell_outflow_rate <= cfl_safety``
    (the positivity limit of upwind Euler; 4 steps of CFL 0.625 for the Heat Invader).  With a
    scale of 0 the ``A`` steps are the identity and the result is the exact ``D(dt)``.  The
    time error is dominated by the first-order advection steps, so it is first order in ``dt``
    overall (Heat Invader, 30 env steps: 0.64 % relative L2 against a converged solution).  On
    CPU the batch is processed in chunks of ``CPU_CHUNK_BYTES`` per field and thread, so that a
    chunk's work fields stay in the L2 cache.

    Time, ``method="euler"`` (reference): explicit forward Euler of the whole operator with
    ``n`` steps, ``h * max_cells(kappa |L_CC| + outflow_rate) <= cfl_safety`` (for a square grid
    away from Dirichlet walls this is ``h (4 kappa / dx^2 + |u|/dx + |v|/dy) <= cfl_safety``),
    which keeps the scheme monotone (maximum principle) and stable.

    Autograd: when grad mode is on and ``T``, ``source`` or ``velocity_scale`` requires grad,
    ``forward`` takes a differentiable path, the same step (same matrices and sweeps) written
    with out-of-place ops; the step is linear in ``T`` and ``S``, so autograd gives its exact
    adjoint (backpropagation through time).  Otherwise it takes the fast path with reused work
    buffers and in-place ops; both paths agree to rounding.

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
        max_substeps: the most sub-steps per ``dt`` the CFL limits may ask for (an int >= 1);
            a larger ``dt`` raises ``ValueError`` naming the largest allowed ``dt``.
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
        *,
        max_substeps: int = 10_000,
    ) -> None:
        super().__init__()
        if not isinstance(grid, Grid):
            raise TypeError(f"grid must be a pdrl.pde.Grid, got {type(grid).__name__}")
        self.grid = grid
        self.diffusivity = check_number("diffusivity", diffusivity, gt=0)
        self.dt = check_number("dt", dt, gt=0)
        self.bc = check_choice("bc", bc, BOUNDARY_CONDITIONS)
        self.method = check_choice("method", method, METHODS)
        dtype = check_choice("dtype", dtype, DTYPES)
        self.cfl_safety = check_number("cfl_safety", cfl_safety, gt=0, le=1)
        self.max_substeps = check_int("max_substeps", max_substeps, low=1)
        self.check_output = bool(check_output)
        self._workspace: dict[str, torch.Tensor] = {}
        self._sweep_cache: tuple | None = None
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
        laplacian = self.diffusivity * laplacian_stencil(grid, bc)

        if self.method == "exponential":
            self._setup_exponential(advection, dtype, device)
        else:
            self._setup_euler(laplacian, advection, dtype, device)

    def _count_substeps(self, rate: float, stages: int) -> int:
        """Sub-steps per ``dt`` for ``stages`` equal stages of explicit steps limited by ``rate``.

        Each stage of ``dt / stages`` takes the fewest equal steps ``h`` with
        ``h * rate <= cfl_safety``; raises ``ValueError`` if the total exceeds ``max_substeps``.
        """
        # a relative 1e-9 slack keeps a dt at a limit (up to rounding) from needing one more step
        per_stage = max(1, math.ceil((self.dt / stages) * rate / self.cfl_safety * (1 - 1e-9)))
        total = stages * per_stage
        if total > self.max_substeps:
            largest = (self.max_substeps // stages) * stages * self.cfl_safety / rate
            # 6 significant digits, rounded down (within the 1e-9 slack of the limit)
            scale = 10.0 ** (5 - math.floor(math.log10(largest)))
            shown = math.floor(largest * scale * (1 + 1e-9)) / scale
            raise ValueError(
                f"dt={self.dt!r} would need {total} sub-steps (CFL limit: step * {rate:.6g}/time "
                f"<= cfl_safety={self.cfl_safety}), more than max_substeps={self.max_substeps}; "
                f"the largest allowed dt is {shown!r} (or raise max_substeps)"
            )
        return total

    def _buffer(
        self,
        name: str,
        value: torch.Tensor | None,
        dtype: torch.dtype,
        device: torch.device | str | None,
    ) -> None:
        value = None if value is None else value.to(device=device, dtype=dtype).contiguous()
        self.register_buffer(name, value)

    def _setup_exponential(
        self, advection: torch.Tensor | None, dtype: torch.dtype, device: torch.device | str | None
    ) -> None:
        """Eigenbases (plain and decayed by ``exp(dt lam)``), source gain, advection steps."""
        outflow_rate = 0.0 if advection is None else float(-advection[CENTRE].min())
        # two advection half-steps around D(dt); no flow: one exact D(dt)
        self.substeps = 1 if advection is None else self._count_substeps(outflow_rate, 2)
        self.step_size = self.dt / self.substeps
        grid = self.grid
        basis_x, lam_x = laplacian_eigenbasis_1d(grid.nx, grid.dx, self.bc)
        basis_y, lam_y = laplacian_eigenbasis_1d(grid.ny, grid.dy, self.bc)
        lam_x, lam_y = self.diffusivity * lam_x, self.diffusivity * lam_y
        lam = lam_y[:, None] + lam_x[None, :]
        self._buffer("basis_x", basis_x, dtype, device)
        self._buffer("basis_x_t", basis_x.T, dtype, device)
        self._buffer("basis_y", basis_y, dtype, device)
        self._buffer("basis_y_t", basis_y.T, dtype, device)
        # exp(dt (lam_y + lam_x)) T^ = (exp(dt lam_y) V_y^T) T (V_x exp(dt lam_x))
        decayed_x = drop_negligible(basis_x * torch.exp(self.dt * lam_x), dtype)
        decayed_y = drop_negligible(basis_y * torch.exp(self.dt * lam_y), dtype)
        self._buffer("decayed_x", decayed_x, dtype, device)
        self._buffer("decayed_y_t", decayed_y.T, dtype, device)
        self._buffer("source_gain", self.dt * phi1(self.dt * lam), dtype, device)
        step = None if advection is None else self.step_size * advection
        self._buffer("advection_step", step, dtype, device)
        # upwind neighbours are zero where the flow leaves a cell: skip those bands
        self._advection_support = None if advection is None else stencil_support(advection)

    def _setup_euler(
        self,
        laplacian: torch.Tensor,
        advection: torch.Tensor | None,
        dtype: torch.dtype,
        device: torch.device | str | None,
    ) -> None:
        """Sub-step count from the positivity limit and the per-sub-step stencils."""
        rate = -laplacian[CENTRE] if advection is None else -laplacian[CENTRE] - advection[CENTRE]
        self.substeps = self._count_substeps(float(rate.max()), 1)
        self.step_size = self.dt / self.substeps
        still = self.step_size * laplacian
        still[CENTRE] += 1.0
        self._buffer("still_coeffs", still, dtype, device)
        flow = None if advection is None else self.step_size * advection
        self._buffer("flow_coeffs", flow, dtype, device)

    @property
    def _reference(self) -> torch.Tensor:
        return self.basis_x if self.method == "exponential" else self.still_coeffs

    @property
    def has_velocity(self) -> bool:
        """Whether the solver was built with an airflow."""
        flow = self.advection_step if self.method == "exponential" else self.flow_coeffs
        return flow is not None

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
            ``T_next (..., H, W)``, same dtype and device as ``T``; differentiable w.r.t. the
            inputs that require grad (see the class docstring).
        """
        scale = self._check_inputs(T, source, velocity_scale)
        inputs = (T, source, velocity_scale)
        if torch.is_grad_enabled() and any(x is not None and x.requires_grad for x in inputs):
            out = self._differentiable(T, source, scale)
            checksum = out.detach().sum() if self.check_output else None
        elif self.method == "exponential":
            out, checksum = self._exponential(T, source, scale)
        else:
            out = self._euler(T, source, scale)
            checksum = out.sum() if self.check_output else None
        if checksum is not None and not bool(torch.isfinite(checksum)):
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

    def _differentiable(
        self, T: torch.Tensor, source: torch.Tensor | None, scale: torch.Tensor | None
    ) -> torch.Tensor:
        """The autograd path: ``T_next (..., H, W)`` from out-of-place ops only."""
        if self.method == "euler":
            coeffs = self.still_coeffs
            if scale is not None:  # (..., 1, 1) -> (..., 1, 1, 1) against (5, H, W)
                coeffs = coeffs + scale[..., None, :, :] * self.flow_coeffs
            step_source = None if source is None else source * self.step_size
            for _ in range(self.substeps):
                T = apply_stencil(T, coeffs)
                if step_source is not None:
                    T = T + step_source
            return T
        state = T if scale is None else self._advect_half_differentiable(T, scale)
        spectrum = self.decayed_y_t @ state @ self.decayed_x
        if source is not None:
            spectrum = spectrum + self.source_gain * (self.basis_y_t @ source @ self.basis_x)
        state = self.basis_y @ spectrum @ self.basis_x_t
        return state if scale is None else self._advect_half_differentiable(state, scale)

    def _advect_half_differentiable(self, T: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
        """``A(dt/2)`` of :meth:`_advect_half` out of place: ``T (..., H, W)``, ``scale``
        ``(..., 1, 1)``; each upwind band's shifted product is zero-padded to the flat field."""
        cells = self.grid.nx * self.grid.ny
        centre, neighbours = self._sweep_coefficients()
        for _ in range(self.substeps // 2):
            scaled = T * scale
            flat_scaled = scaled.reshape(*scaled.shape[:-2], cells)
            update = (centre * scaled).reshape(flat_scaled.shape)
            for coeff, start, stop, shift in neighbours:
                band = coeff * flat_scaled[..., start + shift : stop + shift]
                update = update + nn.functional.pad(band, (start, cells - stop))
            T = T + update.reshape(scaled.shape)
        return T

    def _scratch(self, name: str, shape: torch.Size | tuple[int, ...]) -> torch.Tensor:
        """A contiguous work buffer of ``shape`` reused across calls (fresh large allocations
        page-fault on CPU): a view of flat storage that grows to the largest size asked for."""
        ref = self._reference
        size = math.prod(shape)
        buf = self._workspace.get(name)
        if buf is None or buf.numel() < size or buf.dtype != ref.dtype or buf.device != ref.device:
            buf = torch.empty(size, dtype=ref.dtype, device=ref.device)
            self._workspace[name] = buf
        return buf[:size].view(shape)

    def _exponential(
        self, T: torch.Tensor, source: torch.Tensor | None, scale: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Flatten the batch, transform a shared source once, step chunk by chunk.

        Returns ``T_next`` and, if ``check_output``, the sum of its entries (summed chunk by
        chunk while each is in cache; non-finite iff some entry is, barring overflow).
        """
        h, w = self.grid.shape
        flat_T = T.reshape(-1, h, w)
        out = _fresh_like(T)
        flat_out = out.view(-1, h, w)
        batch = flat_T.shape[0]
        shared_response = None
        if source is not None and source.numel() == h * w:  # one field for the whole batch
            shared_response = self._to_spectrum(source.reshape(1, h, w), "shared_source")
            shared_response.mul_(self.source_gain)
            source = None
        elif source is not None:
            source = source.expand(T.shape).reshape(-1, h, w)
        if scale is not None:
            scale = scale.expand(*T.shape[:-2], 1, 1).reshape(-1, 1, 1)
        chunk = max(1, batch)
        if T.device.type == "cpu":  # each intra-op thread gets about CPU_CHUNK_BYTES per field
            chunk = max(1, CPU_CHUNK_BYTES * torch.get_num_threads() // (h * w * T.element_size()))
        sums = []
        for lo in range(0, batch, chunk):
            hi = min(lo + chunk, batch)
            self._step_chunk(
                flat_T[lo:hi],
                None if source is None else source[lo:hi],
                shared_response,
                None if scale is None else scale[lo:hi],
                flat_out[lo:hi],
            )
            if self.check_output:
                sums.append(flat_out[lo:hi].sum())
        if not self.check_output:
            return out, None
        return out, torch.stack(sums).sum() if sums else out.sum()

    def _step_chunk(
        self,
        T: torch.Tensor,
        source: torch.Tensor | None,
        shared_response: torch.Tensor | None,
        scale: torch.Tensor | None,
        out: torch.Tensor,
    ) -> None:
        """``out = D(dt) T`` or ``A(dt/2) D(dt) A(dt/2) T`` for a chunk ``(n, H, W)``.

        ``source``: the chunk's ``S`` or ``None``; ``shared_response``: ``dt phi1(dt lam) S^``
        ``(1, H, W)`` of one ``S`` for all, or ``None``.  Work fields: ``state``, ``spectrum``
        and ``work`` (the products' intermediate and the advection's ``s T``).
        """
        state = T
        if scale is not None:
            state = self._advect_half(T, scale, self._scratch("state", T.shape))
        # spectrum = dt phi1(dt lam) S^ + exp(dt lam) T^, the decay folded into T's forward bases
        spectrum = self._scratch("spectrum", T.shape)
        has_source = source is not None or shared_response is not None
        if source is not None:
            self._transform(source, self.basis_y_t, self.basis_x, spectrum)
            spectrum.mul_(self.source_gain)
        elif shared_response is not None:
            spectrum.copy_(shared_response.expand_as(spectrum))
        self._transform(state, self.decayed_y_t, self.decayed_x, spectrum, accumulate=has_source)
        if scale is None:
            self._transform(spectrum, self.basis_y, self.basis_x_t, out)
            return
        self._transform(spectrum, self.basis_y, self.basis_x_t, state)
        self._advect_half(state, scale, out)

    def _transform(
        self,
        field: torch.Tensor,
        left: torch.Tensor,
        right: torch.Tensor,
        out: torch.Tensor,
        accumulate: bool = False,
    ) -> torch.Tensor:
        """``out (+)= left @ field @ right`` for ``field (n, H, W)``: two dense products."""
        rows = torch.matmul(left, field, out=self._scratch("work", field.shape))
        flat_rows, flat_out = rows.view(-1, self.grid.nx), out.view(-1, self.grid.nx)
        if accumulate:
            flat_out.addmm_(flat_rows, right)
        else:
            torch.mm(flat_rows, right, out=flat_out)
        return out

    def _to_spectrum(self, source: torch.Tensor, name: str) -> torch.Tensor:
        """``S^ = V_y^T S V_x`` of ``source (n, H, W)`` in the work buffer ``name``."""
        return self._transform(
            source, self.basis_y_t, self.basis_x, self._scratch(name, source.shape)
        )

    def _advect_half(self, T: torch.Tensor, scale: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
        """``A(dt/2)``: ``substeps / 2`` upwind Euler steps ``T <- T + h s A T`` into ``out``.

        ``s`` is per batch element, so ``h s A T = (h A)(s T)``: one scaling pass, the centre
        term fused with the ``T +``, then one shifted multiply-add per upwind neighbour band
        (in place in ``out`` after the first step; the slices are made once per call).
        """
        n, cells = T.shape[0], self.grid.nx * self.grid.ny
        scaled = self._scratch("work", T.shape)
        flat_scaled, flat_out = scaled.view(n, cells), out.view(n, cells)
        centre, neighbours = self._sweep_coefficients()
        terms = [
            (flat_out[:, start:stop], coeff, flat_scaled[:, start + shift : stop + shift])
            for coeff, start, stop, shift in neighbours
        ]
        for _ in range(self.substeps // 2):
            torch.mul(T, scale, out=scaled)
            torch.addcmul(T, centre, scaled, out=out)
            for target, coeff, upwind in terms:
                target.addcmul_(coeff, upwind)
            T = out
        return out

    def _sweep_coefficients(self) -> tuple[torch.Tensor, list[tuple[torch.Tensor, int, int, int]]]:
        """The centre of ``h A`` ``(H, W)`` and its neighbour bands ``(coeff, start, stop, shift)``.

        Views of the ``advection_step`` buffer, rebuilt when the buffer moves (``.to``).
        """
        step = self.advection_step
        key = (step.data_ptr(), step.device, step.dtype)
        if self._sweep_cache is None or self._sweep_cache[0] != key:
            flat = step.view(5, -1)
            bands = [
                (flat[k, start:stop], start, stop, shift)
                for k, start, stop, shift in flat_ranges(self.grid.shape, self._advection_support)
            ]
            self._sweep_cache = (key, (step[CENTRE], bands))
        return self._sweep_cache[1]

    def _euler(
        self, T: torch.Tensor, source: torch.Tensor | None, scale: torch.Tensor | None
    ) -> torch.Tensor:
        coeffs = self.still_coeffs
        if scale is not None:
            scale = scale[..., None, :, :]
            shape = torch.broadcast_shapes(scale.shape, coeffs.shape)
            coeffs = torch.addcmul(
                coeffs, scale, self.flow_coeffs, out=self._scratch("coeffs", shape)
            )
        step_source = None
        if source is not None:
            step_source = torch.mul(
                source, self.step_size, out=self._scratch("source", source.shape)
            )
        for k in range(self.substeps):
            last = k == self.substeps - 1
            out = _fresh_like(T) if last else self._scratch(f"ping{k % 2}", T.shape)
            apply_stencil(T, coeffs, out=out)
            T = out if step_source is None else out.add_(step_source)
        return T


def _fresh_like(T: torch.Tensor) -> torch.Tensor:
    """A new contiguous tensor of ``T``'s shape, dtype and device (the returned field)."""
    return torch.empty(T.shape, dtype=T.dtype, device=T.device)


def _broadcast_shape(a: torch.Size, b: torch.Size) -> torch.Size | None:
    try:
        return torch.broadcast_shapes(a, b)
    except RuntimeError:
        return None
