"""The argument parser of the ``gaitsearch`` command: argument types whose errors name the bad
value, the basis options, and one subparser per command (the commands are in
:mod:`gaitsearch.cli.compute`, :mod:`gaitsearch.cli.sweeps`, :mod:`gaitsearch.cli.movies` and
:mod:`gaitsearch.cli.explore`)."""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from gaitsearch._version import __version__
from gaitsearch.cli.common import NAMED_PROTOCOLS
from gaitsearch.cli.compute import _cmd_continuum, _cmd_evaluate, _cmd_optimize, _cmd_search
from gaitsearch.cli.explore import _cmd_explore
from gaitsearch.cli.movies import _cmd_animate
from gaitsearch.cli.sweeps import _cmd_sweep
from gaitsearch.controls.basis import OMEGA_PAPER
from gaitsearch.sweep import SCHEDULER_TIMEOUT
from gaitsearch.weak.segment.basis import P_MIN

__all__ = ["build_parser"]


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
                   help="add the spatially uniform chemical mode (an extension beyond the "
                        "admissible controls of eq. (17) of arXiv:2405.09302)")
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


def _lams_arg(text):
    values = [_lam(v) for v in text.split(",") if v.strip()]
    if not values:
        raise argparse.ArgumentTypeError(f"lams must be comma-separated numbers >= 0, got "
                                         f"{text!r}")
    return tuple(values)


def _add_animate_parser(sub):
    """The ``animate`` subcommand's options."""
    p = sub.add_parser("animate", help="movie of a gait, or of the optimum across lambda",
                       description=(
                           "Write a movie (.gif through Pillow, .mp4 through ffmpeg where "
                           "installed) of a gait in motion: the body at its position coloured "
                           "by its density, the density map, the profiles of density and "
                           "actuation, the position and the phase (gaitsearch.plots.animate). "
                           "With --lambda-sweep: the continuum optimum as lambda grows "
                           "(gaitsearch.plots.animate_lambda). Prints a JSON summary."))
    p.add_argument("control", nargs="?", default=None,
                   help="a mode table, a segment control file ('gaitsearch continuum'), a "
                        f"named protocol ({', '.join(NAMED_PROTOCOLS)}), or 'continuum' (the "
                        "continuum optimum at --lam)")
    p.add_argument("--out", required=True, type=Path, metavar="FILE",
                   help="movie to write, .gif or .mp4 (replaced if it exists)")
    p.add_argument("--lam", type=_lam, default=None,
                   help="turnover ratio lambda >= 0 (default: the lambda saved with the "
                        "control, else 0)")
    p.add_argument("--eps", type=_positive_float("eps"), default=0.5,
                   help="actuation amplitude: the body is driven by eps*s1, eps*u1 (default 0.5)")
    p.add_argument("--model", choices=("full", "first-order"), default="full",
                   help="density of the full nonlinear model (default) or of the "
                        "weak-actuation expansion")
    p.add_argument("--periods", type=_int_at_least("periods", 1), default=3,
                   help="periods shown (default 3)")
    p.add_argument("--frames-per-period", type=_int_at_least("frames-per-period", 4),
                   default=24, metavar="N", help="frames per period (default 24)")
    p.add_argument("--lambda-sweep", action="store_true",
                   help="the continuum optimum across lambda instead of one gait")
    p.add_argument("--lams", type=_lams_arg, default=None, metavar="L1,L2,...",
                   help="with --lambda-sweep: the lambdas (default 0 and 29 values from 1e-2 "
                        "to 1e12)")
    p.add_argument("--fps", type=_positive_float("fps"), default=None,
                   help="frames per second (default 12; 3 with --lambda-sweep)")
    p.add_argument("--dpi", type=_int_at_least("dpi", 20), default=80,
                   help="resolution (default 80: 640 x 448 pixels for a gait, 720 x 448 for "
                        "--lambda-sweep)")
    p.set_defaults(run=_cmd_animate)


def _add_explore_parser(sub):
    """The ``explore`` subcommand's options."""
    p = sub.add_parser("explore", help="one offline HTML page of the optimal gaits over lambda",
                       description=(
                           "Write one self-contained HTML page (gaitsearch.explore; drawn by "
                           "Plotly: pip install 'gaitsearch[explore]') of the continuum optimum "
                           "at 65 values of lambda from 0 to 1e12: P2*(lambda) against the "
                           "8-coefficient ansatz and the lambda^(1/4) asymptote, the maps of s1, "
                           "u1 and the density on the graded grid, the crawler in motion and the "
                           "readouts, for the lambda chosen with a slider or with the page's "
                           "fragment (explorer.html#lam=1e4). It opens offline from disk. Gait "
                           "files given are evaluated and shown beside the optimum at their "
                           "lambda. Prints a JSON summary."))
    p.add_argument("gaits", nargs="*", metavar="GAIT",
                   help="gait files to add: mode tables (.json/.csv: Control.save, 'gaitsearch "
                        "optimize', 'gaitsearch search') or segment controls ('gaitsearch "
                        "continuum'), each at the lambda saved in it (else 0)")
    p.add_argument("--out", required=True, type=Path, metavar="FILE.html",
                   help="page to write (replaced if it exists)")
    p.add_argument("--table", type=Path, default=None, metavar="DIR",
                   help="read the table from DIR (explorer.csv, explorer_controls.json, "
                        "explorer_summary.csv, as experiments/explorer_table.py writes them) "
                        "instead of the one shipped with the package")
    p.set_defaults(run=_cmd_explore)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``gaitsearch`` command."""
    parser = argparse.ArgumentParser(prog="gaitsearch", description=(
        "Optimal gaits of the 1D chemo-mechanical crawler (Recho & Truskinovsky): evaluate "
        "controls, optimise, search and run resumable sweeps."),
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
    p.add_argument("--quiet", action="store_true", help="no warnings or progress on stderr")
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
    p.add_argument("--quiet", action="store_true", help="no warnings or progress on stderr")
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
    p.add_argument("--quiet", action="store_true", help="no warnings or progress on stderr")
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
    _add_animate_parser(sub)
    _add_explore_parser(sub)

    return parser
