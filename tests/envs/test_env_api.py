"""TorchRL contract of both envs: specs, partial resets, seeding, batching, layouts, bad input."""

import dataclasses
from pathlib import Path

import pytest
import torch
import yaml
from env_helpers import SMALL, random_actions, run
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from pdrl.envs import (
    ENV_NAMES,
    ENVS,
    HeatInvaderEnv,
    HeatInvaderParams,
    PDEModelEnv,
    PDEModelParams,
    env_constants,
    make_env,
    make_params,
)
from pdrl.envs.actuators import layout_for, voronoi_layout
from pdrl.validation import InvalidValue

DEVICES = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("num_envs", [1, 3, 8])
@pytest.mark.parametrize(("name", "k"), [*SMALL, ("pde_model", 100), ("heat_invader", 200)])
def test_specs(name, k, num_envs, device):
    env = make_env(name, k, num_envs=num_envs, device=device, seed=0)
    check_env_specs(env)
    h, w = env.grid_shape
    assert env.batch_size == torch.Size([num_envs])
    assert env.action_dim == k and env.horizon == 50
    assert env.observation_spec["observation"].shape == (num_envs, h, w)
    assert env.observation_spec["action_descriptors"].shape == (num_envs, k, 2)
    assert env.action_spec.shape == (num_envs, k)
    low, high = (-1.0, 1.0) if name == "pde_model" else (-0.5, 0.0)
    assert (env.action_spec.space.low == low).all() and (env.action_spec.space.high == high).all()
    assert env.reward_spec.shape == (num_envs, 1)
    for key in ("done", "terminated", "truncated"):
        assert env.full_done_spec[key].shape == (num_envs, 1)
        assert env.full_done_spec[key].dtype == torch.bool
    td = env.reset()
    assert td["observation"].device.type == device
    torch.testing.assert_close(
        td["action_descriptors"][0].cpu(), layout_for(k, (h, w)).centres, rtol=0, atol=0
    )


@pytest.mark.parametrize(("name", "k"), SMALL)
def test_horizon_truncates_never_terminates(name, k):
    env = make_env(name, k, num_envs=2, seed=1, horizon=4)
    steps = run(env, random_actions(env, 9))
    truncated = steps["truncated"].squeeze(-1)[:, 0].tolist()
    assert truncated == [False, False, False, True] * 2 + [False]
    assert not steps["terminated"].any()
    assert torch.equal(steps["done"], steps["truncated"])


@pytest.mark.parametrize(("name", "k"), SMALL)
def test_partial_reset_touches_only_masked_envs(name, k):
    env, twin = (make_env(name, k, num_envs=4, seed=7) for _ in range(2))
    actions = random_actions(env, 10)
    last = run(env, actions[:6])[-1]
    run(twin, actions[:6])
    before = env.field.clone()
    mask = torch.tensor([True, False, True, False])
    td = env.reset(last.set("_reset", mask.unsqueeze(-1)))
    assert torch.equal(env.field[~mask], before[~mask])
    assert not torch.equal(env.field[mask], before[mask])
    assert torch.equal(td["observation"], env.field)
    # the untouched envs carry on exactly as if no reset had happened
    td["action"] = actions[6]
    twin_td = twin.step(TensorDict({"action": actions[6]}, batch_size=[4]))
    out = env.step(td)
    assert torch.equal(out["next", "observation"][~mask], twin_td["next", "observation"][~mask])
    assert torch.equal(out["next", "reward"][~mask], twin_td["next", "reward"][~mask])
    # the reset envs started their second episode: same as a lone env's second episode
    for i in mask.nonzero().flatten().tolist():
        lone = make_env(name, k, num_envs=1, seed=7, first_env_index=i)
        lone.reset()
        lone_td = lone.reset()
        assert torch.equal(td["observation"][i], lone_td["observation"][0])


