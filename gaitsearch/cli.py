"""The ``gaitsearch`` command line (also ``python -m gaitsearch``).

Subcommands
-----------
``evaluate CONTROL [--lam L] [--method spectral|fd] [--tol T]``
    Metrics of a control (a JSON or CSV mode table written by :meth:`Control.save`, or a named
    protocol: ``travelling_wave``, ``standing_wave``) as JSON on stdout, at ``--lam`` or else
    the lambda saved in the table (``lam_source`` says which).
``optimize --lam L [basis options] [--cost C] [--amplitude A] --out FILE``
    The certified optimum in a basis (:func:`gaitsearch.optimize`), written as a mode table
    with its lambda, cost, amplitude bound, result and provenance.  ``--segment-p P
    [--segment-mesh D0,...] [--rtol R]`` (basis options) takes the edge-resolving
    :class:`gaitsearch.SegmentBasis` instead and writes a segment gait file (JSON, read by
    ``evaluate``), ``--rtol`` refusing a basis that does not resolve lambda.
``continuum --lam L [--tol T] [--omega W] [--K K] [--cost C] [--amplitude A] --out FILE``
    The continuum optimum (:func:`gaitsearch.continuum_optimum`), written as a segment control
    (:meth:`gaitsearch.SegmentControl.save`, JSON) with its lambda, cost, amplitude bound,
    result (P2, error estimate, ...) and provenance; ``evaluate FILE`` reads it back.
``search --lam L [basis options] --n-samples N [--seed S] [--strategy NAME] [--keep N] --out DIR``
    A random search (:func:`gaitsearch.random_search`): its best distinct gaits (up to the
    symmetries, :func:`gaitsearch.controls.symmetry.distinct_gaits`) as mode tables
    ``DIR/gait_000.json``, ... (:func:`gaitsearch.search.driver.save_gaits`) and its table
    ``DIR/search.csv``.  An output of another request is refused.  With ``--segment-p`` the
    gaits are segment gait files.
``--phi PHI [--tau TAU]`` (optimize, continuum, search)
    Coupled actuation (:class:`gaitsearch.Coupling`): one drive a for both controls,
    ``s1 = cos(phi) a``, ``tau d_t u1 + u1 = sin(phi) a``; the optimum or search is over the
    coupled controls, and the gaits written are their (s1, u1) controls.
``sweep SPEC --out DIR [--workers N | --scheduler ADDRESS] [--quiet] [--dry-run]``
    A resumable sweep over the grid of a TOML spec (:func:`gaitsearch.sweep.sweep`).
``sweep --check DIR [SPEC]``
    Verify a sweep folder (checksums, gait files, manifest) and say what a run would rerun
    (:func:`gaitsearch.sweep.check`); changes nothing.
``reproduce [--full] [--only NAME ...] [--out DIR | --write-data] [--list]``
    Run every experiment script in ``experiments/``, at ``$GAITSEARCH_RESOLUTION`` (default
    quick) or, with ``--full``, at full resolution, writing tables and figures into
    ``results/`` (ignored by git) or ``--out DIR``; ``--full --write-data`` regenerates the
    committed ``data/``.  The resolution and the folder reach the scripts as the environment
    variables ``GAITSEARCH_RESOLUTION`` (read with :func:`resolution`) and ``GAITSEARCH_OUTPUT``
    (read with :func:`gaitsearch.provenance.output_dir`).

``gaitsearch --debug COMMAND ...`` shows the traceback of an error instead of one line.

Exit status: 0 on success; 1 when tasks or scripts failed (the rest ran), or when a computed result had to be saved elsewhere than asked
(the path is said); 1 also when ``sweep --check`` finds tasks to rerun; 2 for bad input (the message names the bad value) and for work over the
memory budget; 3 when a feature is missing from this version (e.g. no optimiser yet); 128 +
signal number when interrupted (130 for Ctrl-C, 143 for SIGTERM, 141 when the reader of the
output went away).
"""
from __future__ import annotations

