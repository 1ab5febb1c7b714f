"""The memory budget: its setting, the chunks it sizes (same results, peak within it) and the
refusal of work that cannot fit.  The peak is measured in a subprocess (tracemalloc for the
numpy allocations, and the resident set's high-water mark reset before the work where Linux
allows it); references for the values are the same computations under the default budget."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch import memory
from gaitsearch.search import driver
from gaitsearch.weak import fd

from gaitsearch.weak.spectral import solver as spectral
ROOT = Path(__file__).resolve().parents[1]
MB = 2**20


def test_the_budget_is_set_by_the_api_before_the_variable(monkeypatch):
    monkeypatch.setenv(memory.BUDGET_ENV, "1G")
    with memory.budget_limit("50M") as value:
        assert value == memory.budget() == 50 * MB
        with memory.budget_limit(10 * MB):
            assert memory.budget() == 10 * MB
        assert memory.budget() == 50 * MB
        with pytest.raises(memory.MemoryBudgetError, match=r"set_budget\('50M'\)"):
            memory.require("this", 60 * MB)
    assert memory.budget() == 2**30
    memory.set_budget(0.25)
    try:
        assert memory.budget() == int(0.25 * memory.machine_memory())
    finally:
        memory.set_budget(None)
    for bad in ("lots", -1, 0, True, "0M"):
        with pytest.raises(ValueError):
            memory.set_budget(bad)
    assert memory.budget() == 2**30


def test_rows_per_chunk_fills_the_budget_and_refuses_what_cannot_fit():
    with memory.budget_limit(100 * MB):
        assert memory.rows_per_chunk("x", per_row=MB, fixed=10 * MB) == 90
        assert memory.rows_per_chunk("x", per_row=MB, fixed=10 * MB, cap=7) == 7
        assert memory.rows_per_chunk("x", per_row=1.0, fixed=0.0) == 100 * MB
        with pytest.raises(memory.MemoryBudgetError, match=r"would need about 1\d\d MB"):
            memory.rows_per_chunk("one row", per_row=60 * MB, fixed=50 * MB)


def test_spectral_rows_in_chunks_give_the_same_values():
    basis = gs.Basis(L=12, K=2)
    X = np.random.default_rng(0).standard_normal((600, basis.size))
    ref = spectral.evaluate_rows(basis, X, 3.0)
    with memory.budget_limit("4M"):
        rows = memory.rows_per_chunk("x", spectral.row_bytes(basis),
                                     memory.synthesis_bytes(basis.size, basis.K, basis.L))
        assert rows < 150                                    # several chunks
        small = spectral.evaluate_rows(basis, X, 3.0)
    for k in ref:
        np.testing.assert_allclose(small[k], ref[k], rtol=1e-12, atol=1e-13 * np.abs(ref[k]).max())
    # and each row as the exact evaluator gives it
    ev = gs.evaluate(gs.Control(basis, X[123]), 3.0)
    assert small["P2"][123] == pytest.approx(ev.P2, rel=1e-12)


def test_fd_rows_in_chunks_give_the_same_values():
    basis = gs.Basis(L=2)
    X = np.random.default_rng(1).standard_normal((400, basis.size))
    X[::3, 8:] = 0.0                                         # rows with other first grids
    ref = fd.evaluate_batch(basis, X, 1.0, tol=1e-6)
    fixed = fd.batch._batch_bytes(basis, X, None, fd.MAX_POINTS)
    with memory.budget_limit(int(fixed + 100 * fd.row_bytes(basis))):   # 100 rows a chunk
        small = fd.evaluate_batch(basis, X, 1.0, tol=1e-6)
    for k in ("P2", "C2_mech", "C2_chem", "amplitude", "error_estimate", "grids"):
        np.testing.assert_array_equal(small[k], ref[k])      # rows are independent
    assert small["grid"] == ref["grid"]


def test_a_search_under_a_small_budget_gives_the_same_table():
    basis = gs.Basis(L=6, K=2)
    kw = dict(n_samples=4500, seed=0, strategy="blind", path="spectral")
    ref = gs.random_search(basis, 3.0, **kw)
    with memory.budget_limit("20M"):
        probe, draw, chunk = driver.memory_plan(basis, "spectral", 4500)
        assert chunk < driver.CHUNK / 2 and draw < driver.CHUNK       # smaller chunks, draws
        assert probe == driver.PROBE                                    # the same first draw
        small = gs.random_search(basis, 3.0, **kw)
    err = small.attrs.pop("recheck_max_error"), ref.attrs.pop("recheck_max_error")
    assert max(err) < 1e-12 and small.attrs == ref.attrs
    np.testing.assert_allclose(small.P2, ref.P2, rtol=1e-12)
    np.testing.assert_allclose(np.array([json.loads(c) for c in small.coeffs]),
                               np.array([json.loads(c) for c in ref.coeffs]), rtol=1e-10,
                               atol=1e-12)


PEAK = r"""
import json, sys, tracemalloc
import numpy as np
import gaitsearch as gs
from gaitsearch import memory
from gaitsearch.weak.spectral import solver as spectral

