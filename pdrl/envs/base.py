"""Shared machinery of the pdrl environments: constants, specs, actuators, solver, horizon,
resets, seeding.

:class:`FieldControlEnv` is a natively batched TorchRL ``EnvBase`` (``batch_size=[num_envs]``)
whose state is a temperature field ``T`` of shape ``(num_envs, H, W)``, advanced by a
:class:`~pdrl.pde.ConvectionDiffusionSolver` (``env.solver``). Its constants are one frozen
parameters object, ``env.params`` (a subclass of :class:`EnvParams`, the env's ``Params``; each
field is documented beside it and range-checked when the object is built). A subclass supplies
the physics through these hooks:

- ``_flow(grid) -> FaceVelocity | None``: the solver's airflow (default none);
- ``_init_state()``: register the per-env episode state (buffers) and set ``EPISODE_DRAWS``;
- ``_begin_episodes(idx, uniforms) -> T0``: start new episodes for envs ``idx`` from their
  episode's uniform draws, returning their initial fields ``(n, H, W)``;
- ``_advance(u, source, smoothing=None) -> (T_next, reward)``: integrate one env step for the
  whole batch; ``smoothing=None`` is the exact (fast, in-place) step, a float the autograd-safe
  step with a smooth surrogate reward (see :meth:`FieldControlEnv.differentiable_step`);
- ``_observation_extras() -> dict``: extra per-env observations (e.g. Heat Invader's fan switch).

Randomness. Every random quantity of an episode is drawn at its reset from the env's own
``torch.Generator`` (CPU), re-seeded from ``(seed, first_env_index + i, e)`` for env ``i``'s
``e``-th episode. Env ``i`` of a batch therefore behaves exactly like a single env built with
``first_env_index=i`` and the same seed, whatever the batch size, device or reset pattern, and
``set_seed`` makes rollouts bitwise reproducible. ``set_episode_period(n)`` makes env ``i`` draw
env ``i % n``'s episodes, so one batch of ``m * n`` envs runs ``m`` copies of the same ``n``
episodes (to compare ``m`` controllers on the same episodes in one batched rollout).
``set_group_seeds([s_0, ..., s_{m-1}])`` splits the batch into ``m`` equal groups of ``g`` envs:
group ``j`` behaves exactly like a ``g``-env batch under ``set_seed(s_j)`` (a seed population:
``m`` independent experiments in one batched env).

Differentiable rollouts. :meth:`FieldControlEnv.differentiable_step` advances the state with
autograd intact (the solver's differentiable path) and returns a smooth surrogate reward, for
optimal control by backpropagation through time (:mod:`pdrl.bptt`).

Speed. ``_step`` is on the hot path of every collector, so it does no per-step spec work: the
outputs are built directly in their spec shapes and dtypes, packed with TensorDict's unchecked
constructor (:func:`pdrl.compat.new_tensordict`), and the action is checked with one reduction
(see ``_checked_action``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import torch
from tensordict import TensorDict, TensorDictBase
from torch import Tensor
from torchrl.data import Bounded, Categorical, Composite, TensorSpec, Unbounded
from torchrl.envs import EnvBase

from pdrl.compat import new_tensordict
from pdrl.envs.actuators import ADAPTERS, Layout, layout_for, make_adapter
from pdrl.pde import ConvectionDiffusionSolver, FaceVelocity, Grid
from pdrl.pde.solver import METHODS as SOLVER_METHODS
from pdrl.validation import InvalidValue, check_choice, check_int, check_number

_MASK64 = (1 << 64) - 1


def _splitmix64(x: int) -> int:
    """One round of the splitmix64 finaliser on a Python int (exact 64-bit arithmetic)."""
    x = (x + 0x9E3779B97F4A7C15) & _MASK64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK64
    return x ^ (x >> 31)


def env_episode_seed(seed: int, env_index: int, episode: int) -> int:
    """Seed (63-bit) of env ``env_index``'s ``episode``-th episode under the env seed ``seed``."""
    x = _splitmix64(seed & _MASK64)
    x = _splitmix64(x ^ (env_index & _MASK64))
    return _splitmix64(x ^ (episode & _MASK64)) >> 1


