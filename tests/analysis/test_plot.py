"""Figures and summaries from synthetic sweeps, including a truncated and a corrupt run."""

from __future__ import annotations

import csv
import json
import math
import os

import matplotlib.image
import numpy as np
import pytest

import pdrl.analysis.plot as plot_module
from pdrl.analysis.plot import main, plot_run, plot_sweep
from pdrl.analysis.runs import RunLoadError

EPISODES = 30
STOPPED_AT = 12  # episodes the stopped run wrote
LAST = 20  # plot_sweep's default final window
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
    (truncated / "metrics.csv").write_text("\n".join(metrics[: 1 + STOPPED_AT]) + "\n")
    status = {"state": "running", "episode": STOPPED_AT, "total_episodes": EPISODES, "message": ""}
    (truncated / "status.json").write_text(json.dumps(status))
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

    table = _read_csv(out / "summary.csv")
    assert {r["metric"] for r in table} == {"mean_reward"}  # no run logged an evaluation
    rows = {(r["action_dim"], r["algo"]): r for r in table}
    assert len(rows) == 6
    assert rows[("9", "ddpg")]["n_seeds"] == "1" and rows[("9", "ddpg")]["seeds"] == "0"
    assert rows[("9", "ddpg")]["se"] == "nan"
    assert rows[("4", "ddpg_ad")]["n_seeds"] == "3"
    assert (rows[("4", "ddpg_ad")]["first_episode"], rows[("4", "ddpg_ad")]["last_episode"]) == (
        str(EPISODES - LAST + 1),
        str(EPISODES),
    )
    assert rows[("4", "ddpg_ad")]["label"] == "DDPG with Action Descriptors"
    assert float(rows[("4", "ddpg_ad")]["run_time_s"]) == pytest.approx(0.01 * EPISODES)

    excluded = {r["run"]: r["reason"] for r in _read_csv(out / "excluded.csv")}
    assert set(excluded) == {"pde_model/k9/ddpg/seed1", "pde_model/k9/ddpg/seed2"}
    assert f"{STOPPED_AT}/{EPISODES} episodes" in excluded["pde_model/k9/ddpg/seed1"]
    assert "data row 2" in excluded["pde_model/k9/ddpg/seed2"]

    md = (out / "summary.md").read_text()
    assert "No run logged evaluations." in md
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


# Eval sweep: 3 seeds evaluated after episodes 2, 4, 6 and 8. Hand computation per episode:
#   ep2: -1, -2, -3        mean -2    s = 1                                    se = 1/sqrt(3)
#   ep4: -0.8, -1, -1.2    mean -1    s = sqrt((0.04 + 0 + 0.04) / 2) = 0.2    se = 0.2/sqrt(3)
#   ep6: -0.6 (x3)         mean -0.6  s = 0                                    se = 0
#   ep8: -0.4, -0.1, -0.4  mean -0.3  s = sqrt((0.01 + 0.04 + 0.01) / 2)       se = 0.1
# Last 3 evaluations (episodes 4-8) per seed: -1.8/3, -1.7/3, -2.2/3 -> mean -5.7/9,
#   s = sqrt((0.01 + 0.04 + 0.09) / 2) / 3 = sqrt(0.07) / 3, se = sqrt(0.07) / (3 sqrt(3))
EVALS = {
    0: {2: -1.0, 4: -0.8, 6: -0.6, 8: -0.4},
    1: {2: -2.0, 4: -1.0, 6: -0.6, 8: -0.1},
    2: {2: -3.0, 4: -1.2, 6: -0.6, 8: -0.4},
}
EVAL_EPISODES = [2, 4, 6, 8]
EVAL_MEAN = [-2.0, -1.0, -0.6, -0.3]
EVAL_SE = [1 / math.sqrt(3), 0.2 / math.sqrt(3), 0.0, 0.1]


@pytest.fixture
def eval_sweep(tmp_path, make_run):
    root = tmp_path / "sweep"
    for seed, evals in EVALS.items():
        make_run("pde_model", 4, "ddpg_ad", seed, [-1.0 + 0.1 * seed] * 8, evals=evals, root=root)
    return root


@pytest.fixture
def drawn(monkeypatch):
    """The figures plot_sweep saves, in order, as (figure, its first axes)."""
    figures = []

    def recording_plot_env(curves, *args, **kwargs):
        fig = real_plot_env(curves, *args, **kwargs)
        figures.append((fig, fig.axes[0]))
        return fig

    real_plot_env = plot_module.plot_env
    monkeypatch.setattr(plot_module, "plot_env", recording_plot_env)
    return figures


