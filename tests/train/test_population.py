"""Seed populations: member ``s`` of ``population=N`` is the single run ``seed=s``; members are
independent (a perturbed or failed member leaves the others unchanged); a killed population
resumes from the newest episode every member has checkpointed."""

from __future__ import annotations

import json
import math

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from train_helpers import CONF, TINY, compose_config, curve, read_metrics, train

import pdrl.train.trainer as trainer_mod
from pdrl.analysis.runs import load_sweep, sweep_grid
from pdrl.config import ConfigError, validate_config
from pdrl.train import Trainer
from pdrl.train.learners.base import Learner

EPISODES = 5


class Kill(BaseException):
    """Stands in for SIGKILL: no handler of the trainer catches it."""


@pytest.fixture(scope="module")
def population(tmp_path_factory):
    root = tmp_path_factory.mktemp("population")
    result = train(root, "population=3", "seed=0", f"train.episodes={EPISODES}")
    assert result.state == "completed", result
    return root


def _rewards(run_dir) -> list[float]:
    return [float(r["mean_reward"]) for r in read_metrics(run_dir)]


def test_population_writes_one_ordinary_run_folder_per_member(population):
    assert sorted(p.name for p in population.iterdir() if p.is_dir()) == [
        "seed0",
        "seed1",
        "seed2",
    ]
    for s in range(3):
        folder = population / f"seed{s}"
        for name in ("config.yaml", "metrics.csv", "status.json", "actor.pt", "references.json"):
            assert (folder / name).exists(), (folder, name)
        assert json.loads((folder / "status.json").read_text())["state"] == "completed"
        assert f"seed: {s}\n" in (folder / "config.yaml").read_text()
    sweep = load_sweep(population)
    assert [r.seed for r in sweep.runs] == [0, 1, 2] and not sweep.skipped


def test_member_is_the_single_run_of_its_seed(population, tmp_path):
    train(tmp_path, "seed=1", f"train.episodes={EPISODES}")
    member, single = _rewards(population / "seed1"), _rewards(tmp_path)
    assert len(member) == len(single) == EPISODES
    for a, b in zip(member, single, strict=True):
        assert abs(a - b) <= 1e-3 * abs(b), (member, single)
    assert _rewards(population / "seed0") != member  # members differ from each other


def test_a_shifted_population_shares_its_members(population, tmp_path):
    """Seeds 1..2 trained beside seed 3 instead of seed 0: the same two experiments."""
    train(tmp_path, "population=3", "seed=1", f"train.episodes={EPISODES}")
    for s in (1, 2):
        assert curve(tmp_path / f"seed{s}") == curve(population / f"seed{s}")


def test_a_failing_member_leaves_the_others_unchanged(tmp_path, monkeypatch):
    real_update = Learner.update

    def update(self, n, episode):
        out = real_update(self, n, episode)
        if episode == 2:
            with torch.no_grad():
                next(self.pop.actors[0].parameters()).fill_(math.nan)
        return out

    monkeypatch.setattr(Learner, "update", update)
    result = train(
        tmp_path, "population=3", "seed=0", f"train.episodes={EPISODES}", "train.eval_every=0"
    )
    assert (result.state, result.exit_code) == ("failed", trainer_mod.EXIT_FAILED)
    assert "2 of 3 members completed" in result.message
    failed = json.loads((tmp_path / "seed0" / "status.json").read_text())
    assert failed["state"] == "failed" and failed["episode"] == 2
    assert "non-finite action at episode 3, step 1" in failed["message"]
    assert not (tmp_path / "seed0" / "actor.pt").exists()
    clean = tmp_path / "clean"
    monkeypatch.setattr(Learner, "update", real_update)
    train(clean, "population=3", "seed=0", f"train.episodes={EPISODES}", "train.eval_every=0")
    assert curve(tmp_path / "seed0") == curve(clean / "seed0")[:2]
    for s in (1, 2):  # the other members never noticed
        assert curve(tmp_path / f"seed{s}") == curve(clean / f"seed{s}")
    # a rerun keeps the failed member failed and finds the others complete
    again = train(
        tmp_path, "population=3", "seed=0", f"train.episodes={EPISODES}", "train.eval_every=0"
    )
    assert again.state == "failed"
    assert json.loads((tmp_path / "seed0" / "status.json").read_text())["episode"] == 2


@pytest.mark.parametrize("lagging", [False, True])
def test_killed_population_resumes_to_the_uninterrupted_curves(
    population, tmp_path, monkeypatch, lagging
):
    """Killed at episode 3's checkpoint writes: after all three (every member resumes from
    episode 3) or after the first (``lagging``: every member resumes from episode 2, the first
    from its previous generation)."""
    original = trainer_mod.save_checkpoint
    writes = {"n": 0}

    def save(folder, state):
        if state["progress"]["episode"] == 3:
            writes["n"] += 1
            if lagging and writes["n"] == 2:
                raise Kill
        original(folder, state)
        if not lagging and writes["n"] == 3:
            raise Kill

    monkeypatch.setattr(trainer_mod, "save_checkpoint", save)
    with pytest.raises(Kill):
        train(tmp_path, "population=3", "seed=0", f"train.episodes={EPISODES}")
    states = [
        torch.load(tmp_path / f"seed{s}" / "checkpoint.pt", weights_only=True) for s in range(3)
    ]
    newest = [state["progress"]["episode"] for state in states]
    assert newest == ([3, 2, 2] if lagging else [3, 3, 3])
    monkeypatch.setattr(trainer_mod, "save_checkpoint", original)
    result = train(tmp_path, "population=3", "seed=0", f"train.episodes={EPISODES}")
    assert result.state == "completed", result
    for s in range(3):
        assert [int(r["episode"]) for r in read_metrics(tmp_path / f"seed{s}")] == [1, 2, 3, 4, 5]
        assert curve(tmp_path / f"seed{s}") == curve(population / f"seed{s}")