import argparse
import errno
import json
import logging
import math
import os
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from gaitsearch import __version__, limits
from gaitsearch.controls.basis import OMEGA_PAPER, Basis
from gaitsearch.checks import nonnegative_lam
from gaitsearch.controls.control import Control
from gaitsearch.controls.coupling import Coupling
from gaitsearch.memory import MemoryBudgetError
from gaitsearch.optimization.certified import optimize
from gaitsearch.provenance import DEFAULT_OUTPUT, OUTPUT_ENV, code_version, provenance
from gaitsearch.search.driver import random_search, save_gaits
from gaitsearch.sweep import (HANDLED_SIGNALS, SweepInterrupted, SCHEDULER_TIMEOUT, SpecError, StorageError, SweepFolderError,
                              atomic_write_text, check, optimum_summary, plan,
                              scalar_columns, sweep)
from gaitsearch.optimization.continuum import continuum_optimum
from gaitsearch.weak.evaluation import evaluate
from gaitsearch.search import segment_gaits
from gaitsearch.weak.segment_basis import P_MIN, SegmentBasis
from gaitsearch.weak.segment_control import SegmentControl, is_segment_file

log = logging.getLogger("gaitsearch")

RESOLUTION_ENV = "GAITSEARCH_RESOLUTION"
RESOLUTIONS = ("quick", "full")
NAMED_PROTOCOLS = ("travelling_wave", "standing_wave")
#: scripts that run first, in this order (the rest follow in alphabetical order)
REPRODUCE_FIRST = ("limits_table.py",)
EXIT_FAILED, EXIT_USAGE, EXIT_ENVIRONMENT = 1, 2, 4
#: errno values of an environment that refuses a write (exit status EXIT_ENVIRONMENT)
ENVIRONMENT_ERRNOS = {errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EPERM, errno.EDQUOT,
                      errno.ENOTDIR, errno.EIO, errno.EISDIR}


class UsageError(ValueError):
    """Bad input on the command line (exit status 2)."""


def resolution(default: str = "quick") -> str:
    """The resolution an experiment script should run at: ``GAITSEARCH_RESOLUTION``.

    ``"quick"`` (the default of ``gaitsearch reproduce``: every table and figure within
    minutes on two cores) or ``"full"`` (``gaitsearch reproduce --full``: the resolution of the
    published tables).  ValueError for any other value.

    Examples
    --------
    >>> from gaitsearch.cli import resolution
    >>> n_samples = 100_000 if resolution() == "full" else 5_000   # doctest: +SKIP
    """
    value = os.environ.get(RESOLUTION_ENV, default).strip().lower()
    if value not in RESOLUTIONS:
        raise ValueError(f"{RESOLUTION_ENV} must be 'quick' or 'full', got {value!r}")
    return value


# --------------------------------------------------------------------------------------------
# argument types: errors name the bad value
# --------------------------------------------------------------------------------------------
def _lam(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"lam must be a number >= 0, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"lam must be finite and >= 0, got {text!r}")
    return value


def _positive_float(name):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a positive number, got {text!r}") from None
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"{name} must be positive and finite, got {text!r}")
        return value
    parse.__name__ = name
    return parse


def _int_at_least(name, minimum):
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer >= {minimum}, "
                                             f"got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{name} must be >= {minimum}, got {text!r}")
        return value
    parse.__name__ = name
    return parse


def _half_mesh_arg(text):
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"segment-mesh must be comma-separated numbers, got "
                                         f"{text!r}") from None


