"""Baseline controllers for the pdrl envs and a CLI that scores them.

Each controller is a TorchRL-style policy: ``policy(td) -> td`` writing ``"action"``
``(B, k)`` from ``"observation"`` ``(B, H, W)``, for ``env.rollout(..., policy=...)``.

- :class:`ConstantAction` — ``u_i = value`` for all actuators: ``zero_action(env)`` (do
  nothing) and ``max_cooling(env)`` (every actuator at the lower bound: ``-0.5`` on Heat
  Invader, ``-1`` on PDE Model).
- :class:`ProportionalController` — ``u_i = clip(-gain * (mean_{z in A_i} T(z) - setpoint))``,
  the region-mean temperature fed back through each actuator's own region (on Heat Invader
  ``u <= 0``, so it cools exactly the regions above the setpoint).
- :func:`best_constant` — the constant action value with the best mean reward on TUNING
  episodes (env seed ``seed + TUNING_SEED_OFFSET``), grid-searched in one batched rollout.

:func:`reference_scores` scores zero, best-constant and proportional control on the same
evaluation episodes as :func:`score` (the training run's evaluation, the numbers it is
compared with).

``python -m pdrl.baselines`` prints the mean reward per step (the paper's y axis) over a fixed
set of seeded episodes for each controller, env and paper action dimension.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torch import Tensor

from pdrl.envs import ENV_NAMES, ENVS, make_env
from pdrl.envs.base import FieldControlEnv
from pdrl.validation import check_int, check_number

#: Default proportional gains (ours), tuned on the default constants: PDE Model 10 (per unit
#: time; ``gain * dt = 0.5``, well inside the discrete stability limit ``gain * dt < 2``),
#: Heat Invader 2 (saturates at ``u = -0.5`` for region means above 0.25).
DEFAULT_GAINS = {"pde_model": 10.0, "heat_invader": 2.0}
PAPER_ACTION_DIMS = {"pde_model": (36, 100, 256), "heat_invader": (25, 50, 100, 200)}
#: The best constant is tuned on the episodes of env seed ``seed + TUNING_SEED_OFFSET``, not on
#: the evaluation episodes of ``seed``.
TUNING_SEED_OFFSET = 1
#: Number of evenly spaced candidate values in ``[ACTION_LOW, ACTION_HIGH]`` for the best constant.
CONSTANT_GRID_SIZE = 21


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
        self.env = env
        self.gain = check_number("gain", gain, ge=0)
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


class _ConstantGrid:
    """Policy for a batch of ``len(values) * episodes`` envs: env ``j * episodes + i`` holds
    ``values[j]`` on every actuator."""

    def __init__(self, env: FieldControlEnv, values: Tensor, episodes: int) -> None:
        per_env = values.to(env.device, torch.float32).repeat_interleave(episodes)
        self.action = per_env[:, None].expand(-1, env.action_dim).contiguous()

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        td.set("action", self.action)
        return td


def best_constant(
    name: str,
    action_dim: int,
    *,
    episodes: int,
    seed: int,
    device: str = "cpu",
    values: Sequence[float] | None = None,
    **env_constants,
) -> float:
    """The constant action value ``c`` (``u_i = c`` for all ``i``) with the best mean reward
    per step on ``episodes`` TUNING episodes (env seed ``seed + TUNING_SEED_OFFSET``).

    Every candidate runs on the same episodes, all in one batched rollout of
    ``len(values) * episodes`` envs; a tie goes to the first candidate.

    Args:
        values: the candidates (action units), default :data:`CONSTANT_GRID_SIZE` values evenly
            spanning ``[ACTION_LOW, ACTION_HIGH]``.
        env_constants: overrides of the env's constants (see :func:`pdrl.envs.make_env`).
    """
    episodes = check_int("episodes", episodes, low=1)
    low, high = ENVS[name].ACTION_LOW, ENVS[name].ACTION_HIGH
    if values is None:
        grid = torch.linspace(low, high, CONSTANT_GRID_SIZE, dtype=torch.float64)
    else:
        grid = torch.as_tensor(values, dtype=torch.float64).flatten()
        if grid.numel() == 0 or not bool(torch.isfinite(grid).all()):
            raise ValueError(
                f"values must be a non-empty sequence of finite numbers, got {values!r}"
            )
    env = make_env(
        name,
        action_dim,
        num_envs=grid.numel() * episodes,
        device=device,
        seed=seed + TUNING_SEED_OFFSET,
        **env_constants,
    )
    env.set_episode_period(episodes)
    rewards = mean_reward_per_step(env, _ConstantGrid(env, grid, episodes))
    return float(grid[int(rewards.view(-1, episodes).mean(-1).argmax())])


def reference_scores(
    name: str,
    action_dim: int,
    *,
    episodes: int,
    seed: int,
    device: str = "cpu",
    env_constants: dict | None = None,
) -> dict[str, float]:
    """Mean reward per step of the reference controllers on the evaluation episodes.

    The episodes are those :func:`score` scores for ``seed`` on an env
    of ``num_envs=episodes``: ``env.set_seed(seed)`` then one rollout of ``horizon`` steps.
    Keys: ``"zero"``, ``"best_constant"`` (tuned by :func:`best_constant` on other episodes),
    ``"proportional"`` (default gain) and ``"best_constant_value"`` (the chosen ``u``, action
    units). Uses no global RNG.
    """
    env_constants = dict(env_constants or {})
    value = best_constant(
        name, action_dim, episodes=episodes, seed=seed, device=device, **env_constants
    )
    env = make_env(name, action_dim, num_envs=episodes, device=device, seed=seed, **env_constants)
    policies = {
        "zero": zero_action(env),
        "best_constant": ConstantAction(env, value),
        "proportional": proportional(env),
    }
    scores = {label: score(env, policy, seed) for label, policy in policies.items()}
    scores["best_constant_value"] = value
    return scores


BASELINES = {"zero": zero_action, "max_cooling": max_cooling, "proportional": proportional}


@torch.no_grad()
def mean_reward_per_step(env: FieldControlEnv, policy) -> Tensor:
    """Run one episode in each of the env's ``num_envs`` slots from a fresh reset; returns the
    mean reward per step of each episode, ``(num_envs,)``.

    The same steps as ``env.rollout(env.horizon, policy)``, without stacking the trajectory
    (only the rewards are kept, so large batches stay cheap).
    """
    td = env.reset()
    total = torch.zeros(env.num_envs, device=env.device)
    for _ in range(env.horizon):
        td = env.step(policy(td))
        total += td.get(("next", "reward")).squeeze(-1)
        td = td.get("next")
    return total / env.horizon


def score(env: FieldControlEnv, policy, seed: int) -> float:
    """Mean reward per step of ``policy`` on the env's ``num_envs`` episodes of ``seed``.

    The episodes a training run evaluates on (``env.set_seed(seed)``, then one episode per env
    from a fresh reset); uses no global RNG.
    """
    env.set_seed(seed)
    return float(mean_reward_per_step(env, policy).mean())


def score_baselines(
    name: str, action_dim: int, episodes: int = 16, seed: int = 0, device: str = "cpu", **kw
) -> dict[str, Tensor]:
    """Per-episode mean reward per step of every baseline (:data:`BASELINES`, then
    ``"best_constant"``, tuned on other episodes by :func:`best_constant`) on ``episodes``
    seeded episodes (the same episodes for every controller)."""
    value = best_constant(name, action_dim, episodes=episodes, seed=seed, device=device, **kw)
    builders = {**BASELINES, "best_constant": lambda env: ConstantAction(env, value)}
    out = {}
    for label, build in builders.items():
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
    parser.add_argument(
        "--bptt",
        type=int,
        default=0,
        metavar="ITERATIONS",
        help="also train the BPTT reference (pdrl.bptt) for this many iterations and score it "
        "on the same episodes (minutes per row on a CPU; default 0: skip)",
    )
    args = parser.parse_args(argv)
    if args.bptt < 0:
        parser.error(f"--bptt must be >= 0, got {args.bptt}")
    print(f"mean reward per step, mean ± s.e. over {args.episodes} episodes, seed {args.seed}")
    labels = (*BASELINES, "best_constant")
    print(f"{'env':<13} {'k':>4} " + " ".join(f"{b:>16}" for b in labels))
    for name in args.env:
        for k in args.action_dim or PAPER_ACTION_DIMS[name]:
            scores = score_baselines(name, k, args.episodes, args.seed, args.device)
            cells = []
            for r in scores.values():
                se = r.std() / math.sqrt(len(r)) if len(r) > 1 else float("nan")
                cells.append(f"{r.mean():>8.4f} ± {se:.4f}")
            print(f"{name:<13} {k:>4} " + " ".join(f"{c:>16}" for c in cells))
            if args.bptt:
                from pdrl.bptt import train_bptt  # pdrl.bptt imports this module

                result = train_bptt(  # trained on other episodes than the scored ones
                    name,
                    k,
                    iterations=args.bptt,
                    seed=args.seed + TUNING_SEED_OFFSET,
                    eval_seed=args.seed,
                    eval_episodes=args.episodes,
                    device=args.device,
                    progress=False,
                )
                print(f"{'':<13} {k:>4}   bptt ({args.bptt} iterations): {result.score:.4f}")


if __name__ == "__main__":
    main()