def check_device(device: object) -> str:
    """``cpu`` | ``cuda`` | ``cuda:N`` | ``mps``, available on this machine (a ``str`` or a
    ``torch.device``), as a ``str``; else :class:`~pdrl.validation.InvalidValue` naming the
    value and what is allowed."""
    allowed = "allowed values are cpu, cuda, cuda:N (N < number of GPUs) or mps"
    if isinstance(device, torch.device):
        device = str(device)
    if not isinstance(device, str):
        raise InvalidValue("device", device, allowed)
    try:
        dev = torch.device(device)
    except (RuntimeError, ValueError):
        raise InvalidValue("device", device, allowed) from None
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise InvalidValue(
                "device",
                device,
                "no CUDA GPU is available on this machine (torch.cuda.is_available() is "
                "False); use device=cpu",
            )
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise InvalidValue("device", device, f"only {torch.cuda.device_count()} GPU(s) present")
    elif dev.type == "mps":
        if not torch.backends.mps.is_available():
            raise InvalidValue("device", device, "MPS is not available; use cpu")
    elif dev.type != "cpu":
        raise InvalidValue("device", device, allowed)
    return device


@dataclass(frozen=True, kw_only=True)
class EnvParams:
    """The constants every env has: its grid, solver, episode length and actuator adapter.

    An env's own subclass adds its physics and sets the defaults (``conf/env/<name>.yaml``
    restates them); P = the paper's value, O = ours. Every field is checked when the object is
    built; a bad one raises :class:`~pdrl.validation.InvalidValue` naming it, its value and
    what is allowed. Checked numbers are stored as ``float``.
    """

    grid_size: int
    """Cells per side of the square ``d x d`` state grid, >= 1."""
    diffusivity: float
    """``kappa`` of ``dT/dt = kappa lap(T) + ...`` (length^2 / time), > 0."""
    dt: float
    """Env step (time units), > 0; the solver sub-steps it as its CFL limit needs."""
    horizon: int = 50
    """O: steps per episode, >= 1; the episode is then truncated (never terminated)."""
    adapter: str = "partition"
    """P: the actuator adapter ``I(C, u)``, ``"partition"`` (eq. 4) or ``"gaussian"`` (eq. 3)."""
    adapter_sigma: float | None = None
    """O: the Gaussian adapter's width (normalised length), > 0; ``None``: ``0.5 / sqrt(k)``."""
    solver_method: str = "exponential"
    """O: ``"exponential"`` (exact in time for diffusion) or ``"euler"`` (explicit reference)."""

    def __post_init__(self) -> None:
        self._check_grid_size()
        self._check("diffusivity", check_number, gt=0)
        self._check("dt", check_number, gt=0)
        self._check("horizon", check_int, low=1)
        self._check("adapter", check_choice, allowed=ADAPTERS)
        if self.adapter_sigma is not None:
            self._check("adapter_sigma", check_number, gt=0)
        self._check("solver_method", check_choice, allowed=SOLVER_METHODS)

    def _check(self, name: str, check: Callable[..., Any], **bounds: Any) -> None:
        """Store ``check(name, value, **bounds)`` (the checked, converted value) as ``name``."""
        object.__setattr__(self, name, check(name, getattr(self, name), **bounds))

    def _check_grid_size(self) -> None:
        self._check("grid_size", check_int, low=1)

    def grid_side(self, action_dim: int) -> int:
        """Cells per side of the state grid for ``action_dim`` actuators: ``grid_size``."""
        return self.grid_size


