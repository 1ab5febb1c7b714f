"""The result store of a sweep: the output folder's files, written atomically and checked on
every read.

Every file is written to a temporary file in its folder, flushed and moved into place with
:func:`os.replace`, so it is either absent or complete.  A task file records the sha256 of its
own content (``sha256``) and of the gait files it wrote (``files``): an edited, truncated,
wrongly shaped or unreadable task file, or a missing or edited gait file, is reported by name
and the task counts as not done (it reruns).  A write that fails for the environment (disk
full, read-only folder, permission) raises :class:`StorageError`, a one-line message naming
the path.
"""
from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np
import pandas as pd

from gaitsearch.controls.basis import Basis
from gaitsearch.controls.control import Control
from gaitsearch.sweep.spec import SpecMismatchError

#: table column of a task parameter whose name a result also uses
PARAM_COLUMNS = {"amplitude": "amplitude_bound"}


class SweepFolderError(RuntimeError):
    """The output folder cannot hold this sweep (not a sweep folder, or locked by another)."""


class SweepBusyError(SweepFolderError):
    """Another sweep holds the lock of this output folder."""


class StorageError(OSError):
    """A file of the sweep could not be written (disk full, read-only folder, permission):
    the message names the path and the reason."""

    def __init__(self, path, error):
        super().__init__(error.errno, error.strerror or str(error), str(path))
        self.message = f"cannot write {str(path)!r}: {error.strerror or error}"

    def __str__(self):
        return self.message


@contextlib.contextmanager
def storage(path):
    """Turn an OSError while writing ``path`` into a :class:`StorageError` naming it."""
    try:
        yield
    except StorageError:
        raise
    except OSError as e:
        raise StorageError(e.filename or path, e) from None


@contextlib.contextmanager
def _moved_into_place(tmp, path):
    """The block writes ``tmp``; then ``tmp`` replaces ``path`` (:func:`os.replace`), or, if the
    block or the move fails, ``tmp`` is deleted and the error goes on."""
    try:
        yield
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_text(path, text):
    """Write ``text`` to ``path`` atomically: a temporary file in the same folder, flushed to
    disk, then :func:`os.replace` (readers see the old file or the new one, never a part).
    :class:`StorageError` (naming ``path``) if the folder or the disk refuses."""
    path = Path(path)
    with storage(path):
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".tmp-{path.name}.")
        with _moved_into_place(tmp, path):
            os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the usual permissions
            with os.fdopen(fd, "w") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
    return path


def atomic_save_control(ctrl, path):
    """:meth:`Control.save` to ``path`` atomically (as :func:`atomic_write_text`)."""
    path = Path(path)
    tmp = path.with_name(f".tmp-{uuid.uuid4().hex}-{path.name}")  # keeps the suffix for save()
    with storage(path), _moved_into_place(tmp, path):
        ctrl.save(tmp)
    return path


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _umask()


def dumps(obj):
    """``obj`` as indented JSON (numpy scalars and arrays, paths as plain values)."""
    return json.dumps(obj, indent=1, allow_nan=True, default=json_default)


def dumps_manifest(manifest):
    """The manifest as JSON with one line per task (readable, and compact for big sweeps)."""
    head = {k: v for k, v in manifest.items() if k != "tasks"}
    text = dumps(head)
    tasks = ",\n".join("  " + json.dumps(t, default=json_default) for t in manifest["tasks"])
    return text[:-2] + ',\n "tasks": [\n' + tasks + "\n ]\n}\n"


def json_default(o):
    """JSON form of numpy scalars and arrays and of paths."""
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def checksum(record) -> str:
    """sha256 of a record's canonical JSON (sorted keys, no ``sha256`` key)."""
    body = {k: v for k, v in record.items() if k != "sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=True,
                      default=json_default)
    return hashlib.sha256(text.encode()).hexdigest()


def file_sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class Folder:
    """The paths of a sweep's output folder (``n`` tasks: file names of at least 6 digits)."""

    def __init__(self, out, n):
        self.root = Path(out)
        self.tasks = self.root / "tasks"
        self.gaits = self.root / "gaits"
        self.manifest = self.root / "manifest.json"
        self.failures = self.root / "failures.jsonl"
        self.results = self.root / "results.csv"
        self.width = max(6, len(str(max(n - 1, 0))))

    def task_file(self, i):
        return self.tasks / f"{i:0{self.width}d}.json"

    def failed_file(self, i):
        return self.tasks / f"{i:0{self.width}d}.failed.json"

    def gait_file(self, i, rank):
        return self.gaits / f"{i:0{self.width}d}_{rank}.json"

    def table_file(self, i):
        return self.gaits / f"{i:0{self.width}d}.csv"

    def task_files(self):
        """The task files present (not failure markers or temporaries)."""
        if not self.tasks.is_dir():
            return []
        return sorted(p for p in self.tasks.glob("*.json")
                      if not p.name.endswith(".failed.json") and not p.name.startswith("."))

    def clean_temporaries(self):
        for d in (self.root, self.tasks, self.gaits):
            if d.is_dir():
                for p in d.glob(".tmp-*"):
                    with contextlib.suppress(OSError):
                        p.unlink()


