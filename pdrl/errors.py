"""The errors a run reports as bad input (exit status 2), importable without torch."""

from __future__ import annotations

import os


class RunFolderInUse(RuntimeError):
    """Another process holds the run folder's lock; the message names the folder and its pid."""


class Unresumable(RuntimeError):
    """A run folder's saved state cannot be resumed exactly (a lost replay chunk, metrics rows,
    or every checkpoint corrupt); the message says what is wrong."""


def unwritable_message(path: str | os.PathLike, err: OSError) -> str:
    """The one-line report of a run folder ``path`` that cannot be created or written."""
    return (
        f"run folder {path} is not writable ({err.strerror or err}); "
        "choose another with hydra.run.dir=... or free the disk"
    )
