"""Determinism and pre-emption: the same seed gives the same curve and weights, and a run
killed anywhere (including mid-checkpoint) and restarted finishes with every episode exactly
once and, with a checkpoint every episode, the curve of the uninterrupted run."""

from __future__ import annotations

import contextlib
import json
import os

import pytest
import torch
from train_helpers import TINY, actor_weights, compose_config, curve, read_metrics, train

import pdrl.train.checkpoint as ckpt_mod
import pdrl.train.trainer as trainer_mod
from pdrl.config import ConfigError, validate_config
from pdrl.train import Trainer
from pdrl.train.rundir import RunFolder, RunFolderInUse, Unresumable

EPISODES = 6


class Kill(BaseException):
    """Stands in for SIGKILL: no handler of the trainer catches it."""


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("reference")
    assert train(run_dir, f"train.episodes={EPISODES}").state == "completed"
    return run_dir


def _assert_same_run(run_dir, reference):
    episodes = [int(r["episode"]) for r in read_metrics(run_dir)]
    assert episodes == list(range(1, EPISODES + 1))  # every episode exactly once
    assert curve(run_dir) == curve(reference)
    ref = actor_weights(reference)
    assert all(torch.equal(v, ref[k]) for k, v in actor_weights(run_dir).items())


def test_same_seed_same_curve_and_weights_different_seed_differs(reference, tmp_path):
    assert train(tmp_path / "a", f"train.episodes={EPISODES}").state == "completed"
    _assert_same_run(tmp_path / "a", reference)
    train(tmp_path / "b", f"train.episodes={EPISODES}", "seed=1")
    assert curve(tmp_path / "b") != curve(reference)
    other = actor_weights(tmp_path / "b")
    assert not all(torch.equal(v, other[k]) for k, v in actor_weights(reference).items())


def _kill_checkpoint_at(episode: int, *, before: bool):
    original = trainer_mod.save_checkpoint

    def save(folder, state):
        if state["progress"]["episode"] == episode and before:
            raise Kill
        original(folder, state)
        if state["progress"]["episode"] == episode:
            raise Kill

    return save


def _kill_mid_write(episode: int):
    original = ckpt_mod.atomic_torch_save

    def write(obj, path):
        if path.name.startswith("checkpoint") and obj["progress"]["episode"] == episode:
            tmp = path.with_name(path.name + ".tmp")
            tmp.write_bytes(b"PK\x03\x04 torn checkpoint")  # half-written temp file
            raise Kill
        original(obj, path)

    return write


def _kill_between_renames(episode: int):
    original = ckpt_mod.save_checkpoint

    def save(folder, state):
        if state["progress"]["episode"] != episode:
            return original(folder, state)
        ckpt_mod.atomic_torch_save(state, folder.checkpoint.with_name("checkpoint.pt.new"))
        folder.checkpoint.replace(folder.checkpoint_prev)  # killed before the second rename
        raise Kill

    return save


def _kill_saving_actor(obj, path):
    raise Kill  # the last checkpoint is written; status is not "completed" yet


def _kill_in_journal(episode: int):
    original = ckpt_mod.ReplayJournal.write

    def write(self, index, data):
        if index == episode:
            raise Kill
        original(self, index, data)

    return write


# where -> (object, attribute, fake, checkpoint the restart must resume from)
KILLS = {
    "after-metrics-before-checkpoint": (
        trainer_mod,
        "save_checkpoint",
        _kill_checkpoint_at(3, before=True),
        "checkpoint.pt at 2",
    ),
    "right-after-checkpoint": (
        trainer_mod,
        "save_checkpoint",
        _kill_checkpoint_at(4, before=False),
        "checkpoint.pt at 4",
    ),
    "mid-checkpoint-write": (
        ckpt_mod,
        "atomic_torch_save",
        _kill_mid_write(3),
        "checkpoint.pt at 2",
    ),
    "between-checkpoint-renames": (
        trainer_mod,
        "save_checkpoint",
        _kill_between_renames(2),
        "checkpoint.prev.pt at 1",
    ),
    "after-final-checkpoint": (
        trainer_mod,
        "atomic_torch_save",
        _kill_saving_actor,
        f"checkpoint.pt at {EPISODES}",
    ),
    "during-replay-journal-write": (
        ckpt_mod.ReplayJournal,
        "write",
        _kill_in_journal(5),
        "checkpoint.pt at 4",
    ),
}


