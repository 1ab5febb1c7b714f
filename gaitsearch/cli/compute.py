"""The compute commands of the ``gaitsearch`` command line: ``evaluate``, ``optimize``,
``continuum`` and ``search`` (their options: :func:`gaitsearch.cli.parser.build_parser`)."""
from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

from gaitsearch import limits
from gaitsearch.checks import nonnegative_lam
from gaitsearch.cli.common import (EXIT_FAILED, NAMED_PROTOCOLS, UsageError, _gait_metadata,
                                   _print_json, _request_matches, _save_somewhere, log)
from gaitsearch.controls.basis import Basis
from gaitsearch.controls.control import Control
from gaitsearch.controls.coupling import Coupling
from gaitsearch.optimization.certified import optimize
from gaitsearch.optimization.continuum import continuum_optimum
from gaitsearch.search import segment_gaits
from gaitsearch.search.driver import random_search, save_gaits
from gaitsearch.sweep import atomic_write_text, optimum_summary, scalar_columns
from gaitsearch.weak.evaluation import evaluate
from gaitsearch.weak.segment.basis import SegmentBasis
from gaitsearch.weak.segment.control import SegmentControl, is_segment_file

__all__ = ["load_control", "load_control_with_metadata"]


def load_control(spec):
    """A control from a mode-table path or a named protocol (see ``gaitsearch evaluate``)."""
    return load_control_with_metadata(spec)[0]


def load_control_with_metadata(spec):
    """``(control, metadata)`` from a mode-table path or a named protocol (metadata ``{}``)."""
    if spec in NAMED_PROTOCOLS:
        return getattr(limits, spec)(), {}
    path = Path(spec)
    if not path.exists():
        raise UsageError(f"control {spec!r} is neither a file nor a named protocol "
                         f"({', '.join(NAMED_PROTOCOLS)})")
    if path.is_dir():
        raise UsageError(f"control {spec!r} is a folder, not a mode table")
    try:
        return Control.load_with_metadata(path)
    except (ValueError, KeyError, TypeError, IndexError) as e:
        raise UsageError(f"control {spec!r} is not a readable mode table: {e}") from None


def _cmd_evaluate(args):
    if args.tol is not None and args.method != "fd":
        raise UsageError(f"--tol {args.tol!r} applies only to --method fd")
    if is_segment_file(args.control):
        return _evaluate_segment_file(args)
    ctrl, meta = load_control_with_metadata(args.control)
    if args.lam is not None:
        lam, source = args.lam, "--lam"
    elif "lam" in meta:
        try:
            lam = nonnegative_lam(meta["lam"])
        except ValueError as e:
            raise UsageError(f"{args.control}: the saved {e}; pass --lam") from None
        source = f"saved in {args.control}"
    else:
        lam, source = 0.0, "default (the mode table records no lambda)"
    log.info("evaluate: lambda = %g (%s)", lam, source)
    options = {} if args.tol is None else {"tol": args.tol}
    ev = evaluate(ctrl, lam, method=args.method, **options)
    out = {"control": args.control, "basis": ctrl.basis.to_dict(), **ev.as_dict(),
           "lam_source": source}
    _print_json(out)
    return 0


def _evaluate_segment_file(args):
    """``evaluate`` of a segment control (``gaitsearch continuum``): exact at its own lambda,
    else through :meth:`SegmentControl.at_lambda` (``error_estimate`` in the output)."""
    if args.method != "spectral":
        raise UsageError(f"{args.control} is a segment control: it is evaluated exactly by its "
                         f"own forms, not by --method {args.method}")
    try:
        ctrl, meta = SegmentControl.load_with_metadata(args.control)
    except (ValueError, KeyError, TypeError, IndexError) as e:
        raise UsageError(f"control {args.control!r} is not a readable segment control: {e}") \
            from None
    if args.lam is not None:
        lam, source = args.lam, "--lam"
    else:
        lam, source = ctrl.lam, f"saved in {args.control}"
    ev = evaluate(ctrl, lam)
    _print_json({"control": args.control, "segment": repr(ctrl), "basis": meta.get("basis"),
                 **ev.as_dict(), "lam_source": source, "saved_result": meta.get("result")})
    return 0


