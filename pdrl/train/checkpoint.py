"""Atomic checkpoints with one previous generation kept, and the replay journal.

``save_checkpoint`` writes ``checkpoint.pt.new`` (atomically, fsynced), moves the current
``checkpoint.pt`` to ``checkpoint.prev.pt`` and renames the new file into place, so at every
instant at least one complete checkpoint exists. ``load_checkpoints`` returns the generations
that load and carry every required key, newest first; a corrupt or partial file is reported
and skipped.

The replay buffer is journaled as one file per episode (``replay/000042.pt``: that episode's
transitions), written before the checkpoint that counts it; a checkpoint stores how many
chunks it covers, so a resumed run reloads exactly the buffer it had (chunks written after
the checkpoint are deleted and re-collected). This keeps a per-episode checkpoint cheap
(models + optimisers only) while the buffer grows to ``episodes x horizon`` transitions.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase

from pdrl.train.rundir import RunFolder, Unresumable, atomic_torch_save

FORMAT = 3  # 3: sections of state dicts (the learner's keys are its algorithm's)
SECTIONS = ("format", "progress", "population", "learner", "config")
"""A member checkpoint's top-level keys: ``progress`` (``episode``, ``env_steps``, ``updates``,
``wall_time_s``; the replay is the journal's first ``episode`` chunks), ``population`` and
``learner`` (the member's :meth:`~pdrl.train.components.Population.state_dict` and its
algorithm's :meth:`~pdrl.train.learners.base.Learner.state_dict`) and ``config`` (its
resume-relevant config, flattened, compared on resume)."""


def save_checkpoint(folder: RunFolder, state: dict[str, Any]) -> None:
    """Atomically replace ``checkpoint.pt`` by ``state``, keeping the old one as ``.prev``."""
    missing = [k for k in SECTIONS if k not in state]
    if missing:
        raise ValueError(f"checkpoint state lacks keys {missing}")
    tmp = folder.checkpoint.with_name(folder.checkpoint.name + ".new")
    atomic_torch_save(state, tmp)
    if folder.checkpoint.exists():
        folder.checkpoint.replace(folder.checkpoint_prev)
    tmp.replace(folder.checkpoint)


def _try_load(path: Path) -> dict[str, Any] | None:
    if not path.exists():
        return None
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - any unpickling failure means "corrupt"
        warnings.warn(
            f"checkpoint {path} is corrupt ({type(err).__name__}: {err}); skipping it", stacklevel=2
        )
        return None
    if not isinstance(state, dict) or any(k not in state for k in SECTIONS):
        warnings.warn(f"checkpoint {path} is incomplete (missing keys); skipping it", stacklevel=2)
        return None
    if state["format"] != FORMAT:
        warnings.warn(
            f"checkpoint {path} has format {state['format']}, expected {FORMAT}", stacklevel=2
        )
        return None
    return state


def load_checkpoints(folder: RunFolder) -> list[tuple[dict[str, Any], Path]]:
    """Every loadable checkpoint generation, newest first (``checkpoint.pt``, ``.prev``)."""
    found = []
    for path in (folder.checkpoint, folder.checkpoint_prev):
        state = _try_load(path)
        if state is not None:
            found.append((state, path))
    return found


class ReplayJournal:
    """Per-episode replay chunks under ``folder.replay`` (see module docstring)."""

    def __init__(self, folder: RunFolder) -> None:
        self.dir = folder.replay

    def _path(self, index: int) -> Path:
        return self.dir / f"{index:06d}.pt"

    def write(self, index: int, data: TensorDictBase) -> None:
        """Store chunk ``index`` (1-based) = the transitions ``data`` (flat batch)."""
        self.dir.mkdir(parents=True, exist_ok=True)
        atomic_torch_save(data.to_dict(), self._path(index))

    def read(self, count: int) -> list[TensorDict]:
        """Chunks ``1..count`` in order; drops any later (uncheckpointed) ones from disk."""
        chunks = []
        for index in range(1, count + 1):
            path = self._path(index)
            try:
                raw = torch.load(path, map_location="cpu", weights_only=True)
            except Exception as err:  # noqa: BLE001
                raise Unresumable(f"replay chunk {path} is unreadable ({err})") from err
            chunks.append(TensorDict.from_dict(raw, auto_batch_size=True, batch_dims=1))
        self.prune(count)
        return chunks

    def prune(self, count: int) -> None:
        """Delete chunks after ``count`` and stale temp files."""
        if not self.dir.exists():
            return
        for path in self.dir.iterdir():
            stem = path.name.split(".")[0]
            if not path.name.endswith(".pt") or not stem.isdigit() or int(stem) > count:
                path.unlink()

    def remove(self) -> None:
        """Delete the whole journal (a completed run no longer needs it)."""
        self.prune(0)
        if self.dir.exists():
            self.dir.rmdir()
