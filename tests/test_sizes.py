"""Every size a user can ask for is estimated before it is allocated, and work over the memory
budget is refused at once with its estimate and the knob to turn."""
from __future__ import annotations

import numpy as np
import pytest

import gaitsearch as gs
from gaitsearch import cli, full_model, memory
from gaitsearch.weak.segment.forms import SegmentDiscretisation, default_mesh


@pytest.fixture
def small_budget():
    with memory.budget_limit("1G"):
        yield


@pytest.mark.parametrize("K", [64, 10**6])
def test_continuum_with_many_harmonics_is_refused_at_once(small_budget, K):
    with pytest.raises(memory.MemoryBudgetError, match=rf"K = {K}, refined up to p_max = 14.*"
                                                       "use a smaller K or p_max"):
        gs.continuum_optimum(100.0, K=K)


def test_the_continuum_estimate_is_of_its_finest_level(small_budget):
    """The refinement may reach p_max: the estimate is that of the forms of degree p_max, so a
    lower p_max makes the same K fit."""
    D = SegmentDiscretisation(default_mesh(100.0), 14)
    assert memory.segment_bytes(2 * 8 * D.n) > memory.budget()
    with pytest.raises(memory.MemoryBudgetError):
        gs.continuum_optimum(100.0, K=8)
    D = SegmentDiscretisation(default_mesh(100.0), 5)
    assert memory.segment_bytes(2 * 8 * D.n) < memory.budget()


@pytest.mark.parametrize("basis", [lambda: gs.SegmentBasis(p=40, K=8),
                                   lambda: gs.SegmentBasis(p=6, mesh=np.linspace(0, 0.5, 10**5))],
                         ids=["p=40", "1e5 nodes"])
def test_a_segment_basis_too_large_is_refused(small_budget, basis):
    with pytest.raises(memory.MemoryBudgetError, match="use a smaller p, K or mesh"):
        gs.optimize(basis(), 100.0)


@pytest.mark.parametrize("grid", [(10**6 + 1, 8), (101, 10**12)])
def test_a_full_model_grid_too_large_is_refused(small_budget, grid):
    """Refused before anything of that size is made (the mesh of degree 1e12 included)."""
    with pytest.raises(memory.MemoryBudgetError, match=rf"Nt = {grid[0]} time points and "
                                                       rf"degree p = {grid[1]} on 4 elements"
                                                       r".*coarser grid"):
        full_model.periodic_state(gs.limits.travelling_wave(), 1.0, 0.1, grid=grid)


def test_the_command_line_says_the_estimate(capsys, tmp_path):
    rc = cli.main(["continuum", "--lam", "100", "--K", "100000", "--out",
                   str(tmp_path / "c.json")])
    err = capsys.readouterr().err
    assert rc == cli.EXIT_USAGE and err.count("\n") == 1
    assert err.startswith("gaitsearch continuum: error: the continuum optimum with K = 100000")
    assert "over the memory budget" in err and not (tmp_path / "c.json").exists()


@pytest.mark.parametrize("basis", [dict(L=10**9), dict(K=10**9), dict(L=10**7, K=3),
                                   dict(L=10**8, fields="u", u_mean=True)])
def test_a_basis_too_large_is_refused_before_its_table_is_made(small_budget, basis):
    """A Basis's size is counted, not listed; its coefficient table (and so anything that
    uses the basis: evaluate, the limit protocols, optimize) is refused at once."""
    b = gs.Basis(**basis)
    with pytest.raises(memory.MemoryBudgetError, match=rf"the coefficient table of .*\({b.size} "
                                                       r"coefficients\).*use a smaller L or K"):
        b.index_arrays
    with pytest.raises(memory.MemoryBudgetError, match="coefficient table"):
        gs.evaluate(gs.limits.travelling_wave(b), 1.0)


@pytest.mark.parametrize("basis", [dict(L=3), dict(L=2, K=3, fields="u"),
                                   dict(L=0, u_mean=True), dict(L=4, K=2, u_mean=True),
                                   dict(L=1, fields="s")])
def test_the_counted_size_is_the_tables(basis):
    b = gs.Basis(**basis)
    assert b.size == len(b._table) == len(b.labels)


