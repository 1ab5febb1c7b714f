"""The table comparison of benchmarks/compare_tables.py on hand-made tables (the expected
deviations from its definition, written next to them)."""
import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest


def _compare_tables():
    """benchmarks/compare_tables.py (a script, not a package module)."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "compare_tables.py"
    spec = importlib.util.spec_from_file_location("compare_tables", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_table_comparison(tmp_path):
    cr = _compare_tables()
    a = pd.DataFrame(dict(name=["tw", "sw"], P2=[0.4, 0.0], theta=[0.3, 1e-13],
                          seconds=[1.0, 2.0],
                          coeffs=["[1.0, 2.0]", "[3.0, 4.0]"]))
    b = a.assign(P2=[0.4 * (1 + 1e-6), -4.7e-18], seconds=[5.0, 9.0],
                 coeffs=["[1.0, 2.0000002]", "[3.0, 4.0]"])
    a.to_csv(tmp_path / "a.csv", index=False)
    b.to_csv(tmp_path / "b.csv", index=False)
    problem, devs = cr.compare_table(tmp_path / "a.csv", tmp_path / "b.csv")
    assert problem is None and "seconds" not in devs           # timing skipped
    assert devs["P2"][0] == pytest.approx(1e-6 / (1 + 1e-6), rel=1e-6)   # relative, row 0
    assert devs["theta"][0] == 0.0
    assert devs["coeffs"][0] == pytest.approx(1e-7, rel=1e-6)    # text compared as numbers
    # the zero computed as -4.7e-18 beside 0.4: 4.7e-18 / (1e-4 * 0.4) = 1.2e-13, round-off
    assert cr.deviation([0.4, 0.0], [0.4, -4.7e-18])[0] == pytest.approx(1.175e-13, rel=1e-3)
    assert cr.deviation([1.0, np.nan], [1.0, 2.0])[0] == np.inf
    b.assign(name=["tw", "standing"]).to_csv(tmp_path / "c.csv", index=False)
    problem, _ = cr.compare_table(tmp_path / "a.csv", tmp_path / "c.csv")
    assert "column 'name' differs" in problem