class FieldControlEnv(EnvBase):
    """Batched control of a scalar field through ``k`` actuators (see module docstring).

    Keys (batch dim ``B = num_envs`` first): ``"observation"`` ``(B, H, W)`` float32 field,
    ``"action_descriptors"`` ``(B, k, 2)`` normalised actuator centres, ``"action"`` ``(B, k)``
    bounded by ``[ACTION_LOW, ACTION_HIGH]``, ``"reward"`` ``(B, 1)``, ``"done"`` /
    ``"terminated"`` / ``"truncated"`` ``(B, 1)`` bool. ``terminated`` is always False; an
    episode is truncated after ``params.horizon`` steps.

    Actions outside the bounds are clipped to them (the reward's action cost uses the clipped
    action); an action of the wrong shape or with non-finite entries raises ``ValueError``.

    Args:
        action_dim: number of actuators ``k`` (layout from
            :func:`~pdrl.envs.actuators.layout_for`; ignored when ``layout`` is given).
        num_envs: batch size ``B``, >= 1.
        device: torch device of the state and outputs (see :func:`check_device`).
        seed: RNG seed of the episodes (``None``: drawn from torch's global RNG).
        params: the env's constants, an instance of its ``Params`` (default: ``Params()``).
        layout: explicit actuator layout on the state grid (default: ``layout_for(k)``).
        first_env_index: index of this batch's first env in the seeding scheme (see module
            docstring), >= 0.

    Raises:
        ValueError: on a bad argument, or a ``params.dt`` that would need more solver
            sub-steps than the solver allows (its CFL limit), naming ``dt`` and
            ``solver_method``.
    """

    Params: ClassVar[type[EnvParams]]  # the type of ``params``
    BC: ClassVar[str]  # the solver's wall condition, "dirichlet" or "neumann"
    ACTION_LOW: ClassVar[float]
    ACTION_HIGH: ClassVar[float]
    EPISODE_DRAWS: int  # uniforms drawn per episode reset (set by ``_init_state``)

    def __init__(
        self,
        action_dim: int,
        num_envs: int = 1,
        device: torch.device | str = "cpu",
        seed: int | None = None,
        *,
        params: EnvParams | None = None,
        layout: Layout | None = None,
        first_env_index: int = 0,
    ) -> None:
        params = self.Params() if params is None else params
        if not isinstance(params, self.Params):
            raise TypeError(f"params must be a {self.Params.__name__}, got {type(params).__name__}")
        self.params = params
        device = check_device(device)
        num_envs = check_int("num_envs", num_envs, low=1)
        first_env_index = check_int("first_env_index", first_env_index, low=0)
        side = params.grid_side(action_dim)
        grid = Grid(side, side)
        if layout is None:
            layout = layout_for(action_dim, grid.shape)
        solver = self._build_solver(grid, device)
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.solver = solver
        self._first_env_index = first_env_index
        self.grid_shape = grid.shape
        self.register_buffer("_field", torch.zeros(num_envs, *grid.shape, device=self.device))
        centres = grid.cell_centres(self.device, torch.float32)  # cell-centre x (W,) and y (H,)
        self.register_buffer("_x", centres[0, :, 0].contiguous())
        self.register_buffer("_y", centres[:, 0, 1].contiguous())
        self.register_buffer("_steps", torch.zeros(num_envs, dtype=torch.long, device=self.device))
        self._episodes = [0] * num_envs
        self._episode_period = num_envs
        self._generator = torch.Generator(device="cpu")
        self.register_buffer("_descriptors", None)
        self.set_layout(layout)
        self._set_seed(seed)
        self._init_state()

    def _build_solver(self, grid: Grid, device: str) -> ConvectionDiffusionSolver:
        """The env's integrator over one env step ``params.dt``.

        The solver sub-steps ``dt`` to stay inside its stability (CFL) limit and refuses a
        ``dt`` that would need more sub-steps than it allows (``max_substeps``); its
        ``ValueError`` is re-raised here naming the env constants that caused it (``dt``,
        ``solver_method``, ``diffusivity``).
        """
        p = self.params
        try:
            return ConvectionDiffusionSolver(
                grid,
                p.diffusivity,
                p.dt,
                self.BC,
                velocity=self._flow(grid),
                method=p.solver_method,
                device=device,
            )
        except ValueError as err:
            raise ValueError(
                f"env step dt={p.dt!r} does not fit the solver (solver_method="
                f"{p.solver_method!r}, {grid.ny}x{grid.nx} grid, diffusivity={p.diffusivity!r}): "
                f"{err}"
            ) from err

    # ----------------------------------------------------------------- public properties
    @property
    def num_envs(self) -> int:
        return int(self.batch_size[0])

    @property
    def horizon(self) -> int:
        """Steps per episode (the episode is truncated after this many steps)."""
        return self.params.horizon

    @property
    def action_dim(self) -> int:
        """Number of actuators ``k``."""
        return self.layout.k

    @property
    def seed(self) -> int:
        return self._seed

    @property
    def field(self) -> Tensor:
        """Current temperature field ``(B, H, W)`` (read-only view of the state)."""
        return self._field

    # ----------------------------------------------------------------- actuators
    def set_layout(self, layout: Layout) -> None:
        """Swap the actuators (added, removed or moved); specs, descriptors and adapter follow.

        The field and the episode clocks are kept; the next ``step`` expects ``(B, layout.k)``.
        """
        if not isinstance(layout, Layout):
            raise TypeError(f"layout must be a pdrl.envs.actuators.Layout, got {type(layout)}")
        if layout.grid_shape != tuple(self.grid_shape):
            raise ValueError(
                f"layout is for a {layout.grid_shape} grid but this env's grid is {self.grid_shape}"
            )
        self.layout = layout
        p = self.params
        self.adapter = make_adapter(p.adapter, layout, p.adapter_sigma, device=self.device)
        self._descriptors = layout.centres.to(self.device, copy=True)
        locked = self.is_spec_locked
        self.set_spec_lock_(False)
        self._build_specs()
        self.set_spec_lock_(locked)

    def _build_specs(self) -> None:
        b, k = self.num_envs, self.layout.k
        self.observation_spec = Composite(
            observation=Unbounded(shape=(b, *self.grid_shape), dtype=torch.float32),
            action_descriptors=Bounded(0.0, 1.0, shape=(b, k, 2), dtype=torch.float32),
            **self._extra_observation_specs(),
            shape=(b,),
            device=self.device,
        )
        self.action_spec = Bounded(
            self.ACTION_LOW, self.ACTION_HIGH, shape=(b, k), dtype=torch.float32, device=self.device
        )
        self.reward_spec = Unbounded(shape=(b, 1), dtype=torch.float32, device=self.device)
        flag = Categorical(2, shape=(b, 1), dtype=torch.bool, device=self.device)
        self.done_spec = Composite(
            done=flag,
            terminated=flag.clone(),
            truncated=flag.clone(),
            shape=(b,),
            device=self.device,
        )

    def _extra_observation_specs(self) -> dict[str, TensorSpec]:
        return {}

    def _observation_extras(self) -> dict[str, Tensor]:
        return {}

    # ----------------------------------------------------------------- seeding
    def _set_seed(self, seed: int | None) -> None:
        if seed is None:
            seed = int(torch.randint(0, 2**62, (), dtype=torch.int64).item())
        self._seed = check_int("seed", seed)
        self._group_seeds = [seed]
        self._episodes = [0] * self.num_envs

    def set_group_seeds(self, seeds: list[int]) -> None:
        """Seed ``len(seeds)`` equal groups of envs separately (see the module docstring):
        env ``i`` draws its episodes as env ``i % g`` of a ``g``-env batch seeded with
        ``seeds[i // g]``, ``g = num_envs // len(seeds)``. Episode counters restart at 0."""
        seeds = list(seeds)
        if not seeds or self.num_envs % len(seeds):
            raise ValueError(
                f"seeds must be a non-empty list whose length divides num_envs={self.num_envs}, "
                f"got {len(seeds)} seeds"
            )
        for i, s in enumerate(seeds):
            check_int(f"seeds[{i}]", s)
        self._seed = seeds[0]
        self._group_seeds = seeds
        self._episodes = [0] * self.num_envs

    def set_episode_period(self, period: int) -> None:
        """From the next reset on, env ``i`` draws the episodes of env ``i % period`` (default
        ``num_envs``: every env its own). Each env keeps its own episode counter."""
        self._episode_period = check_int("period", period, low=1, high=self.num_envs)

    def _draw_episodes(self, idx: list[int]) -> Tensor:
        """``(len(idx), EPISODE_DRAWS)`` float32 uniforms in [0, 1) on ``self.device``; one fresh
        episode for each listed env (its episode counter advances)."""
        generator, episodes, offset = self._generator, self._episodes, self._first_env_index
        period, seeds = self._episode_period, self._group_seeds
        group = self.num_envs // len(seeds)
        rows = []
        for i in idx:
            seed, index = seeds[i // group], i % group
            generator.manual_seed(env_episode_seed(seed, offset + index % period, episodes[i]))
            episodes[i] += 1
            rows.append(torch.rand(self.EPISODE_DRAWS, generator=generator, dtype=torch.float64))
        return torch.stack(rows).to(self.device, torch.float32)

    # ----------------------------------------------------------------- TorchRL hooks
    def _output(self, reward: Tensor | None) -> TensorDict:
        """The step/reset TensorDict. Every value is built here in its spec's shape, dtype and
        device, so the unchecked constructor is safe (TorchRL's envs use it the same way)."""
        truncated = self._steps.ge(self.params.horizon).unsqueeze(-1)
        out = {
            "observation": self._field,
            "action_descriptors": self._descriptors.expand(self.num_envs, -1, -1),
            **self._observation_extras(),
            "done": truncated,
            "terminated": torch.zeros_like(truncated),
            "truncated": truncated,
        }
        if reward is not None:
            out["reward"] = reward
        return new_tensordict(out, batch_size=self.batch_size, device=self.device)

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDict:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if mask is None:
            idx = list(range(self.num_envs))
        else:
            idx = mask.reshape(self.num_envs, -1).any(-1).nonzero().flatten().tolist()
        if idx:
            rows = torch.tensor(idx, device=self.device)
            initial = self._begin_episodes(rows, self._draw_episodes(idx))
            self._field = self._with_rows(self._field, rows, initial)
            self._steps.index_fill_(0, rows, 0)
        return self._output(None)

    def _with_rows(self, state: Tensor, rows: Tensor, values: Tensor) -> Tensor:
        """``state`` with ``state[rows] = values``, as a new tensor (earlier outputs may hold the
        old one); just ``values`` when ``rows`` is every env."""
        if len(rows) == self.num_envs:
            return values
        new = state.clone()
        new[rows] = values
        return new

    def _step(self, tensordict: TensorDictBase) -> TensorDict:
        u = self._checked_action(tensordict.get("action"))
        field, reward = self._advance(u, self.adapter(u))
        self._field = field
        self._steps.add_(1)
        return self._output(reward)

    def _checked_action(self, action: Tensor) -> Tensor:
        """``action`` ``(B, k)`` as float32 clipped to the bounds; raises ``ValueError`` on a
        wrong shape or a non-finite entry (tested through the sum, one cheap reduction; the sum
        of finite values overflows only for entries near the float limit, then every entry is
        tested)."""
        expected = (self.num_envs, self.layout.k)
        if not isinstance(action, Tensor) or action.shape != expected:
            shape = tuple(action.shape) if isinstance(action, Tensor) else type(action)
            raise ValueError(f"action must have shape {expected} (num_envs, k), got {shape}")
        if not math.isfinite(action.sum()) and not torch.isfinite(action).all():
            raise ValueError("action contains non-finite values")
        return action.to(torch.float32).clamp(self.ACTION_LOW, self.ACTION_HIGH)

    def differentiable_step(self, u: Tensor, smoothing: float) -> tuple[Tensor, Tensor]:
        """One env step with autograd intact, for backpropagation through time.

        Advances the env's field and step counter like ``env.step`` (no reset at the horizon:
        call ``env.reset()`` first and take at most ``horizon`` steps), through the solver's
        differentiable path, so ``T_next`` and the reward are differentiable w.r.t. ``u`` and
        the field it started from.

        Args:
            u: ``(B, k)`` float32 action, already inside ``[ACTION_LOW, ACTION_HIGH]`` (it is
                not clipped: a clip would zero the gradient at the bounds).
            smoothing: > 0, the width of the surrogate reward's smoothed step functions (see
                the subclass's ``_advance``); the reward is exact where it is already smooth.

        Returns:
            ``T_next (B, H, W)`` and the SURROGATE reward ``(B, 1)``, both float32. The true
            reward of a policy is measured with the ordinary ``env.rollout`` (no grad).
        """
        expected = (self.num_envs, self.layout.k)
        if not isinstance(u, Tensor) or u.shape != expected or u.dtype != torch.float32:
            got = (tuple(u.shape), u.dtype) if isinstance(u, Tensor) else type(u)
            raise ValueError(f"u must be a float32 tensor of shape {expected}, got {got}")
        smoothing = check_number("smoothing", smoothing, gt=0)
        field, reward = self._advance(u, self.adapter(u), smoothing=smoothing)
        self._field = field
        self._steps.add_(1)
        return field, reward

    # ----------------------------------------------------------------- physics hooks
    def _flow(self, grid: Grid) -> FaceVelocity | None:
        """The airflow the solver advects with (full strength, unbatched); ``None``: none."""
        return None

    def _init_state(self) -> None:
        """Register the per-env episode state (buffers of batch size ``B``) and set
        ``EPISODE_DRAWS``; called at the end of ``__init__``."""
        raise NotImplementedError

    def _begin_episodes(self, idx: Tensor, uniforms: Tensor) -> Tensor:
        raise NotImplementedError

    def _advance(
        self, u: Tensor, source: Tensor, smoothing: float | None = None
    ) -> tuple[Tensor, Tensor]:
        """``u`` ``(B, k)`` clipped action, ``source = I(C, u)`` ``(B, H, W)`` (a fresh tensor
        that ``_advance`` may overwrite when ``smoothing is None``) -> ``(T_next (B, H, W),
        reward (B, 1))`` float32. ``smoothing=None``: the exact step and reward; a float > 0:
        autograd-safe ops (no in-place writes to tensors in the graph) and the smooth surrogate
        reward of that width."""
        raise NotImplementedError
