"""The forms cache is bounded in bytes (gaitsearch.linalg.bytes_cache)."""
import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch.weak import forms
from gaitsearch.linalg.bytes_cache import BytesLRU, nbytes


def test_the_cache_never_holds_more_than_its_budget():
    cache = BytesLRU(budget=3000)
    a = np.zeros(100)                      # 800 bytes each
    for i in range(10):
        cache.put(i, (a.copy(), a.copy()))  # 1600 bytes an entry: one fits, two do not
        assert cache.held <= 3000
    assert len(cache) == 1 and cache.get(9) is not None and cache.get(0) is None


def test_least_recent_entries_go_first_and_oversized_ones_are_not_kept():
    cache = BytesLRU(budget=2000)        # two entries of 800 bytes fit, three do not
    cache.put("a", np.zeros(100))
    cache.put("b", np.zeros(100))
    cache.get("a")                         # "b" is now the least recent
    cache.put("c", np.zeros(100))
    assert cache.get("b") is None and cache.get("a") is not None and cache.get("c") is not None
    cache.put("huge", np.zeros(1000))      # 8000 bytes > budget: not stored, nothing evicted
    assert cache.get("huge") is None and len(cache) == 2
    assert nbytes((np.zeros(3), "x", [np.zeros(2)])) == 40
    with pytest.raises(ValueError):
        BytesLRU(budget=-1)


def test_forms_of_many_lambdas_stay_within_the_budget(monkeypatch):
    # 64 coefficients: P in 2 harmonic blocks of 32 x 32 (16 KB), C_mech, C_chem, A in 8 blocks
    # of 8 x 8 (4 KB each), with their index arrays about 31 KB per lambda
    basis = gs.Basis(L=4, K=2)
    small = BytesLRU(budget=75_000)        # room for two lambdas, not ten
    monkeypatch.setattr(forms, "_CACHE", small)
    first = forms.quadratic_forms(basis, 0.5).P
    for lam in np.linspace(1.0, 10.0, 10):
        forms.quadratic_forms(basis, lam)
        assert small.held <= small.budget
    assert len(small) == 2
    # a recomputed entry equals the evicted one exactly (the assembly is deterministic)
    assert np.array_equal(forms.quadratic_forms(basis, 0.5).P, first)
