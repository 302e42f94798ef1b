"""The tasks are not degenerate: proportional control beats doing nothing and (Heat Invader)
cooling at full power, on fixed seeds; and the reward sits on the paper's scale."""

import pytest
import torch
from env_helpers import run

from pdrl.baselines import (
    TUNING_SEED_OFFSET,
    ConstantAction,
    ProportionalController,
    best_constant,
    main,
    max_cooling,
    mean_reward_per_step,
    proportional,
    reference_scores,
    region_means,
    score,
    score_baselines,
    zero_action,
)
from pdrl.envs import make_env
from pdrl.envs.actuators import layout_for


def test_heat_invader_ordering():
    scores = {
        name: r.mean().item() for name, r in score_baselines("heat_invader", 100, 8, 0).items()
    }
    assert scores["proportional"] > scores["zero"] + 0.05
    assert scores["proportional"] > scores["max_cooling"] + 0.05
    assert scores["zero"] > scores["max_cooling"]  # full cooling overcools the room
    assert -0.6 < scores["proportional"] < -0.15 and -0.6 < scores["zero"] < -0.15


def test_pde_model_ordering():
    scores = {name: r.mean().item() for name, r in score_baselines("pde_model", 36, 8, 0).items()}
    assert scores["proportional"] > 2 * scores["zero"]  # rewards are negative: half the cost
    assert -0.05 < scores["zero"] < -0.005


def test_region_means_and_controller_follow_the_layout():
    layout = layout_for(6, (4, 6))
    field = torch.arange(24.0).view(1, 4, 6)
    means = region_means(field, layout.labels.flatten(), 6)
    expected = torch.stack([field[0][layout.labels == i].mean() for i in range(6)])
    torch.testing.assert_close(means[0], expected)
    env = make_env("heat_invader", 25, num_envs=2, seed=0)
    policy = proportional(env)
    env.set_layout(layout_for(50, (50, 50)))
    td = env.reset()
    assert policy(td)["action"].shape == (2, 50)


def test_controllers_respect_bounds():
    env = make_env("heat_invader", 25, num_envs=2, seed=1)
    steps = run(env, torch.zeros(10, 2, 25))  # heat the room up a bit
    td = steps[-1]
    u = ProportionalController(env, gain=100.0)(td)["action"]
    assert u.min() == -0.5 and u.max() <= 0.0
    assert (max_cooling(env)(td)["action"] == -0.5).all()
    assert (zero_action(env)(td)["action"] == 0).all()
    with pytest.raises(ValueError, match=r"^gain=-1\.0 is invalid: must be a finite number >= 0$"):
        ProportionalController(env, gain=-1.0)


def test_cli_prints_a_table(capsys):
    main(["--env", "pde_model", "heat_invader", "--episodes", "2", "--action-dim", "25"])
    out = capsys.readouterr().out
    assert "proportional" in out and "best_constant" in out and out.count(" 25 ") == 2


def test_cli_adds_the_bptt_reference_on_request(capsys):
    main(["--env", "pde_model", "--episodes", "2", "--action-dim", "4", "--bptt", "2"])
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if "bptt (2 iterations):" in x)
    assert -1.0 < float(line.rsplit(":", 1)[1]) < 0.0
    with pytest.raises(SystemExit):
        main(["--env", "pde_model", "--action-dim", "4", "--bptt", "-1"])


def test_episode_period_repeats_the_episodes():
    env = make_env("pde_model", 9, num_envs=6, seed=4)
    env.set_episode_period(2)
    field = env.reset()["observation"]
    for copy in (2, 4):
        assert torch.equal(field[copy : copy + 2], field[:2])
    assert not torch.equal(field[0], field[1])
    single = make_env("pde_model", 9, num_envs=2, seed=4).reset()["observation"]
    assert torch.equal(field[:2], single)
    with pytest.raises(
        ValueError, match=r"^period=7 is invalid: must be an integer >= 1 and <= 6$"
    ):
        env.set_episode_period(7)


def test_best_constant_is_the_best_candidate_on_the_tuning_episodes():
    values = [-0.5, -0.3, -0.1, 0.0]
    chosen = best_constant("heat_invader", 25, episodes=2, seed=5, values=values, grid_size=20)
    env = make_env("heat_invader", 25, num_envs=2, seed=5 + TUNING_SEED_OFFSET, grid_size=20)
    rewards = [float(mean_reward_per_step(env, ConstantAction(env, v)).mean()) for v in values]
    assert chosen == values[rewards.index(max(rewards))]
    with pytest.raises(ValueError, match="values must be a non-empty sequence"):
        best_constant("heat_invader", 25, episodes=2, seed=5, values=[])


def test_reference_scores_use_the_evaluation_episodes():
    state = torch.get_rng_state()
    constants = {"grid_size": 20}
    refs = reference_scores("heat_invader", 25, episodes=3, seed=9, env_constants=constants)
    assert torch.equal(state, torch.get_rng_state())
    assert set(refs) == {"zero", "best_constant", "proportional", "best_constant_value"}
    value = best_constant("heat_invader", 25, episodes=3, seed=9, **constants)
    assert refs["best_constant_value"] == value and -0.5 <= value <= 0.0
    env = make_env("heat_invader", 25, num_envs=3, seed=0, **constants)
    for label, policy in (
        ("zero", zero_action(env)),
        ("best_constant", ConstantAction(env, value)),
        ("proportional", proportional(env)),
    ):
        assert refs[label] == score(env, policy, 9)
        env.set_seed(9)  # the trainer's evaluation: one rollout of the seeded episodes
        rollout = env.rollout(env.horizon, policy, break_when_any_done=False)
        assert refs[label] == pytest.approx(float(rollout.get(("next", "reward")).mean()), rel=1e-6)
