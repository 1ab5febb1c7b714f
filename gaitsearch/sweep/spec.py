"""Sweep specs: parse a TOML file (or dict) into a validated list of tasks with per-task seeds.

The spec format and the keys of each task kind are described in :mod:`gaitsearch.sweep`.
A task's seed is ``SeedSequence(root, spawn_key=(i,))`` (``root.spawn(n)[i]``, independent of
how many tasks follow it) unless the task gives its own.
"""
from __future__ import annotations

import copy
import dataclasses
import difflib
import hashlib
import inspect
import itertools
import json
import math
import numbers
import os
import tomllib
from pathlib import Path

import numpy as np

from gaitsearch import checks, memory
from gaitsearch.controls.basis import OMEGA_PAPER, Basis
from gaitsearch.controls.control import Control
from gaitsearch.controls.coupling import Coupling
from gaitsearch.optimization.certified import optimize
from gaitsearch.search.driver import random_search
from gaitsearch.checks import nonnegative_lam as check_lam
from gaitsearch.weak.segment.basis import SegmentBasis
from gaitsearch.weak.segment.control import is_segment_file

FORMAT = "gaitsearch-sweep"
FORMAT_VERSION = 1      # version of the sweep spec format (FORMAT) written into a spec
KINDS = ("evaluate", "optimize", "search")
BASIS_KEYS = ("L", "K", "omega", "u_mean", "fields")
#: the segment basis (gaitsearch.SegmentBasis): degree and an optional half-mesh "d0,d1,..."
SEGMENT_KEYS = ("segment_p", "segment_mesh")
#: coupled actuation (gaitsearch.Coupling): the coupling angle and the chemical response time
COUPLING_KEYS = ("phi", "tau")
FOURIER_ONLY_KEYS = ("L", "u_mean", "fields")
COMMON_KEYS = ("kind", "lam") + BASIS_KEYS + ("seed",)
KIND_KEYS = {
    "evaluate": ("control", "method", "tol"),
    "optimize": ("cost", "amplitude", "options") + SEGMENT_KEYS + COUPLING_KEYS,
    "search": ("n_samples", "strategy", "keep", "options") + SEGMENT_KEYS + COUPLING_KEYS,
}
ALL_KEYS = COMMON_KEYS + tuple(dict.fromkeys(k for keys in KIND_KEYS.values() for k in keys))
NAMED_CONTROLS = ("travelling_wave", "standing_wave", "random")
SPEC_SECTIONS = ("sweep", "params", "grid")
SWEEP_KEYS = ("name", "description", "seed")
#: the functions whose keyword arguments a task's ``options`` table may set
TASK_FUNCTIONS = {"optimize": optimize, "search": random_search}


class SpecError(ValueError):
    """A sweep spec with a bad value (the message names the key, the value and the task)."""


