"""Load the run folders of a sweep from disk, tolerating incomplete, failed and corrupt runs.

A run folder (its contract: :mod:`pdrl.train.rundir`, :mod:`pdrl.train.trainer` and the
README) is any directory holding a ``config.yaml`` next to a ``metrics.csv`` or a
``status.json``; a sweep is a directory tree of them
(``<sweep>/<env>/k<action_dim>/<algo>/seed<seed>/``). Loading never raises on a bad run: a
folder whose files cannot be read is returned as a :class:`Skipped` entry with the reason,
and a run that is still running, stopped early or failed is loaded with its
:attr:`Run.problem` set, so the caller decides whether to use its episodes.

If the sweep directory has Hydra's ``multirun.yaml``, the expected grid (env x action_dim x
algo x seed) is rebuilt from its sweeper parameters and task overrides, and runs that never
wrote a folder are reported as missing.

Reference controllers. A run folder may hold ``references.json`` (written by the trainer at
the start of a fresh run): the mean reward per step of the zero action, the best constant
action and the proportional controller on the run's own evaluation episodes. BPTT reference
scores live in separate JSON files (``python -m pdrl.bptt ... --out FILE``) holding at least
``env``, ``action_dim`` and ``bptt``; :func:`find_reference_files` looks for them in a sweep.
Old run folders without ``references.json`` load as before (no references).
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

REQUIRED_COLUMNS = ("episode", "mean_reward")
RUN_STATES = ("running", "completed", "failed")
GRID_KEYS = ("env", "action_dim", "algo", "seed")

CellKey = tuple[str, int, str]
"""(env name, action dimension, algo name): one cell of a figure, averaged over seeds."""
PanelKey = tuple[str, int]
"""(env name, action dimension): one panel of a figure (every algorithm of that dimension)."""

REFERENCES_FILE = "references.json"
RUN_REFERENCE_KEYS = ("zero", "best_constant", "proportional")
"""Reference scores a run folder's ``references.json`` holds (mean reward per step)."""
BPTT_KEY = "bptt"
REFERENCE_KEYS = (*RUN_REFERENCE_KEYS, BPTT_KEY)
"""Every reference score, in drawing and table order."""


@dataclass(frozen=True)
class References:
    """Reference scores of one (env, action_dim), read from ``source``.

    ``values``: a subset of :data:`REFERENCE_KEYS` -> mean reward per step (finite floats);
    ``eval_episodes`` / ``eval_seed``: the evaluation episodes they were scored on, when the
    file says (``None`` otherwise).
    """

    source: Path
    env: str
    action_dim: int
    values: dict[str, float]
    eval_episodes: int | None = None
    eval_seed: int | None = None

    @property
    def panel(self) -> PanelKey:
        return (self.env, self.action_dim)


class RunLoadError(ValueError):
    """A run folder's files cannot be read; the message says which file and why."""


@dataclass(frozen=True)
class Run:
    """One training run read from its folder.

    ``metrics`` maps every column of ``metrics.csv`` to a float64 array of shape ``(E,)``
    where ``E`` is the number of episodes written so far; row ``i`` is episode ``i + 1``
    (``mean_reward`` and ``eval_mean_reward`` are mean rewards per env step; empty cells are
    NaN). ``state`` is the ``status.json`` state, or ``"unknown"`` when that file is absent or
    unreadable. ``notes`` says what reading found and did: a half-written last row dropped,
    rows written twice by a resumed run replaced, no ``metrics.csv``, an unreadable
    ``references.json`` ignored.
    """

    path: Path
    env: str
    action_dim: int
    algo: str
    seed: int
    state: str
    total_episodes: int | None
    message: str
    metrics: dict[str, np.ndarray]
    notes: tuple[str, ...] = ()
    references: References | None = None
    """The run folder's ``references.json`` (None when absent or unreadable; an unreadable one
    is named in :attr:`notes`)."""
    population: int = 1
    """Members of the process that trained it (``population`` in ``config.yaml``); they share
    its ``wall_time_s``."""

    @property
    def cell(self) -> CellKey:
        """The figure cell this run belongs to: (env, action_dim, algo)."""
        return (self.env, self.action_dim, self.algo)

    @property
    def n_episodes(self) -> int:
        """Number of episodes in ``metrics.csv``."""
        return len(self.metrics["episode"])

    @property
    def problem(self) -> str | None:
        """Why this run is not a finished run, or None if it is complete."""
        done = f"{self.n_episodes}/{self.total_episodes or '?'} episodes"
        if self.state == "failed":
            return f"failed after {done}: {self.message}".rstrip(": ")
        if self.state != "completed":
            return f"incomplete (state {self.state}): {done}; {self.message}".rstrip("; ")
        if self.total_episodes is not None and self.n_episodes < self.total_episodes:
            return f"incomplete: status says completed but metrics.csv has {done}"
        return None

    @property
    def complete(self) -> bool:
        """True for a completed run with all its episodes on disk."""
        return self.problem is None