@pytest.mark.parametrize("where", list(KILLS))
def test_killed_run_resumes_to_the_uninterrupted_curve(
    where, reference, tmp_path, monkeypatch, capsys
):
    owner, name, fake, resumed_from = KILLS[where]
    with monkeypatch.context() as m:
        m.setattr(owner, name, fake)
        with pytest.raises(Kill):
            train(tmp_path, f"train.episodes={EPISODES}")
    assert read_metrics(tmp_path)  # something was written before the kill
    capsys.readouterr()
    assert train(tmp_path, f"train.episodes={EPISODES}").state == "completed"
    assert f"resumed from {resumed_from.replace(' at ', ' at episode ')}" in capsys.readouterr().out
    _assert_same_run(tmp_path, reference)
    assert not (tmp_path / "replay").exists()  # a finished run drops its replay journal


def test_corrupt_checkpoint_falls_back_to_the_previous_one(
    reference, tmp_path, monkeypatch, capsys
):
    with monkeypatch.context() as m:
        m.setattr(trainer_mod, "save_checkpoint", _kill_checkpoint_at(4, before=False))
        with pytest.raises(Kill):
            train(tmp_path, f"train.episodes={EPISODES}")
    (tmp_path / "checkpoint.pt").write_bytes(b"\x00garbage" * 100)
    capsys.readouterr()
    with pytest.warns(UserWarning, match="checkpoint.pt is corrupt"):
        result = train(tmp_path, f"train.episodes={EPISODES}")
    assert result.state == "completed"
    assert "resumed from checkpoint.prev.pt at episode 3" in capsys.readouterr().out
    _assert_same_run(tmp_path, reference)


def test_sparse_checkpoints_recompute_the_lost_episodes_exactly(tmp_path, monkeypatch, capsys):
    ref = tmp_path / "ref"
    train(ref, f"train.episodes={EPISODES}", "train.checkpoint_every=3")
    run = tmp_path / "run"
    with monkeypatch.context() as m:
        m.setattr(ckpt_mod.ReplayJournal, "write", _kill_in_journal(6))
        with pytest.raises(Kill):
            train(run, f"train.episodes={EPISODES}", "train.checkpoint_every=3")
    assert len(read_metrics(run)) == 5  # episodes 4-5 are after the last checkpoint (3)
    capsys.readouterr()
    train(run, f"train.episodes={EPISODES}", "train.checkpoint_every=3")
    assert "resumed from checkpoint.pt at episode 3" in capsys.readouterr().out
    _assert_same_run(run, ref)


def test_completed_run_says_so_and_does_nothing(reference, capsys):
    before = (reference / "metrics.csv").read_bytes()
    result = train(reference, f"train.episodes={EPISODES}")
    assert (result.state, result.exit_code) == ("completed", 0)
    assert "already complete" in capsys.readouterr().out
    assert (reference / "metrics.csv").read_bytes() == before


def test_resuming_with_a_different_config_is_refused(reference):
    config = compose_config(*TINY, f"train.episodes={EPISODES}", "algo.tau=0.01")
    with pytest.raises(
        ConfigError, match=r"different config \(config.yaml: algo.tau: 0.005 -> 0.01"
    ):
        Trainer(validate_config(config), reference, config).run()