def _add_basis(p):
    g = p.add_argument_group("basis (default: the paper's 8-coefficient ansatz)")
    g.add_argument("--L", type=_int_at_least("L", 1), default=1,
                   help="highest spatial mode l (default 1)")
    g.add_argument("--K", type=_int_at_least("K", 1), default=1,
                   help="highest temporal harmonic k (default 1)")
    g.add_argument("--omega", type=_positive_float("omega"), default=OMEGA_PAPER,
                   help="fundamental frequency (default 4 pi^2)")
    g.add_argument("--fields", choices=("su", "s", "u"), default="su",
                   help="controls spanned: both, mechanical only, chemical only (default su)")
    g.add_argument("--u-mean", action="store_true",
                   help="add the spatially uniform chemical mode (an extension beyond eq. "
                        "expansions1)")
    g.add_argument("--segment-p", type=_int_at_least("segment-p", P_MIN), default=None,
                   metavar="P", help="the edge-resolving segment basis of degree P "
                   "(gaitsearch.SegmentBasis, with --K and --omega; --L, --fields and --u-mean "
                   "do not apply); gaits are written as segment controls (.json)")
    g.add_argument("--segment-mesh", type=_half_mesh_arg, default=None, metavar="D0,D1,...",
                   help="fixed half-mesh of the segment basis: distances to the edge from 0 to "
                        "0.5, comma-separated (default: graded for each lambda)")


def _number(name):
    def parse(text):
        try:
            return float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
    parse.__name__ = name
    return parse


def _add_coupling(p):
    g = p.add_argument_group("coupled actuation: one drive a for both controls, "
                             "s1 = cos(phi) a, tau d_t u1 + u1 = sin(phi) a")
    g.add_argument("--phi", type=_number("phi"), default=None, metavar="PHI",
                   help="coupling angle in [-pi/2, pi/2] (0: mechanics only, +-pi/2: "
                        "chemistry only); without it the controls are independent")
    g.add_argument("--tau", type=_number("tau"), default=None, metavar="TAU",
                   help="chemical response time >= 0 (default 0; needs --phi)")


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


