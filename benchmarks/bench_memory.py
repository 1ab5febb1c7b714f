"""Peak resident memory and wall time of ``optimize`` and of the quadratic forms, one subprocess
per case (so each peak is that case's alone).

Run: ``python benchmarks/bench_memory.py [--L 250 500 1000] [--K 1] [--tree PATH]
[--limit SECONDS]``.
``--tree`` puts another checkout of gaitsearch on the subprocess's PYTHONPATH (to measure the
code before a change in the same session, under the same load).  Peak RSS is ``ru_maxrss`` of
the child minus its peak after the imports (the interpreter, numpy, scipy).  Prints one row per
case and, without ``--tree`` and ``--limit``, writes ``data/bench_memory.csv``.
"""
import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "data" / "bench_memory.csv"

CHILD = r"""
import json, resource, sys, time
import gaitsearch as gs
from gaitsearch.weak.forms import quadratic_forms
L, K, what = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
basis = gs.Basis(L=L, K=K)
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
if what == "optimize":
    g = gs.optimize(basis, 1.0)
    value = g.P2
else:
    F = quadratic_forms(basis, 1.0)
    value = float(F.P[0, 0])
seconds = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps(dict(L=L, K=K, n=basis.size, what=what, seconds=seconds, value=value,
                      peak_MB=(peak - base) / 1024, dense_nxn_MB=8 * basis.size**2 / 2**20)))
"""


def vm_hwm_mb(pid):
    """Peak resident memory of a running process (VmHWM of /proc/PID/status), MB."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def run_limited(L, K, what, tree, limit):
    """The case with a wall-time limit: the child's VmHWM (imports included) when it ends or
    when it is stopped at ``limit`` seconds (a peak so far: the forms and the whitening of the
    QCQP come first, the eigen-solves reuse their memory)."""
    env = dict(os.environ, GAITSEARCH_MEMORY_BUDGET="0.9")
    if tree:
        env["PYTHONPATH"] = tree
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(L), str(K), what], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=tree or None)
    t0, peak = time.monotonic(), 0.0
    while proc.poll() is None and time.monotonic() - t0 < limit:
        peak = max(peak, vm_hwm_mb(proc.pid))
        time.sleep(0.5)
    finished = proc.poll() is not None
    if not finished:
        proc.kill()
    proc.wait()
    return dict(L=L, K=K, what=what, finished=finished, seconds=time.monotonic() - t0,
                vm_hwm_MB=peak)


def run_case(L, K, what, tree):
    env = dict(os.environ)
    if tree:
        env["PYTHONPATH"] = tree
    env["GAITSEARCH_MEMORY_BUDGET"] = env.get("GAITSEARCH_MEMORY_BUDGET", "0.9")
    out = subprocess.run([sys.executable, "-c", CHILD, str(L), str(K), what], env=env,
                         capture_output=True, text=True, cwd=tree or None)
    if out.returncode:
        return dict(L=L, K=K, what=what, error=out.stderr.strip().splitlines()[-1])
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--L", type=int, nargs="+", default=[250, 500, 1000])
    ap.add_argument("--K", type=int, nargs="+", default=[1])
    ap.add_argument("--what", nargs="+", default=["optimize"])
    ap.add_argument("--tree", default=None)
    ap.add_argument("--limit", type=float, default=None,
                    help="stop each case after this many seconds and report VmHWM so far")
    args = ap.parse_args()
    load = os.getloadavg()
    print("load:", load, "tree:", args.tree or "this checkout", flush=True)
    rows = []
    for K in args.K:
        for L in args.L:
            for what in args.what:
                rows.append(run_limited(L, K, what, args.tree, args.limit) if args.limit
                            else run_case(L, K, what, args.tree))
                print(json.dumps(rows[-1]), flush=True)
    if not args.tree and not args.limit:
        import pandas as pd

        from gaitsearch.provenance import stamp
        stamp(pd.DataFrame(rows), OUT, script=__file__,
              params=dict(L=args.L, K=args.K, what=args.what, load=list(load),
                          cpu_count=os.cpu_count()))


if __name__ == "__main__":
    main()
