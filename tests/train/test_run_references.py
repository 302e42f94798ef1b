"""The run folder's ``references.json`` (reference controllers on the run's evaluation
episodes) and the credit-assignment columns of ``metrics.csv``, on tiny real trainings."""

from __future__ import annotations

import csv
import json
import math

import pytest
from train_helpers import curve, read_metrics, train

import pdrl.train.trainer as trainer_mod
from pdrl import baselines
from pdrl.train.rundir import METRICS_HEADER, RunFolder

EPISODES = 5  # TINY: evaluations after episodes 2, 4 and 5
EVALUATED = {2, 4, 5}
SCORES = ("zero", "best_constant", "proportional")


class Kill(BaseException):
    """Stands in for SIGKILL: no handler of the trainer catches it."""


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("fresh")
    assert train(run_dir, f"train.episodes={EPISODES}", "logger=csv").state == "completed"
    return run_dir


def _scalar_log(run_dir, name):
    """``[(step, value)]`` the CSV logger wrote for scalar ``name``."""
    (path,) = (run_dir / "logs").glob(f"*/scalars/{name}.csv")
    return [(int(s), float(v)) for s, v in csv.reader(path.open())]


def test_fresh_run_writes_the_reference_scores_and_logs_them_once(fresh):
    refs = json.loads((fresh / "references.json").read_text())
    assert (refs["env"], refs["action_dim"], refs["eval_episodes"]) == ("pde_model", 4, 2)
    assert set(SCORES) <= set(refs)
    assert all(isinstance(refs[k], float) and math.isfinite(refs[k]) for k in SCORES)
    assert -1 <= refs["best_constant_value"] <= 1  # an action of the box [-1, 1]
    assert refs["proportional"] > refs["zero"]  # feedback beats doing nothing here
    for key in SCORES:
        assert _scalar_log(fresh, f"reference/{key}") == [(0, pytest.approx(refs[key]))]


def test_credit_columns_are_written_at_the_evaluated_episodes_only(fresh):
    rows = read_metrics(fresh)
    assert list(rows[0]) == list(METRICS_HEADER)
    for row in rows:
        for column in ("credit_corr", "action_corr"):
            if int(row["episode"]) in EVALUATED:
                assert -1 <= float(row[column]) <= 1, (row["episode"], column)
            else:
                assert row[column] == "", (row["episode"], column)
    logged = _scalar_log(fresh, "credit_corr")
    assert [step for step, _ in logged] == sorted(EVALUATED)
    by_episode = {int(r["episode"]): float(r["credit_corr"]) for r in rows if r["credit_corr"]}
    assert all(value == pytest.approx(by_episode[step]) for step, value in logged)


def _kill_at_checkpoint(episode):
    original = trainer_mod.save_checkpoint

    def save(folder, state):
        original(folder, state)
        if state["progress"]["episode"] == episode:
            raise Kill

    return save


def test_resume_leaves_references_alone_and_rewrites_a_missing_file(fresh, tmp_path, monkeypatch):
    with monkeypatch.context() as m:
        m.setattr(trainer_mod, "save_checkpoint", _kill_at_checkpoint(2))
        with pytest.raises(Kill):
            train(tmp_path, f"train.episodes={EPISODES}")
    path = tmp_path / "references.json"
    assert path.read_text() == (fresh / "references.json").read_text()
    path.write_text('{"sentinel": 1}\n')  # a resume must not score the references again
    calls = []
    real = baselines.reference_scores

    def counting(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(baselines, "reference_scores", counting)
    with monkeypatch.context() as m:
        m.setattr(trainer_mod, "save_checkpoint", _kill_at_checkpoint(4))
        with pytest.raises(Kill):
            train(tmp_path, f"train.episodes={EPISODES}")
    assert path.read_text() == '{"sentinel": 1}\n' and not calls
    path.unlink()  # a folder from before references.json existed gets one on resume
    assert train(tmp_path, f"train.episodes={EPISODES}").state == "completed"
    assert path.read_text() == (fresh / "references.json").read_text() and len(calls) == 1
    assert curve(tmp_path) == curve(fresh)  # scoring the references left the run unchanged
    done = train(tmp_path, f"train.episodes={EPISODES}")  # nothing scored for a finished run
    assert "already complete" in done.message and len(calls) == 1


def test_a_failing_reference_warns_and_training_goes_on(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("no solver today")

    monkeypatch.setattr(baselines, "reference_scores", broken)
    with pytest.warns(UserWarning, match="reference controllers not scored.*no solver today"):
        result = train(tmp_path, "train.episodes=2")
    assert result.state == "completed"
    assert not (tmp_path / "references.json").exists()


def test_metrics_written_before_the_credit_columns_resume_padded(tmp_path):
    old_header = METRICS_HEADER[: METRICS_HEADER.index("credit_corr")]
    lines = [",".join(old_header), "1,10,-0.5,,,,,0.1", "2,20,-0.4,-0.3,0.1,0.2,0.5,0.2"]
    folder = RunFolder(tmp_path)
    folder.metrics.write_text("\n".join(lines) + "\n")
    folder.truncate_metrics(2)
    rows = read_metrics(tmp_path)
    assert list(rows[0]) == list(METRICS_HEADER)
    assert [r["eval_mean_reward"] for r in rows] == ["", "-0.3"]
    assert all(r["credit_corr"] == r["action_corr"] == "" for r in rows)
    folder.append_metrics({"episode": 3, "mean_reward": -0.2, "credit_corr": 0.5})
    assert read_metrics(tmp_path)[2]["credit_corr"] == "0.5"
