"""The full nonlinear model (eqs. (12), (13)) at finite actuation amplitude.

Everything else in gaitsearch uses the weak-actuation expansion (eqs. (19), (21),
second_order_aver, perf_2).  This module solves the model that expansion came from, driven by
``s = eps * s1`` and ``u = eps * u1`` (``mu = u / rho_tilde``), so that ``<V> / eps**2`` can be
compared with P2 and the amplitude where the expansion fails can be found.

Equations
---------
Eq. model_nd with ``f = -d_y s`` and ``mu = u / rho_tilde`` reads, for ``r = rho / rho_tilde``,

    d_t r = d_y J + lam (1/r - 1 + u),      J = d_y r + r (d_y s + V),      (1)

with ``lam = 1 / (tau rho_tilde**2)`` (eq. (16)): dividing eq. (12) by rho_tilde,
``rho (f - V) - d_y rho = -rho_tilde J`` and ``(1/tau)(1/rho - 1/rho_tilde + mu) / rho_tilde =
lam (1/r - 1 + u)``.  The boundary conditions eq. (13) (rho equal at both edges, zero flux
``J = 0`` at both edges, which defines V) make it a problem on the circle y in [-1/2, 1/2)
(docs/paper-notes.md, note 5) with the crawler's edges at the seam y = +-1/2, where

    V(t) = -d_y w at the seam,    w = s + log r.                            (2)

Linearised about r = 1 (``r = 1 + eps r1``, ``w1 = s1 + r1``), (1) gives ``d_t r1 = d_yy w1 +
lam (u1 - r1)``, i.e. eq. (21) ``d_t w1 - d_yy w1 + lam w1 = d_t s1 + lam (s1 + u1)``, and at
second order eq. (25) with ``s2 = u2 = 0``: ``<V>/eps**2 -> P2`` as eps -> 0, which the tests
check against the weak solvers.

At lam = 0 eq. (1) is homogeneous of degree one in r (a constant factor only shifts w), so the
periodic states form a one-parameter family indexed by the mass and ``<V>`` does not depend on
it; the solver fixes the mass to 1 (``rho = rho_tilde`` on average).  At lam > 0 the mass is
fixed by the solvability condition ``<int (1/r - 1 + u) dy> = 0`` (integrate (1) over the body
and the period), which the solver imposes directly where the turnover is slow, so every lam in
[0, 1e12] converges; as lam -> 0+ the state tends to ``m`` times the lam = 0 one, ``m = <int dy
/ r>`` of that state (:mod:`~gaitsearch.full_model.newton`, "The density's scale").  At lam = 0 the mean
velocity is also a bulk integral, ``<V> = <mean(r f)> / mean(r)`` (integrate ``y`` times (1)
over the body), which the tests use as an independent check of the seam formula (2).

Discretisation
--------------
*Space* (:mod:`~gaitsearch.full_model.elements`, :mod:`~gaitsearch.full_model.galerkin`):
Galerkin spectral elements of degree p with Legendre-Gauss-Lobatto quadrature, on elements
whose ends are the control's own knots and the seam (:func:`~gaitsearch.full_model.elements.
mesh_for`: a SegmentControl's graded mesh, on which its S' jumps and its u1 jumps at the seam;
four equal elements for a Fourier Control).  The unknown is the deviation ``v = r - 1`` (so
round-off is relative to eps) in the flux form (1), which conserves the mass exactly at
lam = 0; ``l = log r`` is taken at the points, so the flux ``r (d_y w + V)`` is exact on the
equilibria ``r ~ exp(-s - V y)``.  The seam node belongs to the first and the last element,
and zero flux on each side by itself is the equation for V (eq. (2)).  The solution is smooth
inside every element, so the error falls exponentially in p.

*Time* (:mod:`~gaitsearch.full_model.newton`): Fourier collocation at ``Nt`` (odd) points of
the period: the periodic state is analytic in t, so the error falls exponentially in Nt too.

*Periodic state* (:mod:`~gaitsearch.full_model.newton`, :mod:`~gaitsearch.full_model.
precondition`, :mod:`~gaitsearch.full_model.sweep`, :mod:`~gaitsearch.full_model.krylov`): all
Nt N + Nt unknowns at once, by Newton's method with GMRES, preconditioned by the time-averaged
Jacobian (one complex system per frequency, condensed on the element ends) or, where the
density varies by a large factor over the period and the turnover is fast, by the periodic
implicit-Euler operator with every time point's Jacobian (two compiled sweeps over the
period); no time stepping and no transient to wait out, whatever the turnover rate.  Where
Newton fails from its start, the solve continues in eps: from zero through a quarter and a
half of it, from a start at another amplitude in geometric steps from that amplitude.

*Resolution* (:mod:`~gaitsearch.full_model.periodic`): levels ``(Nt, p)`` finer in both, each
solve started from the level before, until two successive levels agree to ``tol`` (default
1e-4 relative) on ``<V>`` and the cost; the finer is returned with that difference as its
``error_estimate`` (``benchmarks/bench_full_model_reference.py`` measures the true errors,
far below it, against an independent Chebyshev-collocation reference with its own time
integrator, ``tests/full_model_reference.py``).  At a large amplitude (a density range of
hundreds) the density is steep in the bulk, where the control's elements can be wide: there
the elements are cut where ``log r`` spreads by more than 1 over one
(:func:`~gaitsearch.full_model.periodic.steep_splits`), and Nt, which then limits the
accuracy, grows faster per level (``benchmarks/bench_full_model_amplitude.py``).  A state's
error in time and in space apart, on any grid: :func:`~gaitsearch.full_model.resolution.
resolution_errors` (a solve finer in t only and one finer in y only, from the state).

*Controls* (:mod:`~gaitsearch.full_model.nodal_drive`): a Control or a SegmentControl, its
complex harmonics of s1' and u1 at every element's own points (a SegmentControl by its own
spline evaluation, each element seeing its own piece), so the full model is driven by exactly
the control whose P2 the weak theory gives.

*Gradients and the optimiser*: :func:`gradient` (:mod:`~gaitsearch.full_model.
periodic_adjoint`) is the adjoint of the periodic Galerkin equations, one transposed GMRES
solve per functional (``<V>`` and the cost) whatever the number of coefficients, with respect
to a Control's coefficients, a SegmentControl's spline coefficients, or along any control
direction.  :func:`optimize` (:mod:`~gaitsearch.full_model.optimize`) maximises the full
model's <V> at fixed full-model cost and amplitude over a SegmentBasis (the edge-resolving
space; :func:`continuum_basis` gives the one that contains the continuum optimum) or a Basis,
from the weak optimum rescaled to that cost.

Examples
--------
>>> import gaitsearch as gs
>>> from gaitsearch import full_model
>>> tw = gs.limits.travelling_wave()
>>> P = full_model.mean_velocity(tw, 0.0, 0.05) / 0.05**2     # -> 1/(4 pi) = 0.0796
>>> abs(P - gs.limits.P2_slow_turnover) < 1e-3
True
"""
from gaitsearch.full_model.errors import (DensityBlowUpError, DensityCollapseError, DensityError,
                                          FullModelError, PeriodicStateError, SolverError)
