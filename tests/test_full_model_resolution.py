"""The full model's separate errors in time and in space (gaitsearch.full_model.resolution)
against the independent reference of ``full_model_reference.py`` (Chebyshev collocation in
log density, scipy Radau in time: no code shared with the solver).

On each gait the state is solved on grids coarse in t only, coarse in y only, and coarse in
both; the true error (against the reference, whose own error is below 1e-7 relative here) must
be explained by the sum of the two parts to 20 %, and the part of the coarse direction must
dominate.  Measured (this test's grids): the sum is 0.98 to 1.03 times the true error, from
3e-8 to 2e-3.
"""
import numpy as np
import pytest

import full_model_reference as ref
import gaitsearch as gs
from gaitsearch import full_model as fm

#: (name, control, lam, eps, reference degree, Radau rtol)
GAITS = {
    "travelling wave": (lambda: gs.limits.travelling_wave(), 10.0, 1.0, 12, 1e-10),
    "continuum optimum 1e4": (lambda: gs.continuum_optimum(1e4).control, 1e4, 1.0, 12, 1e-10),
    "continuum optimum 1e6": (lambda: gs.continuum_optimum(1e6).control, 1e6, 1.0, 10, 1e-9),
}
#: (Nt, p) and the direction whose error dominates there (None: neither by 10x)
GRIDS = {
    "travelling wave": (((5, 12), "time"), ((21, 4), "space"), ((7, 6), "time")),
    "continuum optimum 1e4": (((7, 10), "time"), ((17, 4), "space"), ((13, 6), None)),
    "continuum optimum 1e6": (((9, 6), "time"), ((17, 4), "space"), ((13, 6), None)),
}


@pytest.fixture(scope="module")
def references():
    return {}


def _reference(references, name):
    if name not in references:
        make, lam, eps, n, rtol = GAITS[name]
        ctrl = make()
        references[name] = (ctrl, ref.periodic_state(ctrl, lam, eps, n=n, rtol=rtol))
    return references[name]


@pytest.mark.parametrize("name", sorted(GAITS))
def test_the_time_and_space_errors_add_up_to_the_error_against_the_reference(references, name):
    ctrl, want = _reference(references, name)
    _, lam, eps, _, _ = GAITS[name]
    for grid, dominant in GRIDS[name]:
        sol = fm.periodic_state(ctrl, lam, eps, grid=grid)
        err = fm.resolution_errors(sol)
        true = max(abs(sol.mean_V / want.mean_V - 1), abs(sol.cost / want.cost - 1))
        assert 0.8 * true <= err.total <= 1.25 * true, (name, grid, err, true)
        if dominant is not None:
            other = err.space if dominant == "time" else err.time
            assert err.dominant == dominant and 10 * other < err.total, (name, grid, err)
        for finer in (err.finer_in_time, err.finer_in_space):     # each finer in its own
            assert finer.eps == sol.eps and finer.lam == sol.lam   # direction only
        assert err.finer_in_time.grid[0] > sol.grid[0] and err.finer_in_time.mesh.p == sol.mesh.p
        assert (err.finer_in_space.grid[0] == sol.grid[0]
                and err.finer_in_space.mesh.p == sol.mesh.p + 4
                and err.finer_in_space.mesh.E == sol.mesh.E)


def test_a_tol_driven_state_is_checked_on_its_own_elements():
    """A state whose elements were cut keeps them: the finer grids are on the same elements."""
    ctrl = gs.continuum_optimum(1e4).control
    sol = None
    for eps in np.geomspace(0.5, 4.0, 6):
        sol = fm.periodic_state(ctrl, 1e4, eps, start=sol, rho_floor=1e-3, rho_ceiling=1e3)
    assert sol.mesh.E > fm.mesh_for(ctrl, 4, lam=1e4).E          # cut where steep
    err = fm.resolution_errors(sol, time_factor=1.5, degree_step=2, rho_floor=1e-3,
                               rho_ceiling=1e3)
    assert np.array_equal(err.finer_in_space.mesh.d_start, sol.mesh.d_start)
    assert err.finer_in_space.mesh.p == sol.mesh.p + 2
    Nt = sol.grid[0]
    assert err.finer_in_time.grid[0] in (round(1.5 * Nt) - 1, round(1.5 * Nt), round(1.5 * Nt) + 1)
    assert err.finer_in_time.grid[0] % 2 == 1
    assert err.total <= 10 * sol.error_estimate                   # the same size as the ladder's


def test_bad_arguments_are_refused():
    sol = fm.periodic_state(gs.limits.travelling_wave(), 1.0, 0.5, grid=(7, 6))
    with pytest.raises(ValueError, match="time_factor"):
        fm.resolution_errors(sol, time_factor=1.0)
    with pytest.raises(ValueError, match="degree_step"):
        fm.resolution_errors(sol, degree_step=0)
    with pytest.raises(ValueError, match="control"):
        fm.resolution_errors(object())