@contextlib.contextmanager
def lock(root):
    """Hold the folder's ``.lock`` (:class:`SweepBusyError` if another sweep holds it)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    with storage(root / ".lock"):
        f = open(root / ".lock", "a+")
    try:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise SweepBusyError(f"another sweep is running in {str(root)!r} (its lock "
                                 f"{str(root / '.lock')!r} is held)") from None
        yield
    finally:
        f.close()


def differences(old, new, limit=5):
    """Human-readable differences between two spec identities."""
    out = []
    if old.get("seed") != new.get("seed"):
        out.append(f"seed {old.get('seed')} -> {new.get('seed')}")
    a, b = old.get("tasks", []), new.get("tasks", [])
    if len(a) != len(b):
        out.append(f"number of tasks {len(a)} -> {len(b)}")
    for i, (x, y) in enumerate(zip(a, b)):
        if x == y:
            continue
        px, py = x.get("params", {}), y.get("params", {})
        keys = [k for k in dict.fromkeys([*px, *py]) if px.get(k) != py.get(k)]
        if keys:
            out.append(f"task {i}: " + ", ".join(f"{k} {px.get(k, '<unset>')!r} -> "
                                                  f"{py.get(k, '<unset>')!r}" for k in keys))
        elif x.get("control_sha256") != y.get("control_sha256"):
            out.append(f"task {i}: the content of control file {py.get('control')!r} changed")
        else:
            out.append(f"task {i}: seed {x.get('seed')} -> {y.get('seed')}")
        if len(out) >= limit:
            out.append("...")
            break
    return out or ["format or version"]



# --------------------------------------------------------------------------------------------
# reading task files back, checked
# --------------------------------------------------------------------------------------------
def read_task(folder, entry):
    """``(record, problem)`` for the task file of ``entry``: ``(record, None)`` for a finished
    task whose file and gait files are intact; ``(None, None)`` if there is no task file;
    ``(None, "path: reason")`` for a damaged one (the task must rerun)."""
    path = folder.task_file(entry["task"])
    try:
        rec = json.loads(path.read_text())
    except FileNotFoundError:
        return None, None
    except (OSError, ValueError) as e:   # UnicodeDecodeError is a ValueError
        return None, f"{path}: unreadable ({type(e).__name__})"
    reason = _bad_record(folder, rec, entry)
    return (None, f"{path}: {reason}") if reason else (rec, None)


def _bad_record(folder, rec, entry):
    """Why ``rec`` is not a valid finished record of ``entry`` (None if it is)."""
    if not isinstance(rec, dict):
        return f"not a task record (a JSON {type(rec).__name__})"
    missing = [k for k in ("status", "params", "seed", "result", "sha256") if k not in rec]
    if missing:
        return f"not a task record (no {', '.join(missing)})"
    if rec["sha256"] != checksum(rec):
        return "checksum mismatch (edited or damaged)"
    if rec["status"] != "done" or not isinstance(rec["result"], dict):
        return "not a finished task's record"
    if rec["params"] != entry["params"] or rec["seed"] != entry["seed"]:
        return "holds another task's parameters or seed"
    for name, digest in (rec.get("files") or {}).items():
        path = folder.root / name
        try:
            if file_sha256(path) != digest:
                return f"its file {str(path)!r} was edited or damaged"
        except OSError:
            return f"its file {str(path)!r} is missing or unreadable"
    return None


def scan(folder, entries):
    """Per task its state: ``{"done": {i: record}, "failed": [i], "damaged": {i: problem},
    "pending": [i]}`` (damaged tasks are pending too)."""
    state = {"done": {}, "failed": [], "damaged": {}, "pending": []}
    for e in entries:
        rec, problem = read_task(folder, e)
        if rec is not None:
            state["done"][e["task"]] = rec
            continue
        if problem:
            state["damaged"][e["task"]] = problem
        if folder.failed_file(e["task"]).exists():
            state["failed"].append(e["task"])
        else:
            state["pending"].append(e["task"])
    return state


def table(folder, entries, state=None):
    """(csv text, table, state) from the task files of ``folder`` (``state`` as :func:`scan`)."""
    state = scan(folder, entries) if state is None else state
    failed = set(state["failed"])
    rows = []
    params = list(dict.fromkeys(k for e in entries for k in e["params"] if k != "seed"))
    param_cols = [PARAM_COLUMNS.get(k, k) for k in params]
    result_cols = {}
    for e in entries:
        rec = state["done"].get(e["task"])
        status = "done" if rec is not None else "failed" if e["task"] in failed else "pending"
        row = {"task": e["task"], "status": status}
        for k, col in zip(params, param_cols):
            v = e["params"].get(k)
            row[col] = json.dumps(v, sort_keys=True) if isinstance(v, dict) else v
        row["seed"] = e["seed"]
        if rec is not None:
            for k, v in rec["result"].items():
                k = f"{k}_result" if k in param_cols or k in ("task", "status", "seed") else k
                result_cols.setdefault(k, None)
                row[k] = v
        rows.append(row)
    cols = ["task", "status", *param_cols, "seed", *result_cols]
    # object dtype keeps integers integral next to missing values; floats are written with
    # repr (shortest round trip), so the text depends only on the values
    text = pd.DataFrame(rows, columns=cols, dtype=object).to_csv(index=False)
    return text, pd.read_csv(io.StringIO(text)), state


def read_manifest(folder):
    """The manifest of ``folder`` as a dict; None if absent; :class:`SweepFolderError` if it is
    not readable JSON of the right shape."""
    try:
        manifest = json.loads(folder.manifest.read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as e:
        raise SweepFolderError(f"{str(folder.manifest)!r} is not readable JSON "
                               f"({type(e).__name__}: {e})") from None
    if not (isinstance(manifest, dict) and isinstance(manifest.get("tasks"), list)
            and isinstance(manifest.get("runs"), list)):
        raise SweepFolderError(f"{str(folder.manifest)!r} is not a sweep manifest")
    return manifest


def read_results(out) -> pd.DataFrame:
    """The results table of a sweep folder, rebuilt from its task files.

    One row per task in task order: ``task``, ``status`` ("done", "failed" or "pending"), the
    task's parameters, ``seed`` and, for finished tasks, the results (the same table as
    ``results.csv``).  The parameter ``amplitude`` (a bound) is the column
    ``amplitude_bound``, since ``amplitude`` is the measured result.
    """
    manifest = read_manifest(Folder(out, 1))
    if manifest is None:
        raise FileNotFoundError(f"{str(out)!r} is not a sweep folder (no manifest.json)")
    return table(Folder(out, len(manifest["tasks"])), manifest["tasks"])[1]


# --------------------------------------------------------------------------------------------
# the manifest: open, rebuild, reconcile
# --------------------------------------------------------------------------------------------
#: names a sweep folder may hold besides its manifest (anything else: not a sweep folder)
SWEEP_NAMES = (".lock", "tasks", "gaits", "manifest.json", "results.csv", "failures.jsonl")


def open_manifest(folder, identity, fresh):
    """The manifest a run continues, and a note (None, or what was repaired).

    The folder's own manifest if it holds this sweep (:class:`SpecMismatchError` if another);
    ``fresh`` for a new folder; for a folder whose manifest is missing or unreadable, one
    rebuilt from ``fresh`` (the spec) and the task files, provided every task file belongs to
    this spec.  :class:`SweepFolderError` for a folder holding other files.
    """
    try:
        manifest, problem = read_manifest(folder), "missing"
    except SweepFolderError as e:
        manifest, problem = None, f"unreadable ({e})"
    if manifest is not None:
        old = {"format": manifest.get("format"), "version": manifest.get("version"),
               "seed": manifest.get("seed"), "tasks": manifest.get("tasks")}
        if old != json.loads(dumps(identity)):
            raise SpecMismatchError(
                f"{str(folder.root)!r} holds a sweep of a different spec ("
                + "; ".join(differences(old, identity))
                + "): refused rather than mixed in. Use a new --out folder, or delete this one "
                  "to start over.")
        return manifest, None
    if folder.root.is_dir():
        stray = [p.name for p in folder.root.iterdir() if p.name not in SWEEP_NAMES]
        if stray:
            raise SweepFolderError(f"{str(folder.root)!r} is not empty and holds no sweep "
                                   f"(no manifest.json; found {stray[:5]}): choose a new folder")
    files = folder.task_files()
    if not files:
        return fresh, None
    runs = _runs_of_task_files(folder, identity, files)
    manifest = {**fresh, "runs": [{"run": r, "rebuilt": True} for r in range(runs)]}
    return manifest, (f"{str(folder.manifest)!r} was {problem}: rebuilt from the spec and "
                      f"{len(files)} task files")


def _runs_of_task_files(folder, identity, files):
    """How many runs wrote the task files (1 + the highest run number); SpecMismatchError if
    a readable task file holds a task that is not this spec's."""
    entries = identity["tasks"]
    runs = 0
    for path in files:
        try:
            rec = json.loads(path.read_text())
            i, params, seed = int(rec["task"]), rec["params"], rec["seed"]
        except (OSError, ValueError, KeyError, TypeError):
            continue   # damaged: reported and rerun later
        entry = entries[i] if 0 <= i < len(entries) else None
        if entry is None or json.loads(dumps(entry["params"])) != params or entry["seed"] != seed:
            raise SpecMismatchError(
                f"{str(folder.root)!r} has no manifest.json and its task file {str(path)!r} "
                "holds a task of a different spec: refused rather than mixed in")
        if isinstance(rec.get("run"), int):
            runs = max(runs, rec["run"] + 1)
    return runs


