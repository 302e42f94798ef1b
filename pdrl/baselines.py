"""Baseline controllers for the pdrl envs and a CLI that scores them.

Each controller is a TorchRL-style policy: ``policy(td) -> td`` writing ``"action"``
``(B, k)`` from ``"observation"`` ``(B, H, W)``, for ``env.rollout(..., policy=...)``.

- :class:`ConstantAction` — ``u_i = value`` for all actuators: ``zero_action(env)`` (do
  nothing) and ``max_cooling(env)`` (every actuator at the lower bound: ``-0.5`` on Heat
  Invader, ``-1`` on PDE Model).
- :class:`ProportionalController` — ``u_i = clip(-gain * (mean_{z in A_i} T(z) - setpoint))``,
  the region-mean temperature fed back through each actuator's own region (on Heat Invader
  ``u <= 0``, so it cools exactly the regions above the setpoint).

``python -m pdrl.baselines`` prints the mean reward per step (the paper's y axis) over a fixed
set of seeded episodes for each controller, env and paper action dimension.
"""

from __future__ import annotations

import argparse
import math

import torch
from tensordict import TensorDictBase
from torch import Tensor

from pdrl.envs import ENV_NAMES, ENVS, make_env
from pdrl.envs.base import FieldControlEnv

#: Default proportional gains (ours), tuned on the default constants: PDE Model 10 (per unit
#: time; ``gain * dt = 0.5``, well inside the discrete stability limit ``gain * dt < 2``),
#: Heat Invader 2 (saturates at ``u = -0.5`` for region means above 0.25).
DEFAULT_GAINS = {"pde_model": 10.0, "heat_invader": 2.0}
PAPER_ACTION_DIMS = {"pde_model": (36, 100, 256), "heat_invader": (25, 50, 100, 200)}


def region_means(field: Tensor, labels: Tensor, k: int) -> Tensor:
    """Mean of ``field`` ``(B, H, W)`` over each of the ``k`` regions given by ``labels``
    (``(H*W,)`` region index per cell) -> ``(B, k)``."""
    sums = field.new_zeros(field.shape[0], k).index_add_(1, labels, field.flatten(1))
    counts = torch.bincount(labels, minlength=k).to(field.dtype)
    return sums / counts


class ConstantAction:
    """Policy ``u_i = value`` for every actuator (clipped by the env like any action)."""

    def __init__(self, env: FieldControlEnv, value: float) -> None:
        self.env = env
        self.value = float(value)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        shape = (*td.batch_size, self.env.action_dim)
        td.set("action", torch.full(shape, self.value, device=td.device))
        return td


def zero_action(env: FieldControlEnv) -> ConstantAction:
    """Do nothing: ``u = 0``."""
    return ConstantAction(env, 0.0)


def max_cooling(env: FieldControlEnv) -> ConstantAction:
    """Every actuator at its lower bound (full cooling on Heat Invader)."""
    return ConstantAction(env, env.ACTION_LOW)


class ProportionalController:
    """``u_i = clip(-gain * (mean_{A_i} T - setpoint), low, high)`` on the env's current layout
    (it follows ``env.set_layout``)."""

    def __init__(self, env: FieldControlEnv, gain: float, setpoint: float = 0.0) -> None:
        if not math.isfinite(gain) or gain < 0:
            raise ValueError(f"gain must be a finite number >= 0, got {gain!r}")
        self.env = env
        self.gain = float(gain)
        self.setpoint = float(setpoint)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        field = td.get("observation")
        layout = self.env.layout
        labels = layout.labels.flatten().to(field.device)
        error = region_means(field, labels, layout.k) - self.setpoint
        action = (-self.gain * error).clamp(self.env.ACTION_LOW, self.env.ACTION_HIGH)
        td.set("action", action)
        return td


def proportional(env: FieldControlEnv, gain: float | None = None) -> ProportionalController:
    """The proportional controller with the env's default gain (:data:`DEFAULT_GAINS`)."""
    if gain is None:
        gain = next(DEFAULT_GAINS[n] for n, cls in ENVS.items() if isinstance(env, cls))
    return ProportionalController(env, gain)


BASELINES = {"zero": zero_action, "max_cooling": max_cooling, "proportional": proportional}


@torch.no_grad()
def mean_reward_per_step(env: FieldControlEnv, policy) -> Tensor:
    """Run one episode in each of the env's ``num_envs`` slots from a fresh reset; returns the
    mean reward per step of each episode, ``(num_envs,)``."""
    td = env.rollout(env.horizon, policy, auto_reset=True, break_when_any_done=False)
    return td.get(("next", "reward")).mean(dim=(-2, -1))


def evaluate(
    name: str, action_dim: int, episodes: int = 16, seed: int = 0, device: str = "cpu", **kw
) -> dict[str, Tensor]:
    """Per-episode mean reward per step of every baseline on ``episodes`` seeded episodes
    (the same episodes for every controller)."""
    out = {}
    for label, build in BASELINES.items():
        env = make_env(name, action_dim, num_envs=episodes, device=device, seed=seed, **kw)
        out[label] = mean_reward_per_step(env, build(env)).cpu()
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", choices=ENV_NAMES, nargs="*", default=list(ENV_NAMES))
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default="cpu")
    parser.add_argument(
        "--action-dim", type=int, nargs="*", default=None, help="default: the paper's dims"
    )
    args = parser.parse_args(argv)
    print(f"mean reward per step, mean ± s.e. over {args.episodes} episodes, seed {args.seed}")
    print(f"{'env':<13} {'k':>4} " + " ".join(f"{b:>16}" for b in BASELINES))
    for name in args.env:
        for k in args.action_dim or PAPER_ACTION_DIMS[name]:
            scores = evaluate(name, k, args.episodes, args.seed, args.device)
            cells = []
            for r in scores.values():
                se = r.std() / math.sqrt(len(r)) if len(r) > 1 else float("nan")
                cells.append(f"{r.mean():>8.4f} ± {se:.4f}")
            print(f"{name:<13} {k:>4} " + " ".join(f"{c:>16}" for c in cells))


if __name__ == "__main__":
    main()
