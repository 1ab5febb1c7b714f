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


@pytest.mark.parametrize("basis", [lambda: gs.SegmentBasis(p=100, K=8),
                                   lambda: gs.SegmentBasis(p=6, mesh=np.linspace(0, 0.5, 10**5))],
                         ids=["p=100", "1e5 nodes"])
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
