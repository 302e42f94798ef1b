"""Loading run folders: complete, unfinished, failed, corrupt and junk runs; expected grids."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pdrl.analysis.runs import latest_sweep, load_run, load_sweep, parse_metrics


def test_complete_run_loads_every_column(make_run):
    path = make_run("heat_invader", 25, "ddpg_ad", 3, [-0.5, -0.4, -0.3], evals={2: -0.25})
    run = load_run(path)
    assert (run.env, run.action_dim, run.algo, run.seed) == ("heat_invader", 25, "ddpg_ad", 3)
    assert run.complete and run.problem is None and run.state == "completed"
    np.testing.assert_array_equal(run.metrics["episode"], [1, 2, 3])
    np.testing.assert_array_equal(run.metrics["mean_reward"], [-0.5, -0.4, -0.3])
    np.testing.assert_array_equal(np.isnan(run.metrics["eval_mean_reward"]), [True, False, True])
    assert run.metrics["eval_mean_reward"][1] == -0.25


def test_unfinished_and_failed_runs_are_loaded_but_not_used_by_default(tmp_path, make_run):
    make_run("pde_model", 36, "ddpg", 0, [-1.0] * 4)
    make_run("pde_model", 36, "ddpg", 1, [-1.0] * 2, state="running", total=4)
    make_run("pde_model", 36, "ddpg", 2, [-1.0] * 2, total=4)  # "completed" but truncated
    failed = make_run("pde_model", 36, "ddpg", 3, [-1.0], state="failed", total=4)
    status = json.loads((failed / "status.json").read_text())
    (failed / "status.json").write_text(json.dumps(status | {"message": "FloatingPointError: T"}))
    sweep = load_sweep(tmp_path)
    assert [r.seed for r in sweep.runs] == [0, 1, 2, 3]
    assert [r.seed for r in sweep.usable()] == [0]
    assert [r.seed for r in sweep.usable(include_incomplete=True)] == [0, 1, 2]
    reasons = {Path(s.path).name: s.reason for s in sweep.excluded()}
    assert set(reasons) == {"seed1", "seed2", "seed3"}
    assert "incomplete (state running): 2/4" in reasons["seed1"]
    assert "metrics.csv has 2/4" in reasons["seed2"]
    assert (
        reasons["seed3"].startswith("failed after 1/4") and "FloatingPointError" in reasons["seed3"]
    )


def test_run_without_metrics_or_status_is_listed(tmp_path, make_run):
    path = make_run("pde_model", 36, "ddpg", 0, [-1.0], state="failed")
    (path / "metrics.csv").unlink()
    other = make_run("pde_model", 36, "ddpg", 1, [-1.0])
    (other / "status.json").unlink()
    sweep = load_sweep(tmp_path)
    assert [(r.seed, r.n_episodes, r.state) for r in sweep.runs] == [
        (0, 0, "failed"),
        (1, 1, "unknown"),
    ]
    assert sweep.usable() == []


CORRUPT_METRICS = {  # "{h}" stands for the contract's header line
    "empty": "",
    "no header": "\n\n",
    "missing column": "episode,reward\n1,-0.5\n",
    "text in a number": "{h}\n1,50,abc,,0,0,0,0\n2,100,-0.5,,0,0,0,0\n",
    "wrong width": "{h}\n1,50,-0.5\n2,100,-0.5,,0,0,0,0\n",
    "episode gap": "{h}\n1,50,-0.5,,0,0,0,0\n3,150,-0.5,,0,0,0,0\n",
    "starts at 0": "{h}\n0,50,-0.5,,0,0,0,0\n",
    "nan reward": "{h}\n1,50,nan,,0,0,0,0\n",
    "empty reward": "{h}\n1,50,,,0,0,0,0\n",
    "huge field": "{h}\n1,50," + "9" * 200_000 + ",,0,0,0,0\n",
}


@pytest.mark.parametrize("name", sorted(CORRUPT_METRICS))
def test_corrupt_metrics_are_skipped_with_a_reason(tmp_path, make_run, metrics_header, name):
    good = make_run("pde_model", 36, "ddpg", 0, [-1.0, -0.9])
    bad = make_run("pde_model", 36, "ddpg", 1, [-1.0, -0.9])
    (bad / "metrics.csv").write_text(CORRUPT_METRICS[name].replace("{h}", metrics_header))
    sweep = load_sweep(tmp_path)
    assert [r.path for r in sweep.runs] == [good]
    assert [s.path for s in sweep.skipped] == [bad]
    assert "metrics.csv" in sweep.skipped[0].reason


def test_undecodable_files_are_skipped(tmp_path, make_run):
    bad_metrics = make_run("pde_model", 36, "ddpg", 0, [-1.0])
    (bad_metrics / "metrics.csv").write_bytes(b"\xff\xfe\x00garbage")
    bad_config = make_run("pde_model", 36, "ddpg", 1, [-1.0])
    (bad_config / "config.yaml").write_bytes(b"\xff\xfe: [")
    sweep = load_sweep(tmp_path)
    assert sweep.runs == []
    assert sorted(s.path.name for s in sweep.skipped) == ["seed0", "seed1"]


@pytest.mark.parametrize(
    ("config", "reason"),
    [
        ("[1, 2]", "not a mapping"),
        ("env: {name: pde_model}\nalgo: {name: ddpg}\nseed: 0\n", "lacks key action_dim"),
        ("env: pde_model\naction_dim: 4\nalgo: {name: ddpg}\nseed: 0\n", "lacks key env.name"),
        ("env: {name: e}\naction_dim: '4'\nalgo: {name: ddpg}\nseed: 0\n", "not an integer"),
        ("env: {name: e}\naction_dim: 4\nalgo: {name: 7}\nseed: 0\n", "not a string"),
        ("env: [unclosed\n", "unreadable"),
    ],
)
def test_bad_config_is_skipped_naming_the_problem(tmp_path, make_run, config, reason):
    path = make_run("pde_model", 4, "ddpg", 0, [-1.0])
    (path / "config.yaml").write_text(config)
    sweep = load_sweep(tmp_path)
    assert sweep.runs == [] and len(sweep.skipped) == 1
    assert reason in sweep.skipped[0].reason


def test_half_written_last_row_is_dropped(metrics_header):
    text = f"{metrics_header}\n1,50,-0.5,,0,0,0,0\n2,100,-0.4,,0,0,0,0\n3,15"
    columns, notes = parse_metrics(text)
    np.testing.assert_array_equal(columns["mean_reward"], [-0.5, -0.4])
    assert "half-written" in notes[0]


def test_rows_rewritten_after_a_resume_keep_the_later_values(metrics_header):
    rows = [(1, -0.9), (2, -0.8), (3, -0.7), (2, -0.6), (3, -0.5), (4, -0.4)]
    text = metrics_header + "\n" + "\n".join(f"{e},0,{r},,0,0,0,0" for e, r in rows) + "\n"
    columns, notes = parse_metrics(text)
    np.testing.assert_array_equal(columns["episode"], [1, 2, 3, 4])
    np.testing.assert_array_equal(columns["mean_reward"], [-0.9, -0.6, -0.5, -0.4])
    assert "2 row(s)" in notes[0]


def test_junk_status_makes_the_run_incomplete(tmp_path, make_run):
    path = make_run("pde_model", 4, "ddpg", 0, [-1.0])
    (path / "status.json").write_text('{"state": "done"')
    (run,) = load_sweep(tmp_path).runs
    assert run.state == "unknown" and "status.json unreadable" in run.problem


def test_hidden_folders_duplicates_and_run_subfolders(tmp_path, make_run):
    make_run("pde_model", 4, "ddpg", 0, [-1.0])
    make_run("pde_model", 4, "ddpg", 0, [-1.0], root=tmp_path / ".submitit")
    first = make_run("pde_model", 4, "ddpg", 1, [-1.0])
    # wandb writes its own config.yaml inside the run folder: not a run
    (first / "wandb" / "files").mkdir(parents=True)
    (first / "wandb" / "files" / "config.yaml").write_text("x: 1\n")
    (first / "wandb" / "files" / "status.json").write_text("{}")
    copy = make_run("pde_model", 4, "ddpg", 1, [-1.0], root=tmp_path / "copy")
    sweep = load_sweep(tmp_path)
    assert [r.seed for r in sweep.runs] == [0, 1]
    assert [(s.path, s.reason) for s in sweep.skipped] == [(copy, f"duplicate of {first}")]


def _multirun_yaml(params: dict, task: list[str], env="pde_model", algo="ddpg", k=4, seed=0):
    return yaml.safe_dump(
        {
            "env": {"name": env},
            "algo": {"name": algo},
            "action_dim": k,
            "seed": seed,
            "hydra": {"sweeper": {"params": params}, "overrides": {"task": task}},
        }
    )


def test_expected_grid_from_multirun_yaml_reports_missing_runs(tmp_path, make_run):
    params = {"action_dim": "4,9", "algo": "ddpg,ddpg_ad", "seed": "range(0,2)"}
    # the command line narrows algo and widens seed, as Hydra's basic sweeper does
    (tmp_path / "multirun.yaml").write_text(
        _multirun_yaml(params, ["+experiment=smoke", "algo=ddpg_ad", "seed=0,1,2"])
    )
    for k in (4, 9):
        for seed in (0, 1, 2):
            if (k, seed) != (9, 2):
                make_run("pde_model", k, "ddpg_ad", seed, [-1.0])
    (tmp_path / "pde_model/k9/ddpg_ad/seed1/metrics.csv").write_text("junk")
    sweep = load_sweep(tmp_path)
    assert [s.path.relative_to(tmp_path).as_posix() for s in sweep.missing] == [
        "pde_model/k9/ddpg_ad/seed2"
    ]  # the corrupt run is reported as unreadable, not also as missing
    assert len(sweep.runs) == 4 and len(sweep.skipped) == 1


def test_unreadable_multirun_yaml_means_no_expectations(tmp_path, make_run):
    make_run("pde_model", 4, "ddpg", 0, [-1.0])
    (tmp_path / "multirun.yaml").write_text("hydra: {sweeper: {params: {seed: 'range(('}}}\n")
    assert load_sweep(tmp_path).missing == []


def test_latest_sweep_picks_the_newest_sweep_folder(tmp_path):
    for i, name in enumerate(["fig1_b", "smoke_a", "notes"]):
        (tmp_path / name).mkdir()
        if name != "notes":
            (tmp_path / name / "multirun.yaml").write_text("{}")
            os.utime(tmp_path / name / "multirun.yaml", (1000 + i, 1000 + i))
    assert latest_sweep(tmp_path) == tmp_path / "smoke_a"
    with pytest.raises(FileNotFoundError, match="no sweep folder"):
        latest_sweep(tmp_path / "notes")


def test_missing_sweep_dir_raises_naming_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere"):
        load_sweep(tmp_path / "nowhere")


@settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(
    metrics=st.one_of(st.binary(max_size=200), st.text(max_size=200)),
    config=st.one_of(st.binary(max_size=100), st.text(max_size=100)),
    status=st.one_of(st.binary(max_size=60), st.text(max_size=60)),
    which=st.sampled_from(["metrics", "config", "status", "multirun", "all"]),
)
def test_loader_never_crashes_on_junk(make_run, metrics, config, status, which):
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        path = make_run("pde_model", 4, "ddpg", 0, [-1.0, -0.5], root=root)
        junk = {"metrics": metrics, "config": config, "status": status, "multirun": config}
        files = {
            "metrics": path / "metrics.csv",
            "config": path / "config.yaml",
            "status": path / "status.json",
            "multirun": root / "multirun.yaml",
        }
        for key, file in files.items():
            if which in (key, "all"):
                data = junk[key]
                file.write_bytes(data if isinstance(data, bytes) else data.encode())
        sweep = load_sweep(root)
        assert len(sweep.runs) + len(sweep.skipped) == 1
        for run in sweep.runs:
            assert run.n_episodes == len(run.metrics["mean_reward"])
            assert isinstance(run.complete, bool)
