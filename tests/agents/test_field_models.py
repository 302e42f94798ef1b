"""The field critic and the descriptor actor's local read-out: shapes, the action seen as a
field through the env's adapter, locality, any-k evaluation, the bilinear read-out, where
every actor starts, and the ``actor.pt`` round trip."""

from __future__ import annotations

import pytest
import torch
from agent_helpers import small_actor, small_model
from torchrl.data import Bounded

from pdrl.agents import make_actor, make_critic
from pdrl.agents.actors import ActionScaler, _sample_at, bilinear_weights, centre_cells
from pdrl.agents.encoders import FieldFeatureMap
from pdrl.algorithms import ALGO_NAMES
from pdrl.config import compose_spec
from pdrl.envs import make_env
from pdrl.envs.actuators import grid_layout, make_adapter

SMALL = small_model(critic_channels=4)
LOCAL = {"local_channels": 4}  # the descriptor actor's local read-out


@pytest.mark.parametrize(("env_name", "k"), [("pde_model", 36), ("heat_invader", 200)])
def test_field_critic_shapes_and_grad_reaches_every_actuator(env_name, k):
    env = make_env(env_name, k)
    field_shape = tuple(env.observation_spec["observation"].shape[-2:])
    cfg = small_model(critic_channels=16)  # conf/config.yaml's critic width
    critic = make_critic(field_shape, env.action_spec, cfg, action_field=env.adapter).module
    torch.manual_seed(0)
    obs = torch.randn(3, *field_shape)
    u = (env.ACTION_LOW + (env.ACTION_HIGH - env.ACTION_LOW) * torch.rand(3, k)).requires_grad_()
    q = critic(obs, u)
    assert q.shape == (3, 1)
    q.sum().backward()
    assert bool((u.grad != 0).all()), "every actuator's value must reach Q"
    assert critic(obs.unsqueeze(0), u.detach().unsqueeze(0)).shape == (1, 3, 1)


def test_field_critic_sees_the_action_through_the_adapter():
    """Two actions that the adapter maps to the same source field get the same Q."""
    layout = grid_layout(2, 2, (4, 4))
    adapter = make_adapter("partition", layout)
    spec = Bounded(-1.0, 1.0, shape=(4,))
    torch.manual_seed(0)
    critic = make_critic((4, 4), spec, SMALL, action_field=adapter).module
    obs = torch.randn(2, 4, 4)
    u = torch.rand(2, 4) * 2 - 1
    # the critic owns a copy of the adapter: changing the env's adapter afterwards is harmless
    adapter.labels.zero_()
    a = critic.action_field(u)
    direct = critic.features(torch.stack([obs, a, obs * a], dim=1))
    assert direct.shape == (2, 4, 4, 4)
    assert torch.equal(critic(obs, u), critic(obs.clone(), u.clone()))
    field = critic.action_field(u)
    assert torch.equal(field[:, :2, :2], u[:, :1, None].expand(2, 2, 2))


def test_field_critic_needs_the_adapter_and_a_known_kind():
    spec = Bounded(-1.0, 1.0, shape=(4,))
    with pytest.raises(ValueError, match="needs the env's adapter"):
        make_critic((2, 2), spec, SMALL)
    with pytest.raises(ValueError, match="model.critic='mlp'"):
        make_critic((2, 2), spec, small_model(critic="mlp"))


def test_feature_map_is_local():
    """A change of the field in one corner leaves the features far from it unchanged."""
    torch.manual_seed(0)
    fmap = FieldFeatureMap((50, 50), in_channels=1, channels=16, depth=1)
    x = torch.randn(1, 1, 50, 50)
    y = x.clone()
    y[..., :5, :5] += 1.0  # patch (0, 0) of the 10 x 10 map
    fx, fy = fmap(x), fmap(y)
    assert fx.shape == (1, 10, 10, 16)
    changed = (fx - fy).abs().amax(-1)[0] > 0
    assert bool(changed[:2, :2].all())
    assert not bool(changed[2:, :].any()) and not bool(changed[:, 2:].any())


def test_bilinear_weights_interpolate_and_read_cell_centres_exactly():
    h, w = 4, 5
    values = torch.arange(h * w, dtype=torch.float32)
    centres = torch.tensor([[(j + 0.5) / w, (i + 0.5) / h] for i in range(h) for j in range(w)])
    weights = bilinear_weights(centres, (h, w))
    torch.testing.assert_close(weights @ values, values)
    # halfway between cells (0, 0) and (0, 1), and beyond the border (reads the border)
    xy = torch.tensor([[1.0 / w, 0.5 / h], [1.0, 1.0]])
    out = bilinear_weights(xy, (h, w))
    torch.testing.assert_close(out.sum(-1), torch.ones(2))
    torch.testing.assert_close(out @ values, torch.tensor([0.5, float(h * w - 1)]))