def test_population_and_seed_range_are_validated():
    with pytest.raises(ConfigError, match="population=0 is invalid"):
        validate_config(compose_config(*TINY, "population=0"))
    with pytest.raises(ConfigError, match=r"seed=9223372036854775807 is invalid with population=2"):
        validate_config(compose_config(*TINY, "population=2", f"seed={2**63 - 1}"))


def _run_dir(*overrides: str) -> str:
    with initialize_config_dir(str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=list(overrides), return_hydra_config=True)
    return OmegaConf.select(cfg, "hydra.run.dir")


def test_run_dir_is_the_seed_folder_for_one_run_and_the_cell_for_a_population():
    assert _run_dir("seed=4") == "runs/pde_model/k36/ddpg_ad/seed4"
    assert _run_dir("seed=4", "population=5") == "runs/pde_model/k36/ddpg_ad"


def test_sweep_grid_expands_each_population_into_its_seeds():
    cfg = compose_config(*TINY, "seed=10", "population=3")
    cfg["hydra"] = {"sweeper": {"params": {"action_dim": "4,9"}}, "overrides": {"task": []}}
    grid = sweep_grid(cfg)
    assert grid == [("pde_model", k, "ddpg_ad", s) for k in (4, 9) for s in (10, 11, 12)]


def test_trainer_api_accepts_a_population(tmp_path):
    config = compose_config(*TINY, "population=2", "train.episodes=2")
    result = Trainer(validate_config(config), tmp_path, config).run()
    assert result.state == "completed" and result.run_dir == tmp_path
    assert "already complete" in Trainer(validate_config(config), tmp_path, config).run().message


def test_vmap_batching_trains_the_same_members_and_resumes(population, tmp_path, monkeypatch):
    """``train.member_batching=vmap`` (one vmap over the stacked weights: the GPU path) trains
    the loop's members, also when killed mid-run and resumed (its Adam slices round-trip)."""
    original = trainer_mod.save_checkpoint

    def save(folder, state):
        original(folder, state)
        if state["progress"]["episode"] == 3:
            raise Kill

    overrides = ("population=3", "seed=0", f"train.episodes={EPISODES}")
    monkeypatch.setattr(trainer_mod, "save_checkpoint", save)
    with pytest.raises(Kill):
        train(tmp_path, *overrides, "train.member_batching=vmap")
    monkeypatch.setattr(trainer_mod, "save_checkpoint", original)
    assert train(tmp_path, *overrides, "train.member_batching=vmap").state == "completed"
    for s in range(3):
        vmapped, looped = _rewards(tmp_path / f"seed{s}"), _rewards(population / f"seed{s}")
        assert len(vmapped) == EPISODES
        for a, b in zip(vmapped, looped, strict=True):
            assert abs(a - b) <= 1e-4 * abs(b), (s, vmapped, looped)


def test_noise_anneals_from_the_first_learning_episode(tmp_path):
    """sigma (the scale each episode explored with) falls linearly over anneal_episodes from
    the first episode after the warm-up, then stays at sigma_end."""
    overrides = ("train.episodes=6", "algo.noise.anneal_episodes=2", "algo.warmup_episodes=1")
    train(tmp_path, *overrides, "algo.noise.sigma_init=0.5", "algo.noise.sigma_end=0.1")
    sigma = [r["noise_sigma"] for r in read_metrics(tmp_path)]
    assert sigma[0] == ""  # the warm-up explores with random actions
    assert [float(x) for x in sigma[1:]] == pytest.approx([0.5, 0.3, 0.1, 0.1, 0.1])


def test_each_evaluation_writes_a_frame_and_the_action_temperature_pairs(tmp_path):
    import imageio.v3 as iio
    import numpy as np

    from pdrl.analysis.plot import plot_run

    train(tmp_path / "on", "population=2")
    for s in (0, 1):
        frame = iio.imread(tmp_path / "on" / f"seed{s}" / "eval_frame.png")
        assert frame.ndim == 3 and frame.shape[1] == 2 * frame.shape[0]  # field | action map
    with np.load(tmp_path / "on" / "seed1" / "eval_pairs.npz") as pairs:
        states = 2 * 10  # TINY: 2 evaluation episodes of 10 steps
        assert pairs["region_temp"].shape == pairs["action"].shape == (states, 4)
    with_map = iio.imread(plot_run(tmp_path / "on" / "seed1"))  # curve | action vs temperature
    train(tmp_path / "off", "train.eval_frames=false")
    assert not (tmp_path / "off" / "eval_frame.png").exists()
    assert not (tmp_path / "off" / "eval_pairs.npz").exists()
    assert with_map.shape[1] > 1.5 * iio.imread(plot_run(tmp_path / "off")).shape[1]
