"""Progress bars of the long operations (gaitsearch.progress): on stderr when asked, with the
stage and what it has reached; nothing with progress=False, and the result unchanged."""
from __future__ import annotations

import pytest

import gaitsearch as gs
from gaitsearch import cli, progress


@pytest.fixture
def no_delay(monkeypatch):
    monkeypatch.setattr(progress, "DELAY", 0.0)
    monkeypatch.setattr(progress, "MININTERVAL", 0.0)


def test_continuum_shows_its_levels_and_error(no_delay, capsys):
    shown = gs.continuum_optimum(100.0, progress=True)
    err = capsys.readouterr().err
    assert "continuum_optimum: refinement" in err and "error=" in err and "(tol 0.0001)" in err
    quiet = gs.continuum_optimum(100.0, progress=False)
    assert capsys.readouterr().err == ""
    assert quiet.P2 == shown.P2


def test_optimize_shows_its_stages(no_delay, capsys):
    """Basis(L=40): 320 coefficients, the large-problem QCQP (n >= 256): the forms' bands, the
    QCQP's steps with their residual and the certificate's blocks."""
    gait = gs.optimize(gs.Basis(L=40), 10.0, progress=True)
    err = capsys.readouterr().err
    for stage in ("optimize: forms", "optimize: QCQP", "residual=", "optimize: certificate"):
        assert stage in err
    assert gs.optimize(gs.Basis(L=40), 10.0, progress=False).P2 == gait.P2
    assert capsys.readouterr().err == ""


def test_nested_operations_share_one_bar(no_delay, capsys):
    """continuum_optimum at lam = 0 calls optimize: one bar, the outer one's."""
    gs.continuum_optimum(0.0, progress=True)
    assert "optimize" not in capsys.readouterr().err


def test_the_command_line_is_quiet_with_quiet(no_delay, capsys, tmp_path):
    """Under pytest stderr is no terminal: no bar by default; --quiet passes progress=False."""
    assert cli.main(["continuum", "--lam", "100", "--out", str(tmp_path / "c.json"),
                     "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_the_full_models_periodic_state_shows_its_levels_and_newton_steps(no_delay, capsys):
    """The travelling wave at lam = 10, eps = 0.3 (two resolution levels): each level with its
    grid, the second with the change against tol, and Newton's residual; nothing with
    progress=False, and the same state."""
    from gaitsearch import full_model
    ctrl = gs.limits.travelling_wave()
    shown = full_model.periodic_state(ctrl, 10.0, 0.3, progress=True)
    err = capsys.readouterr().err
    assert "full_model.periodic_state: level 1 (Nt = " in err and "residual=" in err
    assert len(shown.levels) >= 2 and "full_model.periodic_state: level 2 (Nt = " in err
    quiet = full_model.periodic_state(ctrl, 10.0, 0.3, progress=False)
    assert capsys.readouterr().err == ""
    assert quiet.mean_V == shown.mean_V


def test_a_nested_entry_point_counts_under_the_outer_stage(no_delay, capsys):
    """full_model.optimize's solves: the periodic state's Newton steps count on the outer bar,
    whose stage stays the outer operation's (not the inner one's resolution level)."""
    from gaitsearch import full_model

    @progress.reported("outer")
    def outer():
        progress.stage("my stage")
        return full_model.periodic_state(gs.limits.travelling_wave(), 10.0, 0.3)

    outer(progress=True)
    err = capsys.readouterr().err
    assert "outer: my stage" in err and "residual=" in err and "level" not in err


def test_steps_of_a_nested_entry_point_do_not_count_against_an_outer_total(no_delay, capsys):
    """Under an outer stage with a total, only the outer steps count (the estimate is theirs);
    the nested periodic state's Newton steps still show what they reached."""
    from gaitsearch import full_model

    @progress.reported("outer")
    def outer():
        progress.stage("rungs", total=2)
        for _ in range(2):
            full_model.periodic_state(gs.limits.travelling_wave(), 10.0, 0.3)
            progress.advance(rung="done")
        return progress._BAR[0].n, progress._BAR[0].total

    assert outer(progress=True) == (2, 2)
    err = capsys.readouterr().err
    assert "outer: rungs" in err and "residual=" in err and "2/2" in err


def test_the_full_model_optimum_counts_its_sqp_iterations(no_delay, capsys):
    """full_model.optimize: a stage of SQP iterations with max_iter as its total, each with its
    optimality; the result unchanged with progress=False."""
    from gaitsearch import full_model
    shown = full_model.optimize(gs.Basis(L=2), 10.0, 0.3, progress=True)
    err = capsys.readouterr().err
    assert "full_model.optimize: SQP iterations (at most)" in err and "optimality=" in err
    quiet = full_model.optimize(gs.Basis(L=2), 10.0, 0.3, progress=False)
    assert capsys.readouterr().err == ""
    assert quiet.mean_V == shown.mean_V


def test_no_terminal_no_bar_by_default(no_delay, capsys, monkeypatch):
    """progress=None on a stderr that is no terminal (pytest's capture): no bar is made at
    all (tqdm is never called), and the result is the one with a bar."""
    import tqdm

    made = []
    real = tqdm.tqdm
    monkeypatch.setattr(tqdm, "tqdm", lambda *a, **k: made.append(1) or real(*a, **k))
    quiet = gs.continuum_optimum(100.0)
    assert made == [] and capsys.readouterr().err == ""
    assert gs.continuum_optimum(100.0, progress=True).P2 == quiet.P2 and made == [1]


def test_terminal_rule_follows_tqdm():
    class Tty:
        def isatty(self):
            return True

    class Pipe:
        def isatty(self):
            return False

    class Closed:
        def isatty(self):
            raise ValueError("I/O operation on closed file")

    assert progress._terminal(Tty()) and progress._terminal(object())
    assert not progress._terminal(Pipe()) and not progress._terminal(Closed())
