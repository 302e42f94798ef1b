"""The training loop of Algorithm 1 (DDPG, with or without action descriptors; any algorithm
of the registry :mod:`pdrl.algorithms`) for a seed population, resumable. A single run is a
population of one.

One iteration = one episode of ``horizon`` steps in each of every member's ``num_envs`` envs
(one batched rollout), then ``round(updates_per_step * frames)`` gradient updates per member,
an optional deterministic evaluation, one ``metrics.csv`` row per member, and a checkpoint per
member every ``checkpoint_every`` episodes.

Run folders. ``population=1``: the run dir is the member's folder. ``population=N``: member
``s`` writes ``<run dir>/seed<s>/``, the folder the single run ``seed=s`` would write, with the
same contents (``config.yaml`` with its own seed, ``metrics.csv``, ``status.json``,
checkpoints, ``actor.pt``, ``references.json``), so analysis, plots and wandb (one run per
member) see ``N`` ordinary runs.

Reproducibility and resume. Member ``s`` is the experiment ``seed=s`` (see
:mod:`pdrl.train.components`): training episode ``n`` re-seeds its envs with
``training_episode_seed(s, n)`` before its reset, its networks are initialised from the
global RNG seeded with ``s``, and every other draw comes from its own generator, whose state
is saved in its checkpoint with its actor, its learner's state (critics, targets, its slice of
both Adam states), the noise schedule and the counters; the replay itself is journaled per
episode in its folder (:class:`~pdrl.train.checkpoint.ReplayJournal`). A restarted run resumes
every live member from the newest episode that all of them have checkpointed (each folder
keeps two generations) and continues as if never stopped: on CPU the same metrics, bit for
bit, except the ``wall_time_s`` column, whatever the checkpoint interval. Episodes after that
checkpoint are recomputed, and each ``metrics.csv`` is first cut back to it (no duplicates, no
gaps). The evaluation and its credit-assignment diagnostic (:mod:`pdrl.train.diagnostics`) draw
no random numbers, and the reference controllers of ``references.json`` are scored before any
member is seeded, so neither changes a training curve. On CUDA the same holds only up to
floating-point non-determinism (cuBLAS/cuDNN reduction order, atomics). Changing
``num_threads`` between a run and its resume can do the same on CPU.

Failure. A member that diverges is marked failed in its folder (status ``failed``, the
message naming what went non-finite and where) and stops; the others go on. A diverged member
stays failed when the population is rerun (it would diverge again), and a member that
completed stays complete; a crashed one (another exception: status message ``crashed: ...``)
is resumed with the others.
"""

from __future__ import annotations

import io
import json
import math
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import numpy as np
import torch
import yaml
from tensordict import TensorDictBase
from tqdm.auto import tqdm

from pdrl import baselines
from pdrl.agents.io import actor_payload
from pdrl.config import ConfigError, RunSpec
from pdrl.train.checkpoint import FORMAT, ReplayJournal, load_checkpoints, save_checkpoint
from pdrl.train.components import (
    REPLAY_KEYS,
    Population,
    PopulationPolicy,
    build_population,
    make_learner,
)
from pdrl.train.diagnostics import DIAGNOSTIC_COLUMNS, credit_diagnostics
from pdrl.train.guards import Divergence, StopFlag, check_batch
from pdrl.train.learners.base import Learner
from pdrl.train.loggers import ScalarLogger, make_logger, prune_csv_mirrors
from pdrl.train.rundir import RunFolder, Unresumable, atomic_torch_save, atomic_write_bytes
from pdrl.train.timing import Timings

EXIT_FAILED = 1
EXIT_INTERRUPTED = 143  # 128 + SIGTERM, what schedulers expect from a pre-empted job
RESUME_FREE_KEYS = (
    "logger",
    "train.progress",
    "num_threads",
    "plot",
    "population",
    "train.member_batching",
    "train.restart",
    "train.eval_frames",
)
EVAL_FRAME = "eval_frame.png"
"""The latest evaluation's picture in the run folder (``train.eval_frames``)."""
EVAL_PAIRS = "eval_pairs.npz"
"""The latest evaluation's (region temperature, action) pairs (``train.eval_frames``)."""
REFERENCES_FILE = "references.json"
"""Reference controllers' scores, in the run folder (see :meth:`Trainer.write_references`)."""
EVAL_COLUMNS = ("eval_mean_reward", *DIAGNOSTIC_COLUMNS)
CRASHED = "crashed: "
"""Start of the status message of a run stopped by an exception other than a divergence (a
full disk, a bug): unlike a diverged member, a crashed one is resumed by a rerun."""
RESTART_HINT = "rerun with train.restart=true to start it over (its metrics are deleted)"