class SpecMismatchError(SpecError):
    """The output folder holds a sweep of a different spec: refused rather than mixed in."""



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
    control_hashes : dict
        sha256 of each control file's content, by the name the spec gives it.
    path : str or None
        The spec file (absolute), if the spec came from one.
    """

    tasks: list
    seed: int
    name: str
    description: str
    source: dict
    base: Path
    control_hashes: dict
    path: str | None = None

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
        return dataclasses.replace(parse(source, base), path=str(path.resolve()))
    elif isinstance(spec, dict):
        source = copy.deepcopy(spec)
        base = Path.cwd()
    else:
        raise SpecError(f"spec must be a TOML file path or a dict, got {type(spec).__name__}")
    return parse(source, base)


def parse(source, base):
    unknown = [k for k in source if k not in SPEC_SECTIONS]
    if unknown:
        raise SpecError(f"unknown spec section(s) {unknown}; expected {list(SPEC_SECTIONS)}")
    meta = source.get("sweep", {})
    if not isinstance(meta, dict):
        raise SpecError(f"[sweep] must be a table, got {meta!r}")
    bad = [k for k in meta if k not in SWEEP_KEYS]
    if bad:
        raise SpecError(f"unknown key(s) {bad} in [sweep]; expected {list(SWEEP_KEYS)}")
    try:
        seed = checks.seed(meta.get("seed", 0))
    except ValueError as e:
        raise SpecError(f"[sweep] {e}") from None
    name = str(meta.get("name", ""))
    description = str(meta.get("description", ""))

    params = source.get("params", {})
    if not isinstance(params, dict):
        raise SpecError(f"[params] must be a table of values, got {params!r}")
    unknown = [k for k in params if k not in ALL_KEYS]
    if unknown:     # checked here: a [params] key that applies to no kind would be dropped
        raise SpecError(f"[params]: unknown key(s) {unknown}{_nearest(unknown)}; "
                        f"allowed: {list(ALL_KEYS)}")
    for key, value in params.items():
        if isinstance(value, list):
            raise SpecError(f"[params] {key} = {value!r} is a list: put axes in [grid]")
    grid = source.get("grid", {})
    blocks = grid if isinstance(grid, list) else [grid]
    if not blocks:
        raise SpecError("[[grid]] is empty: the sweep would have no tasks")
    n = sum(math.prod(len(v) if isinstance(v, list) else 1 for v in block.values())
            for block in blocks if isinstance(block, dict))
    memory.require(f"a sweep of {n} tasks", memory.sweep_bytes(n),
                   "use a smaller grid, or several sweeps")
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
            tasks.append(normalise_task(raw, where, len(tasks), base, hashes))
    explicit = {}
    for i, t in enumerate(tasks):
        if "seed" in t:
            key = json.dumps(t, sort_keys=True)
            if key in explicit:
                raise SpecError(f"tasks {explicit[key]} and {i} are identical ({brief(t)}): "
                                "each would give the same result")
            explicit[key] = i
    return Spec(tasks=tasks, seed=int(seed), name=name, description=description,
                source=source, base=base, control_hashes=hashes)


def brief(params):
    return ", ".join(f"{k}={v!r}" for k, v in params.items())


class _Task:
    """One task's raw values, its checked values (``out``) and the place it came from."""

    def __init__(self, raw, where, index):
        self.raw, self.where, self.index, self.out = raw, where, index, {}
        self.basis = None       # the checked Fourier basis (None for a segment basis)

    def fail(self, key, msg):
        value = self.raw.get(key, "<missing>")
        raise SpecError(f"{self.where}, task {self.index}: {key} = {value!r}: {msg}")

    def positive(self, key, default=None, integer=False):
        """``out[key]``: a positive finite number (or integer), or ``default`` if absent."""
        if key not in self.raw:
            if default is not None:
                self.out[key] = default
            return
        try:
            self.out[key] = (checks.integer(key, self.raw[key], 1) if integer
                             else checks.positive_number(key, self.raw[key]))
        except ValueError as e:
            self.fail(key, str(e))


def _nearest(unknown):
    """`` ('x': did you mean 'y'?)`` for each unknown key with a close valid one."""
    near = {k: difflib.get_close_matches(str(k), ALL_KEYS, n=1) for k in unknown}
    return "".join(f" ({k!r}: did you mean {m[0]!r}?)" for k, m in near.items() if m)


def normalise_task(raw, where, index, base, hashes):
    """One task's parameters, checked and in canonical order with defaults filled in."""
    t = _Task(raw, where, index)
    unknown = [k for k in raw if k not in ALL_KEYS]
    if unknown:
        raise SpecError(f"{where}, task {index}: unknown key(s) {unknown}{_nearest(unknown)}; "
                        f"allowed: {list(ALL_KEYS)}")
    kind = raw.get("kind")
    if kind not in KINDS:
        t.fail("kind", f"kind must be one of {list(KINDS)}")
    allowed = set(COMMON_KEYS) | set(KIND_KEYS[kind])
    wrong = [k for k in raw if k not in allowed]
    if wrong:
        raise SpecError(f"{where}, task {index}: key(s) {wrong} do not apply to kind {kind!r} "
                        f"(it takes {sorted(allowed)})")
    t.out["kind"] = kind
    if "lam" not in raw:
        t.fail("lam", "every task needs lam")
    try:
        t.out["lam"] = check_lam(raw["lam"])
    except (TypeError, ValueError) as e:
        t.fail("lam", str(e))
    _basis_keys(t, _control_basis(t, base, hashes) if kind == "evaluate" else None)
    if "seed" in raw:
        try:
            t.out["seed"] = checks.seed(raw["seed"])
        except ValueError as e:
            t.fail("seed", str(e))
    {"evaluate": _evaluate_keys, "optimize": _optimize_keys, "search": _search_keys}[kind](t)
    if kind in TASK_FUNCTIONS:
        _options(t, TASK_FUNCTIONS[kind])
    _require_memory(t)
    return t.out