def reconcile_runs(folder, manifest, state, current=None):
    """Set every run record's ``completed`` and ``failed`` from the task files and the failure
    log (so they hold after kill -9 or a signal at any moment); a run other than ``current``
    that never finished is marked ``interrupted = "killed"``."""
    done = [rec.get("run") for rec in state["done"].values()]
    failed = []
    with contextlib.suppress(OSError):
        for line in folder.failures.read_text().splitlines():
            with contextlib.suppress(ValueError, AttributeError):
                failed.append(json.loads(line).get("run"))
    for run in manifest["runs"]:
        run["completed"] = done.count(run["run"])
        run["failed"] = failed.count(run["run"])
        if run["run"] != current and "finished" not in run and not run.get("rebuilt"):
            run.setdefault("interrupted", None)
            run["interrupted"] = run["interrupted"] or "killed"


def status_summary(state, n):
    """The manifest's ``status``: counts of done and pending, failed task numbers."""
    return {"done": len(state["done"]), "failed": state["failed"],
            "pending": n - len(state["done"]) - len(state["failed"]),
            "complete": len(state["done"]) == n}


# --------------------------------------------------------------------------------------------
# writing a task's outcome
# --------------------------------------------------------------------------------------------
def record(folder, entry, outcome, meta):
    """Write a finished task's gait files and then its task file (the commit point), or a
    failed task's marker and log line.  ``meta``: code_version, run (and spec_file)."""
    i = entry["task"]
    now = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    if outcome["status"] != "done":
        rec = {"task": i, "status": "failed", "params": entry["params"], "seed": entry["seed"],
               "error": outcome["error"], "traceback": outcome.get("traceback"),
               **meta, "pid": outcome.get("pid"), "time": now}
        atomic_write_text(folder.failed_file(i), dumps(rec))
        with storage(folder.failures), open(folder.failures, "a") as f:
            f.write(json.dumps(rec, default=json_default) + "\n")
            f.flush()
        return rec
    files = {}
    for g in outcome.get("gaits") or ():
        if "segment" in g:      # a segment control's JSON text (gaitsearch.sweep.tasks)
            files[atomic_write_text(folder.gait_file(i, g["rank"]), g["segment"])] = None
            continue
        ctrl = Control(Basis.from_dict(g["basis"]), g["coeffs"])
        files[atomic_save_control(ctrl, folder.gait_file(i, g["rank"]))] = None
    if outcome.get("table") is not None:
        files[atomic_write_text(folder.table_file(i), outcome["table"].to_csv(index=False))] = None
    rec = {"task": i, "status": "done", "params": entry["params"], "seed": entry["seed"],
           "result": outcome["result"], "gaits": [p.name for p in files if p.suffix == ".json"],
           "files": {p.relative_to(folder.root).as_posix(): file_sha256(p) for p in files},
           "elapsed_s": outcome.get("elapsed_s"), **meta, "pid": outcome.get("pid"),
           "finished": now}
    rec = json.loads(dumps(rec))            # the checksum is of the values as read back
    rec["sha256"] = checksum(rec)
    atomic_write_text(folder.task_file(i), dumps(rec))        # the commit point
    with contextlib.suppress(FileNotFoundError):
        folder.failed_file(i).unlink()
    return rec