@dataclass(frozen=True)
class Skipped:
    """A run folder that could not be loaded at all (or a run expected but never written)."""

    path: Path
    reason: str


@dataclass
class Sweep:
    """Everything found under one sweep directory.

    ``runs``: every readable run, complete or not, sorted by (env, action_dim, algo, seed).
    ``skipped``: folders that could not be read (corrupt files, duplicates) with the reason.
    ``missing``: runs the sweep's ``multirun.yaml`` expects but for which no folder exists,
    as ``Skipped`` entries whose path is where the folder should be.
    """

    root: Path
    runs: list[Run] = field(default_factory=list)
    skipped: list[Skipped] = field(default_factory=list)
    missing: list[Skipped] = field(default_factory=list)

    def usable(self, include_incomplete: bool = False) -> list[Run]:
        """Runs to aggregate: complete ones, plus unfinished non-failed ones if asked."""
        if include_incomplete:
            return [r for r in self.runs if r.state != "failed"]
        return [r for r in self.runs if r.complete]

    def excluded(self, include_incomplete: bool = False) -> list[Skipped]:
        """Every run left out of :meth:`usable`, with the reason, for the report."""
        used = {id(r) for r in self.usable(include_incomplete)}
        unused = [Skipped(r.path, r.problem or "") for r in self.runs if id(r) not in used]
        return unused + self.skipped + self.missing


def parse_metrics(text: str) -> tuple[dict[str, np.ndarray], tuple[str, ...]]:
    """Parse the text of a ``metrics.csv`` into columns, as described in :class:`Run`.

    A last row without its newline that does not parse is taken as a write in progress and
    dropped. Rows whose episode number goes back (a run resumed from a checkpoint) are
    replaced by the later rows. Returns ``(columns, notes)``.

    Raises:
        RunLoadError: missing header or required column, a row that does not parse, episodes
            that are not 1..E once resolved, or a non-finite ``mean_reward``.
    """
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as err:
        raise RunLoadError(f"metrics.csv is not CSV: {err}") from None
    if not rows or not any(cell.strip() for cell in rows[0]):
        raise RunLoadError("metrics.csv is empty (no header)")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise RunLoadError(f"metrics.csv header {header} lacks column(s) {missing}")
    notes: list[str] = []
    body = [r for r in rows[1:] if any(cell.strip() for cell in r)]
    parsed: list[list[float]] = []
    for i, row in enumerate(body):
        try:
            parsed.append(_parse_row(row, len(header)))
        except ValueError as err:
            if i == len(body) - 1 and not text.endswith("\n"):
                notes.append(f"dropped a half-written last row ({err})")
                break
            raise RunLoadError(f"metrics.csv data row {i + 1}: {err}") from None
    table = np.array(parsed, dtype=np.float64).reshape(len(parsed), len(header))
    columns = {name: table[:, j] for j, name in enumerate(header)}
    columns, resumed = _resolve_restarts(columns)
    if resumed:
        notes.append(f"{resumed} row(s) written again after a resume were replaced")
    episode = columns["episode"]
    if not np.array_equal(episode, np.arange(1, len(episode) + 1)):
        raise RunLoadError(f"metrics.csv episodes are not 1..{len(episode)}: {episode[:10]}...")
    bad = np.flatnonzero(~np.isfinite(columns["mean_reward"]))
    if bad.size:
        raise RunLoadError(f"metrics.csv mean_reward is not finite at episode {bad[0] + 1}")
    return columns, tuple(notes)