def test_eval_figure_points_are_seed_mean_and_se_at_evaluated_episodes(eval_sweep, drawn):
    written = plot_sweep(eval_sweep, smooth=3)
    names = {p.name for p in written}
    assert {"fig_pde_model.png", "fig_pde_model_eval.png", "fig_pde_model_eval.pdf"} <= names
    assert matplotlib.image.imread(eval_sweep / "figures" / "fig_pde_model_eval.png").ndim == 3
    (_, train_ax), (_, eval_ax) = drawn
    assert "moving average over 3 episodes" in train_ax.get_ylabel()
    label = eval_ax.get_ylabel().replace("\n", " ")
    assert label == "Mean reward per step (deterministic evaluation)"
    (line,) = eval_ax.lines
    assert line.get_marker() == "o"
    np.testing.assert_array_equal(line.get_xdata(), EVAL_EPISODES)  # no NaN episodes drawn
    np.testing.assert_allclose(line.get_ydata(), EVAL_MEAN, rtol=1e-12)
    band = np.concatenate([p.vertices for p in eval_ax.collections[0].get_paths()])
    for x, mean, se in zip(EVAL_EPISODES, EVAL_MEAN, EVAL_SE, strict=True):
        ys = band[band[:, 0] == x, 1]
        assert ys.min() == pytest.approx(mean - se) and ys.max() == pytest.approx(mean + se)


def test_legend_sits_below_the_panel_inside_the_saved_figure(eval_sweep, drawn):
    plot_sweep(eval_sweep)
    for fig, ax in drawn:
        fig.canvas.draw()  # constrained layout places the legend
        legend = ax.get_legend().get_window_extent()
        panel = ax.get_window_extent()
        assert legend.y1 < panel.y0  # it covers no curve
        assert legend.y0 >= 0 and legend.x0 >= 0 and legend.x1 <= fig.bbox.x1  # not cut off


def test_summary_has_a_final_evaluation_row_per_cell(eval_sweep):
    plot_sweep(eval_sweep)
    out = eval_sweep / "figures"
    rows = {r["metric"]: r for r in _read_csv(out / "summary.csv")}
    assert set(rows) == {"mean_reward", "eval_mean_reward"}
    ev = rows["eval_mean_reward"]
    assert (ev["first_episode"], ev["last_episode"], ev["n_seeds"], ev["seeds"]) == (
        "4",
        "8",
        "3",
        "0 1 2",
    )
    assert float(ev["mean"]) == pytest.approx(-5.7 / 9)
    assert float(ev["se"]) == pytest.approx(math.sqrt(0.07) / (3 * math.sqrt(3)))
    assert float(rows["mean_reward"]["mean"]) == pytest.approx(-0.9)  # seeds at -1, -0.9, -0.8
    md = (out / "summary.md").read_text()
    assert "## Final performance (deterministic evaluation)" in md
    assert "last 3 evaluations" in md and f"{-5.7 / 9:.4g} ±" in md


@pytest.mark.parametrize(
    ("metric", "figures"),
    [("mean_reward", {"fig_pde_model.png"}), ("eval_mean_reward", {"fig_pde_model_eval.png"})],
)
def test_metric_option_picks_the_figures(eval_sweep, tmp_path, metric, figures):
    assert main([str(eval_sweep), "--out", str(tmp_path / "o"), "--metric", metric]) == 0
    assert {p.name for p in (tmp_path / "o").glob("*.png")} == figures


def test_eval_figure_is_skipped_without_evaluations(tmp_path, make_run, capsys):
    make_run("pde_model", 4, "ddpg", 0, [-1.0, -0.5])
    assert main([str(tmp_path), "--out", str(tmp_path / "o")]) == 0
    assert "no evaluation figure" in capsys.readouterr().err
    assert main([str(tmp_path), "--out", str(tmp_path / "o"), "--metric", "eval_mean_reward"]) == 1
    assert "no usable run with eval_mean_reward" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["--smooth", "0"], ["--smooth", "-2"], ["--smooth", "x"]])
def test_cli_rejects_a_bad_smoothing_window(eval_sweep, capsys, argv):
    with pytest.raises(SystemExit) as exit_info:
        main([str(eval_sweep), *argv])
    assert exit_info.value.code == 2
    assert "--smooth" in capsys.readouterr().err
    assert not (eval_sweep / "figures").exists()  # rejected before any work


def test_plot_sweep_rejects_bad_options_before_any_work(eval_sweep):
    with pytest.raises(ValueError, match=r"smooth=0 is invalid: must be an integer >= 1"):
        plot_sweep(eval_sweep, smooth=0)
    with pytest.raises(ValueError, match=r"metric=.eval. is invalid: allowed values are"):
        plot_sweep(eval_sweep, metric="eval")
    assert not (eval_sweep / "figures").exists()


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
