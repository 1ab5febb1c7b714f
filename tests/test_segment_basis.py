"""SegmentBasis as a first-class basis: optimize, random_search, sweeps, CLI, files, bad input.

References are independent of the segment forms' Gram matrices: the continuum optimum (its own
p-refinement and extrapolation), the Fourier optima (spectral forms), the Fourier projection of
a segment control evaluated by the exact spectral evaluator (extrapolated in 1/L:
a control that jumps across the seam converges like 1/L, README "The continuum optimum"; L = 32,
64 extrapolated, whose residual is O(1/L^2): measured 1e-9 on P2 and 6e-8 on C2 for the lam = 1
optimum of p = 5, hence the tolerances 1e-8 and 3e-7), and
each control's own fields (:meth:`SegmentControl.values`).
"""
from __future__ import annotations

import importlib
import json
import math

import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch import cli
from gaitsearch.optimization.certified import SegmentGait, UnresolvedMesh
from gaitsearch.weak.segment.basis import (canonical_coordinates, load_gait, shift_distance)

sw = importlib.import_module("gaitsearch.sweep")


def richardson(ctrl, lam):
    """``2 X(64) - X(32)`` of the spectral values X (P2, C2, amplitude) of the Fourier
    projections of ``ctrl``, as a dict."""
    a, b = (gs.evaluate(ctrl.to_control(L), lam) for L in (32, 64))
    return {k: 2 * getattr(b, k) - getattr(a, k) for k in ("P2", "C2", "amplitude")}


@pytest.fixture(scope="module")
def optima():
    return {lam: gs.optimize(gs.SegmentBasis(p=6), lam) for lam in (1.0, 1e4)}


# --------------------------------------------------------------------------------------------
# optimize
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("lam", [1.0, 1e4])
def test_optimum_agrees_with_the_continuum_optimum_within_the_estimates(optima, lam):
    g = optima[lam]
    c = gs.continuum_optimum(lam, tol=1e-6)
    assert isinstance(g, SegmentGait) and g.solver == "segment"
    # P2 is a lower bound of the continuum optimum; its estimate covers the distance
    assert g.P2 <= c.P2 + c.error_estimate
    assert abs(c.P2 - g.P2) <= g.error_estimate + c.error_estimate
    assert g.error_estimate < 1e-4 * g.P2        # p = 6 resolves both lambdas (README table)
    assert [q for q, _ in g.sequence] == [4, 5, 6]
    assert math.isclose(g.sequence[-1][1], g.P2, rel_tol=1e-12)


def test_optimum_agrees_with_the_converged_fourier_optima():
    """lam = 1: the Fourier optima converge like 1/L (seam jump); 2 P(32) - P(16) is within
    2.5e-9 of the continuum (measured), the p = 7 space's estimate is 4.9e-9."""
    P = {L: gs.optimize(gs.Basis(L=L), 1.0).P2 for L in (16, 32)}
    g = gs.optimize(gs.SegmentBasis(p=7), 1.0)
    assert abs(2 * P[32] - P[16] - g.P2) <= 1e-8
    assert g.error_estimate <= 1e-8


@pytest.mark.parametrize("lam", [1.0, 1e4])
def test_certificate_holds(optima, lam):
    g = optima[lam]
    F = g.forms
    assert g.upper_bound >= g.P2 - 1e-12 * g.P2
    assert g.gap <= 1e-9 * g.P2
    assert math.isclose(g.upper_bound, g.mu * g.cost + g.nu * g.amplitude_used, rel_tol=1e-12)
    # P - mu C - nu A negative semidefinite: no control of the space beats upper_bound
    top = np.linalg.eigvalsh(F.P - g.mu * F.C - g.nu * F.A).max()
    assert top <= 1e-10 * np.abs(F.P).max()
    # the control's own fields (no Gram matrix) give the reported values
    v = g.control.values()
    for name in ("P2", "C2_mech", "C2_chem", "amplitude"):
        assert abs(v[name] - getattr(g, name)) <= 1e-10 * max(1.0, abs(g.P2))
    assert math.isclose(g.C2, 0.5, rel_tol=1e-10) and g.amplitude <= 1 + 1e-10


