"""The pdrl envs as Gymnasium environments: ``pdrl/PDEModel-v0`` and ``pdrl/HeatInvader-v0``.

``import pdrl.envs`` registers both ids, so::

    env = gymnasium.make("pdrl/HeatInvader-v0", action_dim=100)             # one env
    envs = gymnasium.make_vec("pdrl/PDEModel-v0", num_envs=16, action_dim=36)  # a vector env

take the env's keyword constants (``conf/env/<name>.yaml``) as keyword arguments too. The
vector env is one natively batched pdrl env (:class:`PDRLVectorEnv`): one solver call per step
for all envs, no subprocesses and no Python loop over envs.

Spaces. Observation: ``Box(-inf, inf, (H, W), float32)``, the temperature field. Action:
``Box(low, high, (k,), float32)`` with the paper's bounds (``[-1, 1]`` on PDE Model,
``[-0.5, 0]`` on Heat Invader); out-of-bound actions are clipped by the env. The action
descriptors (the ``(k, 2)`` actuator centres, constant for a layout) and Heat Invader's fan
switch are not part of the observation: they are in ``info`` (``"action_descriptors"``,
``"fan_on"``), so a standard agent sees the field only. Episodes are truncated at the horizon
(``truncated=True``); ``terminated`` is always False. ``reset(seed=s)`` reproduces the episodes
of a pdrl env seeded with ``s`` (later resets without a seed continue that stream).

The vector env resets every env in the same step it truncates (Gymnasium's ``SAME_STEP``
autoreset): that step returns the new episodes' first observations, with the last ones in
``infos["final_obs"]`` (and ``infos["final_info"]``). All envs share the horizon, so they
truncate together.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from tensordict import TensorDict

from pdrl.envs.base import FieldControlEnv

GYM_IDS = {"pdrl/PDEModel-v0": "pde_model", "pdrl/HeatInvader-v0": "heat_invader"}
"""Registered Gymnasium id -> pdrl env name."""
INFO_KEYS = ("action_descriptors", "fan_on")
"""Observation keys of the pdrl env passed in ``info`` (those the env has)."""


def _spaces(env: FieldControlEnv) -> tuple[spaces.Box, spaces.Box]:
    obs = spaces.Box(-np.inf, np.inf, shape=tuple(env.grid_shape), dtype=np.float32)
    k = env.action_dim
    act = spaces.Box(env.ACTION_LOW, env.ACTION_HIGH, shape=(k,), dtype=np.float32)
    return obs, act


def _info(td: TensorDict) -> dict[str, np.ndarray]:
    return {key: td.get(key).cpu().numpy() for key in INFO_KEYS if key in td}


class PDRLGymEnv(gymnasium.Env):
    """One pdrl env (``name``: ``pde_model`` | ``heat_invader``) as a ``gymnasium.Env``."""

    metadata = {"render_modes": []}

    def __init__(self, name: str, action_dim: int, device: str = "cpu", **constants: Any) -> None:
        from pdrl.envs import make_env

        self.env = make_env(name, action_dim, num_envs=1, device=device, seed=0, **constants)
        self.observation_space, self.action_space = _spaces(self.env)
        self._td: TensorDict | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.env.set_seed(int(seed))
        self._td = self.env.reset()
        return self._td.get("observation")[0].cpu().numpy(), {
            k: v[0] for k, v in _info(self._td).items()
        }

    def step(self, action):
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        u = torch.as_tensor(np.asarray(action, dtype=np.float32), device=self.env.device)
        self._td.set("action", u.reshape(1, -1))
        out = self.env.step(self._td).get("next")
        self._td = out
        obs = out.get("observation")[0].cpu().numpy()
        reward = float(out.get("reward")[0, 0])
        truncated = bool(out.get("truncated")[0, 0])
        return obs, reward, False, truncated, {k: v[0] for k, v in _info(out).items()}


class PDRLVectorEnv(VectorEnv):
    """``num_envs`` pdrl envs as one natively batched ``gymnasium.vector.VectorEnv``."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self, name: str, action_dim: int, num_envs: int = 1, device: str = "cpu", **constants: Any
    ) -> None:
        from pdrl.envs import make_env

        self.env = make_env(name, action_dim, num_envs=num_envs, device=device, seed=0, **constants)
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _spaces(self.env)
        self.observation_space = spaces.Box(
            -np.inf, np.inf, shape=(num_envs, *self.env.grid_shape), dtype=np.float32
        )
        self.action_space = spaces.Box(
            self.env.ACTION_LOW,
            self.env.ACTION_HIGH,
            shape=(num_envs, action_dim),
            dtype=np.float32,
        )
        self._td: TensorDict | None = None

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if isinstance(seed, list | tuple):
            seed = seed[0]  # the batch draws its envs' episodes from one seed
        super().reset(seed=seed)
        if seed is not None:
            self.env.set_seed(int(seed))
        self._td = self.env.reset()
        return self._td.get("observation").cpu().numpy(), _info(self._td)

    def step(self, actions):
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        u = torch.as_tensor(np.asarray(actions, dtype=np.float32), device=self.env.device)
        self._td.set("action", u.reshape(self.num_envs, -1))
        out = self.env.step(self._td).get("next")
        obs = out.get("observation").cpu().numpy()
        rewards = out.get("reward")[:, 0].cpu().numpy().astype(np.float64)
        truncated = out.get("truncated")[:, 0].cpu().numpy()
        terminated = np.zeros_like(truncated)
        infos = _info(out)
        if truncated.any():  # SAME_STEP autoreset of the finished envs
            mask = out.get("truncated").clone()
            reset = self.env.reset(TensorDict({"_reset": mask}, batch_size=[self.num_envs]))
            infos = {**_info(reset), "final_obs": obs, "final_info": infos, "_final_obs": truncated}
            obs = reset.get("observation").cpu().numpy()
            out = reset
        self._td = out
        return obs, rewards, terminated, truncated, infos


def register_envs() -> None:
    """Register :data:`GYM_IDS` with Gymnasium (done by ``import pdrl.envs``; idempotent)."""
    for gym_id, name in GYM_IDS.items():
        if gym_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=gym_id,
            entry_point="pdrl.envs.gym:PDRLGymEnv",
            vector_entry_point="pdrl.envs.gym:PDRLVectorEnv",
            kwargs={"name": name, "action_dim": 36 if name == "pde_model" else 25},
            disable_env_checker=True,  # check_env passes (tests); skip the per-step checker
        )
