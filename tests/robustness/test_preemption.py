"""Pre-emption: SIGKILL at several instants (a checkpoint write included), SIGTERM, corruption.

One run folder is killed five times at five different instants and restarted with the same
command each time; it must end with every episode in ``metrics.csv`` exactly once and, with a
checkpoint every episode, with the uninterrupted run's curve and final actor, bit for bit. The
exact instants inside a file write come from ``stall_run.py`` (the run freezes at a chosen
``fsync``/``os.replace`` and is SIGKILLed there); the first kill is at a plain, timing-driven
instant after a few episodes.
"""

import json
import signal
from pathlib import Path

from robust_run import (
    EPISODES,
    Child,
    actor_weights,
    checkpoint_episode,
    cli,
    curve,
    metrics_rows,
    run_cli,
    same_weights,
    status,
)


def assert_consistent_prefix(run: Path, reference: list[tuple[str, ...]], when: str) -> None:
    """After a kill: status.json and config.yaml parse; metrics rows are episodes 1..n once each
    and equal the uninterrupted run's first n rows."""
    json.loads((run / "status.json").read_text())
    assert (run / "config.yaml").read_text().strip(), when
    rows = curve(run)
    assert [int(r[0]) for r in rows] == list(range(1, len(rows) + 1)), (when, rows)
    assert rows == reference[: len(rows)], when


def newest_checkpoint_episode(run: Path) -> int:
    for name in ("checkpoint.pt", "checkpoint.prev.pt"):
        if (run / name).exists():
            return checkpoint_episode(run / name)
    raise AssertionError(f"no checkpoint in {run}")


def test_sigkill_at_five_instants_then_resume_equals_uninterrupted_run(baseline, tmp_path):
    reference = curve(baseline)
    assert len(reference) == EPISODES
    run, log = tmp_path / "run", tmp_path / "run.log"

    # 1. a hard kill at whatever instant the run is at, after a couple of episodes
    child = Child(cli(run), log)
    child.wait_until("2 episodes", lambda: len(metrics_rows(run)) >= 2)
    child.kill()
    assert_consistent_prefix(run, reference, "kill after 2 episodes")

    # 2-5. frozen at an exact file operation, then SIGKILLed (each run resumes the last one)
    def stalls():
        yield "fsync:checkpoint.pt.new.tmp:2", "checkpoint temp file written, not renamed"
        yield "replace:checkpoint.pt:1", "checkpoint.pt moved to .prev, new one not in place"
        yield "fsync:metrics.csv:2", "metrics row written, its checkpoint not"
        chunk = f"{newest_checkpoint_episode(run) + 2:06d}.pt.tmp"
        yield f"replace:{chunk}:1", "replay chunk renamed into place, its checkpoint not"

    for i, (stall, what) in enumerate(stalls()):
        marker = tmp_path / f"stall{i}"
        child = Child(cli(run, stall=True), log, PDRL_STALL=stall, PDRL_STALL_MARKER=str(marker))
        child.wait_until(f"the stall at {stall}", marker.exists)
        if stall.startswith("replace:checkpoint.pt:"):
            assert not (run / "checkpoint.pt").exists() and (run / "checkpoint.prev.pt").exists()
        child.kill()
        assert "resumed from" in child.output(), child.output()
        if stall.startswith("fsync:checkpoint"):  # a torn temp file, as a kill mid-write leaves
            tmp = run / "checkpoint.pt.new.tmp"
            tmp.write_bytes(tmp.read_bytes()[: tmp.stat().st_size // 2])
        assert_consistent_prefix(run, reference, what)

    # 6. a corrupt (truncated) checkpoint.pt: detected, the previous generation is used
    ckpt = run / "checkpoint.pt"
    corrupt_episode = checkpoint_episode(ckpt)
    prev_episode = checkpoint_episode(run / "checkpoint.prev.pt")
    ckpt.write_bytes(ckpt.read_bytes()[: ckpt.stat().st_size // 2])
    rc, out = run_cli(run, log=log)
    assert rc == 0, out
    assert "checkpoint.pt is corrupt" in out or f"{ckpt} is corrupt" in out, out
    assert f"resumed from checkpoint.prev.pt at episode {prev_episode}" in out, out
    assert prev_episode < corrupt_episode

    # nothing lost, nothing twice, the same numbers as if never interrupted
    assert status(run)["state"] == "completed"
    episodes = [int(r["episode"]) for r in metrics_rows(run)]
    assert episodes == list(range(1, EPISODES + 1))
    assert curve(run) == reference
    assert same_weights(actor_weights(run), actor_weights(baseline))


def test_sigterm_writes_a_final_checkpoint_and_the_run_resumes(baseline, tmp_path):
    # checkpoints only at the end: any checkpoint before that is the one SIGTERM triggered
    sparse = "train.checkpoint_every=1000"
    run, log = tmp_path / "run", tmp_path / "run.log"
    child = Child(cli(run, sparse), log)
    child.wait_until("3 episodes", lambda: len(metrics_rows(run)) >= 3)
    child.proc.send_signal(signal.SIGTERM)
    rc = child.wait()
    assert rc == 143, child.output()  # 128 + SIGTERM: "pre-empted, resumable" to a scheduler
    done = len(metrics_rows(run))
    assert 3 <= done < EPISODES
    state = status(run)
    assert state["state"] == "running" and "SIGTERM" in state["message"], state
    assert state["episode"] == done
    assert checkpoint_episode(run / "checkpoint.pt") == done
    assert not (run / "checkpoint.prev.pt").exists()  # it was the first and only checkpoint

    rc, out = run_cli(run, sparse, log=log)
    assert rc == 0, out
    assert f"resumed from checkpoint.pt at episode {done}" in out, out
    assert status(run)["state"] == "completed"
    # the checkpoint interval changes nothing in the numbers
    assert curve(run) == curve(baseline)
    assert same_weights(actor_weights(run), actor_weights(baseline))
