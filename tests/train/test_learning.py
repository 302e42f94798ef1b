"""The DDPG machinery learns: the critic fits a fixed batch, each algorithm, trained briefly
on a small PDE Model, beats its untrained self and the zero action, and ddpg_ad with the
default agent settings learns spatial feedback: it closes a good part of the gap between the zero
action and the proportional controller on fixed evaluation episodes."""

from __future__ import annotations

import pytest
import torch
from tensordict.nn import TensorDictModule
from train_helpers import compose_config

from pdrl.agents.io import load_actor
from pdrl.baselines import reference_scores
from pdrl.baselines import score as evaluate
from pdrl.config import validate_config
from pdrl.train import Trainer
from pdrl.train.components import (
    REPLAY_KEYS,
    PopulationPolicy,
    build_population,
    make_learner,
)


@pytest.mark.parametrize("algo", ["ddpg", "ddpg_sep", "ddpg_ad"])
def test_critic_loss_falls_on_a_fixed_replay_batch(algo):
    spec = validate_config(compose_config(f"algo={algo}", "action_dim=16", "logger=none"))
    pop = build_population(spec)
    with torch.no_grad():
        rollout = pop.env.rollout(spec.horizon, PopulationPolicy(pop), break_when_any_done=False)
    flat = rollout.select(*REPLAY_KEYS).reshape(1, -1)
    pop.replay.extend({key: flat.get(key) for key in REPLAY_KEYS})
    learner = make_learner(spec, pop)
    batch = next(learner.samples(1))
    losses = []
    for _ in range(150):
        loss = learner.losses(batch, with_actor=False)[0][0]
        learner.critic_optim.zero_grad()
        loss.backward()
        learner.critic_optim.step()
        losses.append(float(loss.detach()))
    assert losses[-1] < 0.1 * losses[0]
    assert all(b <= 1.5 * a for a, b in zip(losses[::10], losses[10::10], strict=False))


@pytest.mark.parametrize("algo", ["ddpg", "ddpg_sep", "ddpg_ad"])
def test_brief_training_beats_untrained_policy_and_zero_action(algo, tmp_path):
    """The paper-literal settings (DDPG's critic, tau and reward; one warm-up episode): the
    per-env defaults are chosen for 200-episode runs, not for 16 episodes."""
    overrides = (
        f"algo={algo}",
        "action_dim=16",
        "train.episodes=16",
        "algo.warmup_episodes=1",
        "algo.tau=0.001",
        "algo.reward_scale=1",
        "model.critic=concat",
        "train.eval_every=0",
        "train.eval_episodes=5",
        "train.progress=false",
        "logger=none",
    )
    config = compose_config(*overrides)
    spec = validate_config(config)
    untrained = build_population(spec)  # the trainer's initial networks
    result = Trainer(spec, tmp_path, config).run()
    assert result.state == "completed"
    zero = TensorDictModule(
        lambda obs: torch.zeros(obs.shape[0], spec.action_dim), ["observation"], ["action"]
    )
    env, seed = untrained.eval_env, spec.train.eval_seed
    trained_r = evaluate(env, load_actor(tmp_path / "actor.pt"), seed)
    untrained_r = evaluate(env, untrained.actors[0], seed)
    zero_r = evaluate(env, zero, seed)
    # rewards are negative costs: require a clear (>= 15 %) cost reduction over both
    assert trained_r > 0.85 * zero_r, (trained_r, zero_r)
    assert trained_r > 0.85 * untrained_r, (trained_r, untrained_r)


def test_ddpg_ad_learns_spatial_feedback_on_a_small_pde_model(tmp_path):
    """Deterministic (fixed seed, one thread): 24 episodes of a 4x4 PDE Model with the default
    agent settings (field critic, local read-out, conf/agent_defaults/pde_model.yaml)."""
    torch.set_num_threads(1)
    config = compose_config(
        "algo=ddpg_ad",
        "action_dim=16",
        "train.episodes=24",
        "train.eval_every=0",
        "train.progress=false",
        "logger=none",
        "seed=1",
    )
    spec = validate_config(config)
    result = Trainer(spec, tmp_path, config).run()
    assert result.state == "completed"
    env, seed = build_population(spec).eval_env, spec.train.eval_seed
    trained = evaluate(env, load_actor(tmp_path / "actor.pt"), seed)
    refs = reference_scores(
        "pde_model", 16, episodes=spec.train.eval_episodes, seed=seed, env_constants={}
    )
    closed = (trained - refs["zero"]) / (refs["proportional"] - refs["zero"])
    assert closed > 0.3, (trained, refs)  # the zero action closes 0, proportional 1
