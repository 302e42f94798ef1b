"""End to end: the experiment configs, the smoke sweep through both launchers, its
aggregation, and the notebook.

One smoke sweep (joblib launcher, 6 populations of 2: 12 runs) is shared by the aggregation,
plotting and notebook tests; a second, narrower one (3 populations) goes through submitit's
local executor, the code path of the SLURM launcher.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from pdrl.algorithms import ALGO_NAMES
from pdrl.analysis import load_sweep
from pdrl.analysis.plot import plot_sweep
from pdrl.analysis.runs import expected_grid, sweep_grid

ROOT = Path(__file__).resolve().parents[1]
SMOKE_DIMS = (4, 9)
PAPER_ALGOS = ("ddpg", "ddpg_sep", "ddpg_ad")  # Figures 1 and 2
ALGOS = ALGO_NAMES  # the smoke sweep: every algorithm of the registry
SEEDS = (0, 1)

PAPER_GRIDS = {
    "fig1": ("pde_model", (36, 100, 256), range(30)),
    "fig2": ("heat_invader", (25, 50, 100, 200), range(50)),
    "smoke": ("pde_model", SMOKE_DIMS, SEEDS),
}


def compose(*overrides: str) -> dict:
    """The composed config with its ``hydra`` node, as a plain dict (not resolved)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from omegaconf import OmegaConf

    with initialize_config_dir(str(ROOT / "conf"), version_base="1.3"):
        cfg = hydra_compose("config", overrides=list(overrides), return_hydra_config=True)
    return OmegaConf.to_container(cfg, resolve=False)


@pytest.mark.parametrize("experiment", sorted(PAPER_GRIDS))
def test_experiment_configs_define_the_paper_grids(experiment):
    cfg = compose(f"+experiment={experiment}")
    env, dims, seeds = PAPER_GRIDS[experiment]
    algos = ALGOS if experiment == "smoke" else PAPER_ALGOS
    assert sweep_grid(cfg) == sorted((env, k, a, s) for k in dims for a in algos for s in seeds)
    assert cfg["hydra"]["sweep"]["dir"].startswith(f"sweeps/{experiment}_")
    assert "seed" not in cfg["hydra"]["sweeper"]["params"]  # one population per cell
    assert (cfg["seed"], cfg["population"]) == (0, len(seeds))
    assert "joblib" in cfg["hydra"]["launcher"]["_target_"].lower()
    if experiment != "smoke":
        assert cfg["train"]["episodes"] == 200


def test_the_algo_config_group_is_the_registry():
    assert sorted(p.stem for p in (ROOT / "conf" / "algo").glob("*.yaml")) == sorted(ALGO_NAMES)


def test_slurm_launcher_keys_are_overridable():
    cfg = compose(
        "+experiment=fig2",
        "hydra/launcher=slurm",
        "hydra.launcher.partition=gpu",
        "hydra.launcher.timeout_min=30",
        "hydra.launcher.cpus_per_task=4",
        "hydra.launcher.gpus_per_node=1",
    )
    launcher = cfg["hydra"]["launcher"]
    assert launcher["_target_"].endswith("SlurmLauncher")
    assert (launcher["partition"], launcher["timeout_min"]) == ("gpu", 30)
    assert (launcher["cpus_per_task"], launcher["gpus_per_node"]) == (4, 1)


