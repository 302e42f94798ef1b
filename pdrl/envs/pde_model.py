"""PDE Model domain (paper section 6.1, Fig. 1): the 2D heat equation with distributed control.

``dT/dt = alpha * lap(T) + S_o(z) + a(z, t)`` on ``[0, 1]^2`` with ``T = 0`` on the walls
(Dirichlet), discretised on a ``d x d`` cell-centred grid; the action grid equals the state grid
(``action_dim = d^2``, one actuator per cell). Reward ``r = -mean_z T(z, t+1)^2 - lambda *
mean_i u_i^2``.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from pdrl.envs.actuators import Layout
from pdrl.envs.base import (
    FieldControlEnv,
    check_int,
    check_margin,
    check_number,
    check_order,
)
from pdrl.envs.sources import gaussian_bumps
from pdrl.pde import Grid


class PDEModelEnv(FieldControlEnv):
    """Batched PDE Model env (see module docstring); keys and clipping as in
    :class:`~pdrl.envs.base.FieldControlEnv`, action ``u in [-1, 1]^k`` (paper).

    Constants (P = the paper's, O = ours; the paper's supplement with its values is unavailable):

    =====================  =========  ===  =====================================================
    ``action_dim``         36/100/256  P   ``d^2``; state grid ``d x d`` = action grid (P)
    action bounds          [-1, 1]     P
    ``diffusivity``        0.1         O   ``alpha``
    ``dt``                 0.05        O   env step (time units); solver sub-steps as needed
    ``horizon``            50          O   steps per episode, a truncation
    ``action_cost``        0.01        O   ``lambda`` in the reward
    ``num_bumps``          3           O   Gaussian bumps in the initial field and in ``S_o``
    ``bump_amplitude``     1.0         O   bump amplitudes ~ U[-A, A]; each field rescaled so
                                           that ``max |field| <= A`` (so ``|S_o| <= 1`` can be
                                           cancelled exactly by ``u in [-1, 1]``)
    ``bump_width_min/max`` 0.1 / 0.2   O   bump standard deviations ~ U[min, max]
    ``bump_margin``        0.2         O   bump centres ~ U[margin, 1 - margin]^2
    =====================  =========  ===  =====================================================

    Each episode draws a new smooth initial field ``T0`` and a new stationary disturbance
    ``S_o`` (both sums of ``num_bumps`` bumps). With these values (16 episodes, seed 0,
    ``python -m pdrl.baselines``) the zero action earns -0.010 per step, the proportional
    controller -0.002 and full negative actuation -0.15, for every paper ``d``: the zero action
    sits inside the paper's Fig. 1 range (about -0.05 to -0.005) and feedback clearly helps.

    Args:
        action_dim: ``k = d^2``; ``grid_size`` defaults to ``d = sqrt(k)``.
        num_envs, device, seed: batch size, torch device, RNG seed (``None``: drawn from torch's
            global RNG).
        layout: explicit actuator layout on the ``d x d`` grid (default: ``layout_for(k)``).
        adapter / adapter_sigma: ``"partition"`` (paper eq. 4) or ``"gaussian"`` (eq. 3).
        solver_method: ``"exponential"`` (exact in time for the linear operator) or ``"euler"``
            (anything else raises ``ValueError``). A ``dt`` that would need more explicit
            sub-steps than the solver allows (its CFL limit; here only with ``"euler"``)
            raises ``ValueError`` naming ``dt`` at construction.
        first_env_index: index of this batch's first env in the seeding scheme (see base).
    """

    ACTION_LOW = -1.0
    ACTION_HIGH = 1.0

    def __init__(
        self,
        action_dim: int = 36,
        num_envs: int = 1,
        device: torch.device | str = "cpu",
        seed: int | None = None,
        *,
        grid_size: int | None = None,
        diffusivity: float = 0.1,
        dt: float = 0.05,
        horizon: int = 50,
        action_cost: float = 0.01,
        num_bumps: int = 3,
        bump_amplitude: float = 1.0,
        bump_width_min: float = 0.1,
        bump_width_max: float = 0.2,
        bump_margin: float = 0.2,
        adapter: str = "partition",
        adapter_sigma: float | None = None,
        solver_method: str = "exponential",
        layout: Layout | None = None,
        first_env_index: int = 0,
    ) -> None:
        if grid_size is None:
            k = check_int("action_dim", action_dim)
            grid_size = math.isqrt(k)
            if grid_size * grid_size != k:
                raise ValueError(
                    f"pde_model needs a square action_dim d*d (state grid = action grid, the "
                    f"paper's 36, 100, 256), got action_dim={k}; or set grid_size explicitly"
                )
        grid_size = check_int("grid_size", grid_size)
        self.diffusivity = check_number("diffusivity", diffusivity, positive=True)
        self.dt = check_number("dt", dt, positive=True)
        self.action_cost = check_number("action_cost", action_cost, low=0.0)
        self.num_bumps = check_int("num_bumps", num_bumps)
        self.bump_amplitude = check_number("bump_amplitude", bump_amplitude, low=0.0)
        self.bump_width_min = check_number("bump_width_min", bump_width_min, positive=True)
        self.bump_width_max = check_number("bump_width_max", bump_width_max, positive=True)
        check_order("bump_width_min", bump_width_min, "bump_width_max", bump_width_max)
        self.bump_margin = check_margin("bump_margin", bump_margin)
        self.EPISODE_DRAWS = 2 * 4 * self.num_bumps
        super().__init__(
            grid=Grid(grid_size, grid_size),
            diffusivity=self.diffusivity,
            dt=self.dt,
            bc="dirichlet",
            velocity=None,
            solver_method=solver_method,
            action_dim=action_dim,
            num_envs=num_envs,
            device=device,
            seed=seed,
            horizon=horizon,
            adapter=adapter,
            adapter_sigma=adapter_sigma,
            layout=layout,
            first_env_index=first_env_index,
        )
        self.register_buffer("_disturbance", torch.zeros_like(self._field))

    @property
    def disturbance(self) -> Tensor:
        """Current episodes' stationary disturbance ``S_o`` ``(B, H, W)``."""
        return self._disturbance

    def _bumps(self, uniforms: Tensor) -> Tensor:
        """``(n, num_bumps * 4)`` uniforms -> ``(n, H, W)`` bump field with peak ``<= A``."""
        u = uniforms.unflatten(-1, (self.num_bumps, 4))
        span = 1.0 - 2.0 * self.bump_margin
        centres = self.bump_margin + span * u[..., 0:2]
        amplitudes = self.bump_amplitude * (2.0 * u[..., 2] - 1.0)
        widths = self.bump_width_min + (self.bump_width_max - self.bump_width_min) * u[..., 3]
        field = gaussian_bumps(self._x, self._y, centres, amplitudes, widths)
        peak = field.abs().amax(dim=(-2, -1), keepdim=True)
        return torch.where(peak > self.bump_amplitude, field * (self.bump_amplitude / peak), field)

    def _begin_episodes(self, idx: Tensor, uniforms: Tensor) -> Tensor:
        initial, disturbance = uniforms.chunk(2, dim=-1)
        self._disturbance = self._with_rows(self._disturbance, idx, self._bumps(disturbance))
        return self._bumps(initial)

    def _advance(
        self, u: Tensor, source: Tensor, smoothing: float | None = None
    ) -> tuple[Tensor, Tensor]:
        """One step (see the base hook). The reward is already smooth, so with a ``smoothing``
        the surrogate is the exact reward, computed without in-place ops."""
        if smoothing is not None:
            field = self.solver(self._field, source + self._disturbance, None)
            reward = -field.square().flatten(1).mean(-1) - self.action_cost * u.square().mean(-1)
            return field, reward.unsqueeze(-1)
        field = self.solver(self._field, source.add_(self._disturbance), None)
        cells = field.flatten(1)
        # r = -mean_z T^2 - lambda mean_i u_i^2, as two dot products, shape (B, 1)
        reward = torch.linalg.vecdot(cells, cells).mul_(-1.0 / cells.shape[-1])
        reward.sub_(torch.linalg.vecdot(u, u), alpha=self.action_cost / u.shape[-1])
        return field, reward.unsqueeze(-1)
