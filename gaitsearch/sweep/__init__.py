"""Resumable, checkpointed sweeps over a grid of tasks, on one core, local processes or Dask.

A *spec* (a TOML file or the equivalent dict) names a grid of tasks; :func:`sweep` runs the
tasks not yet done in an output folder and writes each result the moment it finishes.  Killed
at any moment (SIGINT, SIGTERM, ``kill -9``) and rerun with the same spec and folder, it runs
only the missing tasks, and the final table is byte-for-byte the table of an uninterrupted run.

Spec format
-----------
::

    [sweep]                       # optional metadata
    name = "example"
    description = "free text"
    seed = 20240601               # root of the per-task numpy SeedSequence (default 0)

    [params]                      # scalars shared by every task (optional)
    kind = "evaluate"

    [grid]                        # lists are axes of a Cartesian product, last key fastest;
    control = ["travelling_wave", "standing_wave", "random"]  # scalars are fixed values
    lam = [0.0, 1.0, 100.0]

``[[grid]]`` (an array of tables) concatenates several such products, each with its own axes.
A task is ``params`` updated by one point of one grid block; a ``[params]`` key that does not
apply to a task's kind is left out of that task (so one ``[params]`` can serve several kinds),
while such a key in a grid block is an error.  The keys:

========================  ===============================================================
any kind                  ``kind`` ("evaluate", "optimize", "search"; required), ``lam``
                          (>= 0; required), the basis ``L``, ``K``, ``omega`` (default
                          4 pi^2), ``u_mean``, ``fields``, and ``seed`` (an integer >= 0 that
                          replaces the derived per-task seed)
``kind = "evaluate"``     ``control`` (required): "travelling_wave", "standing_wave" (the
                          closed-form protocols of :mod:`gaitsearch.limits`), "random" (normal
                          coefficients drawn from the task seed, scaled to amplitude 1),
                          or the path of a JSON/CSV mode table written by
                          :meth:`Control.save` (relative to the spec file); ``method``
                          ("spectral" or "fd"), ``tol`` (fd only)
``kind = "optimize"``     ``cost`` (default 0.5), ``amplitude`` (default 1.0), ``options``
                          (a table of extra keyword arguments of :func:`gaitsearch.optimize`)
``kind = "search"``       ``n_samples`` (required), ``strategy`` ("default" means the search's
                          best strategy, i.e. ``None``), ``keep`` (how many of the best gaits
                          to write as mode tables, default 1), ``options``
========================  ===============================================================

Output folder
-------------
``manifest.json``
    The plan, written once before any task runs and refreshed at the end of every run: the
    spec, the code version, every task's parameters and seed (with its SeedSequence spawn key),
    a record per run (code version, executor, tasks completed and failed) and a status summary.
``tasks/NNNNNN.json``
    One per finished task (parameters, seed, results, time taken, code version), written to a
    temporary file and moved into place with :func:`os.replace`: it is either absent or
    complete.  It is the commit point: a task is done if and only if its file is there.
``tasks/NNNNNN.failed.json`` and ``failures.jsonl``
    A failed task's marker (removed when a later run succeeds) and the append-only log of every
    failure with the task's parameters, seed, error and traceback.  Failed tasks are retried on
    the next run; they never stop the sweep.
``gaits/NNNNNN_R.json``, ``gaits/NNNNNN.csv``
    Mode tables of the best gaits (optimize, search) and the table a search returned.
``results.csv``
    One row per task in task order: ``task``, ``status`` (done, failed, pending), the
    parameters, ``seed`` and the results; rebuilt from ``tasks/`` at the end of every run, so it
    depends only on which tasks are done, not on the order, the workers or the interruptions.

Executors
---------
Serial by default; ``workers=N`` starts ``N`` local processes (``spawn``, with
``NUMBA_NUM_THREADS=1`` and one BLAS thread in each, see :func:`init_worker`); any
:class:`concurrent.futures.Executor` runs the tasks as given; a Dask
:class:`distributed.Client` (or ``client.get_executor()``), or ``scheduler="tcp://host:8786"``,
runs them on a cluster.  With any executor each task caps Numba at one thread in the thread
that runs it (parallel over tasks, serial inside each).  Dask is imported only when asked for.
Only the driver touches the output folder, so workers need no shared file system.  Compiled
Numba kernels (``cache=True``) are loaded from ``NUMBA_CACHE_DIR`` by each worker rather than
recompiled.
"""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import copy
import dataclasses
import hashlib
import importlib
import importlib.util
import inspect
import io
import itertools
import json
import math
import multiprocessing
import numbers
import os
import signal
import sys
import tempfile
import threading
import time
import tomllib
import traceback
import uuid
from pathlib import Path

import numpy as np
import pandas as pd

FORMAT = "gaitsearch-sweep"
FORMAT_VERSION = 1
KINDS = ("evaluate", "optimize", "search")
BASIS_KEYS = ("L", "K", "omega", "u_mean", "fields")
COMMON_KEYS = ("kind", "lam") + BASIS_KEYS + ("seed",)
KIND_KEYS = {
    "evaluate": ("control", "method", "tol"),
    "optimize": ("cost", "amplitude", "options"),
    "search": ("n_samples", "strategy", "keep", "options"),
}
ALL_KEYS = COMMON_KEYS + tuple(dict.fromkeys(k for keys in KIND_KEYS.values() for k in keys))
NAMED_CONTROLS = ("travelling_wave", "standing_wave", "random")
SPEC_SECTIONS = ("sweep", "params", "grid")
SWEEP_KEYS = ("name", "description", "seed")
#: environment of worker processes: one thread per process (parallel over tasks only)
SINGLE_THREAD_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
                     "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


class SpecError(ValueError):
    """A sweep spec with a bad value (the message names the key, the value and the task)."""


class SpecMismatchError(SpecError):
    """The output folder holds a sweep of a different spec: refused rather than mixed in."""