def _parse_row(row: list[str], width: int) -> list[float]:
    """One CSV row as floats (empty cell -> NaN); ValueError on a wrong width or bad number."""
    if len(row) != width:
        raise ValueError(f"{len(row)} fields, header has {width}")
    return [float(cell) if cell.strip() else math.nan for cell in row]


def _resolve_restarts(columns: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], int]:
    """Keep, for every episode number, its last row; return (columns, rows replaced)."""
    episode = columns["episode"]
    if np.all(np.diff(episode) > 0):
        return columns, 0
    last_index = {int(e): i for i, e in enumerate(episode) if math.isfinite(e)}
    keep = np.array(sorted(last_index.values(), key=lambda i: episode[i]), dtype=np.int64)
    return {k: v[keep] for k, v in columns.items()}, len(episode) - len(keep)


def read_config(run_dir: Path) -> dict:
    """The run's ``config.yaml`` as a plain dict; RunLoadError if it cannot be read."""
    try:
        cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise RunLoadError(f"config.yaml unreadable: {err}") from None
    if not isinstance(cfg, dict):
        raise RunLoadError(f"config.yaml is not a mapping: {type(cfg).__name__}")
    return cfg


def _run_identity(cfg: dict) -> tuple[str, int, str, int]:
    """(env.name, action_dim, algo.name, seed) from a config; RunLoadError naming a bad key."""

    def get(dotted: str, kind: type) -> object:
        node: object = cfg
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                raise RunLoadError(f"config.yaml lacks key {dotted}")
            node = node[part]
        if kind is int and (isinstance(node, bool) or not isinstance(node, int)):
            raise RunLoadError(f"config.yaml {dotted}={node!r} is not an integer")
        if kind is str and not isinstance(node, str):
            raise RunLoadError(f"config.yaml {dotted}={node!r} is not a string")
        return node

    return get("env.name", str), get("action_dim", int), get("algo.name", str), get("seed", int)


def _read_status(run_dir: Path) -> tuple[str, int | None, str]:
    """(state, total_episodes, message) from ``status.json``; state "unknown" if unreadable."""
    path = run_dir / "status.json"
    if not path.exists():
        return "unknown", None, "no status.json"
    try:
        status = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        return "unknown", None, f"status.json unreadable: {err}"
    if not isinstance(status, dict) or status.get("state") not in RUN_STATES:
        return "unknown", None, f"status.json has no valid state: {status!r:.200}"
    total = status.get("total_episodes")
    total = total if isinstance(total, int) and not isinstance(total, bool) else None
    return status["state"], total, str(status.get("message", ""))


def load_run(run_dir: str | os.PathLike) -> Run:
    """Read one run folder; RunLoadError (with the reason) if its files are unusable.

    A folder without ``metrics.csv`` loads as a run with zero episodes (it failed or is still
    starting), so it is listed rather than silently ignored.
    """
    run_dir = Path(run_dir)
    config = read_config(run_dir)
    env, action_dim, algo, seed = _run_identity(config)
    population = config.get("population", 1)
    population = population if isinstance(population, int) and population >= 1 else 1
    state, total, message = _read_status(run_dir)
    metrics_path = run_dir / "metrics.csv"
    if metrics_path.exists():
        try:
            text = metrics_path.read_text()
        except (OSError, UnicodeDecodeError) as err:
            raise RunLoadError(f"metrics.csv unreadable: {err}") from None
        metrics, notes = parse_metrics(text)
    else:
        metrics, notes = {c: np.zeros(0) for c in REQUIRED_COLUMNS}, ("no metrics.csv",)
    references = None
    if (run_dir / REFERENCES_FILE).exists():
        try:
            references = read_run_references(run_dir)
        except RunLoadError as err:
            notes = (*notes, f"references ignored: {err}")
    return Run(
        run_dir,
        env,
        action_dim,
        algo,
        seed,
        state,
        total,
        message,
        metrics,
        notes,
        references,
        population,
    )


