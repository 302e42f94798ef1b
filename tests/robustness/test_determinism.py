"""Determinism on CPU: the same command and seed give the same metrics and actor, bit for bit.

``metrics.csv`` is compared on every column except ``wall_time_s`` (the contract's only
wall-clock column); floats are written as their shortest round-trip ``repr``, so equal strings
are equal bits. What CUDA does not promise (cuBLAS reduction order, atomics in scatter/index
kernels, TF32) is documented in the robustness report, not tested here: the suite runs on CPU.
"""

from robust_run import (
    actor_weights,
    compose,
    curve,
    metrics_rows,
    run_cli,
    same_weights,
    train_in_process,
)


def test_same_seed_gives_identical_metrics_and_actor(baseline, tmp_path):
    run = tmp_path / "run"
    rc, out = run_cli(run)
    assert rc == 0, out
    header = (run / "metrics.csv").read_text().splitlines()[0]
    assert header == (baseline / "metrics.csv").read_text().splitlines()[0]
    assert curve(run) == curve(baseline)
    assert all(row["eval_mean_reward"] for row in metrics_rows(run)[3::4])  # evals compared too
    assert same_weights(actor_weights(run), actor_weights(baseline))
    assert (run / "config.yaml").read_bytes() == (baseline / "config.yaml").read_bytes()


def test_different_seed_gives_a_different_run(baseline, tmp_path):
    assert compose("seed=1")["seed"] == 1
    result = train_in_process(tmp_path / "run", "seed=1")
    assert result.state == "completed", result.message
    ours, theirs = metrics_rows(tmp_path / "run"), metrics_rows(baseline)
    assert len(ours) == len(theirs)
    # every episode's initial field and disturbance depend on the seed: every reward differs
    assert all(a["mean_reward"] != b["mean_reward"] for a, b in zip(ours, theirs, strict=True))
    assert not same_weights(actor_weights(tmp_path / "run"), actor_weights(baseline))
