"""The main job: the experiment scripts in ``experiments/``, each in its own Python process.

By default (quick resolution) it runs the scripts that give the answer, :data:`MAIN_JOB`: the
closed-form limits, the 8-coefficient optimum and its travelling-to-standing transition, the
certified optima of richer Fourier bases against the search, the continuum optimum over every
admissible control, and the full model driven by it; in about a minute of CPU on two cores.
``--all`` runs every script, and the full reproduction (``--full``) always does.

Each script writes its tables (with a ``.meta.json`` provenance record beside each CSV) and its
figures into the output folder, ``results/`` by default (ignored by git: the main job never
modifies tracked files), and its printed output into ``OUT/logs/NAME.log``; the terminal gets
one line per script (time, CPU time, the files it wrote) and a closing summary with the answer's
headline numbers read back from the tables (:func:`headline`).  ``OUT/reproduce.json`` records
each script's resolution, code version, wall and CPU seconds and exit status.

Run: ``python experiments/run_all.py`` (resolution ``$GAITSEARCH_RESOLUTION``, default quick),
``python experiments/run_all.py --full`` (every script at full resolution), ``--all`` (every
script at the resolution), ``--out DIR`` (another folder), ``--full --write-data`` (regenerate
the committed ``data/``), ``--only NAME ...`` (some scripts), ``--list`` (every script, in run
order).  The resolution and the folder reach the scripts as the
environment variables ``GAITSEARCH_RESOLUTION`` (read with :func:`_resolution.resolution`) and
``GAITSEARCH_OUTPUT`` (read with :func:`gaitsearch.provenance.output_dir`).  Exit status: 0 when
every script succeeded, 1 when one failed (the others ran), 2 for bad options, 128 + the
signal when interrupted (one line ``run_all.py: interrupted``; the script running is stopped
with it, and the summary keeps only the scripts that finished).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path


def _stop(signum, frame):
    """Before the work starts nothing is written: the process ends at once (an exception
    raised inside an import could meet library code that catches it and goes on)."""
    sys.stderr.write("run_all.py: interrupted\n")
    sys.stderr.flush()
    os._exit(128 + signum)


if __name__ == "__main__":      # a signal during the package's imports: one line too
    for _sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(_sig) != signal.SIG_IGN:
            signal.signal(_sig, _stop)

from _resolution import RESOLUTION_ENV, resolution  # noqa: E402
from gaitsearch import interrupts  # noqa: E402
from gaitsearch.cli.common import CommandSignals  # noqa: E402
from gaitsearch.provenance import DEFAULT_OUTPUT, OUTPUT_ENV, code_version  # noqa: E402
from gaitsearch.sweep import atomic_write_text  # noqa: E402

EXIT_FAILED, EXIT_USAGE = 1, 2


class UsageError(ValueError):
    """Bad options of the main job (exit status 2)."""


#: scripts that run first, in this order (the rest follow in alphabetical order)
REPRODUCE_FIRST = ("limits_table.py",)

#: the scripts of the default (quick) run: the answer and its independent checks
MAIN_JOB = ("limits_table.py", "paper_optP2.py", "paper_TWtoSWtransition.py", "study_bases.py",
            "study_continuum.py", "full_model_lambda.py")

LOGS = "logs"
"""Subfolder of the output folder holding each script's printed output (NAME.log)."""


def _repository_root():
    return Path(__file__).resolve().parent.parent


def experiment_scripts(folder):
    """The experiment scripts of ``folder`` in run order: :data:`REPRODUCE_FIRST`, then the
    other ``*.py`` files alphabetically (``run_all.py`` and ``_*.py`` helpers excluded)."""
    names = sorted(p.name for p in Path(folder).glob("*.py")
                   if p.name != "run_all.py" and not p.name.startswith("_"))
    first = [n for n in REPRODUCE_FIRST if n in names]
    return [Path(folder) / n for n in first + [n for n in names if n not in first]]