def test_optimum_through_the_fourier_projection():
    """The spectral evaluator (another code) on the optimum's Fourier projection."""
    g = gs.optimize(gs.SegmentBasis(p=5), 1.0)
    r = richardson(g.control, 1.0)
    assert abs(r["P2"] - g.P2) <= 1e-8
    assert abs(r["C2"] - 0.5) <= 3e-7 and r["amplitude"] <= 1 + 3e-7
    assert math.isclose(g.theta, gs.waves.theta(g.control.to_control(4)), rel_tol=1e-9)
    ev = g.evaluate()
    assert math.isclose(ev.P2, g.P2, rel_tol=1e-12) and ev.method == "segment"


def test_canonical_phase_and_shift_distance():
    b, lam = gs.SegmentBasis(p=4, K=2), 10.0
    x = np.random.default_rng(3).standard_normal(b.dimension(lam))
    k, part = b.phases(lam)
    z = (x[part == 0] + 1j * x[part == 1]) * np.exp(1j * k[part == 0] * 0.7)
    y = np.empty_like(x)
    y[part == 0], y[part == 1] = z.real, z.imag
    np.testing.assert_allclose(canonical_coordinates(b, lam, y), canonical_coordinates(b, lam, x),
                               atol=1e-12)
    assert shift_distance(b, lam, x, y, n_grid=4096) <= 1e-2 * np.linalg.norm(x)
    F = b.forms(lam)
    assert math.isclose(F.values(x)["P2"], F.values(y)["P2"], rel_tol=1e-10)
    # spline coefficients round-trip
    ctrl = b.control(lam, x)
    back = b.control_from_coefficients(lam, b.coefficients(ctrl))
    np.testing.assert_array_equal(back.coefs, ctrl.coefs)


def test_gait_file_round_trip(tmp_path, optima):
    g = optima[1e4]
    path = g.save(tmp_path / "g.json", metadata={"note": "test"})
    ctrl, basis, meta = load_gait(path)
    assert basis == g.basis and meta["lam"] == 1e4 and meta["cost"] == 0.5
    assert meta["amplitude"] == 1.0 and meta["note"] == "test" and "provenance" in meta
    assert meta["result"]["P2"] == g.P2
    np.testing.assert_array_equal(ctrl.coefs, g.control.coefs)
    row = g.to_frame().iloc[0]
    again = basis.control_from_coefficients(1e4, json.loads(row["coeffs"]))
    np.testing.assert_array_equal(again.coefs, g.control.coefs)


# --------------------------------------------------------------------------------------------
# random_search
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("strategy", [None, "blind"])
def test_search_stays_below_the_optimum_and_its_gaits_are_feasible(strategy):
    b, lam = gs.SegmentBasis(p=5), 1.0
    T = gs.random_search(b, lam, n_samples=1000, seed=1, strategy=strategy)
    g = gs.optimize(b, lam)
    assert {"P2", "C2_mech", "C2_chem", "amplitude", "theta", "coeffs"} <= set(T.columns)
    assert T.attrs["n_evaluations"] == 1000 and list(T.P2) == sorted(T.P2, reverse=True)
    assert T.P2.iloc[0] <= g.upper_bound + 1e-12
    if strategy is None:
        assert T.P2.iloc[0] >= g.P2 * (1 - 1e-4)     # the ascent nears the optimum (1.8e-5)
    for ctrl in gs.search.segment_gaits.gaits(T.head(3), b):
        v = ctrl.values()
        assert math.isclose(v["C2"], 0.5, rel_tol=1e-9) and v["amplitude"] <= 1 + 1e-9
    if strategy is None:    # a converged gait is smooth inside: its projection converges
        best = gs.search.segment_gaits.gaits(T, b)[0]
        r = richardson(best, lam)
        assert abs(r["C2"] - 0.5) <= 3e-7 and r["amplitude"] <= 1 + 3e-7
        assert abs(r["P2"] - T.P2.iloc[0]) <= 1e-8


