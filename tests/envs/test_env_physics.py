"""Physics of the envs against their definitions: dynamics, rewards (eq. 2), fan, invaders."""

import math

import pytest
import torch
from env_helpers import random_actions
from tensordict import TensorDict

from pdrl.envs import make_env
from pdrl.envs.sources import gaussian_bumps, reflect_unit


def _step(env, u: torch.Tensor) -> TensorDict:
    return env.step(TensorDict({"action": u}, batch_size=env.batch_size))["next"]


def test_pde_model_step_and_reward():
    env = make_env("pde_model", 100, num_envs=3, seed=2)
    td = env.reset()
    # every episode's initial field and disturbance are smooth bumps with peak <= 1
    assert td["observation"].abs().max() <= 1.0 + 1e-6
    assert env.disturbance.abs().amax(dim=(-2, -1)).min() > 0.05
    assert env.disturbance.abs().max() <= 1.0 + 1e-6
    u = random_actions(env, 1)[0]
    field, disturbance = env.field.clone(), env.disturbance.clone()
    out = _step(env, u)
    expected = env.solver(field, disturbance + u.view(3, 10, 10), None)
    assert torch.equal(out["observation"], expected)  # one cell per actuator (d x d)
    reward = -expected.square().mean((-2, -1)) - 0.01 * u.square().mean(-1)
    torch.testing.assert_close(out["reward"].squeeze(-1), reward)
    assert torch.equal(env.disturbance, disturbance)  # stationary within the episode


def test_pde_model_cancelling_the_disturbance_steers_to_zero():
    """u = -S_o leaves pure diffusion with T = 0 walls: mean T^2 decays at least as fast as
    the slowest discrete Dirichlet mode, exp(-2 alpha lambda_1 t)."""
    env = make_env("pde_model", 36, num_envs=2, seed=0, action_cost=0.0)
    env.reset()
    energies = []
    for _ in range(30):
        energies.append(-_step(env, -env.disturbance.flatten(1))["reward"])
    energies = torch.cat(energies, -1)
    assert (energies[:, 1:] < energies[:, :-1]).all()
    dx = env.solver.grid.dx  # 1 / 6
    lambda_1 = 2 * (2 / dx**2) * (1 - math.cos(math.pi * dx))  # cell-centred, T = 0 on faces
    elapsed = (energies.shape[-1] - 1) * env.params.dt
    bound = math.exp(-2 * env.params.diffusivity * lambda_1 * elapsed)
    assert (energies[:, -1] <= energies[:, 0] * bound * (1 + 1e-4)).all()


def test_heat_invader_conserves_heat_and_rewards_eq2():
    """Insulated walls and a divergence-free fan: the total heat changes only by the sources."""
    env = make_env("heat_invader", 100, num_envs=4, seed=8)
    env.reset()
    for u in random_actions(env, 6, seed=1):
        centres, amplitudes = env.invaders(time_offset=0.5 * env.params.dt)
        heat = gaussian_bumps(env._x, env._y, centres, amplitudes, env.params.invader_width)
        before = env.field.double().mean((-2, -1))
        out = _step(env, u)
        gained = env.params.dt * (
            heat.double().mean((-2, -1)) + env.adapter(u).double().mean((-2, -1))
        )
        torch.testing.assert_close(
            env.field.double().mean((-2, -1)) - before, gained, atol=2e-6, rtol=1e-5
        )
        fan = (-u.mean(-1) > 0.25).float()
        discomfort = (out["observation"].abs() > 0.5).float().mean((-2, -1))
        reward = -(0.1 * u.abs().mean(-1) + 0.05 * fan) - discomfort
        torch.testing.assert_close(out["reward"].squeeze(-1), reward)
        assert torch.equal(out["fan_on"].squeeze(-1), fan.bool())


def test_fan_switches_on_above_half_of_max_cooling():
    env = make_env("heat_invader", 25, num_envs=3, seed=0)
    env.reset()
    u = torch.tensor([[-0.24], [-0.26], [-0.5]]).expand(3, 25)
    assert _step(env, u)["fan_on"].squeeze(-1).tolist() == [False, True, True]
    # the fan's circulation moves heat: same step with and without the fan differs
    field = env.field.clone()
    with_fan = env.solver(field, torch.zeros_like(field), torch.ones(3))
    without = env.solver(field, torch.zeros_like(field), torch.zeros(3))
    assert not torch.allclose(with_fan, without)


def test_invaders_move_straight_and_reflect():
    env = make_env("heat_invader", 25, num_envs=64, seed=3)
    env.reset()
    counts = (env._amplitude > 0).sum(-1)
    assert set(counts.tolist()) == {1, 2}
    assert ((env._amplitude == 0) | (env._amplitude == 3.0)).all()
    start, _ = env.invaders()
    assert ((start >= 0.15) & (start <= 0.85)).all()
    dt = 0.05
    path = torch.stack([env.invaders(time_offset=n * dt)[0] for n in range(400)])  # (T, B, M, 2)
    assert ((path >= 0) & (path <= 1)).all()
    speed = (path[1:] - path[:-1]).norm(dim=-1) / dt
    straight = speed[(speed - 0.1).abs() < 1e-4]
    assert straight.numel() > 0.9 * speed.numel()  # constant speed except at a reflection
    assert (speed <= 0.1 + 1e-4).all()
    # the clock advances with the env steps
    env.step(TensorDict({"action": torch.zeros(64, 25)}, batch_size=[64]))
    torch.testing.assert_close(env.invaders()[0], path[2])  # 1 step = 0.1 = 2 x dt


def test_reflect_unit_is_a_triangle_wave():
    s = torch.tensor([0.3, 1.2, -0.2, 2.7, 4.0, 1.0])
    torch.testing.assert_close(reflect_unit(s), torch.tensor([0.3, 0.8, 0.2, 0.7, 0.0, 1.0]))


def test_gaussian_bumps_match_the_formula():
    x = torch.linspace(0, 1, 7)
    y = torch.linspace(0, 1, 5)
    c = torch.tensor([[[0.3, 0.6], [0.8, 0.1]]])
    a = torch.tensor([[1.5, -0.5]])
    w = torch.tensor([[0.2, 0.1]])
    yy, xx = torch.meshgrid(y, x, indexing="ij")
    expected = sum(
        a[0, m] * torch.exp(-((xx - c[0, m, 0]) ** 2 + (yy - c[0, m, 1]) ** 2) / (2 * w[0, m] ** 2))
        for m in range(2)
    )
    torch.testing.assert_close(gaussian_bumps(x, y, c, a, w)[0], expected)


@pytest.mark.parametrize("adapter", ["partition", "gaussian"])
def test_gaussian_adapter_env_runs(adapter):
    env = make_env("heat_invader", 50, num_envs=2, seed=0, adapter=adapter, adapter_sigma=0.08)
    env.reset()
    out = _step(env, torch.full((2, 50), -0.2))
    assert torch.isfinite(out["observation"]).all()
    # a uniform command cools uniformly under both (normalised) adapters
    torch.testing.assert_close(
        env.adapter(torch.full((1, 50), -0.2)), torch.full((1, 50, 50), -0.2)
    )
    assert ((out["reward"] <= 0) & (out["reward"] >= -1.1)).all()  # eq. 2 is in [-1.1, 0]
