"""The scaling benchmark's exponent fitter on synthetic power laws (correctness only: nothing
here is timed, nothing written to ``data/``).

References are the exponents the synthetic data are made with, and for data with a fixed cost
the bound below.  For y = c + x^p, the points kept have y >= 10 y(1) = 10 (c + 1), so x^p >=
9 c + 10 and the local slope d log y / d log x = p x^p / (c + x^p) >= p (9 c + 10) / (10 c + 10)
> 0.9 p there (and <= p).  The least-squares slope is a weighted mean, with weights
(u_j - u_i)^2 >= 0, of the secant slopes between pairs of points (u = log x), and each secant
slope lies between the extreme local slopes (mean value theorem): so the fit is in (0.9 p, p].
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_scaling.py"


@pytest.fixture(scope="module")
def bench():
    key = "_benchmarks_bench_scaling"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, SCRIPT)
        module = importlib.util.module_from_spec(spec)
        sys.modules[key] = module
        spec.loader.exec_module(module)
    return sys.modules[key]


X = np.array([1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048], float)


@pytest.mark.parametrize("p", [0.5, 1.0, 2.0, 3.0])
def test_pure_power_law(bench, p):
    y = 3.7 * X**p
    assert bench.exponent(X, y, floor=y[0]) == pytest.approx(p, abs=1e-12)
    shuffled = np.random.default_rng(0).permutation(len(X))          # order does not matter
    assert bench.exponent(X[shuffled], y[shuffled], floor=y[0]) == pytest.approx(p, abs=1e-12)


@pytest.mark.parametrize("p", [1.0, 2.0, 3.0])
def test_fixed_cost_is_left_out(bench, p):
    c = 10.0
    y = c + X**p
    fitted = bench.exponent(X, y, floor=y[0])
    assert 0.9 * p < fitted <= p + 1e-12                   # module docstring's bound
    everything = np.polyfit(np.log(X), np.log(y), 1)[0]     # the fit the rule avoids
    assert p - everything > 2 * (p - fitted)


def test_three_largest_where_nothing_dominates(bench):
    y = np.full(len(X), 5.0)
    y[-3:] = 5.0 * X[-3:] / X[-3]                # slope exactly 1 over the three largest sizes
    assert bench.exponent(X, y, floor=y[0]) == pytest.approx(1.0, abs=1e-12)


def test_nonpositive_values_give_nan(bench):
    y = np.zeros(len(X))                 # nothing over the floor: the three largest, all 0
    y[:3] = 1.0
    assert np.isnan(bench.exponent(X, y, floor=1.0))


def test_memory_source(bench):
    traced = 0.01 * X**2
    rss = np.where(X >= 512, X**2 / 1000.0, 0.0)        # 262, 1049, 4194 MB: three qualify
    value, source = bench.memory_exponent(X, rss, traced, 1.0, traced[0])
    assert source == "rss" and value == pytest.approx(2.0, abs=1e-12)
    small = np.full(len(X), 0.5)                          # pages only: below 10 x 1 MB
    value, source = bench.memory_exponent(X, small, traced, 1.0, traced[0])
    assert source == "traced" and value == pytest.approx(2.0, abs=1e-12)


def test_agreement_names_what_is_off(bench):
    ideal = dict(zip(bench.QUANTITIES, bench.IDEAL["forms"]))
    assert bench.agreement("forms", ideal) == "agrees"
    off = dict(ideal, time_L=ideal["time_L"] + 0.5)
    assert bench.agreement("forms", off).startswith("time_L above: ")
