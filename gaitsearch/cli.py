"""The ``gaitsearch`` command line (also ``python -m gaitsearch``).

Subcommands
-----------
``evaluate CONTROL [--lam L] [--method spectral|fd] [--tol T]``
    Metrics of a control (a JSON or CSV mode table written by :meth:`Control.save`, or a named
    protocol: ``travelling_wave``, ``standing_wave``) as JSON on stdout.
``optimize --lam L [basis options] [--cost C] [--amplitude A] --out FILE``
    The certified optimum in a basis (:func:`gaitsearch.optimize`), written as a mode table.
``search --lam L [basis options] --n-samples N [--seed S] [--strategy NAME] [--keep N] --out DIR``
    A random search (:func:`gaitsearch.random_search`): its best gaits as mode tables
    ``DIR/gait_000.json``, ... and its table ``DIR/search.csv``.
``sweep SPEC --out DIR [--workers N | --scheduler ADDRESS] [--quiet] [--dry-run]``
    A resumable sweep over the grid of a TOML spec (:func:`gaitsearch.sweep.sweep`).
``sweep --check DIR [SPEC]``
    Verify a sweep folder (checksums, gait files, manifest) and say what a run would rerun
    (:func:`gaitsearch.sweep.check`); changes nothing.
``reproduce [--full] [--only NAME ...] [--list]``
    Run every experiment script in ``experiments/`` (tables and figures in ``data/``), at the
    quick default resolution or, with ``--full``, at full resolution.  The resolution reaches
    the scripts as the environment variable ``GAITSEARCH_RESOLUTION`` (``quick`` or ``full``),
    read with :func:`resolution`.

Exit status: 0 on success; 1 when tasks or scripts failed (the rest ran), or when ``--check``
finds tasks to rerun; 2 for bad input (the message names the bad value); 4 when the
environment refuses (disk full, read-only folder, permission: the message names the path);
128 + signal number when interrupted (130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP).
"""
from __future__ import annotations

import argparse
import errno
import json
import math
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from gaitsearch import __version__, limits
from gaitsearch.controls.basis import OMEGA_PAPER, Basis
from gaitsearch.controls.control import Control
from gaitsearch.optimization.certified import optimize
from gaitsearch.provenance import code_version
from gaitsearch.search.driver import random_search
from gaitsearch.sweep import (SCHEDULER_TIMEOUT, SpecError, StorageError, SweepFolderError,
                              SweepInterrupted, atomic_write_text, check, optimum_summary, plan,
                              scalar_columns, search_controls, sweep)
