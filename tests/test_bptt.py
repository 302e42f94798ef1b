"""BPTT reference: differentiable env steps, exact rollout gradients, training improves."""

import json

import pytest
import torch

from pdrl.bptt import actor_spec, build_actor, main, surrogate_return, train_bptt
from pdrl.envs import make_env

TINY = ("model.hidden=16", "model.head_hidden=8")  # actor overrides


def tiny_env(name: str = "pde_model", **kw):
    """2 envs, 4 actuators, 3 steps (Heat Invader: 8 x 8 cells)."""
    constants = {"horizon": 3} if name == "pde_model" else {"horizon": 3, "grid_size": 8}
    return make_env(name, 4, num_envs=2, seed=0, **{**constants, **kw})


# per env: PDE Model any u in [-1, 1]; Heat Invader fan on (mean -0.375), fan off (-0.0875)
ACTIONS = {
    "pde_model": torch.tensor([[-0.9, 0.3, 0.7, -0.2], [0.5, -0.6, 0.1, 1.0]]),
    "heat_invader": torch.tensor([[-0.4, -0.3, -0.45, -0.35], [-0.1, 0.0, -0.2, -0.05]]),
}


@pytest.mark.parametrize("name", ["pde_model", "heat_invader"])
def test_differentiable_step_follows_the_exact_step(name):
    """Same fields, clock and fan as ``env.step``; as smoothing -> 0 the surrogate reward is
    the reward (Heat Invader: strong invaders, so cells do cross T*)."""
    kw = {"invader_amplitude": 30.0} if name == "heat_invader" else {}
    env, twin = tiny_env(name, **kw), tiny_env(name, **kw)
    u = ACTIONS[name]
    td = twin.reset()
    env.reset()
    crossed = 0.0
    for _ in range(env.horizon):
        td = twin.step(td.set("action", u.clone()))
        exact = td["next"]
        field, reward = env.differentiable_step(u.clone().requires_grad_(), smoothing=1e-6)
        assert field.requires_grad and reward.requires_grad and reward.shape == (2, 1)
        torch.testing.assert_close(field, exact["observation"], rtol=0, atol=1e-6)
        torch.testing.assert_close(reward, exact["reward"], rtol=0, atol=1e-6)
        assert torch.equal(env._steps, twin._steps)
        if name == "heat_invader":
            assert torch.equal(env._fan_on, exact["fan_on"].squeeze(-1))
            assert env._fan_on.tolist() == [True, False]
            crossed = max(crossed, float((exact["observation"].abs() > 0.5).float().mean()))
        td = exact
    assert name == "pde_model" or crossed > 0


def test_heat_invader_surrogate_prices_the_fan():
    """The fan cost's sigmoid gives the mean command a gradient toward switching it off."""
    grads = []
    for fan_cost in (0.0, 0.05):
        env = tiny_env("heat_invader", fan_cost=fan_cost)
        env.reset()
        u = torch.full((2, 4), -0.26, requires_grad=True)  # just past the threshold -0.25
        _, reward = env.differentiable_step(u, smoothing=0.05)
        assert bool(env._fan_on.all())
        grads.append(torch.autograd.grad(reward.sum(), u)[0])
    assert bool((grads[1] > grads[0]).all())  # less cooling: a cheaper fan


def test_differentiable_step_rejects_bad_arguments():
    env = tiny_env()
    env.reset()
    with pytest.raises(ValueError, match="u must be a float32 tensor of shape"):
        env.differentiable_step(torch.zeros(2, 5), 0.1)
    with pytest.raises(ValueError, match=r"smoothing=.* is invalid: must be a finite number > 0"):
        env.differentiable_step(torch.zeros(2, 4), 0.0)


@pytest.mark.parametrize("name", ["pde_model", "heat_invader"])
def test_rollout_gradient_matches_finite_differences(name):
    """Directional derivative of the return along a random parameter direction, float32.

    Heat Invader: the fan's threshold is moved far from the initial actor's mid-range command
    (the on/off switch is a jump the finite difference would straddle); the fan runs, so the
    gradient passes through the advection sub-steps.
    """
    env = tiny_env(name, **({"fan_threshold": 0.1} if name == "heat_invader" else {}))
    actor = build_actor(env, actor_spec(name, env.action_dim, TINY), seed=0, device="cpu")
    params = list(actor.parameters())
    gen = torch.Generator().manual_seed(1)
    direction = [torch.randn(p.shape, generator=gen) for p in params]

    def objective() -> torch.Tensor:
        env.set_seed(0)  # the same episodes every time
        return surrogate_return(env, actor.module, smoothing=0.2)

    grads = torch.autograd.grad(objective(), params)
    analytic = sum(float((g * d).sum()) for g, d in zip(grads, direction, strict=True))
    h = 1e-2
    values = []
    with torch.no_grad():
        for sign in (1.0, -1.0):
            for p, d in zip(params, direction, strict=True):
                p.add_(d, alpha=sign * h)
            values.append(float(objective()))
            for p, d in zip(params, direction, strict=True):
                p.sub_(d, alpha=sign * h)
    numeric = (values[0] - values[1]) / (2 * h)
    assert abs(analytic) > 1e-4
    assert numeric == pytest.approx(analytic, rel=2e-2)


def train_tiny(**kw):
    """15 iterations on a 10-step Heat Invader of 8 x 8 cells and 4 air conditioners (the
    initial actor's mid-range command sits at the fan threshold: fan and energy costs can be
    cut by learning)."""
    return train_bptt(
        "heat_invader",
        4,
        actor_overrides=TINY,
        iterations=15,
        batch_episodes=4,
        lr=1e-2,
        smoothing=0.05,
        seed=0,
        eval_episodes=4,
        env_constants={"horizon": 10, "grid_size": 8},
        progress=False,
        **kw,
    )


def test_training_improves_deterministically():
    first, second = train_tiny(), train_tiny()
    assert first.surrogate == second.surrogate and first.score == second.score
    assert len(first.surrogate) == 15 and first.iterations == 15
    assert first.score > first.initial_score + 0.01  # the true reward on the eval episodes


def test_training_leaves_the_global_rng_alone():
    state = torch.get_rng_state()
    train_tiny()
    assert torch.equal(state, torch.get_rng_state())


def test_train_bptt_rejects_bad_arguments():
    with pytest.raises(ValueError, match="seed must differ from eval_seed"):
        train_tiny(eval_seed=0)
    with pytest.raises(ValueError, match="iterations=0 is invalid: must be an integer >= 1"):
        train_bptt("pde_model", 4, actor_overrides=TINY, iterations=0, seed=0)


def test_cli_writes_the_summary(tmp_path, capsys):
    out = tmp_path / "sub" / "bptt.json"
    argv = ["--env", "pde_model", "--action-dim", "4", "--iterations", "2"]
    main([*argv, "--batch-episodes", "2", "--eval-episodes", "2", "--out", str(out)])
    summary = json.loads(out.read_text())
    assert summary["env"] == "pde_model" and summary["action_dim"] == 4
    assert summary["iterations"] == 2 and len(summary["surrogate"]) == 2
    assert set(summary["references"]) >= {"zero", "best_constant", "proportional"}
    assert "bptt" in capsys.readouterr().out
    assert [p.name for p in out.parent.iterdir()] == ["bptt.json"]  # no temporary file left
