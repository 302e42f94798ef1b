"""``python -m pdrl.run <overrides>`` that freezes at one chosen file operation, for SIGKILL tests.

A kill at "a random instant" of a 10 ms checkpoint write is a matter of luck; this wrapper makes
the instant exact. ``PDRL_STALL="<event>:<file name>:<n>"`` freezes the run at the ``n``-th
(1-based, counted in this process) matching operation and touches ``PDRL_STALL_MARKER``, so the
test knows the run is frozen there and can SIGKILL it:

- ``fsync:<name>``: just before ``os.fsync`` of a file called ``<name>`` (its bytes are written,
  not yet renamed into place: a kill "during the write" of an atomic temp-file + rename);
- ``replace:<name>``: just after ``os.replace`` (``Path.replace``) moved a file called
  ``<name>`` (a kill between two renames).

Nothing else changes: the same Hydra entry point runs with the same argv.
"""

import os
import runpy
import sys
import time

EVENT, NAME, NTH = os.environ["PDRL_STALL"].split(":")
MARKER = os.environ["PDRL_STALL_MARKER"]
_seen = 0
_fsync, _replace = os.fsync, os.replace


def _hit(path: object) -> None:
    global _seen
    if os.path.basename(os.fspath(path)) != NAME:
        return
    _seen += 1
    if _seen == int(NTH):
        with open(MARKER, "w") as f:
            f.write(f"{EVENT}:{path}\n")
        while True:  # frozen until the test kills us
            time.sleep(1)


def _stalling_fsync(fd: int) -> None:
    _hit(os.readlink(f"/proc/self/fd/{fd}"))
    _fsync(fd)


def _stalling_replace(src, dst, **kwargs) -> None:
    _replace(src, dst, **kwargs)
    _hit(src)


if EVENT == "fsync":
    os.fsync = _stalling_fsync
elif EVENT == "replace":
    os.replace = _stalling_replace
else:
    raise SystemExit(f"PDRL_STALL event must be fsync or replace, got {EVENT!r}")

sys.argv = ["pdrl.run", *sys.argv[1:]]
runpy.run_module("pdrl.run", run_name="__main__", alter_sys=True)