def _cmd_continuum(args):
    if args.out.suffix.lower() != ".json":
        raise UsageError(f"--out {str(args.out)!r} must end in .json (a segment control)")
    if args.out.exists():
        raise UsageError(f"--out {str(args.out)!r} exists: remove it or choose another name")
    if not args.out.parent.exists():
        raise UsageError(f"--out {str(args.out)!r}: folder {str(args.out.parent)!r} does not "
                         "exist")
    coupling = _coupling(args)
    request = _with_coupling({"lam": args.lam, "omega": args.omega, "K": args.K,
                              "cost": args.cost, "amplitude": args.amplitude, "tol": args.tol},
                             coupling)
    g = continuum_optimum(args.lam, omega=args.omega, K=args.K, cost=args.cost,
                          amplitude=args.amplitude, tol=args.tol, coupling=coupling)
    values = {"P2": g.P2, "error_estimate": g.error_estimate, "P2_discrete": g.P2_discrete,
              "upper_bound": g.upper_bound, "C2": g.C2, "C2_mech": g.C2_mech,
              "C2_chem": g.C2_chem, "amplitude": g.amplitude, "p": g.sequence[-1][0],
              "at_floor": g.at_floor, "seconds": g.seconds}
    meta = _gait_metadata("gaitsearch continuum", request, **values)
    path, error = _save_somewhere(lambda p: g.control.save(p, metadata=meta), args.out)
    _print_json({"out": str(path), **request, "amplitude_bound": args.amplitude,
                 **meta["result"]})
    return EXIT_FAILED if error else 0


def _coupling(args):
    """The Coupling of ``--phi``/``--tau``, or None."""
    if args.phi is None:
        if args.tau is not None:
            raise UsageError("--tau applies only with --phi (the coupled actuation)")
        return None
    return Coupling(args.phi, 0.0 if args.tau is None else args.tau)


def _with_coupling(request, coupling):
    """``request`` with the coupling's phi and tau (unchanged without a coupling)."""
    return request if coupling is None else {**request, "coupling": coupling.to_dict()}


def _basis(args):
    """The Basis of the options, or the SegmentBasis of ``--segment-p``."""
    if args.segment_p is None:
        if args.segment_mesh is not None:
            raise UsageError("--segment-mesh applies only with --segment-p")
        return Basis(L=args.L, K=args.K, omega=args.omega, u_mean=args.u_mean,
                     fields=args.fields)
    fourier = [f for f, on in (("--L", args.L != 1), ("--fields", args.fields != "su"),
                               ("--u-mean", args.u_mean)) if on]
    if fourier:
        raise UsageError(f"{', '.join(fourier)} describe a Fourier basis and do not apply with "
                         "--segment-p (the segment basis takes --K, --omega, --segment-mesh)")
    return SegmentBasis(p=args.segment_p, mesh=args.segment_mesh, K=args.K, omega=args.omega)


def _check_table_path(path, what="--out"):
    if path.suffix.lower() not in (".json", ".csv"):
        raise UsageError(f"{what} {str(path)!r} must end in .json or .csv (the mode table format)")
    if path.is_dir():
        raise UsageError(f"{what} {str(path)!r} is a folder, not a mode-table file name")
    if not path.parent.exists():
        raise UsageError(f"{what} {str(path)!r}: folder {str(path.parent)!r} does not exist")
    if not os.access(path.parent, os.W_OK):
        raise UsageError(f"{what} {str(path)!r}: folder {str(path.parent)!r} is not writable")


def _cmd_optimize(args):
    _check_table_path(args.out)
    basis, coupling = _basis(args), _coupling(args)
    if isinstance(basis, SegmentBasis):
        return _optimize_segment(args, basis.coupled(coupling))
    if args.rtol is not None:
        raise UsageError(f"--rtol {args.rtol!r} applies only with --segment-p")
    request = _with_coupling({"basis": basis.to_dict(), "lam": args.lam, "cost": args.cost,
                              "amplitude": args.amplitude}, coupling)
    if args.out.exists():
        try:
            saved = Control.load_with_metadata(args.out)[1]
        except ValueError:
            saved = None
        _refuse_other_gait(args.out, saved, request, "gaitsearch gait")
    gait = optimize(basis, args.lam, cost=args.cost, amplitude=args.amplitude, coupling=coupling)
    values = optimum_summary(gait)
    meta = _gait_metadata("gaitsearch optimize", request, **values)
    path, error = _save_somewhere(lambda p: gait.control.save(p, metadata=meta), args.out)
    _print_json({"out": str(path), **_with_coupling({"basis": basis.to_dict()}, coupling),
                 "lam": args.lam, "cost": args.cost, "amplitude_bound": args.amplitude,
                 **values})
    return EXIT_FAILED if error else 0


def _refuse_other_gait(out, saved, request, what):
    """UsageError unless the existing ``out`` holds a gait (metadata ``saved``) of ``request``."""
    if not saved or _request_matches(saved, request):
        raise UsageError(f"--out {str(out)!r} exists and holds "
                         + (f"no {what}" if not saved else
                            "the gait of another request (differs in "
                            + ", ".join(_request_matches(saved, request)) + ")")
                         + ": remove it or choose another name")


