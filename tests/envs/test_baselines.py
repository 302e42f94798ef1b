"""The tasks are not degenerate: proportional control beats doing nothing and (Heat Invader)
cooling at full power, on fixed seeds; and the reward sits on the paper's scale."""

import pytest
import torch
from env_helpers import run

from pdrl.baselines import (
    ProportionalController,
    evaluate,
    main,
    max_cooling,
    proportional,
    region_means,
    zero_action,
)
from pdrl.envs import make_env
from pdrl.envs.actuators import layout_for


def test_heat_invader_ordering():
    scores = {name: r.mean().item() for name, r in evaluate("heat_invader", 100, 8, 0).items()}
    assert scores["proportional"] > scores["zero"] + 0.05
    assert scores["proportional"] > scores["max_cooling"] + 0.05
    assert scores["zero"] > scores["max_cooling"]  # full cooling overcools the room
    assert -0.6 < scores["proportional"] < -0.15 and -0.6 < scores["zero"] < -0.15


def test_pde_model_ordering():
    scores = {name: r.mean().item() for name, r in evaluate("pde_model", 36, 8, 0).items()}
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
    with pytest.raises(ValueError, match="gain"):
        ProportionalController(env, gain=-1.0)


def test_cli_prints_a_table(capsys):
    main(["--env", "pde_model", "heat_invader", "--episodes", "2", "--action-dim", "25"])
    out = capsys.readouterr().out
    assert "proportional" in out and out.count(" 25 ") == 2