def _finite_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def parse_references(doc: object, source: Path, keys: Iterable[str] = REFERENCE_KEYS) -> References:
    """One reference record from a parsed JSON object: its ``env``, ``action_dim``, the
    finite numbers among ``keys`` (a key whose value is ``null`` or missing is left out), and
    ``eval_episodes`` / ``eval_seed`` if present. For a BPTT summary, the zero / best constant
    / proportional scores may also sit in a nested ``"references"`` object.

    Raises:
        RunLoadError: not an object, or no string ``env`` / integer ``action_dim``.
    """
    if not isinstance(doc, dict):
        raise RunLoadError(f"{source}: not a JSON object")
    env, k = doc.get("env"), doc.get("action_dim")
    if not isinstance(env, str) or isinstance(k, bool) or not isinstance(k, int):
        raise RunLoadError(f"{source}: needs a string 'env' and an integer 'action_dim'")
    nested = doc.get("references") if isinstance(doc.get("references"), dict) else {}
    values = {}
    for key in keys:
        value = doc.get(key, nested.get(key))
        if _finite_number(value):
            values[key] = float(value)

    def count(name: str) -> int | None:
        v = doc.get(name)
        return v if isinstance(v, int) and not isinstance(v, bool) else None

    return References(source, env, k, values, count("eval_episodes"), count("eval_seed"))


def _read_json(path: Path) -> object:
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise RunLoadError(f"{path} unreadable: {err}") from None


def read_run_references(run_dir: str | os.PathLike) -> References:
    """The run folder's ``references.json`` (keys :data:`RUN_REFERENCE_KEYS`).

    Raises:
        RunLoadError: the file is missing, not JSON, or lacks ``env`` / ``action_dim``.
    """
    path = Path(run_dir) / REFERENCES_FILE
    return parse_references(_read_json(path), path, RUN_REFERENCE_KEYS)


def read_reference_file(path: str | os.PathLike) -> list[References]:
    """The BPTT reference records of one JSON file: one object, or a list of objects, each
    with ``env``, ``action_dim`` and a number ``bptt`` (objects without ``bptt`` are left
    out: a run folder's ``references.json`` is not a BPTT file).

    Raises:
        RunLoadError: the file cannot be read or parsed, or holds a malformed object.
    """
    path = Path(path)
    doc = _read_json(path)
    docs = doc if isinstance(doc, list) else [doc]
    records = [parse_references(d, path) for d in docs]
    return [r for r in records if BPTT_KEY in r.values]


def find_reference_files(root: str | os.PathLike) -> list[Path]:
    """Candidate BPTT reference files in a sweep: every ``<root>/references/*.json`` and every
    ``references*.json`` anywhere under ``root`` (hidden folders skipped), sorted; whether a
    file really holds a BPTT score is for :func:`read_reference_file` to say."""
    root = Path(root)
    found = set((root / "references").glob("*.json")) if (root / "references").is_dir() else set()
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = [d for d in dirnames if not d.startswith(".") and d != "wandb"]
        run_folder = "config.yaml" in filenames  # its references.json holds no BPTT score
        found.update(
            Path(dirpath) / f
            for f in filenames
            if f.startswith("references")
            and f.endswith(".json")
            and not (run_folder and f == REFERENCES_FILE)
        )
    return sorted(found)


def find_run_dirs(root: str | os.PathLike) -> list[Path]:
    """Every run folder under ``root`` (itself included), skipping hidden folders.

    Sorted shallowest first, then by path, so of two copies of one run the one nearer the
    sweep root is loaded and the other reported as a duplicate.
    """
    found = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        if "config.yaml" in filenames and {"metrics.csv", "status.json"} & set(filenames):
            found.append(Path(dirpath))
            dirnames[:] = []  # a run's own subfolders (wandb/, ...) hold no runs
    return sorted(found, key=lambda p: (len(p.parts), p))


def load_sweep(root: str | os.PathLike) -> Sweep:
    """Load every run under ``root``; never raises on a bad run (see the module docstring).

    Raises:
        FileNotFoundError: ``root`` is not a directory.
    """
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"sweep dir {str(root)!r} is not a directory")
    sweep = Sweep(root)
    seen: dict[tuple[str, int, str, int], Path] = {}
    for run_dir in find_run_dirs(root):
        try:
            run = load_run(run_dir)
        except RunLoadError as err:
            sweep.skipped.append(Skipped(run_dir, str(err)))
            continue
        key = (*run.cell, run.seed)
        if key in seen:
            sweep.skipped.append(Skipped(run_dir, f"duplicate of {seen[key]}"))
            continue
        seen[key] = run_dir
        sweep.runs.append(run)
    sweep.runs.sort(key=lambda r: (*r.cell, r.seed))
    loaded = set(seen) | {_key_from_path(s.path) for s in sweep.skipped}
    sweep.missing = [
        Skipped(root / f"{e}/k{k}/{a}/seed{s}", "expected by multirun.yaml but no run folder")
        for e, k, a, s in expected_grid(root)
        if (e, k, a, s) not in loaded
    ]
    return sweep


