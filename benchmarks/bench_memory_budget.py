"""The memory budget at work: peak memory of chunked work against the budget, the same values
as unchunked, and the time to refuse work that cannot fit.  One subprocess per case.

Run: ``python benchmarks/bench_memory_budget.py``.  Peak memory is measured twice per case:
tracemalloc's peak of the allocations made during the work (numpy's included), and the
resident set's high-water mark (VmHWM, reset through /proc/self/clear_refs just before the
work) minus the resident set before it.  The refusals run against a budget below what the
work needs (``Basis(L=2000)``: about 3 GB of spectral forms, 47 GB of finite differences).
Prints one JSON row per case and writes ``data/bench_memory_budget.csv``.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from gaitsearch.provenance import stamp  # noqa: E402

OUT = ROOT / "data" / "bench_memory_budget.csv"

CHILD = r"""
import json, sys, time, tracemalloc
import numpy as np
import gaitsearch as gs
from gaitsearch import memory
from gaitsearch.weak import fd

from gaitsearch.weak.spectral import solver as spectral
case, budget = sys.argv[1], sys.argv[2]

def status(key):
    with open("/proc/self/status") as fh:
        return next(int(l.split()[1]) * 1024 for l in fh if l.startswith(key))

def prepare():
    if case == "spectral_rows":
        basis = gs.Basis(L=40, K=2)
        X = np.random.default_rng(0).standard_normal((800, basis.size))
        spectral.evaluate_rows(basis, X[:4], 1.0)
        return lambda: spectral.evaluate_rows(basis, X, 1.0)["P2"]
    if case == "search_blind_spectral":
        basis = gs.Basis(L=12, K=2)
        gs.random_search(basis, 3.0, 50, seed=1, strategy="blind", path="spectral")
        return lambda: gs.random_search(basis, 3.0, 5000, seed=0, strategy="blind",
                                        path="spectral").P2.to_numpy()
    if case == "fd_batch_tol":
        basis = gs.Basis(L=4)
        X = np.random.default_rng(0).standard_normal((3000, basis.size))
        fd.evaluate_batch(basis, X[:2], 1.0, tol=1e-6)
        return lambda: fd.evaluate_batch(basis, X, 1.0, tol=1e-6)["P2"]
    if case == "fd_forms":
        from gaitsearch.weak.forms import fd_forms
        fd_forms(gs.Basis(L=2), 1.0)
        basis = gs.Basis(L=20)
        return lambda: np.asarray(fd_forms(basis, 1.0, grid=(32, 4096), richardson=False).P).ravel()
    big = gs.Basis(L=2000)
    x = np.ones(big.size)
    return {"refuse_optimize": lambda: gs.optimize(big, 1.0),
            "refuse_search": lambda: gs.random_search(big, 1.0, n_samples=10),
            "refuse_fd_tol": lambda: gs.evaluate(gs.Control(big, x), 1.0, method="fd",
                                                 tol=1e-6)}[case]

work = prepare()
if budget != "default":
    memory.set_budget(budget)
with open("/proc/self/clear_refs", "w") as fh:
    fh.write("5")
base = status("VmRSS:")
tracemalloc.start()
t0 = time.perf_counter()
try:
    values, message = [float(v) for v in work()], None
except memory.MemoryBudgetError as err:
    values, message = None, str(err)
seconds = time.perf_counter() - t0
traced = tracemalloc.get_traced_memory()[1]
print(json.dumps(dict(case=case, budget=budget, budget_bytes=memory.budget(), seconds=seconds,
                      traced_MB=traced / 2**20, rss_MB=(status("VmHWM:") - base) / 2**20,
                      values=values, refused=message)))
"""


def run(case, budget):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", CHILD, case, budget], env=env,
                         capture_output=True, text=True)
    if out.returncode:
        raise RuntimeError(f"case {case} at budget {budget} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    with open("/proc/loadavg") as fh:
        load = fh.read().split()[:3]
    print("load:", load)
    table = []
    for case, small in (("spectral_rows", "50M"), ("search_blind_spectral", "30M"),
                        ("fd_batch_tol", "16M"), ("fd_forms", "60M")):
        rows = [run(case, small), run(case, "default")]
        a, b = rows[0]["values"], rows[1]["values"]
        rel = max(abs(x - y) / max(abs(y), 1e-300) for x, y in zip(a, b))
        for r in rows:
            r.pop("values")
            table.append(dict(r, max_rel_difference_to_default=rel))
            print(json.dumps(table[-1]))
    for case, budget in (("refuse_optimize", "1G"), ("refuse_search", "1G"),
                         ("refuse_fd_tol", "16G")):
        r = run(case, budget)
        r.pop("values")
        table.append(r)
        print(json.dumps(r))
    stamp(pd.DataFrame(table), OUT, script=__file__,
          params=dict(load=" ".join(load), cpu_count=os.cpu_count()))


if __name__ == "__main__":
    main()
