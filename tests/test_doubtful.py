"""Doubtful results are flagged (gaitsearch.diagnostics.DoubtfulResult): an error estimate large
against the value, a tolerance not met, a value at the round-off floor of its computation, a
gait file whose coefficients no longer give the P2 it records; on the command line one line
"doubtful", the JSON's "doubtful" list and exit status 5 unless --accept-doubtful."""
from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch import cli, diagnostics, full_model
from gaitsearch.diagnostics import DoubtfulResult
from gaitsearch.limits import standing_wave, travelling_wave


def _no_warning(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("error", DoubtfulResult)
        return fn(*args, **kw)


def _random(basis, seed):
    return gs.Control(basis, np.random.default_rng(seed).standard_normal(basis.size))


# ---- the floors: computed values agree within them, and they are small where nothing cancels

@pytest.mark.parametrize("lam", [0.0, 1e-3, 10.0, 1e6, 1e12, 1e100])
def test_the_two_spectral_routes_agree_within_their_round_off_floors(lam):
    """The single-call modal kernel and the FFT array route share no arithmetic past the
    control's coefficients (the array route works on a grid of Ny points): their P2 differ by
    at most the sum of their floors, and the floor stays within 1e-13 of the amplitude (the
    scale of P2's terms) where lam does not reach the round-off of the reaction."""
    ratios = []
    for basis, seed in ((gs.Basis(L=1), 0), (gs.Basis(L=3, K=2), 1),
                        (gs.Basis(L=2, u_mean=True), 2)):
        ctrl = _random(basis, seed)
        small = _no_warning(gs.evaluate, ctrl, lam)
        wide = ctrl.in_basis(gs.Basis(L=40, K=basis.K, u_mean=basis.u_mean))
        large = _no_warning(gs.evaluate, wide, lam)
        assert small.round_off > 0 and large.round_off > 0
        assert abs(small.P2 - large.P2) <= small.round_off + large.round_off
        assert small.round_off <= 1e-13 * small.amplitude * max(1.0, lam / 1e6)
        ratios.append(abs(small.P2 - large.P2) / (small.round_off + large.round_off))
    print(f"lam = {lam:g}: |difference| / (sum of floors) = {[f'{r:.2g}' for r in ratios]}")


def test_a_value_at_the_floor_is_zero_with_the_floor_as_its_error():
    """evaluate at lam = 1e300: every term of P2 underflows; the value is reported as 0 (not as a
    number with a sign), its error estimate is at least the floor, and a DoubtfulResult says
    so.  At lam = 1e12, P2 = 9.8e-33 stays above its floor, and the FFT route (L = 40) agrees
    with it within the two floors."""
    tw = travelling_wave()
    with pytest.warns(DoubtfulResult, match="round-off floor"):
        ev = gs.evaluate(tw, 1e300)
    assert ev.P2 == 0.0 and math.copysign(1.0, ev.P2) == 1.0
    assert ev.error_estimate * ev.amplitude >= ev.round_off > 0
    a = _no_warning(gs.evaluate, tw, 1e12)
    b = _no_warning(gs.evaluate, tw.in_basis(gs.Basis(L=40)), 1e12)
    assert 1e-33 < a.P2 and a.round_off < 1e-3 * a.P2
    assert abs(a.P2 - b.P2) <= a.round_off + b.round_off


def test_an_exactly_cancelling_P2_is_at_the_floor():
    """The standing wave at lam = 0: P2 = 0 by the reflection y -> -y (eq. (27) is odd under
    it, the standing wave even); the computed value is within round-off of 0 and said so."""
    with pytest.warns(DoubtfulResult, match="round-off floor"):
        ev = gs.evaluate(standing_wave(), 0.0)
    assert ev.P2 == 0.0
    assert _no_warning(gs.evaluate, standing_wave(), 10.0).P2 > 1e-3


def test_ordinary_evaluations_warn_nothing():
    for lam in (0.0, 1.0, 1e4):
        _no_warning(gs.evaluate, travelling_wave(), lam)
        _no_warning(gs.evaluate, travelling_wave(), lam, method="fd")
        _no_warning(gs.evaluate, _random(gs.Basis(L=8, K=2), 3), lam)


# ---- each case of the API

@pytest.fixture(scope="module")
def continuum_1e12():
    return _no_warning(gs.continuum_optimum, 1e12)


def test_a_control_evaluated_far_from_its_lambda_is_doubtful(continuum_1e12):
    """The lambda = 1e12 continuum optimum at lambda = 5: its fit there (at_lambda) has an error
    estimate above the value; the warning names both lambdas and what to do instead."""
    with pytest.warns(DoubtfulResult, match=r"at lam = 5 .*found at lam = 1e\+12") as rec:
        ev = gs.evaluate(continuum_1e12.control, 5.0)
    assert len(rec) == 1
    assert ev.error_estimate * ev.amplitude > diagnostics.DOUBTFUL_FRACTION * abs(ev.P2)
    own = _no_warning(gs.evaluate, continuum_1e12.control, 1e12)     # exact at its own lambda
    assert abs(own.P2 - continuum_1e12.P2_discrete) <= 1e-9 * own.P2


def test_a_tolerance_not_met_is_doubtful():
    """continuum_optimum(1e12, tol=1e-9): refinement stops at the round-off floor of the forms
    (about 1e-7 relative): the gait comes back, at_floor set, and a DoubtfulResult names the
    tolerance and what is met."""
    with pytest.warns(DoubtfulResult, match=r"tolerance 1e-09.*tol >= ") as rec:
        g = gs.continuum_optimum(1e12, tol=1e-9)
    assert len(rec) == 1 and g.at_floor and g.error_estimate > 1e-9 * g.P2
    assert g.error_estimate < 1e-6 * g.P2


def test_the_full_model_at_its_floor_reports_zero():
    """mean_velocity(travelling wave, lam = 1e12, eps = 0.1): the computed <V> (-2.7e-13) is
    below its accuracy floor and has the wrong sign (the weak theory gives eps^2 P2 = 9.8e-35,
    eq. (27)): it is reported as 0 with a warning; the periodic state's own value shows the
    sign it would have had, and the floor covers the distance to the truth."""
    tw = travelling_wave()
    sol = full_model.periodic_state(tw, 1e12, 0.1)
    truth = 0.1**2 * _no_warning(gs.evaluate, tw, 1e12).P2
    assert abs(sol.mean_V - truth) <= sol.mean_V_floor
    with pytest.warns(DoubtfulResult, match="floor"):
        assert full_model.mean_velocity(tw, 1e12, 0.1) == 0.0
    V = _no_warning(full_model.mean_velocity, tw, 0.0, 0.05)     # above the floor: unchanged
    assert abs(V / 0.05**2 - gs.limits.P2_slow_turnover) < 1e-3


# ---- the command line

def _run(capsys, argv):
    rc = cli.main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_doubtful_exit_status_line_and_json(capsys):
    rc, out, err = _run(capsys, ["evaluate", "travelling_wave", "--lam", "1e300"])
    assert rc == cli.EXIT_DOUBTFUL == 5
    lines = [line for line in err.splitlines() if "doubtful" in line]
    assert len(lines) == 1 and lines[0].startswith("gaitsearch evaluate: doubtful: P2 is below")
    assert "Traceback" not in err and ".py:" not in err
    data = json.loads(out)
    assert data["P2"] == 0.0 and len(data["doubtful"]) == 1
    rc, out, err = _run(capsys, ["evaluate", "travelling_wave", "--lam", "1e300",
                                 "--accept-doubtful", "--quiet"])
    assert rc == 0 and "doubtful" not in err and "doubtful" not in json.loads(out)
    rc, out, err = _run(capsys, ["evaluate", "travelling_wave", "--lam", "1e300",
                                 "--accept-doubtful"])
    assert rc == 0 and "gaitsearch evaluate: warning: P2 is below" in err
    rc, out, err = _run(capsys, ["evaluate", "travelling_wave", "--lam", "10"])
    assert rc == 0 and "doubtful" not in err + out


def test_cli_a_gait_file_edited_after_it_was_written(capsys, tmp_path):
    """optimize writes a gait with its P2; one coefficient edited by hand: evaluate says the
    file's P2 and the computed one differ (exit 5); the file as written evaluates cleanly."""
    path = tmp_path / "g.json"
    assert cli.main(["optimize", "--lam", "10", "--out", str(path)]) == 0
    capsys.readouterr()
    rc, out, err = _run(capsys, ["evaluate", str(path)])
    assert rc == 0 and "doubtful" not in err
    d = json.loads(path.read_text())
    d["modes"][0][5] *= 1.3
    edited = tmp_path / "edited.json"
    edited.write_text(json.dumps(d))
    rc, out, err = _run(capsys, ["evaluate", str(edited)])
    assert rc == cli.EXIT_DOUBTFUL
    assert f"doubtful: {edited} records P2 = " in err and "edited or damaged" in err
    saved = d["metadata"]["result"]["P2"]
    assert json.loads(out)["P2"] != saved
    rc, out, err = _run(capsys, ["evaluate", str(edited), "--lam", "11"])   # another lambda
    assert rc == 0


def test_cli_force_replaces_an_output_of_another_request(capsys, tmp_path):
    path = tmp_path / "g.json"
    assert cli.main(["optimize", "--lam", "10", "--out", str(path)]) == 0
    rc, out, err = _run(capsys, ["optimize", "--lam", "20", "--out", str(path)])
    assert rc == cli.EXIT_USAGE and "pass --force" in err
    assert json.loads(path.read_text())["metadata"]["lam"] == 10.0
    rc, out, err = _run(capsys, ["optimize", "--lam", "20", "--out", str(path), "--force"])
    assert rc == 0 and json.loads(path.read_text())["metadata"]["lam"] == 20.0
    path.write_text("not a gait")                       # unreadable: replaced with --force
    assert cli.main(["optimize", "--lam", "20", "--out", str(path)]) == cli.EXIT_USAGE
    assert cli.main(["optimize", "--lam", "20", "--out", str(path), "--force"]) == 0

    seg = tmp_path / "c.json"
    assert cli.main(["continuum", "--lam", "10", "--out", str(seg)]) == 0
    assert cli.main(["continuum", "--lam", "20", "--out", str(seg)]) == cli.EXIT_USAGE
    assert cli.main(["continuum", "--lam", "20", "--out", str(seg), "--force"]) == 0
    assert json.loads(seg.read_text())["lam"] == 20.0

    folder = tmp_path / "s"
    base = ["search", "--lam", "10", "--n-samples", "300", "--keep", "2", "--out", str(folder)]
    assert cli.main(base) == 0
    other = base[:4] + ["400"] + base[5:]
    assert cli.main(other) == cli.EXIT_USAGE
    capsys.readouterr()
    rc, out, err = _run(capsys, other + ["--force"])
    assert rc == 0 and json.loads(out)["folder"] == "replaced"
    meta = json.loads((folder / "search.meta.json").read_text())
    assert meta["request"]["n_samples"] == 400
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "mine.txt").write_text("a user's file")
    bad = base[:-1] + [str(tmp_path / "x"), "--force"]
    assert cli.main(bad) == cli.EXIT_USAGE                  # never a folder of something else
    assert (tmp_path / "x" / "mine.txt").exists()