from gaitsearch.weak.evaluation import evaluate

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
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("evaluate", help="metrics of one control, as JSON",
                       description="Evaluate a control and print P2, C2, C2_mech, C2_chem and "
                                   "the amplitude as JSON on stdout.")
    p.add_argument("control", help="a JSON or CSV mode table (as written by Control.save, "
                                   "'gaitsearch optimize' or 'gaitsearch search'), or a named "
                                   f"protocol: {', '.join(NAMED_PROTOCOLS)}")
    p.add_argument("--lam", type=_lam, default=0.0, help="turnover ratio lambda >= 0 (default 0)")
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
    p.add_argument("--out", required=True, type=Path, metavar="FILE",
                   help="mode table to write (.json, or .csv by suffix)")
    p.set_defaults(run=_cmd_optimize)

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
                   help="how many of the best gaits to write (default 5)")
    p.add_argument("--out", required=True, type=Path, metavar="DIR",
                   help="folder for the mode tables")
    p.set_defaults(run=_cmd_search)

    _add_sweep_parser(sub)

    p = sub.add_parser("reproduce", help="regenerate every table and figure in data/",
                       description=(
                           "Run every experiment script in experiments/ (each writes its tables "
                           "and figures to data/, with provenance). Default: quick resolution "
                           f"({RESOLUTION_ENV}=quick), the README's main job; --full: the full "
                           "resolution. Writes data/reproduce.json with the time of each "
                           "script."),
                       epilog=(
                           "Each script reads the resolution with gaitsearch.cli.resolution() "
                           f"(or os.environ['{RESOLUTION_ENV}']) and documents what 'quick' "
                           "and 'full' mean for it; the quick run of all scripts is meant to "
                           "finish within 10 minutes on 2 cores."))
    p.add_argument("--full", action="store_true", help="full resolution (slow)")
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
    """Entry point of the ``gaitsearch`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    prog = f"gaitsearch {args.command}"
    try:
        return int(args.run(args) or 0)
    except StorageError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    except (UsageError, SpecError, SweepFolderError, ValueError, FileNotFoundError,
            ConnectionError) as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as e:
        if e.errno not in ENVIRONMENT_ERRNOS:
            raise
        print(f"{prog}: error: {str(e.filename)!r}: {e.strerror}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    except SweepInterrupted as e:
        return 128 + int(e.signum)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


# --------------------------------------------------------------------------------------------
# commands
# --------------------------------------------------------------------------------------------
def _print_json(obj):
    print(json.dumps(obj, indent=1))


def load_control(spec):
    """A control from a mode-table path or a named protocol (see ``gaitsearch evaluate``)."""
    if spec in NAMED_PROTOCOLS:
        return getattr(limits, spec)()
    path = Path(spec)
    if not path.exists():
        raise UsageError(f"control {spec!r} is neither a file nor a named protocol "
                         f"({', '.join(NAMED_PROTOCOLS)})")
    if path.is_dir():
        raise UsageError(f"control {spec!r} is a folder, not a mode table")
    try:
        return Control.load(path)
    except (ValueError, KeyError, TypeError, IndexError) as e:
        raise UsageError(f"control {spec!r} is not a readable mode table: {e}") from None


def _cmd_evaluate(args):
    if args.tol is not None and args.method != "fd":
        raise UsageError(f"--tol {args.tol!r} applies only to --method fd")
    ctrl = load_control(args.control)
    options = {} if args.tol is None else {"tol": args.tol}
    ev = evaluate(ctrl, args.lam, method=args.method, **options)
    out = {"control": args.control, "basis": ctrl.basis.to_dict(), **ev.as_dict()}
    _print_json(out)
    return 0


def _basis(args):
    return Basis(L=args.L, K=args.K, omega=args.omega, u_mean=args.u_mean, fields=args.fields)


def _check_table_path(path, what="--out"):
    if path.suffix.lower() not in (".json", ".csv"):
        raise UsageError(f"{what} {str(path)!r} must end in .json or .csv (the mode table format)")
    if not path.parent.exists():
        raise UsageError(f"{what} {str(path)!r}: folder {str(path.parent)!r} does not exist")


def _cmd_optimize(args):
    _check_table_path(args.out)
    basis = _basis(args)
    gait = optimize(basis, args.lam, cost=args.cost, amplitude=args.amplitude)
    gait.control.save(args.out)
    out = {"out": str(args.out), "basis": basis.to_dict(), "lam": args.lam, "cost": args.cost,
           "amplitude_bound": args.amplitude, **optimum_summary(gait)}
    _print_json(out)
    return 0


def _cmd_search(args):
    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {str(args.out)!r} exists and is not a folder")
    basis = _basis(args)
    table = random_search(basis, args.lam, n_samples=args.n_samples, seed=args.seed,
                          strategy=args.strategy)
    controls = search_controls(table, basis)[: args.keep]
    args.out.mkdir(parents=True, exist_ok=True)
    paths = []
    for rank, ctrl in enumerate(controls):
        paths.append(str(ctrl.save(args.out / f"gait_{rank:03d}.json")))
    scalars = scalar_columns(table)
    atomic_write_text(args.out / "search.csv", scalars.to_csv(index=False))
    meta = {"table": "search.csv", "command": "gaitsearch search", "code_version": code_version(),
            "params": {"basis": basis.to_dict(), "lam": args.lam, "n_samples": args.n_samples,
                       "seed": args.seed, "strategy": args.strategy}, "gaits": paths}
    atomic_write_text(args.out / "search.meta.json", json.dumps(meta, indent=1))
    best = {k: (v.item() if hasattr(v, "item") else v)
            for k, v in (scalars.iloc[0].to_dict().items() if len(scalars) else {})}
    _print_json({"out": str(args.out), "gaits": paths, "n_kept": int(len(table)), "best": best})
    return 0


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
    res = sweep(args.spec, args.out, workers=args.workers, scheduler=args.scheduler,
                quiet=args.quiet, scheduler_timeout=args.scheduler_timeout)
    if not res.complete:
        print(f"gaitsearch sweep: {len(res.done)} of {res.n_tasks} tasks done, "
              f"{len(res.failed)} failed (see {str(res.out / 'failures.jsonl')!r}), "
              f"{len(res.pending)} pending: rerun the same command to retry", file=sys.stderr)
        return EXIT_FAILED
    return 0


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


def reproduce(full=False, only=None, experiments=None, quiet=False, stream=None) -> dict:
    """Run every experiment script (each in its own Python process) and time it.

    Parameters
    ----------
    full : bool
        ``GAITSEARCH_RESOLUTION=full`` instead of the default ``quick``.
    only : list of str, optional
        Script names to run (with or without ``.py``); ValueError naming an unknown one.
    experiments : path, optional
        Folder of the scripts (default: the repository's ``experiments/``).
    quiet : bool
        Capture the scripts' output (printed only for a script that fails).

    Returns
    -------
    dict
        The summary also written to ``data/reproduce.json`` beside the experiments folder:
        resolution, code version, and per script its seconds and exit status.
    """
    stream = stream or sys.stdout
    folder = Path(experiments) if experiments is not None else _repository_root() / "experiments"
    if not folder.is_dir():
        raise UsageError(f"experiments folder {str(folder)!r} does not exist (pass --experiments)")
    scripts = experiment_scripts(folder)
    if only:
        wanted = [n if n.endswith(".py") else n + ".py" for n in only]
        known = {p.name for p in scripts}
        bad = [n for n in wanted if n not in known]
        if bad:
            raise UsageError(f"unknown experiment(s) {bad}; available: {sorted(known)}")
        scripts = [p for p in scripts if p.name in wanted]
    level = "full" if full else "quick"
    env = {**os.environ, RESOLUTION_ENV: level}
    env.setdefault("MPLBACKEND", "Agg")
    cwd = folder.parent
    records = []
    start_all = time.perf_counter()
    for path in scripts:
        print(f"== {path.name} ({level})", file=stream, flush=True)
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, str(path)], cwd=cwd, env=env,
                              capture_output=quiet, text=True)
        seconds = time.perf_counter() - start
        records.append({"script": path.name, "seconds": round(seconds, 2),
                        "returncode": proc.returncode})
        if proc.returncode:
            if quiet:
                tail = (proc.stdout or "")[-4000:] + (proc.stderr or "")[-4000:]
                print(tail, file=sys.stderr)
            print(f"== {path.name} FAILED (exit {proc.returncode}) after {seconds:.1f} s",
                  file=stream, flush=True)
        else:
            print(f"== {path.name} done in {seconds:.1f} s", file=stream, flush=True)
    summary = {"resolution": level, "code_version": code_version(), "python": sys.version.split()[0],
               "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
               "total_seconds": round(time.perf_counter() - start_all, 2), "scripts": records}
    data = cwd / "data"
    data.mkdir(exist_ok=True)
    atomic_write_text(data / "reproduce.json", json.dumps(summary, indent=1))
    failed = [r["script"] for r in records if r["returncode"]]
    print(f"== {len(records) - len(failed)} of {len(records)} scripts succeeded in "
          f"{summary['total_seconds']:.1f} s ({level} resolution)"
          + (f"; failed: {failed}" if failed else ""), file=stream, flush=True)
    return summary


def _cmd_reproduce(args):
    if args.list:
        folder = args.experiments or _repository_root() / "experiments"
        if not Path(folder).is_dir():
            raise UsageError(f"experiments folder {str(folder)!r} does not exist")
        for p in experiment_scripts(folder):
            print(p.name)
        return 0
    summary = reproduce(full=args.full, only=args.only, experiments=args.experiments,
                        quiet=args.quiet)
    return EXIT_FAILED if any(r["returncode"] for r in summary["scripts"]) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
