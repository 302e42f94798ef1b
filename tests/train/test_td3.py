"""TD3 and TD3 with action descriptors: TorchRL's TD3Loss per member, twin critics, delayed
actor and target updates, per-member smoothing noise, and the population guarantees (member =
single run, exact resume) that every algorithm keeps."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.objectives import TD3Loss
from train_helpers import TINY, compose_config, curve, read_metrics, train

import pdrl.train.trainer as trainer_mod
from pdrl.config import validate_config
from pdrl.train.components import REPLAY_KEYS, PopulationPolicy, build_population, make_learner
from pdrl.train.learners.td3 import TD3Learner, member_rng

EPISODES = 4


class Kill(BaseException):
    """Stands in for SIGKILL."""


def _filled(*overrides: str):
    spec = validate_config(compose_config(*TINY, *overrides))
    pop = build_population(spec)
    with torch.no_grad():
        rollout = pop.env.rollout(
            spec.horizon, PopulationPolicy(pop, "random"), break_when_any_done=False
        )
    flat = rollout.select(*REPLAY_KEYS).reshape(pop.size, -1)
    pop.replay.extend({key: flat.get(key) for key in REPLAY_KEYS})
    return spec, pop, make_learner(spec, pop)


def _flat(module) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in module.parameters()])


@pytest.mark.parametrize("algo", ["td3", "td3_ad"])
def test_td3_uses_torchrl_td3_loss_with_twin_critics(algo):
    spec, pop, learner = _filled(f"algo={algo}", "population=2")
    assert isinstance(learner, TD3Learner) and pop.algorithm.critics == 2
    assert all(isinstance(loss, TD3Loss) for loss in learner.member_losses)
    assert all(len(t) == 1 for t in pop.twins)
    # the two critics of a member start different (each initialised from the member's seed)
    assert not torch.equal(_flat(pop.critics[0]), _flat(pop.twins[0][0]))
    learner.update(3, episode=1)
    # the member's critic modules are the loss's Q networks, trained in place
    stacked = learner.member_losses[0].qvalue_network_params.flatten_keys(".")
    for j, critic in enumerate([pop.critics[0], pop.twins[0][0]]):
        for name, p in critic.named_parameters():
            torch.testing.assert_close(p, stacked.get(name)[j])


def test_actor_and_targets_move_only_every_policy_delay_updates():
    spec, pop, learner = _filled("algo=td3", "algo.policy_delay=3")
    loss = learner.member_losses[0]
    snapshots = []
    for _ in range(4):
        snapshots.append(
            (
                _flat(pop.actors[0]),
                _flat(pop.critics[0]),
                loss.target_actor_network_params.flatten_keys(".")
                .get(next(iter(dict(pop.actors[0].named_parameters()))))
                .clone(),
            )
        )
        learner.update(1, episode=1)
    moved = [
        [not torch.equal(a, b) for a, b in zip(snapshots[j], snapshots[j + 1], strict=True)]
        for j in range(3)
    ]
    # update 0 steps actor and targets; updates 1 and 2 the critics only
    assert moved[0] == [True, True, True]
    assert moved[1] == [False, True, False] and moved[2] == [False, True, False]


def test_td3_critic_loss_is_torchrls_on_the_member_batch():
    spec, pop, learner = _filled("algo=td3_ad", "population=2")
    batch = next(learner.samples(1))
    td = learner._member_td(1, batch)
    assert td["action_descriptors"].shape == (td.shape[0], spec.action_dim, 2)
    state = pop.generators[1].get_state()
    value, _ = learner.losses(batch, with_actor=False)
    pop.generators[1].set_state(state)
    with member_rng(pop.generators[1]):
        expected, _ = learner.member_losses[1].value_loss(TensorDict(td))
    torch.testing.assert_close(value[1], expected)


def test_member_rng_leaves_the_global_rng_alone_and_advances_the_member():
    generator = torch.Generator().manual_seed(7)
    torch.manual_seed(0)
    before = torch.get_rng_state()
    with member_rng(generator):
        inside = torch.randn(3)
    assert torch.equal(torch.get_rng_state(), before)
    assert torch.equal(inside, torch.randn(3, generator=torch.Generator().manual_seed(7)))
    with member_rng(generator):
        second = torch.randn(3)
    assert not torch.equal(second, inside)  # the member's stream moved on


@pytest.mark.parametrize("env", ["pde_model", "heat_invader"])
def test_td3_ad_member_is_the_single_run_of_its_seed(env, tmp_path):
    extra = () if env == "pde_model" else ("env=heat_invader", "action_dim=25")
    args = ("algo=td3_ad", f"train.episodes={EPISODES}", *extra)
    assert train(tmp_path / "pop", *args, "population=2").state == "completed"
    assert train(tmp_path / "one", *args, "seed=1").state == "completed"
    member = [float(r["mean_reward"]) for r in read_metrics(tmp_path / "pop" / "seed1")]
    single = [float(r["mean_reward"]) for r in read_metrics(tmp_path / "one")]
    assert len(member) == EPISODES
    for a, b in zip(member, single, strict=True):
        assert abs(a - b) <= 1e-3 * abs(b)


def test_killed_td3_run_resumes_to_the_uninterrupted_curve(tmp_path, monkeypatch):
    args = ("algo=td3", f"train.episodes={EPISODES}")
    assert train(tmp_path / "ref", *args).state == "completed"
    original = trainer_mod.save_checkpoint

    def save(folder, state):
        original(folder, state)
        if state["progress"]["episode"] == 2:
            raise Kill

    with monkeypatch.context() as m:
        m.setattr(trainer_mod, "save_checkpoint", save)
        with pytest.raises(Kill):
            train(tmp_path / "run", *args)
    assert train(tmp_path / "run", *args).state == "completed"
    assert curve(tmp_path / "run") == curve(tmp_path / "ref")