class SweepInterrupted(KeyboardInterrupt):
    """Raised by :func:`sweep` on SIGTERM/SIGHUP (SIGINT raises :class:`KeyboardInterrupt`)
    after the finished results are saved; ``signum`` is the signal."""

    def __init__(self, signum):
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum


class SweepFolderError(RuntimeError):
    """The output folder cannot hold this sweep (not a sweep folder, or locked by another)."""


class SweepBusyError(SweepFolderError):
    """Another sweep holds the lock of this output folder."""


# --------------------------------------------------------------------------------------------
# spec parsing and validation
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Spec:
    """A parsed, validated sweep spec.

    Attributes
    ----------
    tasks : list of dict
        Parameters of every task, in task order (defaults filled in).
    seed : int
        Root entropy of the per-task :class:`numpy.random.SeedSequence`.
    name, description : str
    source : dict
        The spec as given (sections ``sweep``, ``params``, ``grid``).
    base : Path
        Folder against which relative control paths are resolved.
    """

    tasks: list
    seed: int
    name: str
    description: str
    source: dict
    base: Path
    control_hashes: dict

    def __len__(self):
        return len(self.tasks)

    def entries(self):
        """Manifest entries: per task its parameters, seed and the seed's spawn key."""
        root = np.random.SeedSequence(self.seed)
        out = []
        for i, params in enumerate(self.tasks):
            if "seed" in params:
                seed, spawn_key = int(params["seed"]), None
            else:
                # SeedSequence(root, spawn_key=(i,)) is root.spawn(n)[i]: independent of n
                child = np.random.SeedSequence(root.entropy, spawn_key=(i,))
                seed, spawn_key = int(child.generate_state(1, np.uint64)[0] >> np.uint64(1)), [i]
            entry = {"task": i, "params": params, "seed": seed, "spawn_key": spawn_key}
            if isinstance(params.get("control"), str) and params["control"] in self.control_hashes:
                entry["control_sha256"] = self.control_hashes[params["control"]]
            out.append(entry)
        return out

    def identity(self):
        """What must match for a folder to be resumed: root seed and every task entry."""
        return {"format": FORMAT, "version": FORMAT_VERSION, "seed": self.seed,
                "tasks": self.entries()}


def load_spec(spec) -> Spec:
    """Parse and validate a sweep spec.

    Parameters
    ----------
    spec : str, os.PathLike, dict or Spec
        A TOML file, or a dict with the same sections (``sweep``, ``params``, ``grid``).

    Returns
    -------
    Spec

    Raises
    ------
    SpecError
        Naming the bad key, its value and where it came from.
    """
    if isinstance(spec, Spec):
        return spec
    if isinstance(spec, (str, os.PathLike)):
        path = Path(spec)
        try:
            with open(path, "rb") as f:
                source = tomllib.load(f)
        except FileNotFoundError:
            raise SpecError(f"spec file {str(path)!r} does not exist") from None
        except tomllib.TOMLDecodeError as e:
            raise SpecError(f"spec file {str(path)!r} is not valid TOML: {e}") from None
        base = path.resolve().parent
    elif isinstance(spec, dict):
        source = copy.deepcopy(spec)
        base = Path.cwd()
    else:
        raise SpecError(f"spec must be a TOML file path or a dict, got {type(spec).__name__}")
    return _parse(source, base)


def _parse(source, base):
    unknown = [k for k in source if k not in SPEC_SECTIONS]
    if unknown:
        raise SpecError(f"unknown spec section(s) {unknown}; expected {list(SPEC_SECTIONS)}")
    meta = source.get("sweep", {})
    if not isinstance(meta, dict):
        raise SpecError(f"[sweep] must be a table, got {meta!r}")
    bad = [k for k in meta if k not in SWEEP_KEYS]
    if bad:
        raise SpecError(f"unknown key(s) {bad} in [sweep]; expected {list(SWEEP_KEYS)}")
    seed = meta.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise SpecError(f"[sweep] seed must be an integer >= 0, got {seed!r}")
    name = str(meta.get("name", ""))
    description = str(meta.get("description", ""))

    params = source.get("params", {})
    if not isinstance(params, dict):
        raise SpecError(f"[params] must be a table of values, got {params!r}")
    for key, value in params.items():
        if isinstance(value, list):
            raise SpecError(f"[params] {key} = {value!r} is a list: put axes in [grid]")
    grid = source.get("grid", {})
    blocks = grid if isinstance(grid, list) else [grid]
    if not blocks:
        raise SpecError("[[grid]] is empty: the sweep would have no tasks")
    tasks = []
    hashes = {}
    for b, block in enumerate(blocks):
        where = f"grid[{b}]" if isinstance(grid, list) else "grid"
        if not isinstance(block, dict):
            raise SpecError(f"{where} must be a table, got {block!r}")
        axes = []
        for key, value in block.items():
            values = value if isinstance(value, list) else [value]
            if not values:
                raise SpecError(f"{where}.{key} is an empty list: the sweep would have no tasks")
            axes.append((key, values))
        for point in itertools.product(*(v for _, v in axes)):
            own = dict(zip((k for k, _ in axes), point))
            raw = {**params, **own}
            kind_keys = KIND_KEYS.get(raw.get("kind"))
            if kind_keys is not None:   # [params] apply where they apply (mixed-kind sweeps)
                raw = {k: v for k, v in raw.items()
                       if k in own or k in COMMON_KEYS or k in kind_keys}
            tasks.append(_normalise_task(raw, where, len(tasks), base, hashes))
    explicit = {}
    for i, t in enumerate(tasks):
        if "seed" in t:
            key = json.dumps(t, sort_keys=True)
            if key in explicit:
                raise SpecError(f"tasks {explicit[key]} and {i} are identical ({_brief(t)}): "
                                "each would give the same result")
            explicit[key] = i
    return Spec(tasks=tasks, seed=int(seed), name=name, description=description,
                source=source, base=base, control_hashes=hashes)


