"""``python -m pdrl.evaluate``: a finished run's actor scored beside the references, on its own
episodes or zero-shot on another layout (the descriptor actors: ddpg_ad, td3_ad only), and
clear exit-2 errors."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from pdrl.algorithms import ALGORITHMS
from pdrl.baselines import ConstantAction, proportional, region_means
from pdrl.config import validate_config
from pdrl.envs import make_env
from pdrl.envs.actuators import layout_for
from pdrl.evaluate import EXIT_BAD_INPUT, action_structure, jittered, main
from pdrl.train import Trainer

CONF = Path(__file__).resolve().parents[1] / "conf"
DESCRIPTOR_ALGOS = ", ".join(a.name for a in ALGORITHMS.values() if a.reads_descriptors)
TINY = (
    "env=pde_model",
    "action_dim=16",
    "env.horizon=10",
    "train.episodes=3",
    "algo.warmup_episodes=1",
    "train.eval_every=3",
    "train.eval_episodes=2",
    "train.progress=false",
    "logger=none",
    "algo.batch_size=16",
    "model.hidden=16",
    "model.head_hidden=8",
)


def _train(run_dir: Path, algo: str) -> Path:
    with initialize_config_dir(str(CONF), version_base="1.3"):
        cfg = OmegaConf.to_container(compose("config", overrides=[*TINY, f"algo={algo}"]))
    torch.manual_seed(0)
    assert Trainer(validate_config(cfg), run_dir, cfg).run().state == "completed"
    return run_dir


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    return {algo: _train(root / algo, algo) for algo in ("ddpg_ad", "td3_ad", "ddpg")}


def test_the_actor_row_repeats_the_runs_final_evaluation(runs, capsys):
    results = main([str(runs["ddpg_ad"])])
    with open(runs["ddpg_ad"] / "metrics.csv", newline="") as f:
        final = float(list(csv.DictReader(f))[-1]["eval_mean_reward"])
    assert results["actor"] == pytest.approx(final, rel=1e-5)
    assert set(results) == {"actor", "zero action", "proportional"} | {
        k for k in results if k.startswith("best constant (u=")
    }
    assert results["proportional"] > results["zero action"]
    assert "proportional" in capsys.readouterr().out


@pytest.mark.parametrize("algo", ["ddpg_ad", "td3_ad"])
def test_descriptor_actors_run_zero_shot_on_other_layouts(runs, algo, tmp_path):
    other_k = main([str(runs[algo]), "--action-dim", "4"])
    moved = main([str(runs[algo]), "--jitter", "0.05", "--gif", str(tmp_path / "ep.gif")])
    for results in (other_k, moved):
        assert all(math.isfinite(v) and v < 0 for v in results.values())
    assert (tmp_path / "ep.gif").stat().st_size > 0


def test_structure_tells_a_fixed_pattern_from_feedback_on_the_disturbance(runs, capsys):
    env = make_env("pde_model", 16, num_envs=6, seed=0)
    pattern = torch.linspace(-0.5, 0.5, 16)[
        torch.randperm(16, generator=torch.Generator().manual_seed(0))
    ]

    def fixed(td):  # the same pattern in every state
        td.set("action", pattern.expand(*td.batch_size, 16).clone())
        return td

    def cancel(td):  # u = -S_o: the pattern is the episode's disturbance
        td.set("action", -region_means(env.disturbance, env.layout.labels.flatten(), 16))
        return td

    still = action_structure(env, fixed, seed=3)
    assert still["shared_share"] == pytest.approx(1.0)
    feedback = action_structure(env, cancel, seed=3)
    assert feedback["disturbance_share"] == pytest.approx(1.0)
    assert feedback["shared_share"] < 0.5  # each episode has its own disturbance
    prop = action_structure(env, proportional(env), seed=3)
    assert prop["action_corr"] == pytest.approx(1.0, abs=0.02)  # u = -gain * Tbar, unsaturated
    assert math.isnan(action_structure(env, ConstantAction(env, 0.3), seed=3)["shared_share"])
    main([str(runs["ddpg"]), "--structure"])
    out = capsys.readouterr().out
    assert "shared_share" in out and "disturbance_share" in out


def test_jittered_layout_moves_the_centres_and_keeps_every_region():
    base = layout_for(100, (50, 50))
    moved = jittered(base, 0.02, seed=3)
    shift = (moved.centres - base.centres.double()).abs()
    assert 0 < float(shift.max()) < 0.2
    assert torch.equal(moved.centres, jittered(base, 0.02, seed=3).centres)
    assert torch.unique(moved.labels).numel() == 100


@pytest.mark.parametrize(
    ("algo", "args", "message"),
    [
        ("ddpg", ["--action-dim", "4"], "a ddpg actor has 16 fixed outputs"),
        ("ddpg", ["--jitter", "0.1"], f"only the descriptor actors ({DESCRIPTOR_ALGOS}) read the"),
        ("ddpg_ad", ["--jitter", "-1"], "--jitter must be >= 0, got -1.0"),
        ("ddpg_ad", ["--action-dim", "0"], "--action-dim must be >= 1, got 0"),
        ("ddpg_ad", ["--action-dim", "7"], "env=pde_model with action_dim=7"),
        ("ddpg", ["--structure", "--episodes", "1"], "it needs --episodes >= 2, got 1"),
    ],
)
def test_bad_input_exits_2_with_one_error_line(runs, algo, args, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([str(runs[algo]), *args])
    assert exit_info.value.code == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and err.count("\n") == 1


def test_a_folder_without_a_finished_run_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([str(tmp_path)])
    assert exit_info.value.code == EXIT_BAD_INPUT
    assert "must be a finished pdrl run folder" in capsys.readouterr().err


def test_an_actor_file_of_an_older_pdrl_is_refused(runs, tmp_path, capsys):
    old = tmp_path / "old_run"
    old.mkdir()
    (old / "config.yaml").write_text((runs["ddpg"] / "config.yaml").read_text())
    payload = torch.load(runs["ddpg"] / "actor.pt", weights_only=True)
    del payload["actor"]  # the format before the payload named its actor
    torch.save(payload, old / "actor.pt")
    with pytest.raises(SystemExit) as exit_info:
        main([str(old)])
    assert exit_info.value.code == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.startswith(f"error: {old / 'actor.pt'}: ") and "older pdrl" in err