def _require_memory(t):
    """A task whose Fourier basis, or the quadratic forms an optimize or search task assembles
    on it, would not fit the memory budget is refused when the spec is read (the estimates
    :class:`Basis` and :func:`gaitsearch.weak.forms.quadratic_forms` check before they
    allocate), not in every task of the run.  A segment basis checks its own size when built;
    a coupled task's forms are on its drive basis and are checked when assembled."""
    if t.basis is None:
        return
    n, K = t.basis.size, t.basis.K
    task = f"{t.where}, task {t.index} (L = {t.out['L']}, K = {K})"
    memory.require(f"{task}: the coefficient table of {n} coefficients",
                   memory.table_bytes(n), "use a smaller L or K")
    if t.out["kind"] in ("optimize", "search") and "phi" not in t.out:
        solver = t.out.get("options", {}).get("solver", "spectral")
        memory.require(f"{task}: the quadratic forms of {n} coefficients",
                       memory.forms_bytes(n, K, solver), "use a smaller L or K")


def _control_basis(t, base, hashes):
    """The basis of an evaluate task's control file (None for a named control); records the
    file's sha256 in ``hashes``."""
    control = t.raw.get("control")
    if not isinstance(control, str) or not control:
        t.fail("control", f"control must be one of {list(NAMED_CONTROLS)} or the path of a "
                          "mode table")
    if control in NAMED_CONTROLS:
        return None
    path = Path(control) if Path(control).is_absolute() else base / control
    if not path.is_file():
        t.fail("control", f"not a named control ({', '.join(NAMED_CONTROLS)}) and no "
                          f"file {str(path)!r}")
    ctrl = load_control(path, lambda msg: t.fail("control", msg))
    hashes[control] = hashlib.sha256(path.read_bytes()).hexdigest()
    return ctrl.basis


def _basis_keys(t, control_basis):
    """The basis keys: the paper's defaults, or the basis of a control read from a file; the
    segment basis keys (:func:`_segment_keys`) when the task names ``segment_p``."""
    if any(k in t.raw for k in SEGMENT_KEYS):
        return _segment_keys(t)
    defaults = (control_basis.to_dict() if control_basis is not None else
                {"L": 1, "K": 1, "omega": OMEGA_PAPER, "u_mean": False, "fields": "su"})
    for key in BASIS_KEYS:
        value = t.raw.get(key, defaults[key])
        if key in ("L", "K") and (isinstance(value, bool) or not isinstance(value, numbers.Integral)):
            t.fail(key, f"{key} must be an integer")
        if key == "omega" and (isinstance(value, bool) or not isinstance(value, numbers.Real)):
            t.fail(key, "omega must be a number")
        if key == "u_mean" and not isinstance(value, bool):
            t.fail(key, "u_mean must be true or false")
        if key == "fields" and not isinstance(value, str):
            t.fail(key, "fields must be 'su', 's' or 'u'")
        t.out[key] = float(value) if key == "omega" else value
    try:
        t.basis = Basis(**{k: t.out[k] for k in BASIS_KEYS})
    except (TypeError, ValueError) as e:
        bad = next((k for k in BASIS_KEYS if k in str(e).split()[0]), "L")
        t.fail(bad, str(e))


def _segment_keys(t):
    """``K``, ``omega``, ``segment_p`` (integer >= 3) and ``segment_mesh`` (optional: the
    half-mesh as a comma-separated string, a list being a grid axis) of a segment-basis task,
    checked by building the :class:`~gaitsearch.weak.segment.basis.SegmentBasis`."""
    if "segment_p" not in t.raw:
        t.fail("segment_mesh", "segment_mesh applies only with segment_p")
    for key in FOURIER_ONLY_KEYS:
        if key in t.raw:
            t.fail(key, f"{key} describes a Fourier basis; a segment basis (segment_p) takes K, "
                        "omega and segment_mesh")
    for key, default in (("K", 1), ("omega", OMEGA_PAPER), ("segment_p", None)):
        value = t.raw.get(key, default)
        integral = key != "omega"
        if isinstance(value, bool) or not isinstance(
                value, numbers.Integral if integral else numbers.Real):
            t.fail(key, f"{key} must be {'an integer' if integral else 'a number'}")
        t.out[key] = value if integral else float(value)
    mesh = t.raw.get("segment_mesh")
    if mesh is not None:
        if not isinstance(mesh, str):
            t.fail("segment_mesh", "segment_mesh must be a string of comma-separated distances "
                                   "to the edge, e.g. \"0, 0.01, 0.1, 0.5\"")
        t.out["segment_mesh"] = mesh
    try:
        segment_basis(t.out)
    except (TypeError, ValueError) as e:
        words = str(e).split()[0]
        t.fail(next((k for k in ("K", "omega") if k == words), "segment_p" if words == "p"
                    else "segment_mesh"), str(e))


