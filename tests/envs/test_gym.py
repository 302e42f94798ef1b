"""The Gymnasium face of the envs: registration, spaces, Gymnasium's own checker, seeding,
truncation, the natively batched vector env, and Stable-Baselines3 training on it."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import pdrl.envs  # noqa: F401 - registers the ids
from pdrl.envs import make_env
from pdrl.envs.gym import GYM_IDS, PDRLVectorEnv

K = {"pdrl/PDEModel-v0": 9, "pdrl/HeatInvader-v0": 25}


@pytest.mark.parametrize("gym_id", sorted(GYM_IDS))
@pytest.mark.filterwarnings("ignore:.*(infinity|symmetric and normalized).*")
def test_gymnasium_env_checker_passes_and_spaces_are_the_papers(gym_id):
    env = gymnasium.make(gym_id, action_dim=K[gym_id], horizon=5)
    check_env(env.unwrapped)
    low, high = (-1.0, 1.0) if gym_id == "pdrl/PDEModel-v0" else (-0.5, 0.0)
    assert env.action_space.shape == (K[gym_id],)
    assert (env.action_space.low == low).all() and (env.action_space.high == high).all()
    obs, info = env.reset(seed=7)
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
    assert info["action_descriptors"].shape == (K[gym_id], 2)
    steps = 0
    while True:
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        steps += 1
        assert not terminated and isinstance(reward, float)
        if truncated:
            break
    assert steps == 5  # truncated at the horizon


@pytest.mark.parametrize("gym_id", sorted(GYM_IDS))
def test_reset_seed_reproduces_the_pdrl_env_episodes(gym_id):
    """(Heat Invader starts from T = 0: its episodes differ in the invaders, seen after steps.)"""
    name, k = GYM_IDS[gym_id], K[gym_id]
    env = gymnasium.make(gym_id, action_dim=k)
    action = env.action_space.low

    def episode(seed: int) -> np.ndarray:
        first, _ = env.reset(seed=seed)
        return np.stack([first] + [env.step(action)[0] for _ in range(3)])

    native = make_env(name, k, seed=11)
    td = native.reset()
    fields = [td["observation"][0].numpy()]
    for _ in range(3):
        td["action"] = torch.as_tensor(action).unsqueeze(0)
        td = native.step(td)["next"]
        fields.append(td["observation"][0].numpy())
    first = episode(11)
    assert np.array_equal(first, episode(11)) and not np.array_equal(first, episode(12))
    assert np.array_equal(first, np.stack(fields))


def test_make_vec_is_one_batched_env_whose_rows_are_the_single_envs():
    envs = gymnasium.make_vec("pdrl/PDEModel-v0", num_envs=4, action_dim=9, horizon=3)
    assert isinstance(envs, PDRLVectorEnv) and envs.env.num_envs == 4  # no subprocesses
    obs, _ = envs.reset(seed=5)
    assert obs.shape == (4, 3, 3)
    native = make_env("pde_model", 9, num_envs=4, seed=5, horizon=3)
    td = native.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, size=(3, 4, 9)).astype(np.float32)
    for t in range(3):
        obs, rewards, terminated, truncated, infos = envs.step(actions[t])
        td["action"] = torch.as_tensor(actions[t])
        step = native.step(td)["next"]
        np.testing.assert_array_equal(rewards, step["reward"][:, 0].numpy().astype(np.float64))
        td = step
    assert truncated.all() and not terminated.any()
    # same-step autoreset: the last fields in final_obs, the new episodes' first ones returned
    np.testing.assert_array_equal(infos["final_obs"], step["observation"].numpy())
    assert not np.array_equal(obs, infos["final_obs"])


def test_stable_baselines3_ddpg_trains_on_the_pde_model():
    sb3 = pytest.importorskip("stable_baselines3")
    env = gymnasium.make("pdrl/PDEModel-v0", action_dim=36, horizon=10)
    model = sb3.DDPG(
        "MlpPolicy",
        env,
        learning_starts=50,
        batch_size=32,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
        device="cpu",
    )
    model.learn(total_timesteps=300)
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (36,) and np.isfinite(action).all()
    assert ((action >= -1) & (action <= 1)).all()
    assert model.num_timesteps == 300
