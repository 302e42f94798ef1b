"""The three actors (joint, separate, descriptor) of every registered algorithm: shapes and
bounds, descriptor equivariance, any-k evaluation, ensemble independence (zero
cross-gradients), equality with a Python loop of separate networks, and the registry's actor
kinds and settings matching the actor builders."""

from __future__ import annotations

import dataclasses
import inspect
import re

import pytest
import torch
from agent_helpers import small_actor, small_model
from tensordict import TensorDict
from torchrl.data import Bounded

from pdrl.agents import (
    DescriptorActor,
    SharedInputEnsemble,
    make_actor,
    make_critic,
    make_encoder,
)
from pdrl.agents.actors import DescriptorFeatures
from pdrl.agents.encoders import CNNEncoder, MLPEncoder, resolve_encoder_kind
from pdrl.agents.factory import ACTORS
from pdrl.algorithms import ALGO_NAMES, ALGORITHMS
from pdrl.config import compose_spec
from pdrl.envs import make_env
from pdrl.envs.actuators import layout_for

# (env, k, field shape, bounds): every action dimension of the paper's Figures 1 and 2
PAPER_DIMS = [
    ("pde_model", 36, (6, 6), (-1.0, 1.0)),
    ("pde_model", 100, (10, 10), (-1.0, 1.0)),
    ("pde_model", 256, (16, 16), (-1.0, 1.0)),
    ("heat_invader", 25, (50, 50), (-0.5, 0.0)),
    ("heat_invader", 50, (50, 50), (-0.5, 0.0)),
    ("heat_invader", 100, (50, 50), (-0.5, 0.0)),
    ("heat_invader", 200, (50, 50), (-0.5, 0.0)),
]


def _td(field_shape, k, batch=3, scale=1.0, seed=0):
    g = torch.Generator().manual_seed(seed)
    return TensorDict(
        {
            "observation": scale * torch.randn(batch, *field_shape, generator=g),
            "action_descriptors": torch.rand(k, 2, generator=g).expand(batch, k, 2),
        },
        [batch],
    )


@pytest.mark.parametrize("algo", ALGO_NAMES)
@pytest.mark.parametrize(("env", "k", "field_shape", "bounds"), PAPER_DIMS)
def test_actor_shape_and_bounds_for_every_paper_dim(algo, env, k, field_shape, bounds):
    low, high = bounds
    spec = Bounded(low, high, shape=(1, k))
    actor = small_actor(algo, field_shape, spec)
    for scale in (1.0, 1e4):  # 1e4 saturates the tanh: outputs must still stay in the box
        td = actor(_td(field_shape, k, scale=scale))
        action = td["action"]
        assert action.shape == (3, k)
        assert bool(((action >= low) & (action <= high)).all())
        assert spec[0].is_in(action[0])


def test_untrained_actor_starts_near_the_middle_of_the_box():
    spec = Bounded(-0.5, 0.0, shape=(25,))
    for algo in ALGO_NAMES:
        action = small_actor(algo, (50, 50), spec)(_td((50, 50), 25))["action"]
        assert torch.allclose(action, torch.full_like(action, -0.25), atol=0.01)


def test_descriptor_actor_is_permutation_equivariant():
    torch.manual_seed(0)
    actor = small_actor("descriptor", (6, 6), Bounded(-1.0, 1.0, shape=(36,)))
    td = _td((6, 6), 36, batch=4)
    perm = torch.randperm(36)
    permuted = td.clone()
    permuted["action_descriptors"] = td["action_descriptors"][:, perm]
    out, out_perm = actor(td.clone())["action"], actor(permuted)["action"]
    torch.testing.assert_close(out_perm, out[:, perm], rtol=0, atol=1e-6)


def test_descriptor_actor_batched_distinct_descriptors_match_one_by_one():
    torch.manual_seed(0)
    actor = small_actor("descriptor", (6, 6), Bounded(-1.0, 1.0, shape=(36,)))
    obs, desc = torch.randn(3, 6, 6), torch.rand(3, 36, 2)  # a different layout per element
    batched = actor.module(obs, desc)
    single = torch.cat([actor.module(obs[i : i + 1], desc[i : i + 1]) for i in range(3)])
    torch.testing.assert_close(batched, single, rtol=0, atol=1e-6)


def test_descriptor_actor_runs_on_another_layout_without_retraining():
    torch.manual_seed(0)
    env = make_env("heat_invader", 25, num_envs=2, seed=0)
    actor = small_actor("descriptor", (50, 50), env.action_spec)
    before = {k: v.clone() for k, v in actor.state_dict().items()}
    with torch.no_grad():
        assert env.rollout(3, actor)["action"].shape == (2, 3, 25)
        env.set_layout(layout_for(100, env.layout.grid_shape))
        rollout = env.rollout(3, actor)
    assert rollout["action"].shape == (2, 3, 100)
    assert env.action_spec.is_in(rollout["action"][:, 0])
    assert all(torch.equal(before[k], v) for k, v in actor.state_dict().items())


@pytest.mark.parametrize("kind", ["joint", "separate"])
def test_fixed_k_actors_reject_a_layout_of_another_size(kind):
    actor = small_actor(kind, (50, 50), Bounded(-0.5, 0.0, shape=(25,)))
    env = make_env("heat_invader", 100, seed=0)
    with pytest.raises(ValueError, match="action must have shape"):
        env.rollout(1, actor)


