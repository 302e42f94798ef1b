"""Reference controllers on every figure and table, and the credit-assignment diagnostics in
the summary, from synthetic run folders (old ones without either still load and plot)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from matplotlib.colors import to_rgb

import pdrl.analysis.plot as plot_module
from pdrl.analysis import load_sweep
from pdrl.analysis.plot import main, plot_run, plot_sweep

LABELS = {
    "zero": "zero action",
    "best_constant": "best constant",
    "proportional": "proportional",
    "bptt": "BPTT reference",
}
REFS = {
    4: {"zero": -0.03, "best_constant": -0.025, "proportional": -0.012},
    9: {"zero": -0.05, "best_constant": -0.04, "proportional": -0.02},
}
BPTT = {4: -0.008, 9: -0.015}
ALGOS = ("ddpg", "ddpg_ad")
EPISODES = 6
EVAL_EPISODES = (2, 4, 6)
# credit_corr / action_corr per seed at the evaluated episodes 2, 4, 6
CREDIT = {0: {2: (0.1, 0.0), 4: (0.3, 0.2), 6: (0.5, 0.4)}, 1: {2: (0.2, 0.1), 4: (0.4, 0.6)}}


@pytest.fixture
def figures(monkeypatch):
    """Every figure the plot module creates, in order."""
    made = []
    real = plot_module._new_figure

    def recording(n_panels):
        fig, axes = real(n_panels)
        made.append(fig)
        return fig, axes

    monkeypatch.setattr(plot_module, "_new_figure", recording)
    return made


def reference_lines(ax) -> dict[str, object]:
    """The horizontal reference lines of ``ax`` by legend label."""
    return {line.get_label(): line for line in ax.lines if line.get_label() in LABELS.values()}


@pytest.fixture
def sweep(tmp_path, make_run):
    """pde_model k=4 and k=9, two algorithms x two seeds, every run with references.json;
    seed 1 evaluated one time less (its episode 6 evaluation has no diagnostics)."""
    root = tmp_path / "sweep"
    for k in (4, 9):
        for algo in ALGOS:
            for seed in (0, 1):
                make_run(
                    "pde_model",
                    k,
                    algo,
                    seed,
                    [-0.1 + 0.01 * e for e in range(EPISODES)],
                    evals={e: -0.05 + 0.001 * e for e in EVAL_EPISODES},
                    diagnostics=CREDIT[seed],
                    references={**REFS[k], "best_constant_value": 0.3, "eval_episodes": 5},
                    root=root,
                )
    (root / "references").mkdir()
    bptt_k4 = {"env": "pde_model", "action_dim": 4, "bptt": BPTT[4], "eval_episodes": 5}
    (root / "references" / "bptt_k4.json").write_text(json.dumps(bptt_k4))
    return root


@pytest.fixture
def bptt_k9(tmp_path):
    """A BPTT summary outside the sweep, as ``python -m pdrl.bptt --out`` writes it."""
    path = tmp_path / "elsewhere" / "bptt_pde_k9.json"
    path.parent.mkdir()
    doc = {"bptt": BPTT[9], "env": "pde_model", "action_dim": 9, "references": {"zero": -9.0}}
    path.write_text(json.dumps(doc))
    return path


def test_every_panel_draws_the_reference_lines(sweep, bptt_k9, figures):
    plot_sweep(sweep, references=[bptt_k9])
    assert len(figures) == 2  # training and evaluation figures
    for fig in figures:
        for ax, k in zip(fig.axes, (4, 9), strict=True):
            lines = reference_lines(ax)
            assert set(lines) == set(LABELS.values()), k
            want = {**REFS[k], "bptt": BPTT[k]}  # the runs' zero wins over the file's
            for key, label in LABELS.items():
                np.testing.assert_allclose(lines[label].get_ydata(), [want[key]] * 2)
                r, g, b = to_rgb(lines[label].get_color())
                assert r == g == b  # grey tones
            assert len({str(line.get_linestyle()) for line in lines.values()}) == 4
            legend = [t.get_text() for t in ax.get_legend().get_texts()]
            assert set(LABELS.values()) <= set(legend)


def test_only_run_references_without_bptt_files(sweep, figures):
    (sweep / "references" / "bptt_k4.json").unlink()
    plot_sweep(sweep, metric="eval_mean_reward")
    (fig,) = figures
    for ax in fig.axes:
        assert set(reference_lines(ax)) == {"zero action", "best constant", "proportional"}


def test_references_anywhere_in_the_sweep_are_found_and_run_files_are_not_bptt(sweep, figures):
    (sweep / "references" / "bptt_k4.json").rename(sweep / "references_bptt_k4.json")
    not_bptt = {"env": "pde_model", "action_dim": 9, "zero": 1.0}
    (sweep / "pde_model" / "references_other.json").write_text(json.dumps(not_bptt))
    plot_sweep(sweep, metric="eval_mean_reward")
    ax4, ax9 = figures[0].axes
    assert reference_lines(ax4)["BPTT reference"].get_ydata()[0] == BPTT[4]
    assert "BPTT reference" not in reference_lines(ax9)
    assert reference_lines(ax9)["zero action"].get_ydata()[0] == REFS[9]["zero"]


def test_a_bptt_file_scored_on_other_evaluation_episodes_warns(sweep, figures):
    other = {"env": "pde_model", "action_dim": 4, "bptt": -0.001, "eval_episodes": 3}
    (sweep / "references" / "bptt_k4.json").write_text(json.dumps(other))
    with pytest.warns(UserWarning, match="scored on 3 evaluation episodes .* the runs on 5"):
        plot_sweep(sweep, metric="eval_mean_reward")
    assert reference_lines(figures[0].axes[0])["BPTT reference"].get_ydata()[0] == -0.001


def test_references_that_differ_between_seeds_warn_and_draw_their_mean(sweep, figures):
    path = sweep / "pde_model/k4/ddpg/seed1/references.json"
    doc = json.loads(path.read_text())
    doc["zero"] = -0.07
    path.write_text(json.dumps(doc))
    with pytest.warns(UserWarning, match=r"pde_model k=4: reference 'zero' differs"):
        plot_sweep(sweep, metric="eval_mean_reward")
    zero = reference_lines(figures[0].axes[0])["zero action"].get_ydata()[0]
    assert zero == pytest.approx((3 * REFS[4]["zero"] - 0.07) / 4)


def _read_csv(path):
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_summary_puts_references_and_credit_beside_the_agents(sweep, bptt_k9):
    plot_sweep(sweep, last_evals=2, references=[bptt_k9])
    out = sweep / "figures"
    rows = _read_csv(out / "summary.csv")
    assert len(rows) == 8  # 2 dims x 2 algos x 2 metrics
    for row in rows:
        k = int(row["action_dim"])
        for key in ("zero", "best_constant", "proportional"):
            assert float(row[f"reference_{key}"]) == pytest.approx(REFS[k][key])
        assert float(row["reference_bptt"]) == pytest.approx(BPTT[k])
        # last 2 evaluations with diagnostics: episodes 4 and 6; seed 1 lacks episode 6
        assert float(row["credit_corr"]) == pytest.approx((0.3 + 0.5) / 2)
        assert row["credit_corr_se"] == "nan"  # one seed
        assert float(row["action_corr"]) == pytest.approx((0.2 + 0.4) / 2)
    md = (out / "summary.md").read_text()
    header = next(line for line in md.splitlines() if line.startswith("| env |"))
    assert header.endswith("| zero action | best constant | proportional | BPTT reference |")
    k4 = next(line for line in md.splitlines() if line.startswith("| PDE Model | 4 |"))
    assert k4.endswith(f"| {-0.03:.4g} | {-0.025:.4g} | {-0.012:.4g} | {-0.008:.4g} |")
    assert "## Credit assignment (deterministic evaluation)" in md
    assert "### `credit_corr`" in md and f"{0.4:.4g} ± n/a (n=1)" in md


def test_old_runs_without_references_or_diagnostics_still_plot(tmp_path, make_run, figures):
    for seed in (0, 1):
        make_run("pde_model", 4, "ddpg", seed, [-0.5, -0.4, -0.3], evals={3: -0.2})
    written = plot_sweep(tmp_path, tmp_path / "out")
    assert {"fig_pde_model.png", "fig_pde_model_eval.png"} <= {p.name for p in written}
    for fig in figures:
        assert reference_lines(fig.axes[0]) == {}
        assert len(fig.axes[0].lines) == 1  # the algorithm's curve only
    rows = _read_csv(tmp_path / "out" / "summary.csv")
    assert all(r["credit_corr"] == r["reference_zero"] == "" for r in rows)
    md = (tmp_path / "out" / "summary.md").read_text()
    assert "No run logged credit-assignment diagnostics" in md
    assert "zero action" not in md


def test_unreadable_run_references_are_noted_and_ignored(sweep, figures):
    (sweep / "pde_model/k4/ddpg/seed0/references.json").write_text("{not json")
    run = next(r for r in load_sweep(sweep).runs if r.path.name == "seed0" and r.action_dim == 4)
    assert run.references is None and any("references ignored" in n for n in run.notes)
    plot_sweep(sweep, metric="eval_mean_reward")  # the other runs still give the lines
    assert reference_lines(figures[0].axes[0])["zero action"].get_ydata()[0] == REFS[4]["zero"]


def test_cli_references_option(sweep, bptt_k9, tmp_path, capsys, figures):
    out = tmp_path / "out"
    assert main([str(sweep), "--out", str(out), "--references", str(bptt_k9)]) == 0
    assert "BPTT reference" in reference_lines(figures[0].axes[1])
    missing = tmp_path / "nope.json"
    assert main([str(sweep), "--out", str(tmp_path / "o2"), "--references", str(missing)]) == 1
    assert "nope.json" in capsys.readouterr().err
    assert not (tmp_path / "o2").exists()  # rejected before anything is written


def test_learning_curve_draws_its_own_references(make_run, figures):
    run_dir = make_run(
        "pde_model", 4, "ddpg_ad", 0, [-0.5, -0.4], evals={2: -0.3}, references=REFS[4]
    )
    plot_run(run_dir)
    (fig,) = figures
    lines = reference_lines(fig.axes[0])
    assert set(lines) == {"zero action", "best constant", "proportional"}
    assert lines["proportional"].get_ydata()[0] == REFS[4]["proportional"]
    legend = {t.get_text() for t in fig.axes[0].get_legend().get_texts()}
    assert {"train", "eval (no noise)", "zero action"} <= legend


def test_learning_curve_and_sweep_figures_share_axis_labels(make_run, figures, tmp_path):
    run_dir = make_run("pde_model", 4, "ddpg_ad", 0, [-0.5, -0.4], evals={2: -0.3})
    plot_run(run_dir)
    plot_sweep(tmp_path, out_dir=tmp_path / "out")
    run_ax, train_ax, eval_ax = (fig.axes[0] for fig in figures)
    assert run_ax.get_ylabel() == "Mean reward per step"  # the metrics are per env step
    assert train_ax.get_ylabel() == "Mean reward per step\n(training episodes)"
    assert eval_ax.get_ylabel() == "Mean reward per step\n(deterministic evaluation)"
    assert {ax.get_xlabel() for ax in (run_ax, train_ax, eval_ax)} == {"Number of Episodes"}


def test_learning_curve_without_references_has_no_lines(make_run, figures):
    run_dir = make_run("pde_model", 4, "ddpg_ad", 0, [-0.5, -0.4])
    plot_run(run_dir)
    assert reference_lines(figures[0].axes[0]) == {}
    assert not math.isnan(figures[0].axes[0].lines[0].get_ydata()[0])