def training_episode_seed(seed: int, episode: int) -> int:
    """Env seed of training episode ``episode`` (1-based) of a run with seed ``seed``."""
    state = np.random.SeedSequence([seed, episode]).generate_state(2, dtype=np.uint32)
    return int(state[0]) << 30 ^ int(state[1])


@dataclass(frozen=True)
class TrainResult:
    """How a call to :meth:`Trainer.run` ended (``state``: completed | failed | interrupted;
    ``failed`` when any member failed). ``episodes``: the episodes done by the live members."""

    run_dir: Path
    state: str
    episodes: int
    total_episodes: int
    message: str
    exit_code: int


@dataclass
class Member:
    """One member of the population: its seed, folder, config and dashboard logger."""

    seed: int
    folder: RunFolder
    config: dict[str, Any]
    logger: ScalarLogger | None = None
    done: int = 0  # episodes in its metrics.csv
    previously_failed: str | None = None  # why it diverged (in an earlier session or this one)
    completed: bool = False  # finished in an earlier session (a kill came before the others)

    @property
    def trains(self) -> bool:
        return self.previously_failed is None and not self.completed


def _flatten(d: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _loggable(value: Any) -> bool:
    """True for a metric value worth sending to the dashboard (not absent, not NaN)."""
    return value is not None and not (isinstance(value, float) and math.isnan(value))


def _free(key: str) -> bool:
    return any(key == f or key.startswith(f + ".") for f in RESUME_FREE_KEYS)


def _diverged(status: dict[str, Any]) -> bool:
    """A failed ``status.json`` of a divergence (older files have no ``reason``)."""
    reason = status.get("reason")
    if reason is None:
        return not str(status.get("message") or "").startswith(CRASHED)
    return reason == "diverged"


def _resume_relevant(config: dict[str, Any]) -> dict[str, Any]:
    """The flattened config minus :data:`RESUME_FREE_KEYS`: what a checkpoint must match."""
    return {k: v for k, v in sorted(_flatten(config).items()) if not _free(k)}


def member_config(config: dict[str, Any], seed: int, population: int) -> dict[str, Any]:
    """The ``config.yaml`` of member ``seed``: the run's config with its own seed (and
    ``population`` kept, so the folder says how it was trained)."""
    return {**config, "seed": seed, "population": population}


class Trainer:
    """Train ``spec`` (``spec.population`` members) into ``run_dir``, resuming any member
    folder that holds a checkpoint of the same config.

    ``config`` is the resolved config as a plain dict: each member's copy (its own seed) is
    written to its ``config.yaml`` and attached to its wandb run. :meth:`run` never raises for
    a divergence (it returns a ``failed`` result and marks the member's folder); other
    exceptions mark every live member's folder failed and propagate.
    """

    def __init__(self, spec: RunSpec, run_dir: str | Path, config: dict[str, Any]) -> None:
        self.spec = spec
        self.root = Path(run_dir)
        single = spec.population == 1
        self.members = [
            Member(
                seed,
                RunFolder(self.root if single else self.root / f"seed{seed}"),
                member_config(config, seed, spec.population),
            )
            for seed in spec.seeds
        ]
        self.pop: Population | None = None
        self.learner: Learner | None = None

    # ---------------------------------------------------------------- preflight
    def _check_resume_config(self, member: Member, saved: dict, where: str) -> None:
        """Raise :class:`ConfigError` when ``saved`` (a config, nested or flat) differs from the
        member's in a key that matters for resuming, listing the keys (old -> new)."""
        old, new = _flatten(saved), _resume_relevant(member.config)
        diff = sorted(k for k in set(old) | set(new) if not _free(k) and old.get(k) != new.get(k))
        if diff:
            shown = ", ".join(f"{k}: {old.get(k)!r} -> {new.get(k)!r}" for k in diff[:6])
            raise ConfigError(
                f"run folder {member.folder.root} holds a run with a different config ({where}: "
                f"{shown}); resuming would mix two experiments. Use another run dir "
                "(hydra.run.dir=...) or delete that folder"
            )

    # ---------------------------------------------------------------- state
    def _checkpoint_state(self, i: int, episode: int, steps: int, wall: float) -> dict:
        """Member ``i``'s checkpoint (:data:`~pdrl.train.checkpoint.SECTIONS`): what the
        trainer owns (progress, config) and the population's and learner's state dicts."""
        return {
            "format": FORMAT,
            "progress": {
                "episode": episode,
                "env_steps": steps,
                "updates": self.learner.updates,
                "wall_time_s": wall,
            },
            "population": self.pop.state_dict(i),
            "learner": self.learner.state_dict(i),
            "config": _resume_relevant(self.members[i].config),
        }

    def _resume_point(self, live: list[Member]) -> tuple[int, dict[int, tuple[dict, Path]]]:
        """The newest episode that every live member has a checkpoint of (0: none), and those
        checkpoints (state, file) by member seed. A member killed between two members'
        checkpoint writes falls back to its previous generation, which is that episode."""
        found = {
            m.seed: {s["progress"]["episode"]: (s, path) for s, path in load_checkpoints(m.folder)}
            for m in live
        }
        for m in live:
            files = [p for p in (m.folder.checkpoint, m.folder.checkpoint_prev) if p.exists()]
            if files and not found[m.seed]:
                raise Unresumable(f"every checkpoint of {m.folder.root} is corrupt or incomplete")
        common = set.intersection(*(set(v) for v in found.values())) if found else set()
        if not common and any(found.values()):
            lacking = [m.folder.root.name for m in live if not found[m.seed]]
            raise Unresumable(
                f"members {lacking} of {self.root} have no checkpoint of an episode the others have"
            )
        if not common:
            return 0, {}
        start = max(common)
        return start, {seed: states[start] for seed, states in found.items()}

    def _mark_failed(self, member: Member, message: str, reason: str) -> None:
        """Set ``status.json`` to failed (``reason``: see
        :data:`~pdrl.train.rundir.FAILURE_REASONS`); if even that write fails (disk full), say
        so on stderr."""
        total = self.spec.train.episodes
        try:
            member.folder.write_status("failed", member.done, total, message, reason)
        except OSError as err:
            print(
                f"could not mark the run failed in {member.folder.status} ({err}); "
                "it still says 'running'",
                file=sys.stderr,
            )

    def _refuse(self, live: list[Member], err: Unresumable):
        """Mark ``live`` failed (reason ``unresumable``) and raise: the folders cannot be
        resumed exactly, and starting over would delete what they hold."""
        message = f"cannot resume: {err}; {RESTART_HINT}"
        for m in live:
            self._mark_failed(m, message, "unresumable")
        raise Unresumable(message) from err

    def _live(self) -> list[tuple[int, Member]]:
        return [(i, m) for i, m in enumerate(self.members) if self.pop.alive[i]]

    # ---------------------------------------------------------------- main loop
    def run(self) -> TrainResult:
        """Train (or resume, or report complete) every member, holding each member folder's
        lock throughout (:class:`~pdrl.train.rundir.RunFolderInUse` if another process has
        one)."""
        try:
            for m in self.members:
                m.folder.check_writable()
                m.folder.lock()
            return self._run()
        finally:
            for m in self.members:
                m.folder.unlock()

    def _run(self) -> TrainResult:
        spec, total = self.spec, self.spec.train.episodes
        for m in self.members:
            try:
                saved = yaml.safe_load(m.folder.config.read_text()) or {}
            except (OSError, yaml.YAMLError):
                continue  # the checkpoints' own copy is checked below
            if isinstance(saved, dict):
                self._check_resume_config(m, saved, "config.yaml")
        statuses = [m.folder.read_status() or {} for m in self.members]
        if all(s.get("state") == "completed" and s.get("episode") == total for s in statuses):
            where = self.members[0].folder.root if len(self.members) == 1 else self.root
            msg = f"run {where} is already complete ({total}/{total} episodes)"
            print(msg)
            for m in self.members:  # in case a kill came between status and cleanup
                ReplayJournal(m.folder).remove()
            return TrainResult(where, "completed", total, total, msg, 0)
        for m, s in zip(self.members, statuses, strict=True):
            message = s.get("message") or ""
            if s.get("state") == "completed" and s.get("episode") == total:
                m.completed = True
            elif s.get("state") == "failed" and _diverged(s) and not spec.train.restart:
                m.previously_failed = message or "failed"  # it would diverge again
                m.done = int(s.get("episode") or 0)
        live = [m for m in self.members if m.trains]
        if not live:
            msg = "every member failed earlier: " + "; ".join(
                f"{m.folder.root}: {m.previously_failed}"
                for m in self.members
                if m.previously_failed
            )
            print(msg)
            return TrainResult(self.root, "failed", 0, total, msg, EXIT_FAILED)

        try:
            start, found = (0, {}) if spec.train.restart else self._resume_point(live)
        except Unresumable as err:
            self._refuse(live, err)
        states = {seed: state for seed, (state, _) in found.items()}
        for m in live:  # config.yaml can be edited or deleted; the checkpoint's copy cannot
            if start:
                self._check_resume_config(m, states[m.seed]["config"], found[m.seed][1].name)
        for m in live:
            atomic_write_bytes(m.folder.config, yaml.safe_dump(m.config, sort_keys=False).encode())
        need_refs = [
            m for m in live if start == 0 or not (m.folder.root / REFERENCES_FILE).exists()
        ]
        references = self.write_references(need_refs) if need_refs else None
        self.pop = p = build_population(spec)
        self.learner = make_learner(spec, p)
        for i, m in enumerate(self.members):
            if m.previously_failed is not None:
                p.fail(i, m.previously_failed)
            elif m.completed:
                p.alive[i] = False  # done: trained no further, its folder left as it is
        journals = [ReplayJournal(m.folder) for m in self.members]
        if start:
            try:
                self._restore(start, states, journals if start < total else None)
            except Unresumable as err:
                self._refuse(live, err)
            note = f"resumed from {found[live[0].seed][1].name} at episode {start}"
        else:
            for m, journal in zip(self.members, journals, strict=True):
                if m.trains:  # nothing of an earlier attempt may be resumed into this one
                    journal.prune(0)
                    for path in (m.folder.metrics, m.folder.checkpoint, m.folder.checkpoint_prev):
                        path.unlink(missing_ok=True)
            note = "started"
        progress = states[live[0].seed]["progress"] if start else {}
        steps = progress.get("env_steps", 0)
        wall0 = progress.get("wall_time_s", 0.0)
        for _, m in self._live():
            exp_name = f"{spec.env_name}-k{spec.action_dim}-{spec.algo.name}-seed{m.seed}"
            prune_csv_mirrors(m.folder.root, start)  # episodes after start are logged again
            m.logger = make_logger(spec.logger, m.folder.root, exp_name, m.config)
            m.folder.write_status("running", start, total, note)
            if references and not start:  # once, before episode 1 (wandb steps only go forward)
                m.logger.log({f"reference/{k}": v for k, v in references.items()}, step=0)
            m.done = start
        if start:
            print(f"{self.root}: {note}")
        try:
            result = self._loop(journals, start, steps, wall0)
        except KeyboardInterrupt:
            for _, m in self._live():
                m.folder.write_status("running", m.done, total, "interrupted; rerun to resume")
            raise
        except Exception as err:
            for _, m in self._live():
                self._mark_failed(m, f"{CRASHED}{type(err).__name__}: {err}", "crashed")
            raise
        finally:
            for m in self.members:
                if m.logger is not None:
                    m.logger.close()
        return result

    def _restore(self, start: int, states: dict[int, dict], journals) -> None:
        """Load every live member's checkpoint of episode ``start`` and, unless ``journals`` is
        ``None`` (nothing left to train), the replay (a failed member's slots are zeros)."""
        p = self.pop
        live = self._live()
        for i, m in live:
            p.load_state_dict(i, states[m.seed]["population"])
            self.learner.load_state_dict(i, states[m.seed]["learner"])
            m.folder.truncate_metrics(start)
        self.learner.updates = states[live[0][1].seed]["progress"]["updates"]
        if journals is None:
            return
        chunks = {i: journals[i].read(start) for i, _ in live}
        template = next(iter(chunks.values()))
        for e in range(start):
            per_member = [
                chunks[i][e] if i in chunks else template[e].apply(torch.zeros_like)
                for i in range(p.size)
            ]
            p.replay.extend(
                {key: torch.stack([c.get(key) for c in per_member]) for key in REPLAY_KEYS}
            )

    def _loop(self, journals, start: int, steps: int, wall0: float):
        spec, p, learner = self.spec, self.pop, self.learner
        total, frames = spec.train.episodes, p.frames_per_episode
        n_updates = max(1, round(spec.algo.updates_per_step * frames))
        session = time.perf_counter()
        timed = Timings().phase
        policy = PopulationPolicy(p)
        bar = tqdm(
            total=total,
            initial=start,
            desc=self.root.name,
            unit="ep",
            disable=not spec.train.progress,
            dynamic_ncols=True,
        )
        with StopFlag() as stop, bar:
            for n in range(start + 1, total + 1):
                with timed("collect") as clock:
                    batch = self._collect(policy, n)
                t_collect = clock.seconds
                self._store(batch, n, journals)
                steps += frames
                learn = n > spec.algo.warmup_episodes
                sigma = p.noise.sigma if learn else None  # the scale episode n explored with
                if learn:
                    p.noise.step(frames)  # anneal by one episode before its updates
                with timed("update") as clock:
                    losses = learner.update(n_updates, n) if learn else ([None] * p.size,) * 2
                t_update = clock.seconds
                evals = self._maybe_evaluate(n)
                self._record_failures()
                if not any(p.alive):
                    break
                rewards = batch.get(("next", "reward")).reshape(p.size, -1).mean(1).tolist()
                wall = wall0 + time.perf_counter() - session
                for i, m in self._live():
                    row = {
                        "episode": n,
                        "env_steps": steps,
                        "mean_reward": rewards[i],
                        **evals[i],
                        "critic_loss": losses[0][i],
                        "actor_loss": losses[1][i],
                        "noise_sigma": sigma,
                        "wall_time_s": wall,
                    }
                    m.folder.append_metrics(row)
                    m.done = n
                    scalars = {k: v for k, v in row.items() if _loggable(v) and k != "episode"}
                    scalars["env_steps_per_s"] = frames * p.size / max(t_collect, 1e-9)
                    if learn:
                        scalars["updates_per_s"] = n_updates * p.size / max(t_update, 1e-9)
                    m.logger.log(scalars, step=n)
                bar.set_postfix(mean_reward=f"{np.mean(rewards):.4g}", refresh=False)
                bar.update(1)
                if n % spec.train.checkpoint_every == 0 or n == total or stop.requested:
                    for i, m in self._live():
                        save_checkpoint(m.folder, self._checkpoint_state(i, n, steps, wall))
                if stop.requested and n < total:
                    msg = f"stopped by {stop.name} after episode {n}; rerun the command to resume"
                    for _, m in self._live():
                        m.folder.write_status("running", n, total, msg)
                    print(msg)
                    return TrainResult(self.root, "interrupted", n, total, msg, EXIT_INTERRUPTED)
                for _, m in self._live():
                    m.folder.write_status("running", n, total, "")
            return self._finish(total)  # a SIGTERM now waits for the final writes

    # ---------------------------------------------------------------- one episode
    def _collect(self, policy: PopulationPolicy, n: int) -> TensorDictBase:
        """Episode ``n`` of every member (envs re-seeded first), checked for non-finites per
        member. A solver error fails every live member (it cannot be traced to one)."""
        p = self.pop
        policy.start_episode(n)
        policy.mode = "random" if n <= self.spec.algo.warmup_episodes else "explore"
        p.env.set_group_seeds([training_episode_seed(s, n) for s in p.seeds])
        try:
            with torch.no_grad():
                batch = p.env.rollout(p.env.horizon, policy, break_when_any_done=False)
        except FloatingPointError as err:
            for i, _ in self._live():
                p.fail(i, f"at episode {n}, step {policy.step}: {err}")
            return None
        rows = p.envs_per_member
        for i, _ in self._live():
            try:
                check_batch(batch[i * rows : (i + 1) * rows], n)
            except Divergence as err:
                p.fail(i, str(err))
        return batch

    def _store(self, batch: TensorDictBase | None, n: int, journals) -> None:
        """Journal each live member's episode ``n``, then add every member's to the replay."""
        if batch is None:
            return
        p = self.pop
        flat = batch.select(*REPLAY_KEYS).reshape(p.size, -1)
        for i, _ in self._live():
            journals[i].write(n, flat[i].clone().cpu())  # its own storage, not the batch's
        p.replay.extend({key: flat.get(key) for key in REPLAY_KEYS})

    def _record_failures(self) -> None:
        """Write the status of members that failed this episode and close their loggers."""
        p = self.pop
        for i, m in enumerate(self.members):
            message = p.failures.get(i)
            if message is None or not m.trains:
                continue
            m.previously_failed = message
            self._mark_failed(m, message, "diverged")
            where = "" if len(self.members) == 1 else f"{m.folder.root}: "
            print(f"run failed: {where}{message}")

    def _maybe_evaluate(self, n: int) -> list[dict[str, float | None]]:
        """Deterministic evaluation every ``eval_every`` episodes and after the last one.

        Returns, per member, the :data:`EVAL_COLUMNS` of episode ``n``'s metrics row: the
        evaluation's mean reward per step and the credit-assignment diagnostics on its states
        (NaN where every state was skipped), or ``None`` for each when ``n`` is not evaluated.
        Every member is scored on the same ``eval_episodes`` episodes of ``eval_seed``.
        """
        spec, p = self.spec, self.pop
        every = spec.train.eval_every
        if not every or (n % every and n != spec.train.episodes) or not any(p.alive):
            return [dict.fromkeys(EVAL_COLUMNS)] * p.size
        policy = PopulationPolicy(p, mode="greedy")
        policy.start_episode(n)
        p.eval_env.set_seed(spec.train.eval_seed)
        with torch.no_grad():
            rollout = p.eval_env.rollout(p.eval_env.horizon, policy, break_when_any_done=False)
        per = spec.train.eval_episodes
        reward = rollout.get(("next", "reward")).reshape(p.size, -1)
        layout = p.eval_env.layout
        out = []
        for i in range(p.size):
            if not p.alive[i]:
                out.append(dict.fromkeys(EVAL_COLUMNS))
                continue
            if not bool(torch.isfinite(reward[i]).all()):
                p.fail(i, f"in the evaluation after episode {n}: non-finite reward")
                out.append(dict.fromkeys(EVAL_COLUMNS))
                continue
            part = rollout[i * per : (i + 1) * per]
            credit = credit_diagnostics(p.critics[i], part, layout.labels, layout.k)
            out.append({"eval_mean_reward": float(reward[i].mean()), **credit})
            if spec.train.eval_frames:
                self._eval_frame(i, n, rollout.get("action")[i * per, -1])
                self._eval_pairs(i, part, layout)
        return out

    def _eval_pairs(self, i: int, rollout: TensorDictBase, layout) -> None:
        """Member ``i``'s evaluation states as ``<member>/eval_pairs.npz``: ``region_temp``
        and ``action``, both ``(states, k)`` float16 (each actuator region's mean temperature
        and the action there), for :func:`pdrl.analysis.plot.plot_run`'s action map."""
        states = rollout.exclude("next").reshape(-1)
        obs = states.get("observation")
        temp = baselines.region_means(obs, layout.labels.flatten().to(obs.device), layout.k)
        buffer = io.BytesIO()
        np.savez_compressed(
            buffer,
            region_temp=temp.cpu().numpy().astype(np.float16),
            action=states.get("action").cpu().numpy().astype(np.float16),
        )
        atomic_write_bytes(self.members[i].folder.root / EVAL_PAIRS, buffer.getvalue())

    def _eval_frame(self, i: int, n: int, action: torch.Tensor) -> None:
        """Member ``i``'s first evaluation episode at its last step (field and action map):
        ``<member>/eval_frame.png`` (replaced at each evaluation) and the ``eval/frame`` image
        of its dashboard."""
        from pdrl.render import render_control

        m = self.members[i]
        title = f"{self.spec.env_name} k={self.spec.action_dim} seed {m.seed}, after episode {n}"
        image = render_control(self.pop.eval_env, action, i * self.spec.train.eval_episodes, title)
        atomic_write_bytes(
            m.folder.root / EVAL_FRAME, iio.imwrite("<bytes>", image, extension=".png")
        )
        if m.logger is not None:
            m.logger.log_image("eval/frame", image, step=n)

    def write_references(self, members: list[Member]) -> dict[str, float] | None:
        """Score the reference controllers on this run's evaluation episodes into each of
        ``members``' ``references.json``; returns the scores, or ``None`` (with a warning) when
        they could not be computed (the run goes on without them).

        :meth:`run` calls it at the start of a fresh run, and on resuming a folder that lacks
        the file (a run started before it existed); a resume never rescores an existing file,
        and a finished run is left as it is. The file plays no part in resuming. The scores
        are the same for every member (same env, action dimension and evaluation episodes).

        The file (one JSON object): ``env``, ``action_dim``, ``eval_episodes``, ``eval_seed``
        and what :func:`pdrl.baselines.reference_scores` returns: ``zero``,
        ``best_constant``, ``proportional`` (mean reward per step, the unit of
        ``eval_mean_reward``) and ``best_constant_value`` (the constant action itself);
        a non-finite value is written as ``null``.
        """
        spec = self.spec
        try:
            scores = baselines.reference_scores(
                spec.env_name,
                spec.action_dim,
                episodes=spec.train.eval_episodes,
                seed=spec.train.eval_seed,
                device=spec.device,
                env_constants=spec.env_constants,
            )
        except Exception as err:  # noqa: BLE001 - a reference must never stop training
            warnings.warn(
                f"reference controllers not scored ({type(err).__name__}: {err}); "
                f"{REFERENCES_FILE} not written, training goes on",
                stacklevel=2,
            )
            return None
        scores = {k: float(v) for k, v in scores.items()}
        doc = {
            "env": spec.env_name,
            "action_dim": spec.action_dim,
            "eval_episodes": spec.train.eval_episodes,
            "eval_seed": spec.train.eval_seed,
            **{k: v if math.isfinite(v) else None for k, v in scores.items()},
        }
        data = (json.dumps(doc, indent=1) + "\n").encode()
        for m in members:
            atomic_write_bytes(m.folder.root / REFERENCES_FILE, data, durable=False)
        return {k: v for k, v in scores.items() if math.isfinite(v)}

    def _finish(self, total: int) -> TrainResult:
        spec, p = self.spec, self.pop
        for i, m in self._live():
            payload = actor_payload(
                p.actors[i], spec, p.field_shape, p.env.action_spec, p.descriptor_dim
            )
            atomic_torch_save(payload, m.folder.actor)
            m.folder.write_status("completed", total, total, f"completed {total} episodes")
            ReplayJournal(m.folder).remove()
        failed = [m for m in self.members if m.previously_failed is not None]
        where = self.members[0].folder.root if len(self.members) == 1 else self.root
        if not failed:
            return TrainResult(where, "completed", total, total, f"completed {total} episodes", 0)
        done = len(self.members) - len(failed)
        msg = "; ".join(f"{m.folder.root.name}: {m.previously_failed}" for m in failed)
        if len(self.members) > 1:
            msg = f"{done} of {len(self.members)} members completed {total} episodes; failed: {msg}"
        episodes = total if done else max(m.done for m in failed)
        return TrainResult(where, "failed", episodes, total, msg, EXIT_FAILED)