@pytest.mark.parametrize(("name", "k"), SMALL)
def test_seeds_reproduce_and_differ(name, k):
    kw = {"num_envs": 3, "horizon": 5}
    actions = random_actions(make_env(name, k, seed=0, **kw), 12)
    a = run(make_env(name, k, seed=11, **kw), actions)
    b = run(make_env(name, k, seed=11, **kw), actions)
    c = run(make_env(name, k, seed=12, **kw), actions)
    assert (a == b).all()
    assert not torch.equal(a["observation"], c["observation"])
    # envs of one batch get different episodes, and so do successive episodes of one env
    assert not torch.equal(a["observation"][0, 0], a["observation"][0, 1])
    assert not torch.equal(a["observation"][0, 0], a["observation"][5, 0])
    # set_seed on a used env restarts the same streams
    env = make_env(name, k, seed=99, **kw)
    run(env, actions[:7])
    env.set_seed(11)
    assert (run(env, actions) == a).all()


@pytest.mark.parametrize(("name", "k"), SMALL)
def test_batched_equals_single_envs(name, k):
    batched = make_env(name, k, num_envs=4, seed=3, horizon=6)
    actions = random_actions(batched, 14)
    together = run(batched, actions)
    for i in range(4):
        alone = run(make_env(name, k, seed=3, horizon=6, first_env_index=i), actions[:, i : i + 1])
        assert (together[:, i : i + 1] == alone).all()


@pytest.mark.parametrize(("name", "k"), SMALL)
def test_group_seeds_make_each_group_the_batch_of_its_seed(name, k):
    """A seed population's env: group j of g envs is a g-env batch under set_seed(seeds[j])."""
    seeds, g = [5, 17, 5], 2
    together = make_env(name, k, num_envs=len(seeds) * g, horizon=4)
    actions = random_actions(together, 9)  # crosses two episode boundaries
    together.set_group_seeds(seeds)
    out = run(together, actions)
    for j, seed in enumerate(seeds):
        alone = make_env(name, k, num_envs=g, horizon=4)
        alone.set_seed(seed)
        rows = slice(j * g, (j + 1) * g)
        assert (out[:, rows] == run(alone, actions[:, rows])).all()
    assert not torch.equal(out["observation"][0, 0], out["observation"][0, 2])
    with pytest.raises(ValueError, match="length divides num_envs=6, got 4 seeds"):
        together.set_group_seeds([1, 2, 3, 4])


def test_set_layout_mid_life():
    env = make_env("heat_invader", 25, num_envs=2, seed=5)
    run(env, random_actions(env, 5))
    field = env.field.clone()
    moved = voronoi_layout(torch.tensor([[0.1, 0.1], [0.9, 0.2], [0.5, 0.5], [0.3, 0.8]]), (50, 50))
    for layout in (layout_for(50, (50, 50)), moved, layout_for(25, (50, 50))):
        env.set_layout(layout)
        assert env.action_dim == layout.k
        assert env.action_spec.shape == (2, layout.k)
        assert env.observation_spec["action_descriptors"].shape == (2, layout.k, 2)
        assert torch.equal(env.field, field)  # the room keeps its temperature
        td = env.step(TensorDict({"action": torch.full((2, layout.k), -0.1)}, batch_size=[2]))
        assert torch.equal(td["next", "action_descriptors"][1], layout.centres)
        check_env_specs(env)
        field = env.field.clone()
        with pytest.raises(ValueError, match=rf"shape \(2, {layout.k}\)"):
            env.step(TensorDict({"action": torch.zeros(2, layout.k + 1)}, batch_size=[2]))
    with pytest.raises(ValueError, match="grid"):
        env.set_layout(layout_for(25, (10, 10)))


def test_set_layout_moves_the_source():
    env = make_env("pde_model", 16, num_envs=1, seed=0, grid_size=8, action_cost=0.0)
    env.reset()
    layout = voronoi_layout(torch.tensor([[0.1, 0.1], [0.9, 0.9]]), (8, 8))
    env.set_layout(layout)
    source = env.adapter(torch.tensor([[1.0, -1.0]]))
    assert torch.equal(source[0], torch.where(layout.labels == 0, 1.0, -1.0))


