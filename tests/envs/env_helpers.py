"""Helpers for the env tests: a fixed random action sequence and a manual rollout."""

import torch
from tensordict import TensorDict

#: (env name, action_dim) used where a test needs one small instance of each env.
SMALL = [("pde_model", 36), ("heat_invader", 25)]


def random_actions(env, steps: int, seed: int = 0) -> torch.Tensor:
    """``(steps, num_envs, k)`` uniform actions inside the env's bounds."""
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(steps, env.num_envs, env.action_dim, generator=g)
    return env.ACTION_LOW + (env.ACTION_HIGH - env.ACTION_LOW) * u


def run(env, actions: torch.Tensor) -> TensorDict:
    """Reset, then step ``actions`` with auto-reset; returns the stacked step outputs."""
    td = env.reset()
    out = []
    for u in actions:
        td["action"] = u
        step, td = env.step_and_maybe_reset(td)
        out.append(step["next"].clone())
    return torch.stack(out)
