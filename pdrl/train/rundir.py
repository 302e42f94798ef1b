"""The run folder (contract): ``config.yaml``, ``metrics.csv``, ``status.json``, checkpoints.

Every file a reader may look at while the run is alive is written so that a kill at any
instant leaves either the old or the new content, never a torn file: ``status.json``,
``config.yaml``, checkpoints and replay chunks go through a temp file in the same folder and
``os.replace`` (all but ``status.json`` are fsynced first, so they also survive an OS
crash); ``metrics.csv`` is appended one complete line at a time and fsynced (before the
checkpoint that counts the row, so an OS crash cannot leave a checkpoint ahead of its rows),
and on resume it is rewritten (atomically) to the checkpointed episode, which drops a torn
last line. A failing write (disk full: ``fsync`` and ``write`` errors carry no file name)
raises ``OSError`` naming the file.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import io
import json
import math
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import torch

from pdrl.errors import RunFolderInUse, Unresumable, unwritable_message

METRICS_HEADER = (
    "episode",
    "env_steps",
    "mean_reward",
    "eval_mean_reward",
    "critic_loss",
    "actor_loss",
    "noise_sigma",
    "wall_time_s",
    "credit_corr",
    "action_corr",
)
"""The columns of ``metrics.csv``, in order. ``credit_corr`` and ``action_corr`` (see
:mod:`pdrl.train.diagnostics`) came last, later than the others: a run folder written before
them is resumed by padding its rows with empty cells."""
STATES = ("running", "completed", "failed")


@contextlib.contextmanager
def _naming(path: Path) -> Iterator[None]:
    """Re-raise an ``OSError`` that names no file (``write``, ``fsync``) as one naming ``path``."""
    try:
        yield
    except OSError as err:
        if err.filename is not None or err.errno is None:
            raise
        raise type(err)(err.errno, err.strerror, str(path)) from err


def atomic_write_bytes(path: Path, data: bytes, durable: bool = True) -> None:
    """Write ``data`` to ``path`` through ``<path>.tmp`` + ``os.replace``.

    ``durable`` (the default) also fsyncs the temp file first, so the new content survives an
    OS crash, not just a killed process (what resume reads needs it; ``status.json`` and
    ``references.json`` are written without).
    """
    tmp = path.with_name(path.name + ".tmp")
    with _naming(tmp), open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        if durable:
            os.fsync(f.fileno())
    os.replace(tmp, path)


def atomic_torch_save(obj: Any, path: Path) -> None:
    """``torch.save`` to ``path`` atomically (temp file + fsync + rename)."""
    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_bytes(path, buf.getvalue())


def _format(value: float | int | None) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, int):
        return str(value)
    return repr(float(value))  # shortest round-trip repr: bit-exact when read back


FAILURE_REASONS = ("diverged", "crashed", "unresumable")
"""``status.json`` ``reason`` of a failed run: a divergence (a rerun would diverge again), any
other exception (a rerun resumes), or a folder that cannot be resumed (``train.restart``)."""


class RunFolder:
    """Paths and writers of one run folder ``root`` (created if missing)."""

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root)
        self.config = self.root / "config.yaml"
        self.metrics = self.root / "metrics.csv"
        self.status = self.root / "status.json"
        self.checkpoint = self.root / "checkpoint.pt"
        self.checkpoint_prev = self.root / "checkpoint.prev.pt"
        self.actor = self.root / "actor.pt"
        self.replay = self.root / "replay"
        self.lock_file = self.root / ".lock"
        self._lock_fd: int | None = None

    def lock(self) -> None:
        """Take the folder's exclusive lock (``flock`` on ``.lock``, which records the pid) until
        :meth:`unlock` or the end of the process; the OS drops the lock of a killed process, so
        a leftover ``.lock`` never blocks. Raises :class:`RunFolderInUse` at once, naming the
        holder's pid, when another process (or another open of this folder) holds it."""
        if self._lock_fd is not None:
            return
        self.root.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.lock_file, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise RunFolderInUse(
                f"run folder {self.root} is in use by another process (pid {holder}); wait "
                "for it to finish, stop it, or use another run dir"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._lock_fd = fd

    def unlock(self) -> None:
        """Release :meth:`lock` (a no-op when not held)."""
        if self._lock_fd is not None:
            fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            os.close(self._lock_fd)
            self._lock_fd = None

    def check_writable(self) -> None:
        """Create the folder and prove a file can be written there; else ``OSError`` naming it."""
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(self.root / ".write_test", b"ok")
            (self.root / ".write_test").unlink()
        except OSError as err:
            raise OSError(unwritable_message(self.root, err)) from err

    # ------------------------------------------------------------------ status
    def write_status(
        self, state: str, episode: int, total: int, message: str = "", reason: str | None = None
    ) -> None:
        """``reason``: one of :data:`FAILURE_REASONS`, for ``state="failed"`` only."""
        if state not in STATES:
            raise ValueError(f"status state={state!r} is not one of {STATES}")
        if (reason is not None) != (state == "failed") or reason not in (None, *FAILURE_REASONS):
            raise ValueError(f"status reason={reason!r} does not fit state={state!r}")
        doc = {"state": state, "episode": episode, "total_episodes": total, "message": message}
        if reason is not None:
            doc["reason"] = reason
        atomic_write_bytes(self.status, (json.dumps(doc, indent=1) + "\n").encode(), durable=False)

    def read_status(self) -> dict[str, Any] | None:
        try:
            return json.loads(self.status.read_text())
        except (OSError, ValueError):
            return None

    # ------------------------------------------------------------------ metrics
    def truncate_metrics(self, episodes: int) -> None:
        """Keep the header and the rows of episodes ``1..episodes`` (atomically rewritten)."""
        rows: list[list[str]] = []
        if self.metrics.exists():
            try:
                with open(self.metrics, newline="") as f:
                    lines = list(csv.reader(f))
            except (OSError, UnicodeDecodeError, csv.Error) as err:
                raise Unresumable(f"{self.metrics} is unreadable ({err})") from err
            header = tuple(lines[0]) if lines else ()
            # a folder written before the last columns existed has a prefix of the header
            old = header and header == METRICS_HEADER[: len(header)]
            width = len(header) if old else len(METRICS_HEADER)
            for row in lines:
                complete = row and len(row) == width and row[0].isdigit()
                if complete and int(row[0]) <= episodes:
                    rows.append(row + [""] * (len(METRICS_HEADER) - width))
        kept = {int(r[0]): r for r in rows}  # last write of an episode wins
        missing = [e for e in range(1, episodes + 1) if e not in kept]
        if missing:
            raise Unresumable(
                f"{self.metrics} lacks the rows of checkpointed episodes {missing[:5]}"
            )
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(METRICS_HEADER)
        writer.writerows(kept[e] for e in range(1, episodes + 1))
        atomic_write_bytes(self.metrics, out.getvalue().encode())

    def append_metrics(self, row: Mapping[str, float | int | None]) -> None:
        """Append one episode's row (header first if the file is new), flushed and fsynced."""
        unknown = set(row) - set(METRICS_HEADER)
        if unknown:
            raise ValueError(f"unknown metrics columns {sorted(unknown)}")
        new = not self.metrics.exists() or self.metrics.stat().st_size == 0
        line = ",".join(_format(row.get(k)) for k in METRICS_HEADER) + "\n"
        with _naming(self.metrics), open(self.metrics, "a") as f:
            if new:
                f.write(",".join(METRICS_HEADER) + "\n")
            f.write(line)
            f.flush()
            os.fsync(f.fileno())
