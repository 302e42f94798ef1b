"""Figures and summaries from synthetic sweeps, including a truncated and a corrupt run."""

from __future__ import annotations

import csv
import os

import matplotlib.image
import numpy as np
import pytest

from pdrl.analysis.plot import main, plot_run, plot_sweep
from pdrl.analysis.runs import RunLoadError

EPISODES = 30
ALGOS = ("ddpg", "ddpg_sep", "ddpg_ad")


@pytest.fixture
def damaged_sweep(tmp_path, make_run):
    """2 action dims x 3 algos x 3 seeds; k=9 ddpg seed 1 stopped mid-way, seed 2 corrupt."""
    root = tmp_path / "sweeps" / "fig1_2024-01-01_00-00-00"
    rng = np.random.default_rng(0)
    for k in (4, 9):
        for a, algo in enumerate(ALGOS):
            for seed in range(3):
                curve = -1.0 + 0.02 * (a + 1) * np.arange(EPISODES) + 0.05 * rng.standard_normal()
                make_run("pde_model", k, algo, seed, curve.tolist(), root=root)
    truncated = root / "pde_model/k9/ddpg/seed1"
    metrics = (truncated / "metrics.csv").read_text().splitlines()
    (truncated / "metrics.csv").write_text("\n".join(metrics[:13]) + "\n")  # 12 episodes
    (truncated / "status.json").write_text(
        '{"state": "running", "episode": 12, "total_episodes": 30, "message": ""}'
    )
    corrupt = root / "pde_model/k9/ddpg/seed2"
    (corrupt / "metrics.csv").write_text("episode,mean_reward\n1,-0.5\n2,oops\n3,-0.4\n")
    return root


def _read_csv(path):
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_damaged_sweep_still_plots_and_reports_both_bad_runs(damaged_sweep):
    written = plot_sweep(damaged_sweep)
    out = damaged_sweep / "figures"
    assert {p.name for p in written} == {
        "summary.md",
        "summary.csv",
        "excluded.csv",
        "fig_pde_model.png",
        "fig_pde_model.pdf",
    }
    image = matplotlib.image.imread(out / "fig_pde_model.png")
    assert image.ndim == 3 and image.shape[1] > image.shape[0]  # two panels side by side
    assert (out / "fig_pde_model.pdf").read_bytes().startswith(b"%PDF")

    rows = {(r["action_dim"], r["algo"]): r for r in _read_csv(out / "summary.csv")}
    assert len(rows) == 6
    assert rows[("9", "ddpg")]["n_seeds"] == "1" and rows[("9", "ddpg")]["seeds"] == "0"
    assert rows[("9", "ddpg")]["se"] == "nan"
    assert rows[("4", "ddpg_ad")]["n_seeds"] == "3"
    assert (rows[("4", "ddpg_ad")]["first_episode"], rows[("4", "ddpg_ad")]["last_episode"]) == (
        "11",
        "30",
    )
    assert rows[("4", "ddpg_ad")]["label"] == "DDPG with Action Descriptors"
    assert float(rows[("4", "ddpg_ad")]["run_time_s"]) == pytest.approx(0.01 * EPISODES)

    excluded = {r["run"]: r["reason"] for r in _read_csv(out / "excluded.csv")}
    assert set(excluded) == {"pde_model/k9/ddpg/seed1", "pde_model/k9/ddpg/seed2"}
    assert "12/30 episodes" in excluded["pde_model/k9/ddpg/seed1"]
    assert "data row 2" in excluded["pde_model/k9/ddpg/seed2"]

    md = (out / "summary.md").read_text()
    assert "pde_model/k9/ddpg/seed1" in md and "pde_model/k9/ddpg/seed2" in md
    assert "| PDE Model | 9 |" in md and "(n=1)" in md
    assert "DDPG with Separate NN" in md


def test_best_algorithm_is_bold_in_the_markdown_table(damaged_sweep):
    plot_sweep(damaged_sweep)
    md = (damaged_sweep / "figures" / "summary.md").read_text()
    row_k4 = next(line for line in md.splitlines() if line.startswith("| PDE Model | 4 |"))
    cells = row_k4.strip("|").split("|")[2:]
    assert [c.strip().startswith("**") for c in cells] == [False, False, True]  # ddpg_ad rises most


def test_include_incomplete_uses_the_stopped_run(damaged_sweep, tmp_path):
    plot_sweep(damaged_sweep, tmp_path / "out", include_incomplete=True)
    rows = {(r["action_dim"], r["algo"]): r for r in _read_csv(tmp_path / "out" / "summary.csv")}
    assert rows[("9", "ddpg")]["n_seeds"] == "1"  # seed 1 lacks the final window
    excluded = {r["run"] for r in _read_csv(tmp_path / "out" / "excluded.csv")}
    assert excluded == {"pde_model/k9/ddpg/seed2"}


def test_cli_latest_plots_the_newest_sweep(damaged_sweep, capsys):
    older = damaged_sweep.parent / "smoke_old"
    older.mkdir()
    (older / "multirun.yaml").write_text("{}")
    os.utime(older / "multirun.yaml", (0, 0))
    assert main(["--latest", str(damaged_sweep.parent)]) == 0
    printed = capsys.readouterr().out.split()
    assert str(damaged_sweep / "figures" / "fig_pde_model.png") in printed


def test_cli_without_usable_runs_writes_the_summary_and_fails(tmp_path, make_run, capsys):
    bad = make_run("heat_invader", 25, "ddpg", 0, [-0.5], state="failed")
    assert main([str(tmp_path), "--out", str(tmp_path / "out")]) == 1
    assert "no usable run" in capsys.readouterr().err
    assert str(bad.relative_to(tmp_path)) in (tmp_path / "out" / "summary.md").read_text()
    assert main([str(tmp_path / "nowhere")]) == 1
    with pytest.raises(SystemExit):
        main([str(tmp_path), "--last", "0"])


def test_plot_run_draws_train_and_eval_curves(make_run):
    run_dir = make_run("heat_invader", 100, "ddpg_ad", 3, [-0.5, -0.4, -0.3], evals={2: -0.2})
    path = plot_run(run_dir)
    assert path == run_dir / "learning_curve.png"
    assert matplotlib.image.imread(path).ndim == 3


def test_plot_run_raises_on_unreadable_metrics(tmp_path):
    with pytest.raises(RunLoadError, match="metrics.csv"):
        plot_run(tmp_path)
    (tmp_path / "metrics.csv").write_text("episode,mean_reward\n1,x\n")
    with pytest.raises(RunLoadError, match="data row 1"):
        plot_run(tmp_path)