def run_sweep(sweep_dir: Path, *overrides: str) -> subprocess.CompletedProcess:
    """``python -m pdrl.run -m +experiment=smoke`` into ``sweep_dir``; fails the test on error."""
    cmd = [sys.executable, "-m", "pdrl.run", "-m", "+experiment=smoke"]
    cmd += [f"hydra.sweep.dir={sweep_dir}", *overrides]
    env = os.environ | {"WANDB_MODE": "disabled", "HYDRA_FULL_ERROR": "1"}
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, (
        f"{' '.join(cmd)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    )
    return proc


@pytest.fixture(scope="module")
def smoke_sweep(tmp_path_factory) -> Path:
    """The full smoke grid, run once through the joblib launcher (2 workers)."""
    sweep_dir = tmp_path_factory.mktemp("sweeps") / "smoke"
    run_sweep(sweep_dir, "hydra.launcher.n_jobs=2")
    return sweep_dir


def test_joblib_smoke_sweep_finds_every_run(smoke_sweep):
    grid = {("pde_model", k, a, s) for k in SMOKE_DIMS for a in ALGOS for s in SEEDS}
    assert set(expected_grid(smoke_sweep)) == grid  # multirun.yaml read back correctly
    sweep = load_sweep(smoke_sweep)
    assert sweep.skipped == [] and sweep.missing == []
    assert {(*r.cell, r.seed) for r in sweep.usable()} == grid
    for run in sweep.runs:
        assert run.path == smoke_sweep / f"pde_model/k{run.action_dim}/{run.algo}/seed{run.seed}"
        assert run.n_episodes == run.total_episodes
        assert run.population == len(SEEDS)  # the members share their process's wall time
        assert (run.path / "learning_curve.png").is_file()
        assert (run.path.parent / "figures" / "summary.md").is_file()  # the population's


def test_smoke_sweep_figure_and_table(smoke_sweep, tmp_path):
    written = plot_sweep(smoke_sweep, tmp_path)
    figures = {"fig_pde_model.png", "fig_pde_model.pdf", "fig_pde_model_eval.png", "summary.md"}
    assert {p.name for p in written} >= figures  # the runs evaluate after their last episode
    with (tmp_path / "summary.csv").open(newline="") as f:
        table = list(csv.DictReader(f))
    for metric in ("mean_reward", "eval_mean_reward"):
        rows = [r for r in table if r["metric"] == metric]
        assert sorted((int(r["action_dim"]), r["algo"]) for r in rows) == sorted(
            (k, a) for k in SMOKE_DIMS for a in ALGOS
        )
        assert {r["n_seeds"] for r in rows} == {str(len(SEEDS))}


def test_submitit_local_smoke_sweep_finds_every_run(tmp_path):
    # the smoke grid narrowed to one action dim: submitit starts every job at once
    sweep_dir = tmp_path / "smoke_submitit"
    run_sweep(sweep_dir, "hydra/launcher=local_submitit", "action_dim=4")
    sweep = load_sweep(sweep_dir)
    grid = {("pde_model", 4, a, s) for a in ALGOS for s in SEEDS}
    assert set(expected_grid(sweep_dir)) == grid
    assert sweep.skipped == [] and sweep.missing == []
    assert {(*r.cell, r.seed) for r in sweep.usable()} == grid
    assert (sweep_dir / ".submitit").is_dir()  # really went through submitit


def test_notebook_executes_on_the_smoke_sweep(smoke_sweep, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("PDRL_SWEEP", str(smoke_sweep))
    nb = nbformat.read(ROOT / "notebooks" / "reproduce.ipynb", as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}
    )
    client.execute()
    text = "\n".join(
        out.get("text", "") for cell in nb.cells if cell.cell_type == "code" for out in cell.outputs
    )
    assert f"{len(SMOKE_DIMS) * len(ALGOS) * len(SEEDS)} complete" in text
    images = [
        out
        for cell in nb.cells
        if cell.cell_type == "code"
        for out in cell.outputs
        if "image/png" in out.get("data", {})
    ]
    assert len(images) >= 2  # the sweep figure and the Heat Invader episodes


def test_a_sweep_with_one_bad_job_fails_before_any_job_starts(tmp_path):
    sweep_dir = tmp_path / "bad"
    cmd = [sys.executable, "-m", "pdrl.run", "-m", "+experiment=smoke", "action_dim=4,0"]
    cmd += ["seed=0,x", f"hydra.sweep.dir={sweep_dir}"]
    env = os.environ | {"WANDB_MODE": "disabled"}
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error: sweep job")]
    jobs = 2 * 2 * len(ALGOS)  # only action_dim=4 seed=0 is valid, for each algorithm
    bad = jobs - len(ALGOS)
    assert len(errors) == bad
    assert any("action_dim=0 is invalid" in e for e in errors)
    assert any("seed='x' is invalid" in e for e in errors)
    assert f"{bad} of {jobs} sweep jobs are invalid; nothing was started" in proc.stderr
    assert not sweep_dir.exists()  # no sweep folder, no run folder