def reproduce(full=None, only=None, experiments=None, quiet=False, stream=None, out=None,
              write_data=False, everything=False) -> dict:
    """Run the experiment scripts (each in its own Python process) and time them.

    Parameters
    ----------
    full : bool, optional
        True: ``GAITSEARCH_RESOLUTION=full``; False: ``quick``; None (default): the value of
        ``GAITSEARCH_RESOLUTION`` if set, else ``quick`` (see :func:`resolution`).
    only : list of str, optional
        Script names to run (with or without ``.py``); UsageError naming an unknown one.
        Without it: the :data:`MAIN_JOB` scripts at quick resolution, every script at full
        resolution or with ``everything``.
    experiments : path, optional
        Folder of the scripts (default: the repository's ``experiments/``).
    quiet : bool
        Print only failures (with the end of the failing script's log) and the summary.
    out : path, optional
        Output folder, passed to the scripts as ``GAITSEARCH_OUTPUT`` (default: ``results/``
        beside the experiments folder, ignored by git).
    write_data : bool
        Write into ``data/`` beside the experiments folder (the committed tables and figures);
        only at full resolution and without ``out``.
    everything : bool
        Every script, also at quick resolution (``--all``).

    Returns
    -------
    dict
        The summary also written to ``OUT/reproduce.json``: per script its resolution, code
        version, wall and CPU seconds and exit status.  Records of scripts not run this time are
        kept.
    """
    stream = stream or sys.stdout
    folder = Path(experiments) if experiments is not None else _repository_root() / "experiments"
    if not folder.is_dir():
        raise UsageError(f"experiments folder {str(folder)!r} does not exist (pass --experiments)")
    level = ("full" if full else "quick") if full is not None else resolution()
    scripts = _selected_scripts(folder, only, everything or level == "full")
    out = _reproduce_output(folder.parent, out, write_data, level)
    (out / LOGS).mkdir(exist_ok=True)
    env = {**os.environ, RESOLUTION_ENV: level, OUTPUT_ENV: str(out)}
    env.setdefault("MPLBACKEND", "Agg")
    records = []
    start_all = time.perf_counter()
    if not quiet:
        print(f"gaitsearch main job: {len(scripts)} scripts at {level} resolution, writing to "
              f"{_shown(out)}/ (their output: {_shown(out / LOGS)}/NAME.log)", file=stream,
              flush=True)
    for path in scripts:
        records.append(_run_script(path, folder.parent, env, level, out, quiet, stream))
        records[-1]["code_version"] = code_version([out])
    total = round(time.perf_counter() - start_all, 2)
    cpu = round(sum(r["cpu_seconds"] for r in records), 2)
    summary = _merge_summary(out / "reproduce.json", records)
    failed = [r["script"] for r in records if r["returncode"]]
    print(f"{len(records) - len(failed)} of {len(records)} scripts succeeded in {total:.1f} s "
          f"({cpu:.1f} s CPU, {level} resolution); tables and figures in {_shown(out)}/"
          + (f"; failed: {failed}" if failed else ""), file=stream, flush=True)
    lines = headline(out)
    if lines:
        print("\n".join(["The answer (from the tables above):", *lines]), file=stream,
              flush=True)
    return {**summary, "resolution": level, "total_seconds": total, "cpu_seconds": cpu,
            "ran": records}