from gaitsearch.full_model.elements import ElementMesh, mesh_for
from gaitsearch.full_model.periodic import (DEFAULT_TOL, FullModelSolution, mean_velocity,
                                            periodic_state, weak_limit)
from gaitsearch.full_model.periodic_adjoint import Sensitivity, gradient, solution_gradient
from gaitsearch.full_model.resolution import ResolutionErrors, resolution_errors
from gaitsearch.full_model.control_space import continuum_basis
from gaitsearch.full_model.optimize import FullModelGait, optimize

__all__ = ["mean_velocity", "periodic_state", "weak_limit", "FullModelSolution", "DEFAULT_TOL",
           "gradient", "solution_gradient", "Sensitivity", "resolution_errors",
           "ResolutionErrors", "optimize", "FullModelGait",
           "continuum_basis", "ElementMesh", "mesh_for", "FullModelError", "DensityError",
           "DensityCollapseError", "DensityBlowUpError", "SolverError", "PeriodicStateError"]

REMOVED = {
    "default_grid": "the resolution is chosen by periodic_state(tol=...); a fixed grid is "
                    "grid=(Nt, p)",
    "SemiDiscretisation": "the finite-volume semi-discretisation is gone: the periodic state "
                          "is solved in space and time at once (gaitsearch.full_model.newton)",
    "CellGrid": "the grid in y is the degree p on the control's elements (ElementMesh)",
    "graded": "the elements are the control's own knots (mesh_for)",
    "uniform": "the elements are the control's own knots (mesh_for)",
    "SDIRK4_A": "there is no time stepper (Fourier collocation in time)",
    "SDIRK4_C": "there is no time stepper (Fourier collocation in time)",
    "ESDIRK4_A": "there is no time stepper (Fourier collocation in time)",
    "ESDIRK4_C": "there is no time stepper (Fourier collocation in time)",
    "tangent_gradient": "the gradient is the adjoint's (gradient); Sensitivity.directional "
                        "gives a derivative along one direction",
    "adjoint_gradient": "use gradient",
}

from gaitsearch._lazy import submodules as _submodules  # noqa: E402

_submodule = _submodules(__name__)


def __getattr__(name):
    if name in REMOVED:
        raise AttributeError(f"gaitsearch.full_model.{name} belonged to the removed "
                             f"finite-volume solver: {REMOVED[name]}")
    return _submodule(name)