def _key_from_path(path: Path) -> tuple[str, int, str, int] | None:
    """(env, k, algo, seed) from a ``<env>/k<k>/<algo>/seed<s>`` path, or None."""
    parts = path.parts[-4:]
    if len(parts) < 4 or not parts[1].startswith("k") or not parts[3].startswith("seed"):
        return None
    try:
        return parts[0], int(parts[1][1:]), parts[2], int(parts[3][4:])
    except ValueError:
        return None


def expected_grid(root: str | os.PathLike) -> list[tuple[str, int, str, int]]:
    """The (env, action_dim, algo, seed) jobs a Hydra sweep launched, from its multirun.yaml.

    Returns [] when there is no readable ``multirun.yaml`` (see :func:`sweep_grid`).
    """
    try:
        cfg = yaml.safe_load((Path(root) / "multirun.yaml").read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return []
    return sweep_grid(cfg) if isinstance(cfg, dict) else []


def sweep_grid(cfg: dict) -> list[tuple[str, int, str, int]]:
    """The sorted (env, action_dim, algo, seed) grid of a multirun config (with its ``hydra``);
    a job with ``population=P`` and ``seed=s`` stands for the seeds ``s .. s + P - 1``.

    Values come from ``hydra.sweeper.params`` overridden by the command-line task overrides
    (as Hydra's basic sweeper does); unswept keys take the resolved config's values. Group
    choices (``env=...``, ``algo=...``) are taken to name configs whose ``name`` is the same.
    Returns [] if the config lacks a key or holds an override that does not parse.
    """
    from hydra.errors import HydraException

    from pdrl.sweep_check import sweep_choices

    try:
        hydra_cfg = cfg["hydra"]
        fixed = dict(zip(GRID_KEYS, _run_identity(cfg), strict=True))
        params = hydra_cfg.get("sweeper", {}).get("params") or {}
        lines = [f"{k}={v}" for k, v in params.items()]
        lines += [str(line) for line in hydra_cfg.get("overrides", {}).get("task") or []]
    except (KeyError, TypeError, AttributeError, RunLoadError):
        return []
    values: dict[str, list[str]] = {k: [str(v)] for k, v in fixed.items()}
    values["population"] = [str(cfg.get("population", 1))]  # members seed .. seed + P - 1
    try:
        for key, choices in sweep_choices(lines).items():
            if key.lstrip("+~") in values:
                values[key.lstrip("+~")] = choices
        grid = {
            (e, int(k), a, int(s) + member)
            for e, k, a, s, p in itertools.product(
                *(values[key] for key in (*GRID_KEYS, "population"))
            )
            for member in range(int(p))
        }
    except (HydraException, ValueError):
        return []
    return sorted(grid)


def latest_sweep(parent: str | os.PathLike) -> Path:
    """The most recently modified sweep folder directly under ``parent``.

    A sweep folder is a child that holds Hydra's ``multirun.yaml`` or at least one run
    folder. Raises FileNotFoundError naming ``parent`` if there is none.
    """
    parent = Path(parent)
    candidates = [
        child
        for child in (sorted(parent.iterdir()) if parent.is_dir() else [])
        if child.is_dir()
        and not child.name.startswith(".")
        and ((child / "multirun.yaml").exists() or find_run_dirs(child))
    ]
    if not candidates:
        raise FileNotFoundError(f"no sweep folder (multirun.yaml or run folders) under {parent}")
    return max(candidates, key=_sweep_mtime)


def _sweep_mtime(sweep_dir: Path) -> float:
    """When a sweep started: its multirun.yaml's modification time, else the folder's."""
    marker = sweep_dir / "multirun.yaml"
    return (marker if marker.exists() else sweep_dir).stat().st_mtime
