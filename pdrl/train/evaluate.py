"""Deterministic evaluation: fixed-seed episodes, no exploration noise."""

from __future__ import annotations

from typing import Literal, overload

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type


@overload
def evaluate(
    env: EnvBase, policy: TensorDictModuleBase, seed: int, *, return_rollout: Literal[False] = ...
) -> float: ...
@overload
def evaluate(
    env: EnvBase, policy: TensorDictModuleBase, seed: int, *, return_rollout: Literal[True]
) -> tuple[float, TensorDictBase]: ...
@torch.no_grad()
def evaluate(
    env: EnvBase, policy: TensorDictModuleBase, seed: int, *, return_rollout: bool = False
) -> float | tuple[float, TensorDictBase]:
    """Mean reward per step over ``env.num_envs`` episodes of ``env.horizon`` steps.

    The env is re-seeded with ``seed`` first, so every call sees the same initial conditions
    (episode ``i`` of the batch is env ``i``'s first episode under ``seed``); the policy runs
    under ``ExplorationType.DETERMINISTIC`` (noise modules are no-ops). Uses no global RNG.
    ``return_rollout=True`` also returns the rollout, batch ``(num_envs, horizon)``
    (``"observation"`` ``(..., H, W)`` and the policy's ``"action"`` ``(..., k)`` per step),
    e.g. for :func:`pdrl.train.diagnostics.credit_diagnostics`.
    """
    env.set_seed(seed)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        rollout = env.rollout(env.horizon, policy=policy, break_when_any_done=False)
    reward = rollout.get(("next", "reward"))
    if not bool(torch.isfinite(reward).all()):
        raise FloatingPointError(f"non-finite reward during evaluation (seed {seed})")
    score = float(reward.mean())
    return (score, rollout) if return_rollout else score
