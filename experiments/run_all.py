"""The main job: every experiment script in ``experiments/``, each in its own Python process.

Each script writes its tables (with a ``.meta.json`` provenance record beside each CSV) and its
figures into the output folder, ``results/`` by default (ignored by git: the main job never
modifies tracked files); ``results/reproduce.json`` records how long each took.

Run: ``python experiments/run_all.py`` (resolution ``$GAITSEARCH_RESOLUTION``, default quick),
``python experiments/run_all.py --full`` (full resolution), ``--out DIR`` (another folder),
``--full --write-data`` (regenerate the committed ``data/``), ``--only NAME ...`` (some
scripts), ``--list`` (the scripts, in run order).  The resolution and the folder reach the
scripts as the environment variables ``GAITSEARCH_RESOLUTION`` (read with
:func:`_resolution.resolution`) and ``GAITSEARCH_OUTPUT`` (read with
:func:`gaitsearch.provenance.output_dir`).  Exit status: 0 when every script succeeded, 1 when
one failed (the others ran), 2 for bad options.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from _resolution import RESOLUTION_ENV, resolution
from gaitsearch.provenance import DEFAULT_OUTPUT, OUTPUT_ENV, code_version
from gaitsearch.sweep import atomic_write_text

EXIT_FAILED, EXIT_USAGE = 1, 2


class UsageError(ValueError):
    """Bad options of the main job (exit status 2)."""


#: scripts that run first, in this order (the rest follow in alphabetical order)
REPRODUCE_FIRST = ("limits_table.py",)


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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="run_all.py", description=(
            "Run every experiment script in experiments/ (each writes its tables and figures, "
            "with provenance, into the output folder: results/ by default, never the committed "
            "data/ unless --full --write-data). "
            f"Default: ${RESOLUTION_ENV}, else quick (the README's main job); --full: the full "
            "resolution. Writes OUT/reproduce.json with the time of each script (other "
            "scripts' records are kept)."),
        epilog=(
            "Each script reads the resolution with _resolution.resolution() "
            f"(or os.environ['{RESOLUTION_ENV}']) and documents what 'quick' and 'full' mean "
            "for it; the quick run of all scripts is meant to finish within 10 minutes on 2 "
            "cores."))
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
                   help="folder of experiment scripts (default: this script's folder)")
    p.add_argument("--quiet", action="store_true",
                   help="hide the scripts' output (shown for a script that fails)")
    return p


def main(argv=None) -> int:
    """Run the main job with the options ``argv``; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return _cmd_reproduce(args)
    except UsageError as e:
        print(f"run_all.py: error: {e}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