def test_search_keeps_distinct_gaits_and_is_reproducible():
    b = gs.SegmentBasis(p=4)
    T1 = gs.random_search(b, 1e4, n_samples=400, seed=3, n_keep=5, strategy="blind")
    T2 = gs.random_search(b, 1e4, n_samples=400, seed=3, n_keep=5, strategy="blind")
    assert T1.equals(T2) and len(T1) == 5
    # rows are not time shifts of each other: compare the (1, 1) Fourier blocks' invariants
    ctrls = gs.search.segment_gaits.gaits(T1, b)
    for i in range(len(ctrls)):
        for j in range(i):
            a, c = ctrls[i].coefs, ctrls[j].coefs
            assert np.abs(np.abs(a) - np.abs(c)).max() > 1e-3 * np.abs(a).max()


def test_search_refuses_what_does_not_apply():
    b = gs.SegmentBasis(p=4)
    for kw, word in (({"strategy": "cem"}, "cross-entropy"), ({"sampler": "smooth"}, "gaussian"),
                     ({"path": "spectral"}, "forms")):
        with pytest.raises(ValueError, match=word):
            gs.random_search(b, 1.0, n_samples=10, **kw)


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kw, word", [({"p": 2}, "p must be >= 3"), ({"K": -1}, "K must be"),
                                      ({"omega": 0.0}, "omega"), ({"mesh": (0, 0.3)}, "0.5"),
                                      ({"mesh": (0, 0.3, 0.2, 0.5)}, "strictly"),
                                      ({"p": 5.5}, "integer")])
def test_bad_basis_is_refused(kw, word):
    with pytest.raises(ValueError, match=word):
        gs.SegmentBasis(**kw)


def test_mesh_not_resolving_lambda_is_refused_at_rtol():
    coarse = gs.SegmentBasis(p=6, mesh=(0.0, 0.1, 0.25, 0.5))
    with pytest.raises(UnresolvedMesh, match="does not resolve lam = 1e\\+08"):
        gs.optimize(coarse, 1e8, rtol=1e-4)
    g = gs.optimize(coarse, 1e8)                    # without rtol: the estimate says it
    assert not g.error_estimate <= 1e-4 * g.P2
    assert gs.optimize(gs.SegmentBasis(p=6), 1e4, rtol=1e-4).error_estimate <= 1e-4 * 1.87
    with pytest.raises(ValueError, match="rtol"):
        gs.optimize(gs.SegmentBasis(p=4), 1.0, rtol=2.0)
    with pytest.raises(gs.optimization.certified.Infeasible, match="raise p"):
        gs.optimize(gs.SegmentBasis(p=6), 1e-3)       # feasible from p = 8 (measured)
    with pytest.raises(ValueError, match="does not apply"):
        gs.optimize(gs.SegmentBasis(p=4), 1.0, solver="fd")
    with pytest.raises(TypeError):
        gs.optimize(gs.SegmentBasis(p=4), 1.0, grid=(8, 8))


# --------------------------------------------------------------------------------------------
# sweeps and CLI
# --------------------------------------------------------------------------------------------
SPEC = {"sweep": {"name": "segment", "seed": 1}, "params": {"segment_p": 4},
        "grid": [{"kind": "optimize", "lam": [1.0, 1e4]},
                 {"kind": "search", "lam": 1e4, "n_samples": 200, "keep": 2}]}