@pytest.mark.parametrize(("name", "k"), SMALL)
def test_out_of_bound_actions_are_clipped(name, k):
    envs = [make_env(name, k, num_envs=2, seed=4) for _ in range(2)]
    for env in envs:
        env.reset()
    wild = torch.tensor([[5.0], [-5.0]]).expand(2, k)
    clipped = wild.clamp(envs[0].ACTION_LOW, envs[0].ACTION_HIGH)
    a = envs[0].step(TensorDict({"action": wild}, batch_size=[2]))["next"]
    b = envs[1].step(TensorDict({"action": clipped}, batch_size=[2]))["next"]
    assert (a == b).all()


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match=r"unknown env name 'cartpole'.*pde_model"):
        make_env("cartpole", 4)
    assert ENV_NAMES == ("pde_model", "heat_invader")
    with pytest.raises(ValueError, match="square action_dim"):
        make_env("pde_model", 50)
    with pytest.raises(ValueError, match="unsupported action_dim=53"):
        make_env("heat_invader", 53)
    with pytest.raises(TypeError, match=r"unknown constant\(s\) \['alpha'\].*diffusivity"):
        make_env("pde_model", 36, alpha=0.1)
    with pytest.raises(ValueError, match=r"^dt=-1 is invalid: must be a finite number > 0$"):
        make_env("heat_invader", 25, dt=-1)
    with pytest.raises(ValueError, match=r"^num_envs=0 is invalid: must be an integer >= 1$"):
        make_env("heat_invader", 25, num_envs=0)
    with pytest.raises(ValueError, match=r"^adapter='spline' is invalid: allowed values are"):
        make_env("heat_invader", 25, adapter="spline")
    env = make_env("heat_invader", 25, num_envs=2, seed=0)
    env.reset()
    with pytest.raises(ValueError, match=r"action must have shape \(2, 25\)"):
        env.step(TensorDict({"action": torch.zeros(2, 24)}, batch_size=[2]))
    with pytest.raises(ValueError, match="non-finite"):
        env.step(TensorDict({"action": torch.full((2, 25), float("nan"))}, batch_size=[2]))


@pytest.mark.parametrize(("name", "k"), SMALL)
def test_bad_solver_and_adapter_choices_raise(name, k):
    """The env names its own keys (not the solver's ``method``) and lists what is allowed."""
    with pytest.raises(
        ValueError,
        match=r"^solver_method='rk4' is invalid: allowed values are \['exponential', 'euler'\]$",
    ):
        make_env(name, k, solver_method="rk4")
    with pytest.raises(ValueError, match=r"^solver_method=None is invalid: allowed values are"):
        make_env(name, k, solver_method=None)
    with pytest.raises(
        ValueError,
        match=r"^adapter='spline' is invalid: allowed values are \['partition', 'gaussian'\]$",
    ):
        make_env(name, k, adapter="spline")


@pytest.mark.parametrize(
    ("name", "k", "overrides"),
    [
        ("heat_invader", 25, {}),  # exponential: advection sub-steps of the fan flow
        ("heat_invader", 25, {"solver_method": "euler"}),
        ("pde_model", 36, {"solver_method": "euler"}),  # diffusion sub-steps
    ],
)
def test_too_large_dt_fails_at_construction(name, k, overrides):
    with pytest.raises(ValueError, match=r"env step dt=10000\.0 .*sub-steps") as err:
        make_env(name, k, dt=1e4, **overrides)
    assert "solver_method=" in str(err.value)
    assert isinstance(err.value.__cause__, ValueError)  # the solver's own message is kept


def test_exponential_pde_model_takes_any_dt():
    """No flow, so the exponential method integrates any dt exactly in one step; a huge dt
    relaxes the field to the steady state of the constant source: -alpha lap T = S."""
    env = make_env("pde_model", 16, num_envs=1, seed=0, dt=1e4, action_cost=0.0)
    env.reset()
    u = torch.zeros(1, 16)
    first = env.step(TensorDict({"action": u}, batch_size=[1]))["next", "observation"]
    second = env.step(TensorDict({"action": u}, batch_size=[1]))["next", "observation"]
    torch.testing.assert_close(first, second, rtol=1e-4, atol=1e-6)
    assert env.solver.substeps == 1