def segment_basis(params) -> SegmentBasis:
    """The SegmentBasis of a task's (checked) parameters."""
    mesh = params.get("segment_mesh")
    if mesh is not None:
        try:
            mesh = tuple(float(v) for v in mesh.split(","))
        except ValueError:
            raise ValueError(f"segment_mesh must be comma-separated numbers, got {mesh!r}") \
                from None
    return SegmentBasis(p=params["segment_p"], mesh=mesh, K=params["K"], omega=params["omega"])


def _evaluate_keys(t):
    raw, out = t.raw, t.out
    out["control"] = raw["control"]
    method = raw.get("method", "spectral")
    if method not in ("spectral", "fd"):
        t.fail("method", "method must be 'spectral' or 'fd'")
    out["method"] = method
    if "tol" in raw and method != "fd":
        t.fail("tol", "tol applies only to method = 'fd'")
    t.positive("tol")
    if raw["control"] == "standing_wave" and not math.isclose(out["omega"], OMEGA_PAPER,
                                                               rel_tol=1e-14):
        t.fail("omega", "the standing wave of eq. (47) is defined at "
                        "omega = 4 pi^2 only")
    if raw["control"] in ("travelling_wave", "standing_wave") and "s" not in out["fields"]:
        t.fail("fields", f"{raw['control']} needs the mechanical field 's'")
    if raw["control"] == "standing_wave" and "u" not in out["fields"]:
        t.fail("fields", "standing_wave needs both fields ('su')")


def _optimize_keys(t):
    t.positive("cost", 0.5)
    t.positive("amplitude", 1.0)
    _coupling_keys(t)


def _coupling_keys(t):
    """``phi`` and ``tau`` (default 0) of a coupled task, checked as :class:`Coupling` checks
    them; ``tau`` alone is refused."""
    if "phi" not in t.raw:
        if "tau" in t.raw:
            t.fail("tau", "tau applies only with phi (the coupled actuation)")
        return
    try:
        c = Coupling(t.raw["phi"], t.raw.get("tau", 0.0))
    except ValueError as e:
        t.fail("tau" if "tau must" in str(e) else "phi", str(e))
    t.out["phi"], t.out["tau"] = c.phi, c.tau


def coupling_of(params):
    """The :class:`Coupling` of a task's parameters, or None."""
    return Coupling(params["phi"], params["tau"]) if "phi" in params else None


def _search_keys(t):
    if "n_samples" not in t.raw:
        t.fail("n_samples", "a search task needs n_samples")
    t.positive("n_samples", integer=True)
    strategy = t.raw.get("strategy", "default")
    if not isinstance(strategy, str) or not strategy:
        t.fail("strategy", "strategy must be a name (\"default\" for the best strategy)")
    t.out["strategy"] = strategy
    t.positive("keep", 1, integer=True)
    _coupling_keys(t)


def _options(t, fn):
    """``options``: a table of keyword arguments that ``fn`` takes."""
    options = t.raw.get("options", {})
    if not isinstance(options, dict):
        t.fail("options", "options must be a table of keyword arguments")
    params = inspect.signature(fn).parameters
    if options and not any(p.kind is p.VAR_KEYWORD for p in params.values()):
        bad = [k for k in options if k not in params]
        if bad:
            t.fail("options", f"{fn.__module__}.{fn.__name__} takes no option(s) {bad}")
    if options:
        t.out["options"] = dict(options)


def load_control(path, fail):
    """The control of a mode-table file; ``fail(message)`` if it cannot be read."""
    if is_segment_file(path):
        fail(f"{path} is a segment control: evaluate tasks take Fourier mode tables (evaluate "
             "it with gs.evaluate or 'gaitsearch evaluate')")
    try:
        return Control.load(path)
    except (ValueError, KeyError, TypeError, json.JSONDecodeError, IndexError) as e:
        fail(f"{path} is not a readable mode table: {e}")