# ---- per thread: quiet() and collected()

def test_quiet_and_collected_are_each_threads_own():
    """A thread inside ``quiet()`` (or collecting) does not silence or capture another thread's
    doubt (a warnings filter would: it is the process's)."""
    import threading
    inside, done = threading.Event(), threading.Event()
    seen = {}

    def quiet_thread():
        with diagnostics.quiet(), diagnostics.collected() as doubts:
            inside.set()
            done.wait(30)
            seen["quiet"] = list(doubts)

    t = threading.Thread(target=quiet_thread)
    t.start()
    assert inside.wait(30)
    try:
        with diagnostics.collected() as doubts:
            assert gs.evaluate(travelling_wave(), 1e300).P2 == 0.0
            assert gs.evaluate(travelling_wave(), 1e300).P2 == 0.0     # the same doubt once
        with pytest.warns(DoubtfulResult, match="round-off floor"):
            gs.evaluate(travelling_wave(), 1e300)
        with warnings.catch_warnings():
            warnings.simplefilter("error", DoubtfulResult)
            with diagnostics.quiet():
                assert gs.evaluate(travelling_wave(), 1e300).P2 == 0.0
    finally:
        done.set()
        t.join(30)
    assert len(doubts) == 1 and "below the round-off floor" in doubts[0]
    assert seen["quiet"] == []


