"""The training loop of Algorithm 1 (DDPG, with or without action descriptors), resumable.

One iteration = one episode of ``horizon`` steps in each of ``num_envs`` envs (one
``Collector`` batch), then ``round(updates_per_step * frames)`` gradient updates, an optional
deterministic evaluation, one ``metrics.csv`` row, and a checkpoint every
``checkpoint_every`` episodes.

Reproducibility and resume. Training episode ``n`` re-seeds the env with
``episode_seed(seed, n)`` before its reset, so its initial condition and disturbance depend on
``(seed, n)`` only; every other random draw (network init, exploration noise, warm-up random
actions, replay sampling) comes from torch's global RNG, seeded with ``seed`` at start and
saved in each checkpoint. A checkpoint holds the networks, target networks, both Adam
states, the noise schedule, the RNG state, the counters and the number of replay chunks; the
replay itself is journaled per episode (:class:`~pdrl.train.checkpoint.ReplayJournal`). A
restarted run therefore continues bit for bit as if never stopped (CPU), whatever the
checkpoint interval: episodes after the last checkpoint are simply recomputed, and
``metrics.csv`` is first cut back to the checkpointed episode (no duplicates, no gaps).
The evaluation and its credit-assignment diagnostic (:mod:`pdrl.train.diagnostics`) draw no
random numbers, and the reference controllers of ``references.json`` are scored before the
global RNG is seeded, so neither changes the training curve.
On CUDA the same holds only up to floating-point non-determinism (cuBLAS/cuDNN reduction
order, atomics): same-seed runs start identically and then drift apart at round-off level, so
curves agree statistically, not bit for bit. Changing ``num_threads`` between a run and its
resume can do the same on CPU.
"""

from __future__ import annotations

import json
import math
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from tqdm.auto import tqdm

from pdrl import baselines
from pdrl.agents import noise_sigma
from pdrl.agents.io import actor_payload
from pdrl.config import ConfigError, RunSpec
from pdrl.train.checkpoint import FORMAT, ReplayJournal, load_checkpoint, save_checkpoint
from pdrl.train.components import (
    REPLAY_KEYS,
    Components,
    DDPGUpdater,
    build_components,
    layout_descriptors,
    make_collector,
)
from pdrl.train.diagnostics import DIAGNOSTIC_COLUMNS, credit_diagnostics
from pdrl.train.evaluate import evaluate
from pdrl.train.guards import Divergence, StopFlag, check_batch
from pdrl.train.loggers import make_logger
from pdrl.train.rundir import RunFolder, atomic_torch_save, atomic_write_bytes

EXIT_FAILED = 1
EXIT_INTERRUPTED = 143  # 128 + SIGTERM, what schedulers expect from a pre-empted job
RESUME_FREE_KEYS = ("logger", "train.progress", "num_threads", "plot")
REFERENCES_FILE = "references.json"
"""Reference controllers' scores, in the run folder (see :meth:`Trainer.write_references`)."""
EVAL_COLUMNS = ("eval_mean_reward", *DIAGNOSTIC_COLUMNS)


def episode_seed(seed: int, episode: int) -> int:
    """Env seed of training episode ``episode`` (1-based) of a run with seed ``seed``."""
    state = np.random.SeedSequence([seed, episode]).generate_state(2, dtype=np.uint32)
    return int(state[0]) << 30 ^ int(state[1])


@dataclass(frozen=True)
class TrainResult:
    """How a call to :meth:`Trainer.run` ended (``state``: completed | failed | interrupted)."""

    run_dir: Path
    state: str
    episodes: int
    total_episodes: int
    message: str
    exit_code: int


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