def test_sweep_with_the_segment_basis_runs_and_resumes(tmp_path):
    out = tmp_path / "run"
    res = sw.sweep(SPEC, out, quiet=True)
    assert res.complete and res.n_tasks == 3
    table = (out / "results.csv").read_text()
    direct = gs.optimize(gs.SegmentBasis(p=4), 1e4)
    assert math.isclose(res.table.P2[1], direct.P2, rel_tol=1e-12)
    ctrl, basis, meta = load_gait(out / "gaits" / "000001_0.json")
    assert basis == gs.SegmentBasis(p=4) and meta["lam"] == 1e4
    assert math.isclose(ctrl.values()["P2"], direct.P2, rel_tol=1e-10)
    assert load_gait(out / "gaits" / "000002_1.json")[2]["rank"] == 1
    (out / "tasks" / "000001.json").unlink()
    again = sw.sweep(SPEC, out, quiet=True)
    assert again.completed == 1 and (out / "results.csv").read_text() == table


@pytest.mark.parametrize("change, words", [
    ({"segment_pp": 4}, "did you mean 'segment_p'"), ({"segment_p": 2}, "p must be >= 3"),
    ({"L": 2}, "Fourier basis"), ({"segment_mesh": [0, 0.5]}, "string"),
    ({"segment_mesh": "0,0.7"}, "0.5")])
def test_bad_segment_specs_are_refused(change, words):
    spec = {**SPEC, "params": {**SPEC["params"], **change}}
    if isinstance(change.get("segment_mesh"), list):
        spec = {**SPEC, "params": {"segment_p": 4}, "grid": {"kind": "optimize", "lam": 1.0,
                                                             "segment_mesh": [[0, 0.5]]}}
    with pytest.raises(sw.SpecError, match=words):
        sw.load_spec(spec)


def test_cli_optimize_search_evaluate_round_trip(tmp_path, capsys):
    gfile = tmp_path / "g.json"
    assert cli.main(["optimize", "--segment-p", "5", "--lam", "1e4", "--out", str(gfile)]) == 0
    saved = json.loads(capsys.readouterr().out)
    assert cli.main(["evaluate", str(gfile)]) == 0
    ev = json.loads(capsys.readouterr().out)
    assert ev["lam"] == 1e4 and math.isclose(ev["P2"], saved["P2"], rel_tol=1e-10)
    assert ev["basis"]["p"] == 5 and ev["saved_result"]["error_estimate"] > 0
    folder = tmp_path / "s"
    assert cli.main(["search", "--segment-p", "4", "--lam", "1e4", "--n-samples", "300",
                     "--keep", "2", "--out", str(folder), "--quiet"]) == 0
    best = json.loads(capsys.readouterr().out)["best"]
    assert best["P2"] <= gs.optimize(gs.SegmentBasis(p=4), 1e4).upper_bound + 1e-12
    assert cli.main(["evaluate", str(folder / "gait_000.json")]) == 0
    ev = json.loads(capsys.readouterr().out)
    assert math.isclose(ev["P2"], best["P2"], rel_tol=1e-9) and ev["lam_source"].startswith("saved")


@pytest.mark.parametrize("argv, words", [
    (["--segment-p", "2"], "segment-p must be >= 3"),
    (["--segment-p", "6", "--L", "3"], "Fourier basis"),
    (["--segment-p", "6", "--K", "-1"], "K must be >= 1"),
    (["--segment-p", "6", "--segment-mesh", "0,0.6"], "0.5"),
    (["--segment-mesh", "0,0.5"], "only with --segment-p"),
    (["--segment-p", "6", "--segment-mesh", "0,0.1,0.25,0.5", "--rtol", "1e-4", "--lam", "1e8"],
     "does not resolve"),
])
def test_cli_bad_segment_input_is_one_line(tmp_path, capsys, argv, words):
    argv = argv + (["--lam", "1"] if "--lam" not in argv else [])
    with pytest.raises(SystemExit) if "must be >= " in words else _no_exit():
        status = cli.main(["optimize", *argv, "--out", str(tmp_path / "x.json")])
        assert status == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err


class _no_exit:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False