# ---- in sweeps: the doubtful column

DOUBT_SPEC = {"sweep": {"name": "doubts", "seed": 3}, "params": {"kind": "evaluate"},
              "grid": {"control": ["travelling_wave", "random"], "lam": [1.0, 1e300]}}


def test_a_sweeps_doubtful_results_are_a_column_whatever_runs_the_tasks(tmp_path):
    """A task's DoubtfulResult is its row's ``doubtful`` text (empty for a sound one) and one
    warning naming the task; the column is collected in the thread that runs the task, so the
    table is the same in this process, in two threads (tasks at once), in worker processes
    and on Dask."""
    import concurrent.futures as cf

    import distributed
    import pandas as pd

    from gaitsearch.sweep import sweep

    with pytest.warns(DoubtfulResult) as caught:
        sweep(DOUBT_SPEC, tmp_path / "serial", quiet=True)
    text = (tmp_path / "serial" / "results.csv").read_text()
    table = pd.read_csv(tmp_path / "serial" / "results.csv")
    doubtful = table["doubtful"].fillna("")
    tw = table["control"] == "travelling_wave"
    far, near = tw & (table["lam"] == 1e300), tw & (table["lam"] == 1.0)
    assert (table["P2"][far] == 0.0).all()                      # at the round-off floor
    assert doubtful[far].str.startswith("P2 is below the round-off floor").all()
    assert (doubtful[near] == "").all()
    messages = sorted(str(w.message) for w in caught)
    assert len(messages) == (doubtful != "").sum() >= 1
    assert all(m.startswith("task ") for m in messages)
    assert any("lam=1e+300" in m and "round-off floor" in m for m in messages)
    with cf.ThreadPoolExecutor(2) as threads, \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                     dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        for name, how in (("processes", {"workers": 2}), ("threads", {"executor": threads}),
                          ("dask", {"executor": client})):
            sweep(DOUBT_SPEC, tmp_path / name, quiet=True, **how)
            assert (tmp_path / name / "results.csv").read_text() == text, name