def _brief(params):
    return ", ".join(f"{k}={v!r}" for k, v in params.items())


def _normalise_task(raw, where, index, base, hashes):
    """One task's parameters, checked and in canonical order with defaults filled in."""
    from gaitsearch.controls.basis import OMEGA_PAPER, Basis
    from gaitsearch.weak.evaluation import check_lam

    def fail(key, msg):
        value = raw.get(key, "<missing>")
        raise SpecError(f"{where}, task {index}: {key} = {value!r}: {msg}")

    unknown = [k for k in raw if k not in ALL_KEYS]
    if unknown:
        raise SpecError(f"{where}, task {index}: unknown key(s) {unknown}; "
                        f"allowed: {list(ALL_KEYS)}")
    kind = raw.get("kind")
    if kind not in KINDS:
        fail("kind", f"kind must be one of {list(KINDS)}")
    allowed = set(COMMON_KEYS) | set(KIND_KEYS[kind])
    wrong = [k for k in raw if k not in allowed]
    if wrong:
        raise SpecError(f"{where}, task {index}: key(s) {wrong} do not apply to kind {kind!r} "
                        f"(it takes {sorted(allowed)})")
    out = {"kind": kind}
    if "lam" not in raw:
        fail("lam", "every task needs lam")
    try:
        out["lam"] = check_lam(raw["lam"])
    except (TypeError, ValueError) as e:
        fail("lam", str(e))

    # basis: defaults of the paper, or the basis of a control read from a file
    control_basis = None
    if kind == "evaluate":
        control = raw.get("control")
        if not isinstance(control, str) or not control:
            fail("control", f"control must be one of {list(NAMED_CONTROLS)} or the path of a "
                            "mode table")
        if control not in NAMED_CONTROLS:
            path = Path(control) if Path(control).is_absolute() else base / control
            if not path.is_file():
                fail("control", f"not a named control ({', '.join(NAMED_CONTROLS)}) and no "
                                f"file {str(path)!r}")
            ctrl = _load_control(path, lambda msg: fail("control", msg))
            control_basis = ctrl.basis
            hashes[control] = hashlib.sha256(path.read_bytes()).hexdigest()
    defaults = (control_basis.to_dict() if control_basis is not None else
                {"L": 1, "K": 1, "omega": OMEGA_PAPER, "u_mean": False, "fields": "su"})
    for key in BASIS_KEYS:
        value = raw.get(key, defaults[key])
        if key in ("L", "K") and (isinstance(value, bool) or not isinstance(value, numbers.Integral)):
            fail(key, f"{key} must be an integer")
        if key == "omega" and (isinstance(value, bool) or not isinstance(value, numbers.Real)):
            fail(key, "omega must be a number")
        if key == "u_mean" and not isinstance(value, bool):
            fail(key, "u_mean must be true or false")
        if key == "fields" and not isinstance(value, str):
            fail(key, "fields must be 'su', 's' or 'u'")
        out[key] = float(value) if key == "omega" else value
    try:
        Basis(**{k: out[k] for k in BASIS_KEYS})
    except (TypeError, ValueError) as e:
        bad = next((k for k in BASIS_KEYS if k in str(e).split()[0]), "L")
        fail(bad, str(e))
    if "seed" in raw:
        s = raw["seed"]
        if isinstance(s, bool) or not isinstance(s, numbers.Integral) or s < 0:
            fail("seed", "seed must be an integer >= 0")
        out["seed"] = int(s)

    def positive(key, default=None, integer=False):
        if key not in raw:
            if default is not None:
                out[key] = default
            return
        v = raw[key]
        if integer:
            ok = not isinstance(v, bool) and isinstance(v, numbers.Integral) and v >= 1
        else:
            ok = (not isinstance(v, bool) and isinstance(v, numbers.Real) and math.isfinite(v)
                  and v > 0)
        if not ok:
            fail(key, f"{key} must be a positive {'integer' if integer else 'finite number'}")
        out[key] = int(v) if integer else float(v)

    if kind == "evaluate":
        out["control"] = raw["control"]
        method = raw.get("method", "spectral")
        if method not in ("spectral", "fd"):
            fail("method", "method must be 'spectral' or 'fd'")
        out["method"] = method
        if "tol" in raw and method != "fd":
            fail("tol", "tol applies only to method = 'fd'")
        positive("tol")
        if method == "fd" and importlib.util.find_spec("gaitsearch.weak.fd") is None:
            fail("method", "the finite-difference solver (gaitsearch.fd) is not available "
                           "in this version")
        if raw["control"] == "standing_wave" and not math.isclose(out["omega"], OMEGA_PAPER,
                                                                   rel_tol=1e-14):
            fail("omega", "the standing wave of eq. protocols_inf_lambda is defined at "
                          "omega = 4 pi^2 only")
        if raw["control"] in ("travelling_wave", "standing_wave") and "s" not in out["fields"]:
            fail("fields", f"{raw['control']} needs the mechanical field 's'")
        if raw["control"] == "standing_wave" and "u" not in out["fields"]:
            fail("fields", "standing_wave needs both fields ('su')")
    elif kind == "optimize":
        positive("cost", 0.5)
        positive("amplitude", 1.0)
    else:
        if "n_samples" not in raw:
            fail("n_samples", "a search task needs n_samples")
        positive("n_samples", integer=True)
        strategy = raw.get("strategy", "default")
        if not isinstance(strategy, str) or not strategy:
            fail("strategy", "strategy must be a name (\"default\" for the best strategy)")
        out["strategy"] = strategy
        positive("keep", 1, integer=True)
    if kind in ("optimize", "search"):
        options = raw.get("options", {})
        if not isinstance(options, dict):
            fail("options", "options must be a table of keyword arguments")
        fn_name = {"optimize": ("optimization.certified", "optimize"),
                   "search": ("search", "random_search")}
        module, name = fn_name[kind]
        try:
            fn = lazy_function(module, name)
        except FeatureUnavailable as e:
            fail("kind", str(e))
        try:
            sig = inspect.signature(fn)
        except (TypeError, ValueError):  # pragma: no cover - builtins
            sig = None
        if sig is not None and options and not any(
                p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
            bad = [k for k in options if k not in sig.parameters]
            if bad:
                fail("options", f"{module}.{name} takes no option(s) {bad}")
        if options:
            out["options"] = dict(options)
    return out


def _load_control(path, fail):
    from gaitsearch.controls.control import Control

    try:
        return Control.load(path)
    except (ValueError, KeyError, TypeError, json.JSONDecodeError, IndexError) as e:
        fail(f"{path} is not a readable mode table: {e}")


# --------------------------------------------------------------------------------------------
# lazy access to modules written elsewhere
# --------------------------------------------------------------------------------------------
class FeatureUnavailable(RuntimeError):
    """A task kind or option needs a module that this version of gaitsearch does not have."""


def lazy_function(module, name):
    """``gaitsearch.<module>.<name>``, imported now (so optional modules are picked up when
    they exist); :class:`FeatureUnavailable` if the module or name is missing."""
    full = f"gaitsearch.{module}"
    try:
        mod = importlib.import_module(full)
    except ModuleNotFoundError as e:
        if e.name == full:
            raise FeatureUnavailable(f"{full}.{name} is not available in this version of "
                                     "gaitsearch") from None
        raise
    fn = getattr(mod, name, None)
    if fn is None:
        raise FeatureUnavailable(f"{full} has no {name!r}: not available in this version")
    return fn


# --------------------------------------------------------------------------------------------
# the task function (runs on workers: must be importable, pickles only plain data)
# --------------------------------------------------------------------------------------------
def _basis_of(params):
    from gaitsearch.controls.basis import Basis

    return Basis(**{k: params[k] for k in BASIS_KEYS})


def _float(x):
    return float("nan") if x is None else float(x)


def _gait_record(ctrl, rank):
    return {"rank": rank, "basis": ctrl.basis.to_dict(), "coeffs": [float(c) for c in ctrl.coeffs]}


def run_task(payload) -> dict:
    """Run one task.

    Parameters
    ----------
    payload : dict
        ``{"params": ..., "seed": int, "control": None or {"basis": ..., "coeffs": ...}}``: the
        task's parameters (as in the spec), its seed, and a file control's mode table (read by
        the driver, so that workers need no access to the spec's folder).

    Returns
    -------
    dict
        ``{"result": {name: number}, "gaits": [{"rank", "basis", "coeffs"}], "table": None or
        DataFrame}``.
    """
    from gaitsearch import limits
    from gaitsearch.controls.basis import Basis
    from gaitsearch.controls.control import Control
    from gaitsearch.weak.evaluation import evaluate

    p = payload["params"]
    seed = int(payload["seed"])
    kind = p["kind"]
    basis = _basis_of(p)
    if kind == "evaluate":
        name = p["control"]
        if name == "travelling_wave":
            ctrl = limits.travelling_wave(basis)
        elif name == "standing_wave":
            ctrl = limits.standing_wave(basis)
        elif name == "random":
            x = np.random.default_rng(seed).standard_normal(basis.size)
            ctrl = Control(basis, x)
            amp = evaluate(ctrl, 0.0).amplitude
            ctrl = ctrl.scaled(1.0 / math.sqrt(amp))
        else:
            table = payload["control"]
            ctrl = Control(Basis.from_dict(table["basis"]), table["coeffs"])
            if ctrl.basis != basis:
                ctrl = ctrl.in_basis(basis)
        options = {"tol": p["tol"]} if "tol" in p else {}
        ev = evaluate(ctrl, p["lam"], method=p["method"], **options)
        result = {k: v for k, v in ev.as_dict().items() if k not in ("lam", "method")}
        if p["method"] == "fd" and ev.grid and ev.grid[0] is not None:
            result["Nt"], result["Ny"] = int(ev.grid[0]), int(ev.grid[1])
        return {"result": result, "gaits": [], "table": None}
    if kind == "optimize":
        optimize = lazy_function("optimization.certified", "optimize")
        gait = optimize(basis, p["lam"], cost=p["cost"], amplitude=p["amplitude"],
                        **p.get("options", {}))
        result = {"P2": _float(gait.P2), "C2": _float(gait.C2_mech) + _float(gait.C2_chem),
                  "C2_mech": _float(gait.C2_mech), "C2_chem": _float(gait.C2_chem),
                  "upper_bound": _float(getattr(gait, "upper_bound", None))}
        result["gap"] = result["upper_bound"] - result["P2"]
        if hasattr(gait, "as_dict"):
            result.update(_plain_values(gait.as_dict(), skip=("lam",)))
        return {"result": result, "gaits": [_gait_record(gait.control, 0)], "table": None}
    if kind == "search":
        random_search = lazy_function("search", "random_search")
        strategy = None if p["strategy"] == "default" else p["strategy"]
        table = random_search(basis, p["lam"], n_samples=p["n_samples"], seed=seed,
                              strategy=strategy, **p.get("options", {}))
        controls = search_controls(table, basis)
        gaits = [_gait_record(c, r) for r, c in enumerate(controls[: p["keep"]])]
        result = {"n_kept": int(len(table))}
        if len(table):
            result.update(_plain_values(table.iloc[0].to_dict(), skip=("lam",), strings=False))
        return {"result": result, "gaits": gaits, "table": scalar_columns(table)}
    raise ValueError(f"unknown task kind {kind!r}")  # pragma: no cover - validated in the spec


def _plain_values(values, skip=(), strings=True):
    """The numeric (and, with ``strings``, text) entries of a dict, as plain Python values,
    leaving out the keys in ``skip`` (a task's parameters, e.g. lam)."""
    out = {}
    for k, v in values.items():
        if k in skip:
            continue
        if isinstance(v, (bool, np.bool_)):
            out[k] = bool(v)
        elif isinstance(v, (numbers.Real, np.number)):
            out[k] = float(v)
        elif strings and isinstance(v, str):
            out[k] = v
    return out


def search_controls(table, basis):
    """The controls of a :func:`random_search` table, best first.

    Reads a ``control`` column of :class:`Control` objects, or a ``coeffs`` column of
    coefficient vectors in ``basis`` order (lists, arrays or JSON text, as
    :func:`gaitsearch.search.driver.random_search` writes them); ValueError if there is neither.
    """
    from gaitsearch.controls.control import Control

    def vector(c):
        return np.asarray(json.loads(c) if isinstance(c, str) else c, dtype=float)

    if "control" in table.columns:
        return [c if isinstance(c, Control) else Control(basis, vector(c)) for c in table["control"]]
    for col in ("coeffs", "coefficients"):
        if col in table.columns:
            return [Control(basis, vector(c)) for c in table[col]]
    raise ValueError("the search table has no 'control' or 'coeffs' column: cannot write its "
                     f"gaits as mode tables (columns: {list(table.columns)})")


def scalar_columns(table):
    """The columns of ``table`` holding plain scalars (drops controls and arrays)."""
    keep = [c for c in table.columns
            if all(isinstance(v, (numbers.Number, str, np.number, np.bool_)) or v is None
                   for v in table[c])]
    return table[keep].reset_index(drop=True)


def _run_guarded(payload):
    """``run_task`` with its failure (if any) returned as data, with the time taken."""
    start = time.perf_counter()
    if payload.get("single_thread"):
        _cap_numba_threads()
    try:
        out = run_task(payload)
        out["status"] = "done"
    except Exception as e:  # noqa: BLE001 - a task's failure is recorded, never fatal
        out = {"status": "failed", "error": f"{type(e).__name__}: {e}",
               "traceback": traceback.format_exc()}
    out["elapsed_s"] = time.perf_counter() - start
    out["pid"] = os.getpid()
    return out


# --------------------------------------------------------------------------------------------
# workers
# --------------------------------------------------------------------------------------------
def init_worker(parent_pid=None):
    """Initializer of local worker processes.

    Sets ``NUMBA_NUM_THREADS=1`` (and one OpenMP/BLAS thread) for anything imported later,
    caps an already imported Numba at one thread, lets the driver alone handle Ctrl-C (workers
    ignore SIGINT and are ended by the driver), and, given ``parent_pid``, exits the worker
    within a second of its driver's death (``kill -9`` leaves no orphans).  Pass it as
    ``initializer=`` to your own ``ProcessPoolExecutor`` to get the same behaviour.
    """
    os.environ.update(_single_thread_env())
    _cap_numba_threads()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if parent_pid is not None:
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()


def _watch_parent(parent_pid):
    while True:
        if os.getppid() != parent_pid:
            os._exit(3)
        time.sleep(0.5)


def _cap_numba_threads():
    """One Numba thread for the calling thread (``set_num_threads`` is per thread)."""
    if "numba" in sys.modules:
        with contextlib.suppress(Exception):
            sys.modules["numba"].set_num_threads(1)


def _numba_threads_launched():
    """True if this process has started Numba's thread pool (its size is then fixed)."""
    parallel = sys.modules.get("numba.np.ufunc.parallel")
    return bool(getattr(parallel, "_is_initialized", False))


def _single_thread_env():
    """:data:`SINGLE_THREAD_ENV`, less NUMBA_NUM_THREADS where changing it would make Numba
    refuse (its threads already launched in this process)."""
    env = dict(SINGLE_THREAD_ENV)
    if _numba_threads_launched():
        env.pop("NUMBA_NUM_THREADS")
    return env


def _dask_worker_setup(driver_pid):  # runs on each Dask worker (client.run)
    """NUMBA_NUM_THREADS=1 for a worker process's later imports (not for a worker living in
    the driver's own process, whose environment is left alone)."""
    if os.getpid() != driver_pid:
        os.environ.update(_single_thread_env())
    return True


@contextlib.contextmanager
def _env(values):
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _check_engine_args(executor, workers, scheduler):
    if workers is not None:
        if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if scheduler is not None and not (isinstance(scheduler, str) and scheduler):
        raise ValueError(f"scheduler must be an address such as 'tcp://host:8786', "
                         f"got {scheduler!r}")
    given = [name for name, v in (("executor", executor), ("workers", workers),
                                  ("scheduler", scheduler))
             if v is not None and not (name == "workers" and v == 1)]
    if len(given) > 1:
        raise ValueError(f"give only one of executor, workers and scheduler, got {given}")


class _Engine:
    """How tasks run: in-process (``executor is None``) or through an Executor."""

    def __init__(self, executor=None, workers=None, scheduler=None):
        self.executor = None
        self.owned = False
        self.client = None
        self.max_inflight = 1
        self._stack = contextlib.ExitStack()
        _check_engine_args(executor, workers, scheduler)
        if scheduler is not None:
            distributed = _import_distributed()
            try:
                self.client = distributed.Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as e:
                raise ConnectionError(f"cannot reach the Dask scheduler at {scheduler!r}: {e}") from None
            self.client.run(_dask_worker_setup, os.getpid())
            self.executor = self.client.get_executor()
            self.owned = True
            self.description = f"dask scheduler {scheduler}"
            self.max_inflight = max(4, 4 * sum(self.client.nthreads().values()))
        elif executor is not None:
            if hasattr(executor, "get_executor") and not isinstance(executor, cf.Executor):
                self.executor = executor.get_executor()  # a distributed.Client
                self.description = f"dask client {getattr(executor, 'scheduler', '')}"
                try:
                    self.max_inflight = max(4, 4 * sum(executor.nthreads().values()))
                except Exception:  # noqa: BLE001 - any failure: a generous default
                    self.max_inflight = 1024
            elif isinstance(executor, cf.Executor):
                self.executor = executor
                self.description = type(executor).__name__
                n = getattr(executor, "_max_workers", None)
                self.max_inflight = 4 * n if isinstance(n, int) else 1024
            else:
                raise TypeError("executor must be a concurrent.futures.Executor or a Dask "
                                f"Client, got {type(executor).__name__}")
        elif workers is not None and workers > 1:
            # spawned children inherit the environment as it is when they start: set it for
            # the pool's lifetime (restored in close), so Numba and BLAS start single-threaded
            self._stack.enter_context(_env(_single_thread_env()))
            self.executor = cf.ProcessPoolExecutor(
                max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                initializer=init_worker, initargs=(os.getpid(),))
            self.owned = True
            self.description = f"{workers} local processes"
            self.max_inflight = 4 * workers
        else:
            self.description = "serial"

    def close(self, interrupted=False):
        try:
            if self.owned and self.executor is not None:
                if isinstance(self.executor, cf.ProcessPoolExecutor) and interrupted:
                    for proc in list((getattr(self.executor, "_processes", None) or {}).values()):
                        with contextlib.suppress(Exception):
                            proc.terminate()
                if isinstance(self.executor, cf.ProcessPoolExecutor):
                    self.executor.shutdown(wait=not interrupted, cancel_futures=True)
                else:  # a Dask ClientExecutor: cancels what it still holds
                    self.executor.shutdown(wait=not interrupted)
            if self.client is not None:
                self.client.close()
        finally:
            self._stack.close()


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise ImportError("Dask is not installed: pip install 'gaitsearch[dask]' "
                          "(or pip install dask distributed)") from None
    return distributed


# --------------------------------------------------------------------------------------------
# files
# --------------------------------------------------------------------------------------------
def atomic_write_text(path, text):
    """Write ``text`` to ``path`` atomically: a temporary file in the same folder, flushed to
    disk, then :func:`os.replace` (readers see the old file or the new one, never a part)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".tmp-{path.name}.")
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the usual permissions
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


def _atomic_save_control(ctrl, path):
    path = Path(path)
    tmp = path.with_name(f".tmp-{uuid.uuid4().hex}-{path.name}")  # keeps the suffix for save()
    try:
        ctrl.save(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _umask()


def _dumps(obj):
    return json.dumps(obj, indent=1, allow_nan=True, default=_json_default)


def _dumps_manifest(manifest):
    """The manifest as JSON with one line per task (readable, and compact for big sweeps)."""
    head = {k: v for k, v in manifest.items() if k != "tasks"}
    text = _dumps(head)
    tasks = ",\n".join("  " + json.dumps(t, default=_json_default) for t in manifest["tasks"])
    return text[:-2] + ',\n "tasks": [\n' + tasks + "\n ]\n}\n"


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


class _Folder:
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

    def clean_temporaries(self):
        for d in (self.root, self.tasks, self.gaits):
            if d.is_dir():
                for p in d.glob(".tmp-*"):
                    with contextlib.suppress(OSError):
                        p.unlink()


@contextlib.contextmanager
def _lock(root):
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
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


def _differences(old, new, limit=5):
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


def _read_task(folder, entry):
    """A finished task's record, or None if absent, unreadable or not this task's."""
    path = folder.task_file(entry["task"])
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if (rec.get("status") != "done" or rec.get("params") != entry["params"]
            or rec.get("seed") != entry["seed"]):
        return None
    return rec


def read_results(out) -> pd.DataFrame:
    """The results table of a sweep folder, rebuilt from its task files.

    One row per task in task order: ``task``, ``status`` ("done", "failed" or "pending"), the
    task's parameters, ``seed`` and, for finished tasks, the results (the same table as
    ``results.csv``).  The parameter ``amplitude`` (a bound) is the column
    ``amplitude_bound``, since ``amplitude`` is the measured result.
    """
    folder = _Folder(out, 1)
    try:
        manifest = json.loads(folder.manifest.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{str(out)!r} is not a sweep folder (no manifest.json)") from None
    folder = _Folder(out, manifest["n_tasks"])
    return _table(folder, manifest["tasks"])[1]


#: table column of a task parameter whose name a result also uses
PARAM_COLUMNS = {"amplitude": "amplitude_bound"}


def _table(folder, entries):
    """(csv text, table, done ids, failed ids) from the task files of ``folder``."""
    rows, done, failed = [], [], []
    params = list(dict.fromkeys(k for e in entries for k in e["params"] if k != "seed"))
    param_cols = [PARAM_COLUMNS.get(k, k) for k in params]
    result_cols = {}
    for e in entries:
        rec = _read_task(folder, e)
        if rec is not None:
            status = "done"
            done.append(e["task"])
        elif folder.failed_file(e["task"]).exists():
            status = "failed"
            failed.append(e["task"])
        else:
            status = "pending"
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
    table = pd.read_csv(io.StringIO(text))
    return text, table, done, failed


# --------------------------------------------------------------------------------------------
# the sweep
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass
class SweepResult:
    """What :func:`sweep` did.

    Attributes
    ----------
    out : Path
    table : pandas.DataFrame
        ``results.csv`` as written (one row per task, ``status`` column).
    n_tasks, completed, failed_now : int
        Tasks in the sweep; tasks this run finished; tasks that failed in this run.
    done, failed, pending : list of int
        Task numbers by status after this run.
    elapsed_s : float
    """

    out: Path
    table: pd.DataFrame
    n_tasks: int
    completed: int
    failed_now: int
    done: list
    failed: list
    pending: list
    elapsed_s: float

    @property
    def complete(self) -> bool:
        """True when every task is done."""
        return len(self.done) == self.n_tasks


def sweep(spec, out, executor=None, workers=None, quiet=False, scheduler=None) -> SweepResult:
    """Run the tasks of ``spec`` not yet done in ``out``; resumable after any interruption.

    Parameters
    ----------
    spec : str, os.PathLike, dict or Spec
        A TOML spec file or the equivalent dict (see the module docstring).
    out : str or os.PathLike
        Output folder: created if absent; an existing one must hold a sweep of the same spec.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Where tasks run (the caller keeps ownership: it is not shut down).
    workers : int, optional
        Start this many local worker processes (``NUMBA_NUM_THREADS=1`` in each).  ``None`` or
        1 runs the tasks in this process.
    quiet : bool
        No progress bar and no messages on stderr.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``); needs ``gaitsearch[dask]``.

    Returns
    -------
    SweepResult

    Raises
    ------
    SpecError
        A bad value in the spec.
    SpecMismatchError
        ``out`` holds a sweep of another spec.
    KeyboardInterrupt, SweepInterrupted
        On SIGINT, or SIGTERM/SIGHUP, after the finished results are saved.

    Examples
    --------
    >>> spec = {"params": {"kind": "evaluate", "control": "travelling_wave"},
    ...         "grid": {"lam": [0.0, 1.0]}}
    >>> res = sweep(spec, "out/tw", quiet=True)             # doctest: +SKIP
    >>> res.table[["lam", "P2"]]                            # doctest: +SKIP
    """
    from gaitsearch.provenance import code_version

    start = time.perf_counter()
    _check_engine_args(executor, workers, scheduler)
    spec = load_spec(spec)
    entries = spec.entries()
    identity = spec.identity()
    n = len(entries)
    folder = _Folder(out, n)
    folder.root.mkdir(parents=True, exist_ok=True)
    say = (lambda msg: None) if quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))

    with _lock(folder.root):
        version = code_version()
        manifest = _existing_manifest(folder, identity)
        if manifest is not None:
            if manifest.get("code_version") != version:
                say(f"note: code version {version} differs from the first run's "
                    f"{manifest.get('code_version')}; each task file records its own")
        else:
            manifest = {**identity, "name": spec.name, "description": spec.description,
                        "spec": spec.source, "spec_base": str(spec.base), "n_tasks": n,
                        "code_version": version,
                        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "runs": [],
                        "status": {}}
        run_no = len(manifest["runs"])
        run = {"run": run_no, "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
               "code_version": version, "executor": None, "completed": 0, "failed": 0,
               "interrupted": None, "python": sys.version.split()[0]}
        manifest["runs"].append(run)
        atomic_write_text(folder.manifest, _dumps_manifest(manifest))   # before any task
        folder.tasks.mkdir(exist_ok=True)
        folder.gaits.mkdir(exist_ok=True)
        folder.clean_temporaries()

        done = {e["task"] for e in entries if _read_task(folder, e) is not None}
        pending = [e for e in entries if e["task"] not in done]
        cache = {}
        payloads = {e["task"]: _payload(e, spec, cache) for e in pending}
        counts = {"completed": 0, "failed": 0}
        interrupted = None
        engine = None
        bar = None
        previous = _install_signal_handlers()
        try:
            engine = _Engine(executor, workers, scheduler)
            run["executor"] = engine.description
            say(f"sweep {str(folder.root)!r}: {n} tasks, {len(done)} done, {len(pending)} to run "
                f"({engine.description})")
            bar = _progress(n, len(done), quiet)

            def record(entry, outcome):
                _record(folder, entry, outcome, version, run_no, counts)
                if outcome["status"] != "done":
                    _log(bar, say, f"task {entry['task']} failed ({_brief(entry['params'])}): "
                                   f"{outcome['error']}")
                if bar is not None:
                    bar.update(1)
                    if counts["failed"]:
                        bar.set_postfix(failed=counts["failed"], refresh=False)

            if engine.executor is None:
                for e in pending:
                    record(e, _run_guarded(payloads[e["task"]]))
            else:
                for p in payloads.values():
                    p["single_thread"] = True   # parallel over tasks, serial inside each
                _run_parallel(engine, pending, payloads, record)
        except SweepInterrupted as e:
            interrupted = signal.Signals(e.signum).name
            raise
        except KeyboardInterrupt:
            interrupted = "SIGINT"
            raise
        finally:
            if bar is not None:
                bar.close()
            if engine is not None:
                engine.close(interrupted=interrupted is not None)
            _restore_signal_handlers(previous)
            # finishing touches survive a second Ctrl-C as far as possible
            text, table, done_ids, failed_ids = _table(folder, entries)
            atomic_write_text(folder.results, text)
            pending_ids = sorted(set(range(n)) - set(done_ids) - set(failed_ids))
            run.update(counts, finished=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                       interrupted=interrupted)
            manifest["status"] = {"done": len(done_ids), "failed": failed_ids,
                                  "pending": len(pending_ids), "complete": len(done_ids) == n}
            atomic_write_text(folder.manifest, _dumps_manifest(manifest))
            if interrupted:
                say(f"interrupted ({interrupted}): {len(done_ids)} of {n} tasks done and saved; "
                    "rerun the same command to resume")
    elapsed = time.perf_counter() - start
    result = SweepResult(out=folder.root, table=table, n_tasks=n, completed=counts["completed"],
                         failed_now=counts["failed"], done=done_ids, failed=failed_ids,
                         pending=pending_ids, elapsed_s=elapsed)
    say(f"sweep {str(folder.root)!r}: {len(done_ids)}/{n} done, {counts['completed']} this run, "
        f"{len(failed_ids)} failed, in {elapsed:.1f} s; table {str(folder.results)!r}")
    if failed_ids:
        say(f"failed tasks {failed_ids[:20]}{' ...' if len(failed_ids) > 20 else ''}: see "
            f"{str(folder.failures)!r}; rerun the same command to retry them")
    return result


def _existing_manifest(folder, identity):
    """The manifest of ``folder`` if it holds this sweep; None for a new or empty folder;
    :class:`SpecMismatchError` for another sweep, :class:`SweepFolderError` for other files."""
    if not folder.manifest.exists():
        if folder.root.is_dir():
            stray = [p.name for p in folder.root.iterdir() if p.name != ".lock"
                     and not (p.name in ("tasks", "gaits") and p.is_dir() and not any(p.iterdir()))]
            if stray:
                raise SweepFolderError(f"{str(folder.root)!r} is not empty and holds no sweep "
                                       f"(no manifest.json; found {stray[:5]}): choose a new "
                                       "folder")
        return None
    try:
        manifest = json.loads(folder.manifest.read_text())
    except ValueError as e:
        raise SweepFolderError(f"{str(folder.manifest)!r} is not readable JSON: {e}") from None
    old = {"format": manifest.get("format"), "version": manifest.get("version"),
           "seed": manifest.get("seed"), "tasks": manifest.get("tasks")}
    if old != json.loads(_dumps(identity)):
        raise SpecMismatchError(
            f"{str(folder.root)!r} holds a sweep of a different spec ("
            + "; ".join(_differences(old, identity))
            + "): refused rather than mixed in. Use a new --out folder, or delete this one to "
              "start over.")
    return manifest


def plan(spec, out=None) -> dict:
    """What :func:`sweep` would do, without running anything or writing to ``out``.

    Returns
    -------
    dict
        ``tasks`` (DataFrame of task parameters and seeds), ``n_tasks``, and ``done`` (tasks
        already finished in ``out``; 0 for a new folder).  Raises :class:`SpecError` or
        :class:`SpecMismatchError` as :func:`sweep` would.
    """
    spec = load_spec(spec)
    entries = spec.entries()
    done = 0
    if out is not None:
        folder = _Folder(out, len(entries))
        if _existing_manifest(folder, spec.identity()) is not None:
            done = sum(_read_task(folder, e) is not None for e in entries)
    table = pd.DataFrame([{"task": e["task"], **e["params"], "seed": e["seed"]} for e in entries])
    return {"tasks": table, "n_tasks": len(entries), "done": done}


def _payload(entry, spec, cache):
    control = None
    name = entry["params"].get("control")
    if isinstance(name, str) and name not in NAMED_CONTROLS:
        if name not in cache:
            path = Path(name) if Path(name).is_absolute() else spec.base / name
            ctrl = _load_control(path, _spec_error)
            cache[name] = {"basis": ctrl.basis.to_dict(),
                           "coeffs": [float(c) for c in ctrl.coeffs]}
        control = cache[name]
    return {"params": entry["params"], "seed": entry["seed"], "control": control}


def _spec_error(msg):
    raise SpecError(msg)


def _run_parallel(engine, pending, payloads, record):
    todo = iter(pending)
    inflight = {}
    broken = 0

    def submit_next():
        e = next(todo, None)
        if e is None:
            return False
        inflight[engine.executor.submit(_run_guarded, payloads[e["task"]])] = e
        return True

    for _ in range(engine.max_inflight):
        if not submit_next():
            break
    try:
        while inflight:
            finished, _ = cf.wait(list(inflight), timeout=1.0, return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                e = inflight.pop(fut)
                try:
                    outcome = fut.result()
                except Exception as exc:  # noqa: BLE001 - worker lost, pool broken, ...
                    outcome = {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                               "traceback": "".join(traceback.format_exception(exc)),
                               "elapsed_s": None, "pid": None}
                    if isinstance(exc, cf.BrokenExecutor):
                        broken += 1
                record(e, outcome)
                if broken:
                    continue  # no new work for a broken executor: the rest stay pending
                submit_next()
    finally:
        for fut in inflight:
            fut.cancel()


def _record(folder, entry, outcome, version, run_no, counts):
    i = entry["task"]
    if outcome["status"] == "done":
        gait_paths = []
        if outcome.get("gaits"):
            from gaitsearch.controls.basis import Basis
            from gaitsearch.controls.control import Control

            for g in outcome["gaits"]:
                ctrl = Control(Basis.from_dict(g["basis"]), g["coeffs"])
                gait_paths.append(_atomic_save_control(ctrl, folder.gait_file(i, g["rank"])).name)
        if outcome.get("table") is not None:
            atomic_write_text(folder.table_file(i), outcome["table"].to_csv(index=False))
        rec = {"task": i, "status": "done", "params": entry["params"], "seed": entry["seed"],
               "result": outcome["result"], "gaits": gait_paths,
               "elapsed_s": outcome.get("elapsed_s"), "code_version": version, "run": run_no,
               "pid": outcome.get("pid"), "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        atomic_write_text(folder.task_file(i), _dumps(rec))        # the commit point
        with contextlib.suppress(FileNotFoundError):
            folder.failed_file(i).unlink()
        counts["completed"] += 1
    else:
        rec = {"task": i, "status": "failed", "params": entry["params"], "seed": entry["seed"],
               "error": outcome["error"], "traceback": outcome.get("traceback"),
               "code_version": version, "run": run_no, "pid": outcome.get("pid"),
               "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        atomic_write_text(folder.failed_file(i), _dumps(rec))
        with open(folder.failures, "a") as f:
            f.write(json.dumps(rec, default=_json_default) + "\n")
            f.flush()
        counts["failed"] += 1


def _progress(total, initial, quiet):
    if quiet:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, unit="task", desc="sweep", mininterval=0.5,
                dynamic_ncols=True, file=sys.stderr)


def _log(bar, say, msg):
    if bar is not None:
        bar.write(msg, file=sys.stderr)
    else:
        say(msg)


def _raise_interrupted(signum, frame):
    raise SweepInterrupted(signum)


def _install_signal_handlers():
    if threading.current_thread() is not threading.main_thread():
        return {}
    previous = {}
    for name in ("SIGTERM", "SIGHUP"):
        sig = getattr(signal, name, None)
        if sig is not None:
            previous[sig] = signal.signal(sig, _raise_interrupted)
    return previous


def _restore_signal_handlers(previous):
    for sig, handler in previous.items():
        signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
