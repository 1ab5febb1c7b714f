"""The import time of gaitsearch against that of its dependencies.

Each row is the CPU time (user + system, of a fresh interpreter, ``resource.RUSAGE_CHILDREN``)
of one statement run with ``python -c``, the best of ``--repeat`` runs, the statements
alternated so that every one meets the same load:

- ``dependencies``: ``import numpy, scipy.fft, scipy.linalg, scipy.sparse, pandas, numba``
  (what the package's core modules import: the controls build pandas tables and sparse
  matrices, the solvers are FFTs, Numba kernels and LAPACK calls);
- ``gaitsearch``: ``import gaitsearch``;
- ``first use``: ``import gaitsearch`` and the names a script meets first (``gs.Basis``,
  ``gs.Control``, ``gs.evaluate``, ``gs.optimize``, ``gs.continuum_optimum``), which import
  their modules;
- ``full model``: ``import gaitsearch`` and ``gs.full_model.mean_velocity``;
- ``python``: ``pass`` (the interpreter alone).

``ratio`` is each row's time over the dependencies' (the first two must stay below 1.1).
Writes ``data/bench_import.csv``.  Run: ``python benchmarks/bench_import.py [--repeat 15]``.
"""
import argparse
import os
import resource
import subprocess
import sys
from pathlib import Path

import pandas as pd

OUT = Path(__file__).resolve().parents[1] / "data"

STATEMENTS = {
    "python": "pass",
    "dependencies": "import numpy, scipy.fft, scipy.linalg, scipy.sparse, pandas, numba",
    "gaitsearch": "import gaitsearch",
    "first use": ("import gaitsearch as gs; gs.Basis; gs.Control; gs.evaluate; gs.optimize; "
                  "gs.continuum_optimum"),
    "full model": "import gaitsearch as gs; gs.full_model.mean_velocity",
}


def cpu_of(statement, env):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-c", statement], env=env, check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main():
    from gaitsearch.provenance import stamp
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])
           + os.pathsep + os.environ.get("PYTHONPATH", "")}
    best = {name: float("inf") for name in STATEMENTS}
    for name, stmt in STATEMENTS.items():           # one run each first: page caches warm
        cpu_of(stmt, env)
    for _ in range(args.repeat):
        for name, stmt in STATEMENTS.items():
            best[name] = min(best[name], cpu_of(stmt, env))
    deps = best["dependencies"]
    table = pd.DataFrame([dict(what=name, statement=STATEMENTS[name], cpu_s=t, ratio=t / deps)
                          for name, t in best.items()])
    print(table[["what", "cpu_s", "ratio"]].to_string(index=False,
                                                      float_format=lambda v: f"{v:.3f}"))
    OUT.mkdir(exist_ok=True)
    stamp(table, OUT / "bench_import.csv", script=__file__,
          params=dict(repeat=args.repeat, timer="RUSAGE_CHILDREN user+system, best of repeat, "
                      "alternated", python=sys.version.split()[0], cpu_count=os.cpu_count(),
                      load_1min=os.getloadavg()[0]))


if __name__ == "__main__":
    main()
