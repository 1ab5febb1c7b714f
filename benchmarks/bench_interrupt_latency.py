"""How long a signal waits for the package's compiled work: SIGINT at random moments of long
calls, the time from the signal to the KeyboardInterrupt in the caller (minutes).

A signal handler runs between bytecodes of the main thread, so a signal that lands inside a
compiled call (a Numba kernel, LAPACK) waits until the call returns: the time it waits is the
longest uninterruptible stretch of that work at that moment (gaitsearch.interrupts bounds it
by cutting the work into pieces or moving it to a helper thread).  Each trial starts one
workload in this process and a separate process that, after a random delay, sends SIGINT to
this one and records when (CLOCK_MONOTONIC, shared by the processes): a thread of this process
could not send it on time, since a kernel that holds the interpreter holds it off too.
``stop_s`` is the time from that moment to the KeyboardInterrupt caught around the workload.

Workloads (each runs well past the latest delay):

- ``random_search``: ``gs.random_search`` of 1e9 samples (sampling, the compiled ascent, the
  four quadratic forms of every candidate);
- ``quad_many``: the four quadratic forms of 50,000 random controls of an L = 64, K = 8
  basis (the search's evaluator, :func:`gaitsearch.linalg.blockdiag.quad_many`) in one call;
- ``fd_batch``: the finite-difference evaluation of 100,000 controls on one grid
  (:func:`gaitsearch.weak.fd.batch.evaluate_batch`);
- ``optimize``: ``gs.optimize`` in an L = 1000 basis (the assembly of P, the QCQP, the
  certificate's factorisation in a helper thread);
- ``continuum 1e12``: ``gs.continuum_optimum(1e12, tol=1e-9, K=2)`` (below its floor: every
  level);
- ``full model``: ``gs.full_model.periodic_state`` (spectral elements) of the travelling wave
  at lambda = 1e4, eps = 0.3 on a fine grid (1025 time points, degree 32).

Usage::

    python benchmarks/bench_interrupt_latency.py [--trials 6] [--seed 0] [--only NAME ...]

Writes ``data/bench_interrupt_latency.csv`` (one row per workload: trials, trials
interrupted, the median and largest stop times) with its ``.meta.json`` and prints it.
"""
from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "data"

import gaitsearch as gs  # noqa: E402
from gaitsearch import interrupts  # noqa: E402

# sleeps, sends SIGINT to the process given, prints the monotonic time it sent it
SENDER = """
import os, signal, sys, time
time.sleep(float(sys.argv[2]))
sent = time.monotonic()
os.kill(int(sys.argv[1]), signal.SIGINT)
print(repr(sent), flush=True)
"""


def _random_search():
    return lambda: gs.random_search(gs.Basis(L=8, K=2), 10.0, n_samples=10**9, seed=1,
                                    progress=False)


def _quad_many():
    from gaitsearch.linalg.blockdiag import quad_many
    from gaitsearch.weak.forms import spectral_forms
    basis = gs.Basis(L=64, K=8)
    forms = spectral_forms(basis, 10.0)
    mats = [forms.P, forms.C_mech, forms.C_chem, forms.A]
    X = np.random.default_rng(0).standard_normal((50_000, basis.size))
    return lambda: quad_many(mats, X)


def _fd_batch():
    from gaitsearch.weak.fd.batch import evaluate_batch
    basis = gs.Basis(L=4, K=2)
    X = np.random.default_rng(0).standard_normal((100_000, basis.size))
    return lambda: evaluate_batch(basis, X, 10.0, grid=(257, 2049))


def _optimize():
    return lambda: gs.optimize(gs.Basis(L=1000, K=1), 10.0, progress=False)


def _continuum():
    import warnings

    def work():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gs.continuum_optimum(1e12, tol=1e-9, K=2, progress=False)
    return work


def _full_model():
    from gaitsearch.limits import travelling_wave
    ctrl = travelling_wave()
    return lambda: gs.full_model.periodic_state(ctrl, 1e4, 0.3, grid=(1025, 32))


WORKLOADS = {"random_search": (_random_search, 6.0), "quad_many": (_quad_many, 3.0),
             "fd_batch": (_fd_batch, 4.0), "optimize": (_optimize, 8.0),
             "continuum 1e12": (_continuum, 2.0), "full model": (_full_model, 4.0)}
"""name: (set-up returning the workload, latest delay of the signal in seconds)."""


def trial(work, delay):
    """Run ``work`` with SIGINT sent ``delay`` s after its start by another process; the
    seconds from the signal to the KeyboardInterrupt, or None when ``work`` finished first
    (the sender is then stopped; a signal it sent in that last moment is absorbed here)."""
    sender = subprocess.Popen([sys.executable, "-c", SENDER, str(os.getpid()), str(delay)],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    time.sleep(0.05)                     # the sender's interpreter starts before the work
    try:
        try:
            work()
        except KeyboardInterrupt:
            caught = time.monotonic()
            return caught - float(sender.communicate(timeout=60)[0])
        try:
            sender.kill()
            sender.communicate(timeout=60)
            time.sleep(0.1)              # a signal sent just before the kill lands here
        except KeyboardInterrupt:
            pass
        return None
    finally:
        if sender.poll() is None:
            sender.kill()
            sender.communicate(timeout=60)
        interrupts.wait_abandoned()      # an interrupted factorisation ends before the next


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=6, help="trials per workload (default 6)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", nargs="*", choices=sorted(WORKLOADS), default=None)
    args = ap.parse_args()
    signal.signal(signal.SIGINT, signal.default_int_handler)   # whatever this was started with
    rng = random.Random(args.seed)
    rows = []
    for name, (setup, latest) in WORKLOADS.items():
        if args.only and name not in args.only:
            continue
        try:                             # set up and compiled, outside the trials
            work = setup()
            trial(work, latest + 5.0)   # compiled (or loaded) whole: no signal inside Numba's first compile
        except Exception as e:           # noqa: BLE001 - report and go on
            print(f"{name}: cannot run ({type(e).__name__}: {e})", flush=True)
            continue
        stops = []
        for i in range(args.trials):
            delay = rng.uniform(0.3, latest)
            stop = trial(work, delay)
            print(f"{name:<15} {i:>2}  signal after {delay:5.2f} s: "
                  + ("finished first" if stop is None else f"stopped in {stop:.3f} s"),
                  flush=True)
            if stop is not None:
                stops.append(stop)
        rows.append({"workload": name, "trials": args.trials, "interrupted": len(stops),
                     "median_stop_s": float(np.median(stops)) if stops else float("nan"),
                     "max_stop_s": max(stops) if stops else float("nan")})
    table = pd.DataFrame(rows)
    if args.only is None:
        from gaitsearch.provenance import stamp
        stamp(table, OUT / "bench_interrupt_latency.csv", script=__file__,
              params={"trials": args.trials, "cpu_count": os.cpu_count(),
                      "load_before": os.getloadavg()[0],
                      "work_per_call": interrupts.WORK_PER_CALL},
              seeds=[args.seed])
    print(table.to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
