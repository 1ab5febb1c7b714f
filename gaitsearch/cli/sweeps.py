"""The sweep commands of the ``gaitsearch`` command line: ``sweep SPEC --out DIR`` and
``sweep --check DIR`` (:mod:`gaitsearch.sweep`)."""
from __future__ import annotations

import shlex
import sys

import pandas as pd

from gaitsearch.cli.common import EXIT_FAILED, UsageError
from gaitsearch.sweep import check, plan, sweep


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