def _optimize_segment(args, basis):
    """``optimize --segment-p``: the SegmentGait, written as a segment control (JSON)."""
    if args.out.suffix.lower() != ".json":
        raise UsageError(f"--out {str(args.out)!r} must end in .json (a segment control)")
    request = {"basis": basis.to_dict(), "lam": args.lam, "cost": args.cost,
               "amplitude": args.amplitude, "rtol": args.rtol}
    if args.out.exists():
        saved = (SegmentControl.load_with_metadata(args.out)[1]
                 if is_segment_file(args.out) else None)
        _refuse_other_gait(args.out, saved, request, "segment gait")
    gait = optimize(basis, args.lam, cost=args.cost, amplitude=args.amplitude, rtol=args.rtol)
    values = optimum_summary(gait)
    meta = _gait_metadata("gaitsearch optimize", request)
    path, error = _save_somewhere(
        lambda p: gait.save(p, metadata={"command": meta["command"], "rtol": args.rtol}),
        args.out)
    _print_json({"out": str(path), "basis": basis.to_dict(), "lam": args.lam,
                 "cost": args.cost, "amplitude_bound": args.amplitude,
                 **{k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                    for k, v in values.items()}})
    return EXIT_FAILED if error else 0


def _search_folder(out, request):
    """Check ``out`` for ``gaitsearch search``: new, empty, or holding the same request."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {str(out)!r} exists and is not a folder")
    existing = next(p for p in (out, *out.absolute().parents) if p.exists())
    if not os.access(existing, os.W_OK):
        raise UsageError(f"--out {str(out)!r}: {str(existing)!r} is not writable")
    if not out.exists() or not any(out.iterdir()):
        return "new"
    meta_path = out / "search.meta.json"
    try:
        saved = json.loads(meta_path.read_text()).get("request", {})
    except (OSError, ValueError, AttributeError):
        raise UsageError(f"--out {str(out)!r} is not empty and holds no gaitsearch search: "
                         "choose a new folder") from None
    differs = _request_matches(saved, request)
    if differs:
        raise UsageError(f"--out {str(out)!r} holds another search (differs in "
                         f"{', '.join(differs)}): choose a new folder or remove it")
    return "same request"


def _cmd_search(args):
    basis, coupling = _basis(args), _coupling(args)
    if isinstance(basis, SegmentBasis):
        basis, coupling = basis.coupled(coupling), None
    request = _with_coupling({"basis": basis.to_dict(), "lam": args.lam, "cost": 0.5,
                              "amplitude": 1.0, "n_samples": args.n_samples, "seed": args.seed,
                              "strategy": args.strategy, "keep": args.keep}, coupling)
    state = _search_folder(args.out, request)
    table = random_search(basis, args.lam, n_samples=args.n_samples, seed=args.seed,
                          strategy=args.strategy, n_keep=args.keep,
                          progress=not args.quiet and sys.stderr.isatty(), coupling=coupling)
    if len(table) < args.keep:
        log.info("search: %d distinct gait(s) among the %d best feasible evaluations "
                 "(asked for %d)", len(table), table.attrs.get("n_candidates", 0), args.keep)
    scalars = scalar_columns(table)
    counts = {"n_evaluations": int(table.attrs["n_evaluations"]),
              "n_candidates": int(table.attrs.get("n_candidates", 0)),
              "n_distinct": int(table.attrs.get("n_distinct", 0)), "n_written": len(table)}

    def write(folder):
        folder = Path(folder)
        folder = folder.with_suffix("") if folder.suffix else folder   # fallback names a file
        folder.mkdir(parents=True, exist_ok=True)
        for old in folder.glob("gait_*.json"):
            old.unlink()
        save = (segment_gaits.save_gaits if isinstance(basis, SegmentBasis) else save_gaits)
        paths = [str(p) for p in save(table, basis, folder, metadata={
            "command": "gaitsearch search", **request})]
        atomic_write_text(folder / "search.csv", scalars.to_csv(index=False))
        meta = {"table": "search.csv", "command": "gaitsearch search", "request": request,
                "params": request, **counts, "gaits": paths,
                "provenance": _gait_metadata("gaitsearch search", request)["provenance"]}
        atomic_write_text(folder / "search.meta.json", json.dumps(meta, indent=1))
        return folder

    folder, error = _save_somewhere(write, args.out)
    best = {k: (v.item() if hasattr(v, "item") else v)
            for k, v in (scalars.iloc[0].to_dict().items() if len(scalars) else {})}
    _print_json({"out": str(folder), "folder": state,
                 "gaits": sorted(str(p) for p in Path(folder).glob("gait_*.json")),
                 **counts, "best": best})
    return EXIT_FAILED if error else 0