def test_a_segment_degree_above_its_range_is_a_parameter_error():
    """Degrees above P_MAX lose accuracy to round-off (measured: P_MAX's docstring): refused
    by name, at once, for any p (p = 1e9 once spent minutes listing knots)."""
    from gaitsearch.weak.segment.basis import P_MAX
    for p in (P_MAX + 1, 10**9):
        with pytest.raises(ValueError, match=rf"^p must be <= {P_MAX} \(degrees above"):
            gs.SegmentBasis(p=p)
    assert gs.SegmentBasis(p=P_MAX).p == P_MAX
    with pytest.raises(ValueError, match=rf"^p_max must be <= {P_MAX}"):
        gs.continuum_optimum(100.0, p_max=P_MAX + 1)
    with pytest.raises(ValueError, match=r"^p_max must be >= 20, got 14"):
        gs.continuum_optimum(100.0, p_start=20)


def test_spline_sizes_are_counted_without_their_knots():
    from gaitsearch.weak.segment.splines import SplineSpace
    nodes = np.linspace(0.0, 0.5, 7)
    for degree, smooth in ((3, 2), (6, 0), (14, 2), (40, 2)):
        space = SplineSpace(nodes, degree, smooth)
        assert space.size == space.knots.size - degree - 1


def test_a_continuum_mesh_too_fine_is_refused_at_once(small_budget):
    """10^7 half-mesh nodes: the estimate is counted from the mesh, nothing of its size made."""
    with pytest.raises(memory.MemoryBudgetError, match="on 10000000 half-mesh nodes"):
        gs.continuum_optimum(100.0, dnodes=np.linspace(0.0, 0.5, 10**7))


def test_a_sweep_grid_too_large_is_refused_before_its_tasks_are_listed(small_budget, capsys,
                                                                         tmp_path):
    """10^4 x 10^4 grid points: refused when the spec is read (listing them took minutes)."""
    from gaitsearch.sweep.spec import load_spec
    spec = {"params": {"kind": "evaluate", "control": "travelling_wave"},
            "grid": {"lam": [float(x) for x in range(10**4)], "L": list(range(1, 10**4 + 1))}}
    with pytest.raises(memory.MemoryBudgetError, match=r"a sweep of 100000000 tasks would need "
                                                       r"about .*use a smaller grid"):
        load_spec(spec)
    path = tmp_path / "big.toml"
    path.write_text(f"[params]\nkind = 'evaluate'\ncontrol = 'travelling_wave'\n[grid]\n"
                    f"lam = {list(range(10**4))}\nL = {list(range(1, 10**4 + 1))}\n")
    rc = cli.main(["sweep", str(path), "--out", str(tmp_path / "w"), "--dry-run"])
    err = capsys.readouterr().err
    assert rc == cli.EXIT_USAGE and "a sweep of 100000000 tasks" in err and err.count("\n") == 1


def test_a_sweep_task_too_large_is_refused_when_the_spec_is_read(small_budget, capsys, tmp_path):
    """Under a 1 GB budget: an optimize task on Basis(L=2000) (16000 coefficients: its dense
    forms 2 GB) and an evaluate task on L = 10^7 (its coefficient table 32 GB) are refused
    with the task named, before anything runs; an evaluate task on L = 2000 (no forms) is not."""
    from gaitsearch.sweep.spec import load_spec
    assert gs.Basis(L=2000).size == 16000
    with pytest.raises(memory.MemoryBudgetError,
                       match=r"grid, task 0 \(L = 2000, K = 1\): the quadratic forms"):
        load_spec({"grid": {"kind": "optimize", "lam": 1.0, "L": 2000}})
    with pytest.raises(memory.MemoryBudgetError, match=r"task 0 \(L = 10000000, K = 1\): the "
                                                       r"coefficient table"):
        load_spec({"grid": {"kind": "evaluate", "control": "travelling_wave", "lam": 1.0,
                            "L": 10**7}})
    assert len(load_spec({"grid": {"kind": "evaluate", "control": "travelling_wave",
                                   "lam": 1.0, "L": 2000}}).tasks) == 1
    path = tmp_path / "big.toml"
    path.write_text("[grid]\nkind = 'optimize'\nlam = [1.0, 2.0]\nL = 2000\n")
    rc = cli.main(["sweep", str(path), "--out", str(tmp_path / "w")])
    err = capsys.readouterr().err
    assert rc == cli.EXIT_USAGE and "the quadratic forms of 16000" in err and err.count("\n") == 1
    assert not (tmp_path / "w").exists()
