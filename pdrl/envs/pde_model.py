"""PDE Model domain (paper section 6.1, Fig. 1): the 2D heat equation with distributed control.

``dT/dt = alpha * lap(T) + S_o(z) + a(z, t)`` on ``[0, 1]^2`` with ``T = 0`` on the walls
(Dirichlet), discretised on a ``d x d`` cell-centred grid; the action grid equals the state grid
(``action_dim = d^2``, one actuator per cell). Reward ``r = -mean_z T(z, t+1)^2 - lambda *
mean_i u_i^2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from pdrl.envs.base import EnvParams, FieldControlEnv
from pdrl.envs.sources import gaussian_bumps
from pdrl.validation import InvalidValue, check_int, check_number, check_order


@dataclass(frozen=True, kw_only=True)
class PDEModelParams(EnvParams):
    """PDE Model constants (see :class:`~pdrl.envs.base.EnvParams` for the shared ones).

    P = the paper's value, O = ours (the paper's supplement with its values is unavailable).
    The paper's action dimensions are ``k = d^2`` = 36/100/256 with the action grid equal to
    the ``d x d`` state grid, and its action bounds ``[-1, 1]``.
    """

    grid_size: int | None = None  # None: d = sqrt(action_dim), state grid = action grid (P)
    diffusivity: float = 0.1  # O: alpha
    dt: float = 0.05  # O
    action_cost: float = 0.01
    """O: ``lambda`` of the reward's action cost ``lambda * mean_i u_i^2``, >= 0."""
    num_bumps: int = 3
    """O: Gaussian bumps in the initial field and in the disturbance ``S_o``, >= 1."""
    bump_amplitude: float = 1.0
    """O: ``A``, >= 0; bump amplitudes ~ U[-A, A], each field rescaled so ``max |field| <= A``
    (so ``|S_o| <= 1`` can be cancelled exactly by ``u in [-1, 1]``)."""
    bump_width_min: float = 0.1
    """O: smallest bump standard deviation (normalised length), > 0; widths ~ U[min, max]."""
    bump_width_max: float = 0.2
    """O: largest bump standard deviation, > 0 and >= ``bump_width_min``."""
    bump_margin: float = 0.2
    """O: bump centres ~ U[margin, 1 - margin]^2, in [0, 0.5)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check("action_cost", check_number, ge=0)
        self._check("num_bumps", check_int, low=1)
        self._check("bump_amplitude", check_number, ge=0)
        self._check("bump_width_min", check_number, gt=0)
        self._check("bump_width_max", check_number, gt=0)
        check_order("bump_width_min", self.bump_width_min, "bump_width_max", self.bump_width_max)
        self._check("bump_margin", check_number, ge=0, lt=0.5)

    def _check_grid_size(self) -> None:
        if self.grid_size is not None:
            super()._check_grid_size()

    def grid_side(self, action_dim: int) -> int:
        """``grid_size``, or ``d = sqrt(action_dim)`` when it is ``None`` (``action_dim`` must
        then be a square)."""
        if self.grid_size is not None:
            return self.grid_size
        k = check_int("action_dim", action_dim, low=1)
        d = math.isqrt(k)
        if d * d != k:
            raise InvalidValue(
                "action_dim",
                k,
                "pde_model needs a square action_dim d*d (state grid = action grid, the "
                "paper's 36, 100, 256), or set grid_size explicitly",
            )
        return d


class PDEModelEnv(FieldControlEnv):
    """Batched PDE Model env (see module docstring); arguments, keys and clipping as in
    :class:`~pdrl.envs.base.FieldControlEnv`, constants in :class:`PDEModelParams`, action
    ``u in [-1, 1]^k`` (paper).

    Each episode draws a new smooth initial field ``T0`` and a new stationary disturbance
    ``S_o`` (both sums of ``num_bumps`` bumps); ``python -m pdrl.baselines`` scores the
    reference controllers. Without flow the ``"exponential"`` solver integrates any ``dt``
    exactly; with ``"euler"`` a ``dt`` beyond the solver's sub-step limit raises
    ``ValueError`` naming ``dt`` at construction.
    """

    Params = PDEModelParams
    BC = "dirichlet"
    ACTION_LOW = -1.0
    ACTION_HIGH = 1.0
    params: PDEModelParams

    def _init_state(self) -> None:
        self.EPISODE_DRAWS = 2 * 4 * self.params.num_bumps  # (x, y, amplitude, width) per bump
        self.register_buffer("_disturbance", torch.zeros_like(self._field))

    @property
    def disturbance(self) -> Tensor:
        """Current episodes' stationary disturbance ``S_o`` ``(B, H, W)``."""
        return self._disturbance

    def _bumps(self, uniforms: Tensor) -> Tensor:
        """``(n, num_bumps * 4)`` uniforms -> ``(n, H, W)`` bump field with peak ``<= A``."""
        p = self.params
        u = uniforms.unflatten(-1, (p.num_bumps, 4))
        span = 1.0 - 2.0 * p.bump_margin
        centres = p.bump_margin + span * u[..., 0:2]
        amplitudes = p.bump_amplitude * (2.0 * u[..., 2] - 1.0)
        widths = p.bump_width_min + (p.bump_width_max - p.bump_width_min) * u[..., 3]
        field = gaussian_bumps(self._x, self._y, centres, amplitudes, widths)
        peak = field.abs().amax(dim=(-2, -1), keepdim=True)
        return torch.where(peak > p.bump_amplitude, field * (p.bump_amplitude / peak), field)

    def _begin_episodes(self, idx: Tensor, uniforms: Tensor) -> Tensor:
        initial, disturbance = uniforms.chunk(2, dim=-1)
        self._disturbance = self._with_rows(self._disturbance, idx, self._bumps(disturbance))
        return self._bumps(initial)

    def _advance(
        self, u: Tensor, source: Tensor, smoothing: float | None = None
    ) -> tuple[Tensor, Tensor]:
        """One step (see the base hook). The reward is already smooth, so with a ``smoothing``
        the surrogate is the exact reward, computed without in-place ops."""
        cost = self.params.action_cost
        if smoothing is not None:
            field = self.solver(self._field, source + self._disturbance, None)
            reward = -field.square().flatten(1).mean(-1) - cost * u.square().mean(-1)
            return field, reward.unsqueeze(-1)
        field = self.solver(self._field, source.add_(self._disturbance), None)
        cells = field.flatten(1)
        # r = -mean_z T^2 - lambda mean_i u_i^2, as two dot products, shape (B, 1)
        reward = torch.linalg.vecdot(cells, cells).mul_(-1.0 / cells.shape[-1])
        reward.sub_(torch.linalg.vecdot(u, u), alpha=cost / u.shape[-1])
        return field, reward.unsqueeze(-1)
