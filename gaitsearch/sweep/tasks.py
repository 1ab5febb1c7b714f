"""The task function of a sweep: runs on workers, so it is importable and takes and returns
plain data (a payload dict in, a result dict out).

:func:`run_task` runs one task of a kind described in :mod:`gaitsearch.sweep`;
:func:`run_guarded` (what executors are given) returns a task's failure as data, with the time
taken and the worker's pid.
"""
from __future__ import annotations

import json
import math
import numbers
import os
import time
import traceback

import numpy as np

from gaitsearch import diagnostics, limits
from gaitsearch.controls.basis import Basis
from gaitsearch.controls.control import Control
from gaitsearch.optimization.certified import optimize
from gaitsearch.search.driver import random_search
from gaitsearch.controls.samplers import random_control_coefficients
from gaitsearch.linalg.threads import cap_numba_threads
from gaitsearch.search import segment_gaits
from gaitsearch.sweep.spec import BASIS_KEYS, coupling_of, segment_basis
from gaitsearch.weak.evaluation import evaluate
from gaitsearch.weak.segment.basis import SegmentBasis
from gaitsearch.weak.segment.control import SegmentControl


def basis_of(params):
    """The :class:`Basis` of a task's parameters, or its SegmentBasis (``segment_p``, with the
    task's coupling: its gait files record it)."""
    if "segment_p" in params:
        return segment_basis(params).coupled(coupling_of(params))
    return Basis(**{k: params[k] for k in BASIS_KEYS})


def _float(x):
    return float("nan") if x is None else float(x)


def gait_record(ctrl, rank, metadata=None):
    """A control as plain data: ``{"rank", "basis", "coeffs"}``; a SegmentControl as
    ``{"rank", "segment"}``, its file's text (:meth:`SegmentControl.to_json` with
    ``metadata``, read back by :func:`gaitsearch.weak.segment.basis.load_gait`)."""
    if isinstance(ctrl, SegmentControl):
        return {"rank": rank, "segment": ctrl.to_json(metadata)}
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
    kind = payload["params"]["kind"]
    runners = {"evaluate": _evaluate_task, "optimize": _optimize_task, "search": _search_task}
    if kind not in runners:  # pragma: no cover - validated in the spec
        raise ValueError(f"unknown task kind {kind!r}")
    return runners[kind](payload["params"], int(payload["seed"]), payload.get("control"))


def _evaluate_task(p, seed, table):
    basis = basis_of(p)
    name = p["control"]
    if name == "travelling_wave":
        ctrl = limits.travelling_wave(basis)
    elif name == "standing_wave":
        ctrl = limits.standing_wave(basis)
    elif name == "random":
        x = random_control_coefficients(basis, seed)
        ctrl = Control(basis, x)
        with diagnostics.quiet():           # only the amplitude (lam-free) is used
            amp = evaluate(ctrl, 0.0).amplitude
        ctrl = ctrl.scaled(1.0 / math.sqrt(amp))
    else:
        ctrl = Control(Basis.from_dict(table["basis"]), table["coeffs"])
        if ctrl.basis != basis:
            ctrl = ctrl.in_basis(basis)
    options = {"tol": p["tol"]} if "tol" in p else {}
    ev = evaluate(ctrl, p["lam"], method=p["method"], **options)
    result = {k: v for k, v in ev.as_dict().items() if k not in ("lam", "method")}
    if p["method"] == "fd" and ev.grid and ev.grid[0] is not None:
        result["Nt"], result["Ny"] = int(ev.grid[0]), int(ev.grid[1])
    return {"result": result, "gaits": [], "table": None}


def _optimize_task(p, seed, table):
    basis = basis_of(p)
    gait = optimize(basis, p["lam"], cost=p["cost"], amplitude=p["amplitude"],
                    coupling=coupling_of(p), **p.get("options", {}))
    result = optimum_summary(gait)
    return {"result": result, "gaits": [gait_record(gait.control, 0, _context(p, basis, result))],
            "table": None}


def _context(p, basis, result):
    """What a segment gait file records (as ``gaitsearch optimize`` writes it): lam, cost,
    amplitude bound, basis, result; None for a Fourier basis (its mode table has no metadata)."""
    if not isinstance(basis, SegmentBasis):
        return None
    options = p.get("options", {})
    return {"lam": p["lam"], "cost": p.get("cost", options.get("cost", 0.5)),
            "amplitude": p.get("amplitude", options.get("amplitude", 1.0)),
            "basis": basis.to_dict(),
            "result": {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                       for k, v in result.items()}}


def optimum_summary(gait) -> dict:
    """The numbers of a certified optimum (:func:`gaitsearch.optimize`) as plain floats:
    P2, C2, C2_mech, C2_chem, upper_bound, gap and the rest of ``gait.as_dict()``."""
    result = {"P2": _float(gait.P2), "C2": _float(gait.C2_mech) + _float(gait.C2_chem),
              "C2_mech": _float(gait.C2_mech), "C2_chem": _float(gait.C2_chem),
              "upper_bound": _float(getattr(gait, "upper_bound", None))}
    result["gap"] = result["upper_bound"] - result["P2"]
    if hasattr(gait, "as_dict"):
        result.update(plain_values(gait.as_dict(), skip=("lam",)))
    return result


def _search_task(p, seed, table):
    basis = basis_of(p)
    strategy = None if p["strategy"] == "default" else p["strategy"]
    found = random_search(basis, p["lam"], n_samples=p["n_samples"], seed=seed,
                          strategy=strategy, coupling=coupling_of(p), **p.get("options", {}))
    result = {"n_kept": int(len(found))}
    if len(found):
        result.update(plain_values(found.iloc[0].to_dict(), skip=("lam",), strings=False))
    if isinstance(basis, SegmentBasis):
        controls = segment_gaits.gaits(found, basis) if len(found) else []
        gaits = [gait_record(c, r, {**_context(p, basis, plain_values(row.to_dict())),
                                    "rank": r})
                 for r, (c, (_, row)) in enumerate(zip(controls[: p["keep"]], found.iterrows()))]
    else:
        controls = search_controls(found, basis)
        gaits = [gait_record(c, r) for r, c in enumerate(controls[: p["keep"]])]
    return {"result": result, "gaits": gaits, "table": scalar_columns(found)}


def plain_values(values, skip=(), strings=True):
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


def run_guarded(payload):
    """``run_task`` with its failure (if any) returned as data, with the time taken; the
    :class:`~gaitsearch.diagnostics.DoubtfulResult` messages of a finished task are its
    result's ``doubtful`` entry (joined by `` | ``; empty when there is none), collected in the
    thread that runs it (:func:`gaitsearch.diagnostics.collected`), so that the table is the
    same whatever runs the tasks."""
    start = time.perf_counter()
    if payload.get("single_thread"):
        cap_numba_threads()
    try:
        with diagnostics.collected() as doubts:
            out = run_task(payload)
        out["result"]["doubtful"] = " | ".join(doubts)
        out["status"] = "done"
    except Exception as e:  # noqa: BLE001 - a task's failure is recorded, never fatal
        out = {"status": "failed", "error": f"{type(e).__name__}: {e}",
               "traceback": traceback.format_exc()}
    out["elapsed_s"] = time.perf_counter() - start
    out["pid"] = os.getpid()
    return out
