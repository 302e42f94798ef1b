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
from dataclasses import dataclass

import torch
from torch import Tensor
from torchrl.data import Categorical, TensorSpec

from pdrl.envs.base import EnvParams, FieldControlEnv
from pdrl.envs.sources import gaussian_bumps, reflect_unit
from pdrl.pde import FaceVelocity, Grid, circulation_velocity
from pdrl.validation import check_int, check_number, check_order


@dataclass(frozen=True, kw_only=True)
class HeatInvaderParams(EnvParams):
    """Heat Invader constants (see :class:`~pdrl.envs.base.EnvParams` for the shared ones).

    P = the paper's value, O = ours (the paper's supplement with its values is unavailable).
    The paper's action dimensions are 25/50/100/200 air conditioners (layouts 5x5, 5x10,
    10x10, 10x20) and its action bounds ``[-0.5, 0]`` (cooling only).
    """

    grid_size: int = 50  # P: the 50 x 50 floor
    diffusivity: float = 0.01  # O: 1/Pe
    dt: float = 0.1  # O
    comfort_threshold: float = 0.5
    """O: ``T*``, >= 0; a cell is uncomfortable where ``|T| > T*`` (paper: a predefined value)."""
    energy_cost: float = 0.1
    """O: weight of ``mean_i |u_i|`` in ``cost(u)``, >= 0."""
    fan_cost: float = 0.05
    """O: cost per step while the fan runs, >= 0."""
    fan_peak_speed: float = 0.5
    """O: largest face speed of the fan's circulation (length / time), > 0."""
    fan_threshold: float = 0.5
    """O: the fan runs iff the mean cooling exceeds this fraction of the maximum, >= 0."""
    invader_amplitude: float = 3.0
    """O: peak heating rate of an invader (temperature / time), >= 0."""
    invader_width: float = 0.12
    """O: standard deviation of an invader's Gaussian (normalised length), > 0."""
    invader_speed: float = 0.1
    """O: speed of an invader on its straight path, reflected at the walls, >= 0."""
    min_invaders: int = 1
    """O: fewest invaders per episode, >= 0 (the count is ~ U{min_invaders..max_invaders})."""
    max_invaders: int = 2
    """O: most invaders per episode, >= 1 and >= ``min_invaders``."""
    invader_margin: float = 0.15
    """O: invaders start at ~ U[margin, 1 - margin]^2, in [0, 0.5)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check("comfort_threshold", check_number, ge=0)
        self._check("energy_cost", check_number, ge=0)
        self._check("fan_cost", check_number, ge=0)
        self._check("fan_peak_speed", check_number, gt=0)
        self._check("fan_threshold", check_number, ge=0)
        self._check("invader_amplitude", check_number, ge=0)
        self._check("invader_width", check_number, gt=0)
        self._check("invader_speed", check_number, ge=0)
        self._check("min_invaders", check_int, low=0)
        self._check("max_invaders", check_int, low=1)
        check_order("min_invaders", self.min_invaders, "max_invaders", self.max_invaders)
        self._check("invader_margin", check_number, ge=0, lt=0.5)


class HeatInvaderEnv(FieldControlEnv):
    """Batched Heat Invader env (see module docstring); arguments, keys and clipping as in
    :class:`~pdrl.envs.base.FieldControlEnv`, constants in :class:`HeatInvaderParams`, plus the
    key ``"fan_on"`` ``(B, 1)`` bool (the fan state during the last step, for logging).
    Action ``u in [-0.5, 0]^k`` (paper).

    Each episode starts from the comfortable field ``T = 0``. The default constants make the
    room overheat without control and overcool, paying for the fan, under full cooling, so the
    task is worth learning (``python -m pdrl.baselines`` scores the reference controllers).
    Both solver methods sub-step the fan's advection, so a too large ``dt`` raises with either.
    """

    Params = HeatInvaderParams
    BC = "neumann"
    ACTION_LOW = -0.5
    ACTION_HIGH = 0.0
    params: HeatInvaderParams

    def _flow(self, grid: Grid) -> FaceVelocity:
        return circulation_velocity(grid, self.params.fan_peak_speed, dtype=torch.float32)

    def _init_state(self) -> None:
        b, m = self.num_envs, self.params.max_invaders
        self.EPISODE_DRAWS = 1 + 3 * m  # count; (x, y, heading) per invader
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
        t = (self._steps.to(torch.float32) * self.params.dt + time_offset).view(-1, 1, 1)
        return reflect_unit(self._start + self._velocity * t), self._amplitude

    def _begin_episodes(self, idx: Tensor, uniforms: Tensor) -> Tensor:
        p = self.params
        n, m = len(idx), p.max_invaders
        span = p.max_invaders - p.min_invaders + 1
        count = p.min_invaders + (uniforms[:, 0] * span).long().clamp_max(span - 1)
        per = uniforms[:, 1:].view(n, m, 3)
        start = p.invader_margin + (1.0 - 2.0 * p.invader_margin) * per[..., 0:2]
        heading = 2.0 * math.pi * per[..., 2]
        velocity = p.invader_speed * torch.stack([heading.cos(), heading.sin()], dim=-1)
        active = torch.arange(m, device=self.device) < count.unsqueeze(-1)
        for name, value in (
            ("_start", start),
            ("_velocity", velocity),
            ("_amplitude", p.invader_amplitude * active.float()),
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
        p = self.params
        centres, amplitudes = self.invaders(time_offset=0.5 * p.dt)  # mid-step positions
        # S_o + I(C, u): the invaders' heat added in place to the actuators' source
        source = gaussian_bumps(
            self._x, self._y, centres, amplitudes, p.invader_width, add_to=source
        )
        fan_on = u.mean(-1, keepdim=True) < p.fan_threshold * self.ACTION_LOW  # (B, 1)
        fan = fan_on.to(torch.float32)
        field = self.solver(self._field, source, fan.squeeze(-1))
        # the fraction of cells with |T| > T*, counted in float (faster than bool reductions)
        # in a reused buffer (a fresh (B, H, W) tensor per step would page-fault on CPU)
        above = torch.abs(field, out=self._work).gt_(p.comfort_threshold)
        discomfort = above.flatten(1).mean(-1, keepdim=True)
        reward = u.abs().mean(-1, keepdim=True).mul_(-p.energy_cost)
        reward.sub_(fan, alpha=p.fan_cost).sub_(discomfort)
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
        p = self.params
        centres, amplitudes = self.invaders(time_offset=0.5 * p.dt)  # mid-step positions
        heat = gaussian_bumps(self._x, self._y, centres, amplitudes, p.invader_width)
        mean_u = u.mean(-1, keepdim=True)  # (B, 1)
        fan_on = mean_u.detach() < p.fan_threshold * self.ACTION_LOW
        field = self.solver(self._field, source + heat, fan_on.to(torch.float32).squeeze(-1))
        discomfort = torch.sigmoid((field.abs() - p.comfort_threshold) / eps)
        eps_u = eps * (self.ACTION_HIGH - self.ACTION_LOW)
        fan_price = torch.sigmoid((p.fan_threshold * self.ACTION_LOW - mean_u) / eps_u)
        reward = -p.energy_cost * u.abs().mean(-1, keepdim=True) - p.fan_cost * fan_price
        self._fan_on = fan_on.squeeze(-1)
        return field, reward - discomfort.flatten(1).mean(-1, keepdim=True)