def test_ensemble_gradient_of_action_i_wrt_network_j_is_zero():
    torch.manual_seed(0)
    k, h, m = 7, 5, 3
    ens = SharedInputEnsemble(h, m, k)
    x = torch.randn(4, h)
    for i in range(k):
        grads = torch.autograd.grad(ens(x)[:, i].sum(), list(ens.parameters()))
        w1, b1, w2, b2 = grads
        others = [j for j in range(k) if j != i]
        for g in (w1[:, others], b1[others], w2[others], b2[others]):
            assert torch.count_nonzero(g) == 0
        assert torch.count_nonzero(w1[:, i]) > 0 and torch.count_nonzero(w2[i]) > 0


def test_sep_actor_action_i_depends_only_on_head_i():
    torch.manual_seed(0)
    actor = small_actor("separate", (6, 6), Bounded(-1.0, 1.0, shape=(36,))).module
    obs = torch.randn(2, 6, 6)
    heads = actor.heads
    out = actor(obs)
    g = torch.autograd.grad(out[:, 5].sum(), [heads.weight1, heads.weight2, heads.bias2])
    assert torch.count_nonzero(g[0][:, torch.arange(36) != 5]) == 0
    assert torch.count_nonzero(g[1][torch.arange(36) != 5]) == 0
    assert torch.count_nonzero(g[2][torch.arange(36) != 5]) == 0


def test_ensemble_equals_a_python_loop_of_separate_networks():
    torch.manual_seed(0)
    ens = SharedInputEnsemble(12, 6, 20)
    x = torch.randn(5, 12)
    loop = torch.cat([ens.member(i)(x) for i in range(20)], dim=-1)
    torch.testing.assert_close(ens(x), loop, rtol=1e-5, atol=1e-6)


def test_encoder_auto_choice_and_shapes():
    assert resolve_encoder_kind("auto", (16, 16)) == "mlp"
    assert resolve_encoder_kind("auto", (50, 50)) == "cnn"
    assert isinstance(make_encoder("auto", (2, 2), 8), MLPEncoder)
    cnn = make_encoder("auto", (50, 50), 8)
    assert isinstance(cnn, CNNEncoder)
    assert cnn(torch.randn(2, 3, 50, 50)).shape == (2, 3, 8)  # any leading batch dims
    with pytest.raises(ValueError, match="model.encoder='conv'"):
        make_encoder("conv", (6, 6), 8)
    with pytest.raises(ValueError, match="spatial shape"):
        cnn(torch.randn(2, 40, 40))


def test_descriptor_actor_rejects_non_uniform_bounds_and_bad_features():
    enc = make_encoder("mlp", (3, 3), 8)
    with pytest.raises(ValueError, match="same action bounds"):
        DescriptorActor(enc, 2, 4, torch.tensor([-1.0, 0.0]), torch.tensor([1.0, 2.0]))
    with pytest.raises(ValueError, match="descriptor_features='sine'"):
        DescriptorFeatures(2, "sine")
    assert DescriptorFeatures(2, "fourier", 3)(torch.rand(5, 2)).shape == (5, 14)


def test_unknown_actor_kind_is_rejected():
    # make_actor takes the actor kind (ALGORITHMS[name].actor), not an algorithm name
    message = "actor kind 'td3' is not one of ['joint', 'separate', 'descriptor']"
    with pytest.raises(ValueError, match=re.escape(message)):
        make_actor("td3", (3, 3), Bounded(-1.0, 1.0, shape=(9,)), small_model())


def _builder_settings(kind: str) -> set[str]:
    """The keyword-only parameters of the builder of actor ``kind``: its settings."""
    parameters = inspect.signature(ACTORS[kind]).parameters.values()
    return {p.name for p in parameters if p.kind is inspect.Parameter.KEYWORD_ONLY}


@pytest.mark.parametrize("name", ALGO_NAMES)
def test_every_algorithm_has_a_known_actor_kind_whose_builder_takes_its_actor_settings(name):
    entry = ALGORITHMS[name]
    assert entry.actor in ACTORS
    declared = {f.name for f in dataclasses.fields(entry.config) if f.metadata.get("actor")}
    assert declared == _builder_settings(entry.actor)
    # the training config of the algorithm: its actor_settings() build its actor
    spec = compose_spec(f"algo={name}", "logger=none")
    assert type(spec.algo) is entry.config
    settings = spec.algo.actor_settings()
    assert set(settings) == _builder_settings(entry.actor)
    actor = make_actor(entry.actor, (6, 6), Bounded(-1.0, 1.0, shape=(36,)), spec.model, **settings)
    assert actor(_td((6, 6), 36))["action"].shape == (3, 36)


def test_concat_critic_shape_and_action_normalisation():
    spec = Bounded(-0.5, 0.0, shape=(25,))
    critic = make_critic((50, 50), spec, small_model(critic="concat"))
    td = _td((50, 50), 25, batch=4)
    td["action"] = torch.full((4, 25), -0.25)
    assert critic(td)["state_action_value"].shape == (4, 1)
    torch.testing.assert_close(critic.module.normalise.mid, torch.full((25,), -0.25))
    torch.testing.assert_close(critic.module.normalise.half_range, torch.full((25,), 0.25))