def test_classes_exported():
    assert isinstance(make_env("pde_model", 36), PDEModelEnv)
    assert isinstance(make_env("heat_invader", 25), HeatInvaderEnv)


@pytest.mark.parametrize(("name", "k"), [("pde_model", 16), ("heat_invader", 50)])
def test_hydra_config_builds_the_env(name, k):
    """conf/env/<name>.yaml = name + every constant; the train code calls make_env with it."""
    cfg = yaml.safe_load((Path(__file__).parents[2] / f"conf/env/{name}.yaml").read_text())
    assert cfg.pop("name") == name
    assert set(cfg) == set(env_constants(name))
    env = make_env(name, k, num_envs=2, seed=0, **cfg)
    defaults = make_env(name, k, num_envs=2, seed=0)  # the yaml restates the defaults
    assert (run(env, random_actions(env, 3)) == run(defaults, random_actions(env, 3))).all()
    check_env_specs(env)


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a GPU")
@pytest.mark.parametrize("device", ["cuda", "cuda:1", "tpu", 3])
def test_an_unavailable_device_through_the_library_api_names_itself(device):
    """make_env checks the device as the CLI does (before: torch's raw assertion)."""
    with pytest.raises(ValueError, match=rf"device={device!r} is invalid"):
        make_env("pde_model", 36, device=device)


@pytest.mark.parametrize(("name", "k"), SMALL)
def test_params_object_is_the_env_constants(name, k):
    """make_env(**constants) builds the env's frozen Params; the class takes it directly."""
    cls = ENVS[name]
    assert env_constants(name) == tuple(f.name for f in dataclasses.fields(cls.Params))
    params = make_params(name, horizon=4, dt=1)
    assert type(params) is cls.Params and params.horizon == 4
    assert params.dt == 1.0 and isinstance(params.dt, float)  # checked numbers become floats
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.dt = 2.0
    direct = cls(k, 2, seed=3, params=params)
    assert direct.params is params and direct.horizon == 4
    actions = random_actions(direct, 6)
    assert (
        run(direct, actions) == run(make_env(name, k, 2, seed=3, horizon=4, dt=1), actions)
    ).all()
    assert cls(k).params == cls.Params()  # no params: the defaults
    other = HeatInvaderParams() if name == "pde_model" else PDEModelParams()
    with pytest.raises(TypeError, match=f"params must be a {cls.Params.__name__}"):
        cls(k, params=other)


def test_params_check_their_fields_naming_key_value_and_range():
    cases = [
        (lambda: PDEModelParams(bump_margin=0.5), "bump_margin=0.5", ">= 0 and < 0.5"),
        (lambda: PDEModelParams(grid_size=0), "grid_size=0", "an integer >= 1"),
        (lambda: HeatInvaderParams(grid_size=None), "grid_size=None", "an integer >= 1"),
        (lambda: HeatInvaderParams(adapter_sigma=0.0), "adapter_sigma=0.0", "> 0"),
        (lambda: HeatInvaderParams(min_invaders=3), "min_invaders=3", "max_invaders=2 must be >="),
        (lambda: PDEModelParams(bump_width_min=0.3), "bump_width_min=0.3", "bump_width_max=0.2"),
    ]
    for build, named, allowed in cases:
        with pytest.raises(InvalidValue) as info:
            build()
        assert str(info.value).startswith(f"{named} is invalid: ") and allowed in str(info.value)
    assert PDEModelParams(grid_size=None).grid_side(36) == 6  # the d x d grid of k = d^2
    assert PDEModelParams(grid_size=8).grid_side(16) == 8
    with pytest.raises(InvalidValue, match=r"^action_dim=17 is invalid: .*square action_dim d\*d"):
        PDEModelParams().grid_side(17)
