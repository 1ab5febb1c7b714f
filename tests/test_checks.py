"""Bad numbers at the public entry points: each is an error naming the parameter (through
gaitsearch.checks), not a NaN result or a message that names nothing."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch import checks
from gaitsearch.diagnostics import SearchStoppedEarly

BASIS = gs.Basis()
COEFFS = np.ones(BASIS.size)


@pytest.mark.parametrize("call, words", [
    (lambda: gs.Control(BASIS, COEFFS * 1e300), "coeffs must have magnitude <= 1e+100"),
    (lambda: gs.Control(BASIS, COEFFS * (1 + 1j)), "coeffs must be real, got complex"),
    (lambda: gs.Control(BASIS, ["a"] * BASIS.size), "coeffs must be an array of real numbers"),
    (lambda: gs.evaluate(gs.Control(BASIS, COEFFS * 1e99), 1e300), "the evaluation overflowed"),
    (lambda: gs.random_search(BASIS, 1.0, n_samples=100, n_keep=0), "n_keep must be >= 1"),
    (lambda: gs.random_search(BASIS, 1.0, n_samples=100, seed=-1), "seed must be an integer >= 0"),
    (lambda: gs.random_search(BASIS, 1.0, n_samples=math.nan), "n_samples must be an integer"),
    (lambda: gs.random_search(BASIS, 1.0, n_samples=10.5), "n_samples must be an integer"),
    (lambda: gs.random_search(BASIS, 1.0, n_samples=100, cost=None), "cost must be a real"),
    (lambda: gs.random_search(BASIS, 1.0, n_samples=100, amplitude=math.inf), "amplitude must"),
    (lambda: gs.full_model.mean_velocity(gs.limits.travelling_wave(), 1.0, 1e200),
     "eps (the actuation amplitude) must be a finite number > 0 and < 1000"),
], ids=["coeff-1e300", "complex", "strings", "overflow", "n_keep", "seed", "n_samples-nan",
        "n_samples-fraction", "cost-None", "amplitude-inf", "eps-1e200"])
def test_bad_numbers_are_errors_naming_the_parameter(call, words):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # the overflow case warns on its way
        with pytest.raises(ValueError) as info:
            call()
    assert words in str(info.value)


def test_integral_floats_count_and_real_complex_coefficients_pass():
    assert checks.count("n_samples", 1e8) == 100_000_000
    checks.coefficients("coeffs", COEFFS + 0j)       # zero imaginary part: real values
    assert gs.Control(BASIS, COEFFS * 1e100).coeffs[0] == 1e100   # the limit itself is allowed


def test_a_search_that_stops_early_says_so():
    with pytest.warns(SearchStoppedEarly, match=r"stopped early: 127073 of n_samples = 100000000"):
        checks.budget_used(127073, 100_000_000, "ascent")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        checks.budget_used(100, 100, "blind")      # the budget spent: silent


def test_continuum_parameters_out_of_range_are_parameter_errors():
    for kwargs, name in ((dict(dnodes=[]), "dnodes"), (dict(p_start=20), "p_max"),
                         (dict(p_start=2), "p_start"), (dict(dnodes=[0.0, float("nan")]),
                                                        "dnodes")):
        with pytest.raises(ValueError, match=name):
            gs.continuum_optimum(100.0, **kwargs)


def test_a_documented_limit_is_an_input_error_on_the_command_line(capsys, tmp_path):
    from gaitsearch import cli
    code = cli.main(["continuum", "--lam", "1e13", "--out", str(tmp_path / "c.json")])
    err = capsys.readouterr().err
    assert code == 2 and "LAM_MAX = 1e+12" in err and "internal error" not in err