def test_the_checkpoint_holds_the_config_when_config_yaml_is_lost(tmp_path, monkeypatch):
    """config.yaml deleted or garbled after a kill: the checkpoint's own copy refuses a
    resume with another learning rate (before: a silent resume that kept the old one)."""
    monkeypatch.setattr(trainer_mod, "save_checkpoint", _kill_checkpoint_at(3, before=False))
    with pytest.raises(Kill):
        train(tmp_path, f"train.episodes={EPISODES}")
    monkeypatch.undo()
    for damage in ("delete", "garble"):
        if damage == "delete":
            (tmp_path / "config.yaml").unlink()
        else:
            (tmp_path / "config.yaml").write_text("{{{ not yaml")
        with pytest.raises(ConfigError, match=r"checkpoint.pt: algo.actor_lr: 0.0001 -> 0.01"):
            train(tmp_path, f"train.episodes={EPISODES}", "algo.actor_lr=0.01")
    assert train(tmp_path, f"train.episodes={EPISODES}").state == "completed"


def test_a_second_writer_is_refused_at_once_naming_the_holder(tmp_path):
    holder = RunFolder(tmp_path)
    holder.lock()
    try:
        with pytest.raises(RunFolderInUse, match=rf"{tmp_path} is in use .*\(pid {os.getpid()}\)"):
            train(tmp_path, f"train.episodes={EPISODES}")
        assert not (tmp_path / "metrics.csv").exists()  # nothing was touched
    finally:
        holder.unlock()
    assert train(tmp_path, "train.episodes=2").state == "completed"  # free again


@pytest.mark.parametrize(
    ("damage", "what"),
    [
        ("metrics", "lacks the rows of checkpointed episodes"),
        ("chunk", "replay chunk .* is unreadable"),
        ("checkpoints", "every checkpoint of .* is corrupt"),
    ],
)
def test_a_folder_that_cannot_be_resumed_is_refused_until_restart(
    tmp_path, monkeypatch, damage, what
):
    """One path for every unrecoverable resume: Unresumable (the CLI exits 2), status failed
    with the reason and the way out, nothing deleted; ``train.restart=true`` starts over."""
    monkeypatch.setattr(trainer_mod, "save_checkpoint", _kill_checkpoint_at(3, before=False))
    with pytest.raises(Kill):
        train(tmp_path, f"train.episodes={EPISODES}")
    monkeypatch.undo()
    if damage == "metrics":
        (tmp_path / "metrics.csv").unlink()
    elif damage == "chunk":
        (tmp_path / "replay" / "000002.pt").unlink()
    else:
        for path in (tmp_path / "checkpoint.pt", tmp_path / "checkpoint.prev.pt"):
            path.write_bytes(b"garbage")
    kept = sorted(p.name for p in tmp_path.iterdir())
    warns = pytest.warns(UserWarning) if damage == "checkpoints" else contextlib.nullcontext()
    with warns, pytest.raises(Unresumable, match=what):
        train(tmp_path, f"train.episodes={EPISODES}")
    state = json.loads((tmp_path / "status.json").read_text())
    assert (state["state"], state["reason"]) == ("failed", "unresumable")
    assert "train.restart=true" in state["message"] and "rerun to resume" not in state["message"]
    assert sorted(p.name for p in tmp_path.iterdir()) == kept
    warns = pytest.warns(UserWarning) if damage == "checkpoints" else contextlib.nullcontext()
    with warns, pytest.raises(Unresumable):  # a plain rerun is refused again
        train(tmp_path, f"train.episodes={EPISODES}")
    result = train(tmp_path, f"train.episodes={EPISODES}", "train.restart=true")
    assert result.state == "completed"
    assert [int(r["episode"]) for r in read_metrics(tmp_path)] == list(range(1, EPISODES + 1))


def test_a_resumed_run_logs_each_episode_once_to_the_csv_logger(tmp_path, monkeypatch):
    """Episodes after the checkpoint are recomputed; their CSV-logger rows are not doubled."""
    monkeypatch.setattr(trainer_mod, "save_checkpoint", _kill_checkpoint_at(3, before=True))
    with pytest.raises(Kill):
        train(tmp_path, f"train.episodes={EPISODES}", "logger=csv")
    monkeypatch.undo()
    assert train(tmp_path, f"train.episodes={EPISODES}", "logger=csv").state == "completed"
    (rows,) = [p.read_text().splitlines() for p in tmp_path.glob("logs/*/scalars/mean_reward.csv")]
    assert [int(line.split(",")[0]) for line in rows] == list(range(1, EPISODES + 1))