def _add_sweep_parser(sub):
    """The ``sweep`` subcommand's options."""
    p = sub.add_parser("sweep", help="resumable sweep over a TOML spec",
                       description=(
                           "Run the grid of tasks of a TOML spec (see "
                           "experiments/specs/example_sweep.toml and gaitsearch.sweep). Each "
                           "result is written atomically as it finishes; interrupted at any "
                           "moment (Ctrl-C, SIGTERM, SIGHUP, kill -9), the same command "
                           "resumes and gives the table of an uninterrupted run; a signal "
                           "ignored at start (nohup) stays ignored. Damaged task or gait files "
                           "are reported and rerun, a lost manifest is rebuilt. A different "
                           "spec in an existing DIR is refused."))
    p.add_argument("spec", type=Path, metavar="SPEC", nargs="?", default=None,
                   help="TOML spec file (optional with --check)")
    p.add_argument("--out", type=Path, metavar="DIR", default=None,
                   help="output folder (created, or resumed if it holds this sweep)")
    p.add_argument("--check", type=Path, metavar="DIR", default=None,
                   help="verify the sweep folder DIR (checksums, gait files, manifest) and say "
                        "what a run would rerun; changes nothing")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=_int_at_least("workers", 1), default=None, metavar="N",
                   help="local worker processes (NUMBA_NUM_THREADS=1 in each; default: serial)")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler address, e.g. tcp://host:8786 (needs gaitsearch[dask])")
    p.add_argument("--scheduler-timeout", type=_positive_float("scheduler-timeout"),
                   default=SCHEDULER_TIMEOUT, metavar="S",
                   help=f"seconds the scheduler has to answer (default {SCHEDULER_TIMEOUT:g})")
    p.add_argument("--quiet", action="store_true", help="no progress bar or messages")
    p.add_argument("--dry-run", action="store_true",
                   help="validate the spec and list the tasks; run nothing")
    p.set_defaults(run=_cmd_sweep)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``gaitsearch`` command."""
    parser = argparse.ArgumentParser(prog="gaitsearch", description=(
        "Optimal gaits of the 1D chemo-mechanical crawler (Recho & Truskinovsky): evaluate "
        "controls, optimise, search, run resumable sweeps and reproduce the study's tables."),
        epilog="Run 'gaitsearch COMMAND --help' for the options of each command.")
    parser.add_argument("--version", action="version", version=f"gaitsearch {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the Python traceback of an error (and debug messages)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("evaluate", help="metrics of one control, as JSON",
                       description="Evaluate a control and print P2, C2, C2_mech, C2_chem and "
                                   "the amplitude as JSON on stdout.")
    p.add_argument("control", help="a JSON or CSV mode table (as written by Control.save, "
                                   "'gaitsearch optimize' or 'gaitsearch search'), or a named "
                                   f"protocol: {', '.join(NAMED_PROTOCOLS)}")
    p.add_argument("--lam", type=_lam, default=None,
                   help="turnover ratio lambda >= 0 (default: the lambda saved in the mode "
                        "table, else 0; the output says which was used)")
    p.add_argument("--method", choices=("spectral", "fd"), default="spectral",
                   help="exact spectral solver (default) or finite differences")
    p.add_argument("--tol", type=_positive_float("tol"), default=None,
                   help="target error of the finite-difference solver (only with --method fd)")
    p.set_defaults(run=_cmd_evaluate)

    p = sub.add_parser("optimize", help="certified optimum in a basis, as a mode table",
                       description="Maximise P2 in a basis at fixed cost and amplitude "
                                   "(gaitsearch.optimize); write the optimal control as a mode "
                                   "table and print its metrics as JSON.")
    p.add_argument("--lam", type=_lam, required=True, help="turnover ratio lambda >= 0")
    _add_basis(p)
    p.add_argument("--cost", type=_positive_float("cost"), default=0.5, help="C2 (default 0.5)")
    p.add_argument("--amplitude", type=_positive_float("amplitude"), default=1.0,
                   help="amplitude <f1^2 + u1^2> (default 1)")
    p.add_argument("--rtol", type=_positive_float("rtol"), default=None,
                   help="with --segment-p: refuse (exit 2) when the estimated distance to the "
                        "continuum optimum exceeds rtol * P2 (the basis does not resolve lambda)")
    _add_coupling(p)
    p.add_argument("--out", required=True, type=Path, metavar="FILE",
                   help="mode table to write (.json, or .csv by suffix), with lambda, cost, "
                        "amplitude and provenance; an existing file is replaced only if it "
                        "holds the same request")
    p.set_defaults(run=_cmd_optimize)

    p = sub.add_parser("continuum", help="continuum optimum, as a segment control (JSON)",
                       description="The optimum of P2 over every admissible control "
                                   "(gaitsearch.continuum_optimum), to relative accuracy --tol; "
                                   "write its SegmentControl and print its metrics as JSON.")
    p.add_argument("--lam", type=_lam, required=True, help="turnover ratio lambda >= 0")
    p.add_argument("--tol", type=_positive_float("tol"), default=1e-4,
                   help="relative accuracy of P2 (default 1e-4)")
    p.add_argument("--omega", type=_positive_float("omega"), default=OMEGA_PAPER,
                   help="frequency (default 4 pi^2)")
    p.add_argument("--K", type=_int_at_least("K", 1), default=1, help="harmonics (default 1)")
    p.add_argument("--cost", type=_positive_float("cost"), default=0.5, help="C2 (default 0.5)")
    p.add_argument("--amplitude", type=_positive_float("amplitude"), default=1.0,
                   help="amplitude <f1^2 + u1^2> (default 1)")
    _add_coupling(p)
    p.add_argument("--out", required=True, type=Path, metavar="FILE",
                   help="segment-control file to write (.json), with lambda, cost, amplitude, "
                        "result and provenance; an existing file is not replaced")
    p.set_defaults(run=_cmd_continuum)

    p = sub.add_parser("search", help="random search; best gaits as mode tables",
                       description="Random search of the best gaits (gaitsearch.random_search); "
                                   "writes DIR/gait_000.json ... (best first) and "
                                   "DIR/search.csv, and prints the best row as JSON.")
    p.add_argument("--lam", type=_lam, required=True, help="turnover ratio lambda >= 0")
    _add_basis(p)
    p.add_argument("--n-samples", type=_int_at_least("n-samples", 1), required=True, metavar="N",
                   help="number of control evaluations")
    p.add_argument("--seed", type=_int_at_least("seed", 0), default=0, metavar="S",
                   help="random seed (default 0)")
    p.add_argument("--strategy", default=None, metavar="NAME",
                   help="search strategy ('blind' for pure sampling; default: the best one)")
    p.add_argument("--keep", type=_int_at_least("keep", 1), default=5, metavar="N",
                   help="how many of the best distinct gaits to write (default 5; gaits equal "
                        "up to the model's symmetries count once)")
    _add_coupling(p)
    p.add_argument("--out", required=True, type=Path, metavar="DIR",
                   help="folder for the mode tables: new, empty, or holding the same search "
                        "(rerun); another search's folder is refused")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=_cmd_search)

    _add_sweep_parser(sub)

    p = sub.add_parser("reproduce", help="rerun every experiment: tables and figures",
                       description=(
                           "Run every experiment script in experiments/ (each writes its tables "
                           "and figures, with provenance, into the output folder: results/ by "
                           "default, never the committed data/ unless --full --write-data). "
                           f"Default: ${RESOLUTION_ENV}, else quick (the README's main job); "
                           "--full: the full resolution. Writes OUT/reproduce.json with the "
                           "time of each script (other scripts' records are kept)."),
                       epilog=(
                           "Each script reads the resolution with gaitsearch.cli.resolution() "
                           f"(or os.environ['{RESOLUTION_ENV}']) and documents what 'quick' "
                           "and 'full' mean for it; the quick run of all scripts is meant to "
                           "finish within 10 minutes on 2 cores."))
    p.add_argument("--full", action="store_true",
                   help=f"full resolution (slow; default: ${RESOLUTION_ENV}, else quick)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default: results/ at the repository root, ignored by "
                        "git); reaches the scripts as GAITSEARCH_OUTPUT")
    p.add_argument("--write-data", action="store_true",
                   help="write into the committed data/ instead (needs --full)")
    p.add_argument("--only", nargs="+", metavar="NAME", default=None,
                   help="run only these scripts (file names, with or without .py)")
    p.add_argument("--list", action="store_true", help="list the scripts and exit")
    p.add_argument("--experiments", type=Path, default=None, metavar="DIR",
                   help="folder of experiment scripts (default: the repository's experiments/)")
    p.add_argument("--quiet", action="store_true",
                   help="hide the scripts' output (shown for a script that fails)")
    p.set_defaults(run=_cmd_reproduce)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``gaitsearch`` console script; returns the exit status.

    Errors of input or environment (a bad value, a missing or unwritable file, a closed pipe)
    print one line naming the problem; ``--debug`` shows the traceback instead.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.debug else logging.INFO,
                        format="gaitsearch: %(message)s", stream=sys.stderr, force=True)
    prog = f"gaitsearch {args.command}"
    try:
        status = int(args.run(args) or 0)
        sys.stdout.flush()
        return status
    except BrokenPipeError:
        # the reader went away (`gaitsearch ... | head`): stop quietly, like a shell tool
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + 13
    except KeyboardInterrupt as e:
        signum = getattr(e, "signum", None)             # SweepInterrupted: SIGTERM, SIGHUP
        if signum is None:
            print(f"{prog}: interrupted", file=sys.stderr)
        return 128 + int(signum or 2)
    except Exception as e:                                      # noqa: BLE001 - see below
        if args.debug:
            raise
        return _report_error(prog, e)
    finally:
        if argv is not None:        # in-process call: give the caller its handlers back
            _restore_handlers()


def _report_error(prog, e) -> int:
    """One line for ``e`` on stderr and the exit status of its kind (module docstring)."""
    if isinstance(e, StorageError):
        print(f"{prog}: error: {e}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    if isinstance(e, MemoryBudgetError):
        print(f"{prog}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    if isinstance(e, (UsageError, SpecError, SweepFolderError, ValueError, FileNotFoundError,
                      ConnectionError)):
        print(f"{prog}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    if isinstance(e, OSError):
        where = f" ({e.filename})" if e.filename else ""
        print(f"{prog}: error: {e.strerror or e}{where}", file=sys.stderr)
        return EXIT_ENVIRONMENT if e.errno in ENVIRONMENT_ERRNOS else EXIT_FAILED
    print(f"{prog}: internal error: {type(e).__name__}: {e} (rerun with --debug for the "
          "traceback, and please report it)", file=sys.stderr)
    return EXIT_FAILED


# --------------------------------------------------------------------------------------------
# commands
# --------------------------------------------------------------------------------------------
def _print_json(obj):
    print(json.dumps(obj, indent=1))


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


def _request_matches(saved, request):
    """Keys of ``request`` whose saved value differs (``[]``: the same request)."""
    return [k for k in request if saved.get(k) != request[k]]


def _gait_metadata(command, request, **result):
    """A saved gait's context: the request (lambda, cost, amplitude bound, basis...) at the top
    level, the computed values under ``result``, and the provenance."""
    plain = {k: (v.item() if hasattr(v, "item") else v) for k, v in result.items()}
    return {"command": command, **request, "result": plain,
            "provenance": provenance([])}


def _save_somewhere(write, target):
    """``write(target)``; if that fails (OSError), ``write`` into a fresh temporary folder
    instead, so that a computed result is never lost.  Returns ``(path, error or None)``."""
    try:
        return write(target), None
    except OSError as e:
        fallback = Path(tempfile.mkdtemp(prefix="gaitsearch-")) / Path(target).name
        path = write(fallback)
        log.warning("could not write %s (%s); the result is saved in %s instead",
                    target, e.strerror or e, path)
        return path, e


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


def _cmd_sweep(args):
    if args.check is not None:
        return _cmd_sweep_check(args)
    if args.spec is None or args.out is None:
        raise UsageError("give a spec and --out DIR (or --check DIR)")
    if args.dry_run:
        info = plan(args.spec, args.out)
        with pd.option_context("display.width", 160, "display.max_columns", 40,
                               "display.max_rows", 40):
            print(info["tasks"].to_string(index=False, max_rows=40))
        print(f"{info['n_tasks']} tasks, {info['done']} already done in {str(args.out)!r}")
        return 0
    with _LateSignals():
        res = sweep(args.spec, args.out, workers=args.workers, scheduler=args.scheduler,
                    quiet=args.quiet, scheduler_timeout=args.scheduler_timeout)
    if not res.complete:
        print(f"gaitsearch sweep: {len(res.done)} of {res.n_tasks} tasks done, "
              f"{len(res.failed)} failed (see {str(res.out / 'failures.jsonl')!r}), "
              f"{len(res.pending)} pending: rerun the same command to retry", file=sys.stderr)
        return EXIT_FAILED
    return 0


class _LateSignals:
    """The CLI's handlers around :func:`sweep` for the signals it handles.

    :func:`sweep` installs its own handlers for its duration and restores these on return.
    Before it has (folder set-up), a signal raises :class:`SweepInterrupted`, which ``main``
    turns into exit status 128 + signal.  After it has returned, the sweep is finished and
    saved: a signal that lands while the program is exiting is recorded and ignored, so the
    exit status stays that of the finished sweep (0) instead of death by the signal.  The
    handlers stay until the process exits; an in-process caller of :func:`main` gets its own
    handlers back when ``main`` returns (``_restore_handlers``)."""

    saved: dict = {}

    def __enter__(self):
        self.running = True
        for name in HANDLED_SIGNALS:
            sig = getattr(signal, name, None)
            if sig is not None and signal.getsignal(sig) != signal.SIG_IGN:
                _LateSignals.saved.setdefault(sig, signal.signal(sig, self._handle))
        return self

    def __exit__(self, *exc):
        self.running = False

    def _handle(self, signum, frame):
        if self.running:
            raise SweepInterrupted(signum)


def _restore_handlers():
    for sig, old in _LateSignals.saved.items():
        signal.signal(sig, old if old is not None else signal.SIG_DFL)
    _LateSignals.saved.clear()


def _cmd_sweep_check(args):
    """``sweep --check DIR``: what a run would rerun (exit 0 if nothing, 1 otherwise)."""
    if args.out is not None and args.out != args.check:
        raise UsageError(f"--check {str(args.check)!r} and --out {str(args.out)!r} differ")
    report = check(args.check, args.spec)
    if report["note"]:
        print(f"note: {report['note']}")
    for problem in report["damaged"].values():
        print(f"damaged: {problem}")
    rerun = report["rerun"]
    print(f"{str(args.check)!r}: {report['done']} of {report['n_tasks']} tasks done, "
          f"{len(report['failed'])} failed, {len(report['pending'])} pending "
          f"({len(report['damaged'])} of them damaged)")
    if report["results_stale"]:
        print("results.csv is missing or stale: the next run rewrites it")
    if rerun:
        spec = shlex.quote(str(args.spec)) if args.spec is not None else "SPEC"
        print(f"would rerun {len(rerun)} task(s): {rerun[:30]}{' ...' if len(rerun) > 30 else ''}"
              f" (gaitsearch sweep {spec} --out {shlex.quote(str(args.check))})")
        return EXIT_FAILED
    print("nothing to rerun")
    return EXIT_FAILED if report["results_stale"] else 0


def _repository_root():
    return Path(__file__).resolve().parents[1]


def experiment_scripts(folder):
    """The experiment scripts of ``folder`` in run order: :data:`REPRODUCE_FIRST`, then the
    other ``*.py`` files alphabetically (``run_all.py`` and ``_*.py`` helpers excluded)."""
    names = sorted(p.name for p in Path(folder).glob("*.py")
                   if p.name != "run_all.py" and not p.name.startswith("_"))
    first = [n for n in REPRODUCE_FIRST if n in names]
    return [Path(folder) / n for n in first + [n for n in names if n not in first]]


def reproduce(full=None, only=None, experiments=None, quiet=False, stream=None, out=None,
              write_data=False) -> dict:
    """Run every experiment script (each in its own Python process) and time it.

    Parameters
    ----------
    full : bool, optional
        True: ``GAITSEARCH_RESOLUTION=full``; False: ``quick``; None (default): the value of
        ``GAITSEARCH_RESOLUTION`` if set, else ``quick`` (see :func:`resolution`).
    only : list of str, optional
        Script names to run (with or without ``.py``); UsageError naming an unknown one.
    experiments : path, optional
        Folder of the scripts (default: the repository's ``experiments/``).
    quiet : bool
        Capture the scripts' output (printed only for a script that fails).
    out : path, optional
        Output folder, passed to the scripts as ``GAITSEARCH_OUTPUT`` (default: ``results/``
        beside the experiments folder, ignored by git).
    write_data : bool
        Write into ``data/`` beside the experiments folder (the committed tables and figures);
        only at full resolution and without ``out``.

    Returns
    -------
    dict
        The summary also written to ``OUT/reproduce.json``: per script its resolution, code
        version, seconds and exit status.  Records of scripts not run this time are kept.
    """
    stream = stream or sys.stdout
    folder = Path(experiments) if experiments is not None else _repository_root() / "experiments"
    if not folder.is_dir():
        raise UsageError(f"experiments folder {str(folder)!r} does not exist (pass --experiments)")
    scripts = _selected_scripts(folder, only)
    level = ("full" if full else "quick") if full is not None else resolution()
    out = _reproduce_output(folder.parent, out, write_data, level)
    env = {**os.environ, RESOLUTION_ENV: level, OUTPUT_ENV: str(out)}
    env.setdefault("MPLBACKEND", "Agg")
    records = []
    start_all = time.perf_counter()
    print(f"== writing to {str(out)!r}", file=stream, flush=True)
    for path in scripts:
        records.append(_run_script(path, folder.parent, env, level, quiet, stream))
        records[-1]["code_version"] = code_version([out])
    total = round(time.perf_counter() - start_all, 2)
    summary = _merge_summary(out / "reproduce.json", records)
    failed = [r["script"] for r in records if r["returncode"]]
    print(f"== {len(records) - len(failed)} of {len(records)} scripts succeeded in "
          f"{total:.1f} s ({level} resolution), outputs in {str(out)!r}"
          + (f"; failed: {failed}" if failed else ""), file=stream, flush=True)
    return {**summary, "resolution": level, "total_seconds": total, "ran": records}


def _selected_scripts(folder, only):
    scripts = experiment_scripts(folder)
    if not only:
        return scripts
    wanted = [n if n.endswith(".py") else n + ".py" for n in only]
    known = {p.name for p in scripts}
    bad = [n for n in wanted if n not in known]
    if bad:
        raise UsageError(f"unknown experiment(s) {bad}; available: {sorted(known)}")
    return [p for p in scripts if p.name in wanted]


def _reproduce_output(root, out, write_data, level):
    """The output folder of :func:`reproduce`, created; UsageError if it cannot be."""
    if write_data:
        if out is not None:
            raise UsageError("--write-data writes data/; it cannot be combined with --out")
        if level != "full":
            raise UsageError("--write-data regenerates the committed data/ and needs the full "
                             "resolution (--full)")
        out = root / "data"
    out = Path(out) if out is not None else root / DEFAULT_OUTPUT
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {str(out)!r} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"cannot create the output folder {str(out)!r}: {e.strerror}") from None
    if not os.access(out, os.W_OK):
        raise UsageError(f"the output folder {str(out)!r} is not writable (pass --out DIR)")
    return out.resolve()


def _run_script(path, cwd, env, level, quiet, stream):
    print(f"== {path.name} ({level})", file=stream, flush=True)
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, str(path)], cwd=cwd, env=env,
                          capture_output=quiet, text=True)
    seconds = time.perf_counter() - start
    if proc.returncode:
        if quiet:
            print((proc.stdout or "")[-4000:] + (proc.stderr or "")[-4000:], file=sys.stderr)
        print(f"== {path.name} FAILED (exit {proc.returncode}) after {seconds:.1f} s",
              file=stream, flush=True)
    else:
        print(f"== {path.name} done in {seconds:.1f} s", file=stream, flush=True)
    return {"script": path.name, "resolution": level, "seconds": round(seconds, 2),
            "returncode": proc.returncode, "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def _merge_summary(path, records):
    """Update ``reproduce.json``: the records of the scripts just run replace theirs, the
    others are kept (so ``--only X`` rewrites X's record alone); ``resolution`` is the one of
    every record, or ``"mixed"``."""
    try:
        old = json.loads(path.read_text()).get("scripts", [])
        old = [r for r in old if isinstance(r, dict) and "script" in r]
    except (OSError, ValueError, AttributeError):
        old = []
    merged = {r["script"]: r for r in old}
    merged.update({r["script"]: r for r in records})
    levels = {r.get("resolution") for r in merged.values()}
    summary = {"resolution": levels.pop() if len(levels) == 1 else "mixed",
               "python": sys.version.split()[0], "scripts": list(merged.values())}
    atomic_write_text(path, json.dumps(summary, indent=1))
    return summary


def _cmd_reproduce(args):
    if args.list:
        folder = args.experiments or _repository_root() / "experiments"
        if not Path(folder).is_dir():
            raise UsageError(f"experiments folder {str(folder)!r} does not exist")
        for p in experiment_scripts(folder):
            print(p.name)
        return 0
    summary = reproduce(full=True if args.full else None, only=args.only,
                        experiments=args.experiments, quiet=args.quiet, out=args.out,
                        write_data=args.write_data)
    return EXIT_FAILED if any(r["returncode"] for r in summary["ran"]) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