def _shown(path):
    """``path`` relative to the working folder when inside it (shorter lines), else as is."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _selected_scripts(folder, only, everything=True):
    scripts = experiment_scripts(folder)
    if not only:
        return scripts if everything else [p for p in scripts if p.name in MAIN_JOB]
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


def _run_script(path, cwd, env, level, out, quiet, stream):
    """Run one script with its output in ``OUT/logs/NAME.log``; its record for reproduce.json."""
    log = out / LOGS / f"{path.stem}.log"
    before = _listing(out)
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    with open(log, "w") as f:
        proc = subprocess.run([sys.executable, str(path)], cwd=cwd, env=env, stdout=f,
                              stderr=subprocess.STDOUT)
    seconds = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - usage.ru_utime) + (after.ru_stime - usage.ru_stime)
    wrote = sorted(p for p, stamp in _listing(out).items()
                   if before.get(p) != stamp and not p.endswith(".meta.json")
                   and p != "reproduce.json" and _written_by(out / p, path.name))
    if proc.returncode:
        tail = log.read_text(errors="replace")[-4000:]
        print(f"{path.name} FAILED (exit {proc.returncode}) after {seconds:.1f} s; the end of "
              f"{_shown(log)}:\n{tail}", file=stream, flush=True)
    elif not quiet:
        shown = ", ".join(wrote[:6]) + (f" and {len(wrote) - 6} more" if len(wrote) > 6 else "")
        print(f"  {path.stem:<26} {seconds:6.1f} s  {cpu:6.1f} s CPU   {shown or '-'}",
              file=stream, flush=True)
    return {"script": path.name, "resolution": level, "seconds": round(seconds, 2),
            "cpu_seconds": round(cpu, 2), "returncode": proc.returncode, "wrote": wrote,
            "log": str(log.relative_to(out)), "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def _written_by(path, script):
    """Whether ``path`` is the output of ``script``: a table whose provenance record
    (``.meta.json`` beside it) names another script was written by a run beside this one."""
    meta = path.with_suffix(".meta.json")
    try:
        return json.loads(meta.read_text()).get("script", script) == script
    except (OSError, ValueError, AttributeError):
        return True


def _listing(folder):
    """``{name: (size, mtime)}`` of the files directly in ``folder``."""
    out = {}
    with os.scandir(folder) as it:
        for e in it:
            if e.is_file():
                st = e.stat()
                out[e.name] = (st.st_size, st.st_mtime_ns)
    return out


def headline(out) -> list:
    """The answer's headline numbers, read from the tables in ``out`` (those present): the
    continuum optimum at lambda = 0 and at its largest lambda with ``P2*/lambda^(1/4)``, its dip,
    the 8-coefficient ansatz at its largest lambda and its dip, the lambda where the ansatz's
    optimum stops travelling, the best Fourier basis against the ansatz at the largest lambda,
    and the full model's ``<V>/(eps^2 P2)`` as eps -> 0 at its largest lambda."""
    import pandas as pd                      # only when there is something to summarise

    def table(name):
        try:
            return pd.read_csv(Path(out) / name)
        except (OSError, ValueError):
            return None

    def quantity(frame, name):
        if frame is None or "quantity" not in frame:
            return math.nan
        hit = frame.loc[frame.quantity == name, "value"]
        return float(hit.iloc[0]) if len(hit) else math.nan

    lines = []
    cont, summ = table("continuum.csv"), table("continuum_summary.csv")
    if cont is not None and "P2" in cont:
        ok = cont.dropna(subset=["P2"])
        zero, top = ok[ok.lam == 0], ok.iloc[-1]
        if len(zero):
            lines.append(f"  continuum optimum P2*(0) = {zero.P2.iloc[0]:.6f} (1/(4 pi) = "
                         f"{1 / (4 * math.pi):.6f}: the paper's travelling wave)")
        lines.append(f"  continuum optimum P2*({top.lam:.3g}) = {top.P2:.6g} +- "
                     f"{top.P2_error:.1g}, P2*/lambda^(1/4) = {top.P2 / top.lam ** 0.25:.4f} "
                     "(grows without bound)")
    dip = quantity(summ, "dip_lam")
    if math.isfinite(dip):
        lines.append(f"  continuum dip: P2* = {quantity(summ, 'dip_P2'):.6g} at lambda = "
                     f"{dip:.4g}, {100 * quantity(summ, 'dip_relative_depth'):.2f}% below "
                     "1/(4 pi)")
    ans = table("optP2.csv")
    if ans is not None and {"lam", "P2"} <= set(ans):
        big = ans.dropna(subset=["P2"]).iloc[-1]
        lines.append(f"  8-coefficient ansatz: P2 = {big.P2:.6g} at lambda = {big.lam:.3g} "
                     "(its plateau 0.444447)")
    ansd = table("optP2_summary.csv")
    if math.isfinite(quantity(ansd, "dip lambda")):
        lines.append(f"  ansatz dip: P2 = {quantity(ansd, 'dip P2'):.6g} at lambda = "
                     f"{quantity(ansd, 'dip lambda'):.4g}")
    tw = quantity(table("TWtoSWtransition_summary.csv"), "lambda where theta falls below 0.01")
    if math.isfinite(tw):
        lines.append(f"  ansatz travelling-to-standing transition: theta < 0.01 above lambda = "
                     f"{tw:.4g}")
    bases = table("study_bases.csv")
    if bases is not None and {"L", "K", "lam", "P2_opt"} <= set(bases):
        lam = bases.lam.max()
        at = bases[bases.lam == lam]
        best, ansatz = at.loc[at.P2_opt.idxmax()], at[(at.L == 1) & (at.K == 1)]
        if len(ansatz):
            lines.append(f"  Fourier bases at lambda = {lam:.3g}: L = {best.L}, K = {best.K} "
                         f"reaches P2 = {best.P2_opt:.6g}, "
                         f"{best.P2_opt / ansatz.P2_opt.iloc[0]:.3g} times the ansatz")
    full = table("full_model_lambda.csv")
    if full is not None and {"lam", "ratio_at_eps0", "eps_10"} <= set(full):
        ok = full.dropna(subset=["ratio_at_eps0"])
        if len(ok):
            row = ok.loc[ok.lam.idxmax()]
            within = (f", within 10% up to eps = {row.eps_10:.3g}"
                      if math.isfinite(row.eps_10) else "")
            lines.append(f"  full model driven by the continuum optimum at lambda = {row.lam:.3g}:"
                         f" <V>/(eps^2 P2) -> {row.ratio_at_eps0:.4f} as eps -> 0{within}")
    return lines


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
                        write_data=args.write_data, everything=args.all)
    return EXIT_FAILED if any(r["returncode"] for r in summary["ran"]) else 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="run_all.py", description=(
            "The main job: run the experiment scripts in experiments/ (each writes its tables "
            "and figures, with provenance, into the output folder: results/ by default, never "
            "the committed data/ unless --full --write-data; its printed output goes to "
            "OUT/logs/NAME.log). "
            f"Default: ${RESOLUTION_ENV}, else quick, and at quick resolution the main job's "
            "scripts (the answer, in about a minute of CPU); --full: every script at the full "
            "resolution. Prints one line per script and the answer's headline numbers; writes "
            "OUT/reproduce.json with the time of each script (other scripts' records are "
            "kept)."),
        epilog=(
            "Each script reads the resolution with _resolution.resolution() "
            f"(or os.environ['{RESOLUTION_ENV}']) and documents what 'quick' and 'full' mean "
            "for it; the quick run of all scripts (--all) is meant to finish within 10 minutes "
            "on 2 cores."))
    p.add_argument("--full", action="store_true",
                   help=f"full resolution, every script (slow; default: ${RESOLUTION_ENV}, "
                        "else quick)")
    p.add_argument("--all", action="store_true",
                   help="every script (default at quick resolution: the main job, "
                        + ", ".join(n[:-3] for n in MAIN_JOB) + ")")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default: results/ at the repository root, ignored by "
                        "git); reaches the scripts as GAITSEARCH_OUTPUT")
    p.add_argument("--write-data", action="store_true",
                   help="write into the committed data/ instead (needs --full)")
    p.add_argument("--only", nargs="+", metavar="NAME", default=None,
                   help="run only these scripts (file names, with or without .py)")
    p.add_argument("--list", action="store_true", help="list the scripts and exit")
    p.add_argument("--experiments", type=Path, default=None, metavar="DIR",
                   help="folder of experiment scripts (default: this script's folder)")
    p.add_argument("--quiet", action="store_true",
                   help="print only failures and the summary (each script's output is in "
                        "OUT/logs/NAME.log either way)")
    return p


def main(argv=None) -> int:
    """Run the main job with the options ``argv``; returns the exit status."""
    args = build_parser().parse_args(argv)
    signals = CommandSignals()      # SIGINT, SIGTERM, SIGHUP: one line, 128 + the signal
    try:
        with signals, interrupts.guarded():
            return _cmd_reproduce(args)
    except UsageError as e:
        print(f"run_all.py: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt as e:  # the running script is killed with it (subprocess.run)
        print("run_all.py: interrupted", file=sys.stderr)
        return 128 + int(getattr(e, "signum", None) or signal.SIGINT)
    finally:
        if argv is not None:        # in-process call: give the caller its handlers back
            signals.restore()


if __name__ == "__main__":
    sys.exit(main())
