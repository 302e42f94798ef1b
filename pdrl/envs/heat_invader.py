"""Heat Invader domain (paper eq. 1, 2; section 6.2, Fig. 2): cooling a room against moving
heat sources.

``dT/dt = div(1/Pe grad T) - div(v T) + S_o(z, t) + a(z, t)`` on the floor ``[0, 1]^2``, a
``50 x 50`` finite-volume grid with insulated (zero-flux) walls; comfortable temperature 0.
``S_o`` is one or two Gaussian "invaders" moving on straight paths reflected at the walls;
``a = I(C, u)`` is the cooling of ``k`` air conditioners, ``u in [-0.5, 0]^k``. The fan blows a
divergence-free circulation ``v`` (stream function ``~ sin(pi x) sin(pi y)``, no flow through the
walls) while the mean commanded cooling exceeds ``fan_threshold`` of the maximum.
Reward (eq. 2): ``r = -(energy_cost * mean_i |u_i| + fan_cost * fan_on)
- (1/|Z|) * |{z : |T(z, t+1)| > T*}|``.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor
from torchrl.data import Categorical, TensorSpec

from pdrl.envs.actuators import Layout
from pdrl.envs.base import (
    FieldControlEnv,
    check_int,
    check_margin,
    check_number,
    check_order,
)
from pdrl.envs.sources import gaussian_bumps, reflect_unit
from pdrl.pde import Grid, circulation_velocity


class HeatInvaderEnv(FieldControlEnv):
    """Batched Heat Invader env (see module docstring); keys and clipping as in
    :class:`~pdrl.envs.base.FieldControlEnv`, plus ``"fan_on"`` ``(B, 1)`` bool (the fan
    state during the last step, for logging). Action ``u in [-0.5, 0]^k`` (paper).

    Constants (P = the paper's, O = ours; the paper's supplement with its values is unavailable):

    ======================  ==============  ===  ===============================================
    ``grid_size``           50              P    50 x 50 state grid
    ``action_dim``          25/50/100/200   P    layouts 5x5, 5x10, 10x10, 10x20
    action bounds           [-0.5, 0]       P    cooling only
    ``comfort_threshold``   0.5             O    ``T*`` (paper: a predefined threshold)
    ``diffusivity``         0.01            O    ``1/Pe``
    ``dt``                  0.1             O    env step (time units)
    ``horizon``             50              O    steps per episode, a truncation
    ``energy_cost``         0.1             O    ``cost(u)`` weight on ``mean_i |u_i|``
    ``fan_cost``            0.05            O    cost per step while the fan runs
    ``fan_peak_speed``      0.5             O    max face speed of the circulation
    ``fan_threshold``       0.5             O    fan ON iff mean cooling > this x max cooling
    ``invader_amplitude``   3.0             O    peak heating rate of an invader
    ``invader_width``       0.12            O    Gaussian standard deviation
    ``invader_speed``       0.1             O    straight path, random direction, reflected
    ``min/max_invaders``    1 / 2           O    invaders per episode ~ U{min..max}
    ``invader_margin``      0.15            O    start positions ~ U[margin, 1 - margin]^2
    ======================  ==============  ===  ===============================================

    Each episode starts from the comfortable field ``T = 0``. With these values (16 episodes,
    seed 0, ``python -m pdrl.baselines``) zero action, maximal cooling and the proportional
    controller earn -0.45, -0.67 and -0.30 per step (the same for k = 25...200): the room
    overheats without control and overcools, paying for the fan, under full cooling, so the
    task is worth learning, on the paper's Fig. 2 scale (about -0.6 to -0.15).

    Args:
        action_dim: number of air conditioners ``k`` (layout from ``layout_for``).
        num_envs, device, seed, layout, adapter, adapter_sigma, solver_method,
        first_env_index: as in :class:`~pdrl.envs.pde_model.PDEModelEnv` (here both solver
            methods sub-step the fan's advection, so a too large ``dt`` raises with either).
    """

    ACTION_LOW = -0.5
    ACTION_HIGH = 0.0

    def __init__(
        self,
        action_dim: int = 100,
        num_envs: int = 1,
        device: torch.device | str = "cpu",
        seed: int | None = None,
        *,
        grid_size: int = 50,
        diffusivity: float = 0.01,
        dt: float = 0.1,
        horizon: int = 50,
        comfort_threshold: float = 0.5,
        energy_cost: float = 0.1,
        fan_cost: float = 0.05,
        fan_peak_speed: float = 0.5,
        fan_threshold: float = 0.5,
        invader_amplitude: float = 3.0,
        invader_width: float = 0.12,
        invader_speed: float = 0.1,
        min_invaders: int = 1,
        max_invaders: int = 2,
        invader_margin: float = 0.15,
        adapter: str = "partition",
        adapter_sigma: float | None = None,
        solver_method: str = "exponential",
        layout: Layout | None = None,
        first_env_index: int = 0,
    ) -> None:
        grid_size = check_int("grid_size", grid_size)
        self.diffusivity = check_number("diffusivity", diffusivity, positive=True)
        self.dt = check_number("dt", dt, positive=True)
        self.comfort_threshold = check_number("comfort_threshold", comfort_threshold, low=0.0)
        self.energy_cost = check_number("energy_cost", energy_cost, low=0.0)
        self.fan_cost = check_number("fan_cost", fan_cost, low=0.0)
        self.fan_peak_speed = check_number("fan_peak_speed", fan_peak_speed, positive=True)
        self.fan_threshold = check_number("fan_threshold", fan_threshold, low=0.0)
        self.invader_amplitude = check_number("invader_amplitude", invader_amplitude, low=0.0)
        self.invader_width = check_number("invader_width", invader_width, positive=True)
        self.invader_speed = check_number("invader_speed", invader_speed, low=0.0)
        self.min_invaders = check_int("min_invaders", min_invaders, low=0)
        self.max_invaders = check_int("max_invaders", max_invaders)
        check_order("min_invaders", min_invaders, "max_invaders", max_invaders)
        self.invader_margin = check_margin("invader_margin", invader_margin)
        self.EPISODE_DRAWS = 1 + 3 * self.max_invaders  # count; (x, y, heading) per invader
        grid = Grid(grid_size, grid_size)
        super().__init__(
            grid=grid,
            diffusivity=self.diffusivity,
            dt=self.dt,
            bc="neumann",
            velocity=circulation_velocity(grid, self.fan_peak_speed, dtype=torch.float32),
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
        b, m = self.num_envs, self.max_invaders
        self.register_buffer("_start", torch.zeros(b, m, 2, device=self.device))
        self.register_buffer("_velocity", torch.zeros(b, m, 2, device=self.device))
        self.register_buffer("_amplitude", torch.zeros(b, m, device=self.device))
        self.register_buffer("_fan_on", torch.zeros(b, dtype=torch.bool, device=self.device))
        self.register_buffer("_work", torch.empty_like(self._field), persistent=False)

    def _extra_observation_specs(self) -> dict[str, TensorSpec]:
        return {"fan_on": Categorical(2, shape=(self.num_envs, 1), dtype=torch.bool)}

    def _observation_extras(self) -> dict[str, Tensor]:
        return {"fan_on": self._fan_on.unsqueeze(-1)}

    def invaders(self, time_offset: float = 0.0) -> tuple[Tensor, Tensor]:
        """Invader centres ``(B, M, 2)`` at each env's current time (+ ``time_offset``) and
        their amplitudes ``(B, M)`` (0 for the unused slots of episodes with fewer invaders)."""
        t = (self._steps.to(torch.float32) * self.dt + time_offset).view(-1, 1, 1)
        return reflect_unit(self._start + self._velocity * t), self._amplitude

    def _begin_episodes(self, idx: Tensor, uniforms: Tensor) -> Tensor:
        n, m = len(idx), self.max_invaders
        span = self.max_invaders - self.min_invaders + 1
        count = self.min_invaders + (uniforms[:, 0] * span).long().clamp_max(span - 1)
        per = uniforms[:, 1:].view(n, m, 3)
        start = self.invader_margin + (1.0 - 2.0 * self.invader_margin) * per[..., 0:2]
        heading = 2.0 * math.pi * per[..., 2]
        velocity = self.invader_speed * torch.stack([heading.cos(), heading.sin()], dim=-1)
        active = torch.arange(m, device=self.device) < count.unsqueeze(-1)
        for name, value in (
            ("_start", start),
            ("_velocity", velocity),
            ("_amplitude", self.invader_amplitude * active.float()),
            ("_fan_on", torch.zeros(n, dtype=torch.bool, device=self.device)),
        ):
            setattr(self, name, self._with_rows(getattr(self, name), idx, value))
        return torch.zeros(n, *self.grid_shape, device=self.device)

    def _advance(
        self, u: Tensor, source: Tensor, smoothing: float | None = None
    ) -> tuple[Tensor, Tensor]:
        """One step (see the base hook); with a ``smoothing`` eps, :meth:`_surrogate_advance`."""
        if smoothing is not None:
            return self._surrogate_advance(u, source, smoothing)
        centres, amplitudes = self.invaders(time_offset=0.5 * self.dt)  # mid-step positions
        # S_o + I(C, u): the invaders' heat added in place to the actuators' source
        source = gaussian_bumps(
            self._x, self._y, centres, amplitudes, self.invader_width, add_to=source
        )
        fan_on = u.mean(-1, keepdim=True) < self.fan_threshold * self.ACTION_LOW  # (B, 1)
        fan = fan_on.to(torch.float32)
        field = self.solver(self._field, source, fan.squeeze(-1))
        # the fraction of cells with |T| > T*, counted in float (faster than bool reductions)
        # in a reused buffer (a fresh (B, H, W) tensor per step would page-fault on CPU)
        above = torch.abs(field, out=self._work).gt_(self.comfort_threshold)
        discomfort = above.flatten(1).mean(-1, keepdim=True)
        reward = u.abs().mean(-1, keepdim=True).mul_(-self.energy_cost)
        reward.sub_(fan, alpha=self.fan_cost).sub_(discomfort)
        self._fan_on = fan_on.squeeze(-1)
        return field, reward

    def _surrogate_advance(self, u: Tensor, source: Tensor, eps: float) -> tuple[Tensor, Tensor]:
        """The autograd-safe step with the smooth surrogate of eq. 2 (``eps = smoothing``).

        ``r~ = -(energy_cost * mean_i |u_i| + fan_cost * sigmoid((fan_threshold * ACTION_LOW -
        mean_i u_i) / eps_u)) - mean_z sigmoid((|T(z, t+1)| - T*) / eps)``: the discomfort
        count ``frac(|T| > T*)`` becomes a sigmoid of width ``eps`` (temperature units), and
        the fan's cost a sigmoid of width ``eps_u = eps * (ACTION_HIGH - ACTION_LOW)`` (action
        units) in the mean command, so the gradient sees the fan's price. The airflow itself
        stays the hard on/off decision on the detached mean command, as in the exact step
        (no gradient flows through the switch). Both sigmoids tend to the exact step functions
        as ``eps -> 0``.
        """
        centres, amplitudes = self.invaders(time_offset=0.5 * self.dt)  # mid-step positions
        heat = gaussian_bumps(self._x, self._y, centres, amplitudes, self.invader_width)
        mean_u = u.mean(-1, keepdim=True)  # (B, 1)
        fan_on = mean_u.detach() < self.fan_threshold * self.ACTION_LOW
        field = self.solver(self._field, source + heat, fan_on.to(torch.float32).squeeze(-1))
        discomfort = torch.sigmoid((field.abs() - self.comfort_threshold) / eps)
        eps_u = eps * (self.ACTION_HIGH - self.ACTION_LOW)
        fan_price = torch.sigmoid((self.fan_threshold * self.ACTION_LOW - mean_u) / eps_u)
        reward = -self.energy_cost * u.abs().mean(-1, keepdim=True) - self.fan_cost * fan_price
        self._fan_on = fan_on.squeeze(-1)
        return field, reward - discomfort.flatten(1).mean(-1, keepdim=True)