class Trainer:
    """Train ``spec`` into ``run_dir`` (resuming if it holds a checkpoint of the same config).

    ``config`` is the resolved config as a plain dict: it is written to ``config.yaml`` and
    attached to the wandb run. :meth:`run` never raises for a divergence (it returns a
    ``failed`` result and marks the folder); other exceptions mark the folder failed and
    propagate.
    """

    def __init__(self, spec: RunSpec, run_dir: str | Path, config: dict[str, Any]) -> None:
        self.spec = spec
        self.folder = RunFolder(run_dir)
        self.config = config
        self.parts: Components | None = None

    # ---------------------------------------------------------------- preflight
    def _check_resume_config(self) -> None:
        try:
            saved = yaml.safe_load(self.folder.config.read_text()) or {}
        except (OSError, yaml.YAMLError):
            return
        old, new = _flatten(saved), _flatten(self.config)
        diff = sorted(k for k in set(old) | set(new) if not _free(k) and old.get(k) != new.get(k))
        if diff:
            shown = ", ".join(f"{k}: {old.get(k)!r} -> {new.get(k)!r}" for k in diff[:6])
            raise ConfigError(
                f"run folder {self.folder.root} holds a run with a different config ({shown}); "
                "resuming would mix two experiments. Use another run dir (hydra.run.dir=...) "
                "or delete that folder"
            )

    # ---------------------------------------------------------------- state
    def _checkpoint_state(self, episode: int, steps: int, wall: float, upd: DDPGUpdater) -> dict:
        p = self.parts
        return {
            "format": FORMAT,
            "episode": episode,
            "env_steps": steps,
            "updates": upd.updates,
            "wall_time_s": wall,
            "loss": p.loss.state_dict(),
            "actor_optim": p.actor_optim.state_dict(),
            "critic_optim": p.critic_optim.state_dict(),
            "exploration": p.exploration.state_dict(),
            "torch_rng": torch.get_rng_state(),
            "cuda_rng": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
            "replay_chunks": episode,
        }

    def _restore(self, state: dict, upd: DDPGUpdater, journal: ReplayJournal | None) -> None:
        """Load ``state`` into the live objects; ``journal=None`` skips the replay (not needed
        when no episode is left to train)."""
        p = self.parts
        p.loss.load_state_dict(state["loss"])
        p.actor_optim.load_state_dict(state["actor_optim"])
        p.critic_optim.load_state_dict(state["critic_optim"])
        p.exploration.load_state_dict(state["exploration"])
        for chunk in journal.read(state["replay_chunks"]) if journal else ():
            p.replay.extend(chunk.to(self.spec.device))
        upd.updates = state["updates"]
        torch.set_rng_state(state["torch_rng"])
        if state.get("cuda_rng") and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state["cuda_rng"])

    def _mark_failed(self, message: str) -> None:
        """Set ``status.json`` to failed; if even that write fails (disk full), say so on stderr."""
        try:
            self.folder.write_status("failed", self._done, self.spec.train.episodes, message)
        except OSError as err:
            print(
                f"could not mark the run failed in {self.folder.status} ({err}); "
                "it still says 'running'",
                file=sys.stderr,
            )

    # ---------------------------------------------------------------- main loop
    def run(self) -> TrainResult:
        spec, folder = self.spec, self.folder
        total = spec.train.episodes
        folder.check_writable()
        if folder.config.exists():
            self._check_resume_config()
        status = folder.read_status()
        if status and status.get("state") == "completed" and status.get("episode") == total:
            msg = f"run {folder.root} is already complete ({total}/{total} episodes)"
            print(msg)
            ReplayJournal(folder).remove()  # in case a kill came between status and cleanup
            return TrainResult(folder.root, "completed", total, total, msg, 0)
        atomic_write_bytes(folder.config, yaml.safe_dump(self.config, sort_keys=False).encode())

        state, path = load_checkpoint(folder)
        start = state["episode"] if state else 0
        references = None
        if state is None or not (folder.root / REFERENCES_FILE).exists():
            references = self.write_references()  # before seeding: draws leave no trace
        torch.manual_seed(spec.seed)
        self.parts = p = build_components(spec)
        upd = DDPGUpdater(p)
        journal = ReplayJournal(folder)
        warm_left = max(0, spec.algo.warmup_episodes - start)
        collector = make_collector(p, total - start, warm_left) if start < total else None
        if state:
            self._restore(state, upd, journal if start < total else None)
            folder.truncate_metrics(start)
            steps, wall0 = state["env_steps"], state["wall_time_s"]
            note = f"resumed from {path.name} at episode {start}"
        else:
            journal.prune(0)
            folder.metrics.unlink(missing_ok=True)
            steps, wall0 = 0, 0.0
            note = "started"
        exp_name = f"{spec.env_name}-k{spec.action_dim}-{spec.algo.name}-seed{spec.seed}"
        logger = make_logger(spec.logger, folder.root, exp_name, self.config)
        folder.write_status("running", start, total, note)
        if references and not start:  # once, before episode 1 (wandb steps only go forward)
            logger.log({f"reference/{k}": v for k, v in references.items()}, step=0)
        self._done = start
        if start:
            print(f"{folder.root}: {note}")
        try:
            result = self._loop(collector, upd, journal, logger, start, steps, wall0)
        except Divergence as err:
            self._mark_failed(str(err))
            print(f"run failed: {err}")
            result = TrainResult(folder.root, "failed", self._done, total, str(err), EXIT_FAILED)
        except KeyboardInterrupt:
            folder.write_status("running", self._done, total, "interrupted; rerun to resume")
            raise
        except Exception as err:
            self._mark_failed(f"crashed: {type(err).__name__}: {err}")
            raise
        finally:
            logger.close()
            if collector is not None:
                collector.shutdown()
        return result

    def _loop(
        self,
        collector: Collector | None,
        upd: DDPGUpdater,
        journal: ReplayJournal,
        logger,
        start: int,
        steps: int,
        wall0: float,
    ) -> TrainResult:
        spec, folder, p = self.spec, self.folder, self.parts
        total, frames = spec.train.episodes, p.frames_per_episode
        n_updates = max(1, round(spec.algo.updates_per_step * frames))
        session = time.perf_counter()
        bar = tqdm(
            total=total,
            initial=start,
            desc=folder.root.name,
            unit="ep",
            disable=not spec.train.progress,
            dynamic_ncols=True,
        )
        iterator = iter(collector) if collector is not None else iter(())
        with StopFlag() as stop, bar:
            for n in range(start + 1, total + 1):
                t0 = time.perf_counter()
                batch = self._collect(iterator, n)
                t_collect = time.perf_counter() - t0
                self._store(batch, n, journal, upd)
                steps += batch.numel()
                learn = n > spec.algo.warmup_episodes
                sigma = noise_sigma(p.exploration) if learn else None
                t1 = time.perf_counter()
                critic_loss, actor_loss = self._learn(upd, n, n_updates) if learn else (None, None)
                t_update = time.perf_counter() - t1
                row = {
                    "episode": n,
                    "env_steps": steps,
                    "mean_reward": float(batch.get(("next", "reward")).mean()),
                    **self._maybe_evaluate(n),
                    "critic_loss": critic_loss,
                    "actor_loss": actor_loss,
                    "noise_sigma": sigma,
                    "wall_time_s": wall0 + time.perf_counter() - session,
                }
                folder.append_metrics(row)
                self._done = n
                scalars = {k: v for k, v in row.items() if _loggable(v) and k != "episode"}
                scalars["env_steps_per_s"] = frames / max(t_collect, 1e-9)
                if learn:
                    scalars["updates_per_s"] = n_updates / max(t_update, 1e-9)
                logger.log(scalars, step=n)
                bar.set_postfix(mean_reward=f"{row['mean_reward']:.4g}", refresh=False)
                bar.update(1)
                if n % spec.train.checkpoint_every == 0 or n == total or stop.requested:
                    state = self._checkpoint_state(n, steps, row["wall_time_s"], upd)
                    save_checkpoint(folder, state)
                if stop.requested and n < total:
                    msg = f"stopped by {stop.name} after episode {n}; rerun the command to resume"
                    folder.write_status("running", n, total, msg)
                    print(msg)
                    return TrainResult(folder.root, "interrupted", n, total, msg, EXIT_INTERRUPTED)
                folder.write_status("running", n, total, "")
        return self._finish(total)

    # ---------------------------------------------------------------- one episode
    def _collect(self, iterator, n: int) -> TensorDictBase:
        """Episode ``n`` from the collector (env re-seeded first), checked for non-finites."""
        p = self.parts
        p.action_check.start_episode(n)
        p.env.set_seed(episode_seed(self.spec.seed, n))
        try:
            batch = next(iterator)
        except FloatingPointError as err:
            if isinstance(err, Divergence):
                raise
            raise Divergence(f"at episode {n}, step {p.action_check.step}: {err}") from err
        check_batch(batch, n)
        return batch

    def _store(self, batch: TensorDictBase, n: int, journal: ReplayJournal, upd) -> None:
        """Journal episode ``n``'s transitions, then add them to the replay buffer."""
        p = self.parts
        flat = batch.reshape(-1).select(*REPLAY_KEYS)
        if upd.descriptors is None and p.uses_descriptors:
            upd.descriptors = layout_descriptors(batch)
        journal.write(n, flat.cpu())
        p.replay.extend(flat)

    def _learn(self, upd: DDPGUpdater, n: int, n_updates: int) -> tuple[float, float]:
        """Anneal the noise by one episode and run the episode's gradient updates."""
        self.parts.exploration.step(self.parts.frames_per_episode)
        return upd.update(n_updates, n)

    def _maybe_evaluate(self, n: int) -> dict[str, float | None]:
        """Deterministic evaluation every ``eval_every`` episodes and after the last one.

        Returns the :data:`EVAL_COLUMNS` of episode ``n``'s metrics row: the evaluation's mean
        reward per step and the credit-assignment diagnostics on its states (NaN where every
        state was skipped), or ``None`` for each when ``n`` is not evaluated.
        """
        spec, p = self.spec, self.parts
        every = spec.train.eval_every
        if not every or (n % every and n != spec.train.episodes):
            return dict.fromkeys(EVAL_COLUMNS)
        p.eval_policy[-1].start_episode(n)
        try:
            score, rollout = evaluate(
                p.eval_env, p.eval_policy, spec.train.eval_seed, return_rollout=True
            )
        except FloatingPointError as err:
            raise Divergence(f"in the evaluation after episode {n}: {err}") from err
        layout = getattr(p.eval_env, "base_env", p.eval_env).layout
        credit = credit_diagnostics(p.critic, rollout, layout.labels, layout.k)
        return {"eval_mean_reward": score, **credit}

    def write_references(self) -> dict[str, float] | None:
        """Score the reference controllers on this run's evaluation episodes into
        ``<run dir>/references.json``; returns the scores, or ``None`` (with a warning) when
        they could not be computed (the run goes on without them).

        :meth:`run` calls it at the start of a fresh run, and on resuming a folder that lacks
        the file (a run started before it existed); a resume never rescores an existing file,
        and a finished run is left as it is. The file plays no part in resuming.

        The file (one JSON object): ``env``, ``action_dim``, ``eval_episodes``, ``eval_seed``
        and what :func:`pdrl.baselines.reference_scores` returns: ``zero``,
        ``best_constant``, ``proportional`` (mean reward per step, the unit of
        ``eval_mean_reward``) and ``best_constant_value`` (the constant action itself);
        a non-finite value is written as ``null``.
        """
        spec = self.spec
        path = self.folder.root / REFERENCES_FILE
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
                f"{path} not written, training goes on",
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
        atomic_write_bytes(path, (json.dumps(doc, indent=1) + "\n").encode(), durable=False)
        return {k: v for k, v in scores.items() if math.isfinite(v)}

    def _finish(self, total: int) -> TrainResult:
        spec, folder, p = self.spec, self.folder, self.parts
        payload = actor_payload(
            p.actor, spec.algo.name, p.field_shape, p.env.action_spec, spec.model, p.descriptor_dim
        )
        atomic_torch_save(payload, folder.actor)
        msg = f"completed {total} episodes"
        folder.write_status("completed", total, total, msg)
        ReplayJournal(folder).remove()
        return TrainResult(folder.root, "completed", total, total, msg, 0)