@pytest.mark.parametrize("order", ["in order", "shuffled", "off centre"])
def test_the_read_at_cell_centres_is_the_bilinear_read(order):
    """At cell centres the read-out gathers the cells (or returns the map when the layout lists
    every cell in order); its values and gradients are the dense bilinear product's."""
    h, w, n, channels = 4, 5, 3, 2
    centres = torch.tensor([[(j + 0.5) / w, (i + 0.5) / h] for i in range(h) for j in range(w)])
    if order == "shuffled":
        centres = centres[torch.randperm(h * w, generator=torch.Generator().manual_seed(0))][:7]
    if order == "off centre":
        centres = centres + torch.tensor([0.3 / w, 0.0])
    expected_cells = None if order == "off centre" else (centres * torch.tensor([w, h])).long()
    index = centre_cells(centres, (h, w))
    if expected_cells is None:
        assert index is None
    else:
        assert index.tolist() == (expected_cells[:, 1] * w + expected_cells[:, 0]).tolist()
    fmap = torch.randn(n, h, w, channels, requires_grad=True)
    weights = bilinear_weights(centres, (h, w))
    dense = torch.einsum("kc,nce->nke", weights, fmap.reshape(n, h * w, channels))
    read = _sample_at(fmap, centres.unsqueeze(0))
    torch.testing.assert_close(read, dense)
    grad = torch.randn_like(read)
    (fast,) = torch.autograd.grad(read, fmap, grad)
    (slow,) = torch.autograd.grad(dense, fmap, grad)
    torch.testing.assert_close(fast, slow)
    if order == "in order":
        assert read.data_ptr() == fmap.data_ptr()  # the map itself, no copy


def test_local_actor_responds_to_the_field_near_each_actuator():
    """With the local read-out, heating one actuator's region changes that actuator's action
    through the local path; the action of a far actuator changes only through the global code."""
    torch.manual_seed(0)
    env = make_env("heat_invader", 100)
    actor = small_actor("descriptor", (50, 50), env.action_spec, SMALL, **LOCAL).module
    desc = env.layout.centres
    obs = torch.zeros(1, 50, 50)
    hot = obs.clone()
    hot[0, :5, :5] = 1.0  # the region of actuator 0 (bottom-left 0.1 x 0.1)
    with torch.no_grad():
        local_only = actor.local(hot.unsqueeze(1)) - actor.local(obs.unsqueeze(1))
    assert float(local_only[0, :2, :2].abs().max()) > 0
    assert float(local_only[0, 5:, 5:].abs().max()) == 0.0
    assert actor(hot, desc).shape == (1, 100)
    # any k: the same actor on a 5 x 5 layout
    env25 = make_env("heat_invader", 25)
    assert actor(hot, env25.layout.centres).shape == (1, 25)


def test_paper_head_without_local_read_out():
    env = make_env("heat_invader", 25)
    actor = small_actor("descriptor", (50, 50), env.action_spec, local_channels=0).module
    assert actor.local is None


@pytest.mark.parametrize("algo", ALGO_NAMES)
def test_initial_action_sets_where_every_actor_starts(algo):
    torch.manual_seed(0)
    env = make_env("heat_invader", 25)
    cfg = small_model(initial_action=-0.05)
    actor = small_actor(algo, (50, 50), env.action_spec, cfg)
    with torch.no_grad():
        action = actor(env.reset())["action"]
    # output layers start in U(+-3e-3): the action is within a few 1e-3 of -0.05
    assert float((action + 0.05).abs().max()) < 5e-3


def test_initial_action_outside_the_bounds_is_rejected():
    with pytest.raises(ValueError, match="model.initial_action=0.0"):
        ActionScaler(torch.tensor(-0.5), torch.tensor(0.0), initial_action=0.0)


def _spec_and_actor(algo: str, *overrides: str):
    """A small run spec of ``algo`` on PDE Model k=9 and its actor, seeded."""
    spec = compose_spec(
        "env=pde_model", "action_dim=9", f"algo={algo}", "model.hidden=16", *overrides
    )
    env = make_env("pde_model", 9)
    torch.manual_seed(0)
    actor = make_actor(
        spec.algorithm.actor, (3, 3), env.action_spec, spec.model, **spec.algo.actor_settings()
    )
    return spec, env, actor


@pytest.mark.parametrize(
    ("algo", "overrides"),
    [(name, ()) for name in ALGO_NAMES] + [("ddpg_ad", ("algo.local_channels=0",))],
)
def test_actor_payload_round_trip(algo, overrides, tmp_path):
    from pdrl.agents.io import actor_payload, load_actor

    spec, env, actor = _spec_and_actor(algo, *overrides)
    td = env.reset()
    payload = actor_payload(actor, spec, (3, 3), env.action_spec)
    kind, settings = spec.algorithm.actor, spec.algo.actor_settings()
    assert (payload["algo"], payload["actor"], payload["settings"]) == (algo, kind, settings)
    torch.save(payload, tmp_path / "actor.pt")
    loaded = load_actor(tmp_path / "actor.pt")
    with torch.no_grad():
        assert torch.equal(loaded(td.clone())["action"], actor(td.clone())["action"])
    if kind == "descriptor":
        assert (loaded.module.local is None) == (settings["local_channels"] == 0)


def test_old_payloads_without_the_actor_kind_are_refused(tmp_path):
    """An ``actor.pt`` from before the registry (the algorithm name, no actor kind or settings)
    gets a clear error instead of a wrong actor."""
    from pdrl.agents.io import actor_payload, load_actor

    spec, env, actor = _spec_and_actor("ddpg_ad")
    payload = actor_payload(actor, spec, (3, 3), env.action_spec)
    del payload["actor"], payload["settings"]
    torch.save(payload, tmp_path / "actor.pt")
    with pytest.raises(ValueError, match="written by an older pdrl"):
        load_actor(tmp_path / "actor.pt")