def status(key):
    with open("/proc/self/status") as fh:
        return next(int(l.split()[1]) * 1024 for l in fh if l.startswith(key))

basis = gs.Basis(L=40, K=2)
X = np.random.default_rng(0).standard_normal((800, basis.size))
spectral.evaluate_rows(basis, X[:4], 1.0)                  # imports, caches, synthesis
if sys.argv[1] != "default":
    memory.set_budget(sys.argv[1])
try:
    with open("/proc/self/clear_refs", "w") as fh:         # reset the high-water mark
        fh.write("5")
    base = status("VmRSS:")
except OSError:
    base = None
tracemalloc.start()
out = spectral.evaluate_rows(basis, X, 1.0)
traced = tracemalloc.get_traced_memory()[1]
rss = None if base is None else status("VmHWM:") - base
print(json.dumps(dict(traced=traced, rss=rss, P2=out["P2"].tolist())))
"""


def _peak(budget):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", PEAK, budget], capture_output=True, text=True,
                          env=env, timeout=300, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_peak_memory_stays_under_a_50MB_budget():
    small = _peak("50M")
    basis = gs.Basis(L=40, K=2)                   # the subprocess's work, here unchunked
    X = np.random.default_rng(0).standard_normal((800, basis.size))
    spectral.evaluate_rows(basis, X[:4], 1.0)
    tracemalloc.start()
    try:
        full = spectral.evaluate_rows(basis, X, 1.0)["P2"]
        traced = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert traced > 50 * MB                       # unchunked, the work would not fit ...
    assert small["traced"] < 50 * MB              # ... chunked, its allocations do
    if small["rss"] is not None:                  # and so does the resident memory
        assert small["rss"] < 50 * MB
    np.testing.assert_allclose(small["P2"], full, rtol=1e-12, atol=1e-14)


def test_work_that_cannot_fit_is_refused_with_the_estimate():
    big = gs.Basis(L=2000)
    x = np.ones((1, big.size))
    with memory.budget_limit("1G"):
        for call in (lambda: gs.optimize(big, 1.0),
                     lambda: gs.random_search(big, 1.0, n_samples=10),
                     lambda: spectral.evaluate_rows(big, x, 1.0),
                     lambda: fd.evaluate_batch(big, x, 1.0, tol=1e-6),
                     lambda: fd.evaluate_batch(big, x, 1.0, grid=(8, 2**17))):
            with pytest.raises(memory.MemoryBudgetError, match=r"would need about [\d.]+ GB"):
                call()


def test_fd_forms_in_blocks_of_basis_vectors_are_the_same():
    from gaitsearch.weak.forms import fd_forms
    basis = gs.Basis(L=6, K=2)
    ref = fd_forms(basis, 3.0, grid=(32, 1024), richardson=False)
    n, Ny, per_harmonic = basis.size, 1024, basis.size // 2
    with memory.budget_limit("8M"):
        held = 72.0 * n * Ny + 64.0 * n * n      # what forms.py declares held
        one_block = 2 * 16.0 * fd.grid.GRAM_ROW_ARRAYS * Ny * per_harmonic
        assert memory.budget() - held < one_block / 4          # several blocks per harmonic
        small = fd_forms(basis, 3.0, grid=(32, 1024), richardson=False)
        with pytest.raises(memory.MemoryBudgetError, match="finite-difference forms"):
            fd_forms(gs.Basis(L=20), 3.0, grid=(32, 4096), richardson=False)
    for key in ("P", "C_mech", "C_chem", "A"):
        M, R = getattr(small, key), getattr(ref, key)
        np.testing.assert_allclose(M, R, rtol=0, atol=1e-13 * np.abs(R).max())
