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

In ``q = log r`` eq. (1) is docs/paper-notes.md, note 7,
``d_t q = d_yy w + d_y q (d_y w + V) + lam (e^{-2q} - e^{-q} + u e^{-q})``; the flux form (1) is
the one discretised, because it conserves the mass ``mean(r)`` exactly at lam = 0.  Linearised
about r = 1 (``q = eps q1``, ``w1 = s1 + q1``), (1) gives ``d_t q1 = d_yy w1 + lam (u1 - q1)``, i.e.
eq. (21) ``d_t w1 - d_yy w1 + lam w1 = d_t s1 + lam (s1 + u1)``, and at second order eq.
(25) with ``s2 = u2 = 0``; ``tests/test_full_model.py`` checks the first statement on
the discrete right-hand side and the consequence ``<V>/eps**2 -> P2`` on the solutions.

At lam = 0 eq. (1) is homogeneous of degree one in r (a constant factor only shifts w), so the
periodic states form a one-parameter family indexed by the mass and ``<V>`` does not depend on
it; the solver starts from ``rho = rho_tilde`` (mass 1) and keeps the mass fixed.  At lam = 0 the
mean velocity is also a bulk integral, ``<V> = <mean(r f)> / mean(r)`` (integrate ``y`` times (1)
over the body), which the tests use as an independent check of the seam formula (2).

Discretisation
--------------
*Space*: finite volumes on cells with the seam a face (:mod:`~gaitsearch.full_model.grid`):
uniform, or graded towards the seam by an equidistributed exponential monitor (a smooth map of
uniform cells), with widths ``hc_j`` and centre distances ``dc_j``.  The flux on the face between
cells j and j+1 is the Scharfetter-Gummel flux ``J = (B(-x) r_{j+1} - B(x) r_j) / dc_j``,
``x = s_{j+1} - s_j + V dc_j``, ``B(x) = x / (e^x - 1)``: second order in the cell width, exact
on the discrete equilibria ``r ~ exp(-s - V y)``, and a monotone (M-matrix) scheme, so implicit
steps keep r > 0.  Zero flux on the seam face gives ``V = -(w_0 - w_{N-1}) / dc_{N-1}``
exactly, the centred (second-order) form of (2).  The unknown is the deviation ``v = r - 1``
(:mod:`~gaitsearch.full_model.kernels`), so round-off is relative to eps.  The
semi-discretisation is an ODE for v alone, with a Jacobian that is tridiagonal plus the two
columns through which v_0 and v_{N-1} set V (a rank-one term).

*Time*: ``Nt`` fixed steps per period of the 6-stage, order-4, L-stable, stiffly accurate
ESDIRK of Kennedy & Carpenter (ARK4(3)6L[2]SA's implicit part, gamma = 1/4: an explicit first
stage and five implicit ones; ``ESDIRK4_A``), stable for any lam and any cell width.  Its stage
order 2 keeps the error small where the reaction is stiff over a step (``lam dt`` from ~1 to
~1e4), where the 5-stage SDIRK4 of Hairer & Wanner (stage order 1; ``SDIRK4_A``,
selectable by ``periodic_state(..., tableau=SDIRK4_A)``) loses its order: 5 to
10 times fewer steps at the same error from lambda = 10 to 1e4, at the same cost per step
(``benchmarks/bench_full_model_stepper.py``).  The implicit stages are solved
by simplified Newton (the Newton matrix ``I - gamma dt J`` factored once per step, refreshed
when the iteration slows), each iteration a tridiagonal (Thomas) solve and the Sherman-Morrison
formula for the rank-one V term: O(Ny) work.  Implicit stage slopes are taken from the stage
equations, so no 1/h^2 amplification of round-off reaches the state, and the mass is conserved
at lam = 0 to the Newton residual.

*Periodic state* (:mod:`~gaitsearch.full_model.solver`): the period map ``v -> Phi(v)`` is
iterated from ``v = 0`` with Anderson acceleration (depth 3; it removes the slowly decaying
uniform mode, rate lam) until ``max |Phi(v) - v| <= tol * eps**2`` (default ``tol = 1e-9``) or
the defect stagnates at round-off (scale-aware: relative to max |v|).  ``<V>`` is the mean of V
over the Nt step points of the last period (spectrally accurate for a periodic V).

*Resolution* (:mod:`~gaitsearch.full_model.resolution`): :func:`default_grid` picks the cells
(graded where the control's actuation sits in a seam layer) and the steps (the fewest that an
error model of ESDIRK4 in the stiffness ``lam T`` allows for half the tolerance) from the
control, lambda and a tolerance: ``<V>`` and the cost within 1e-4 relative of their grid
limit, measured on the Fourier L = 64 optima at lambda = 1e2 .. 1e6 and the travelling wave
(``benchmarks/bench_full_model.py``, ``tests/test_full_model.py``), and on the continuum optima
(SegmentControls, graded to ``3 |kappa|^-1/2``) at 13 lambdas from 0 to 1e6
(``benchmarks/bench_full_model_continuum.py``, ``tests/test_full_model_continuum.py``).  At
large eps the density's log range sharpens it in time: :func:`periodic_state` on the default
grid adds steps for the log range it finds, solves again and doubles the steps until ``<V>``
and the cost settle (:func:`~gaitsearch.full_model.solver.resolve_steps`).

*Controls* (:mod:`~gaitsearch.full_model.drive`): a Control or a SegmentControl, sampled at
the cell centres (a SegmentControl by its own fields, from the centres' distance to the edge),
with the seam-face difference corrected for a jump of u1 at the edges (second order again).

*Gradients and the optimiser*: :func:`gradient` (:mod:`~gaitsearch.full_model.adjoint`) is
the discrete adjoint of the periodic state, the exact transpose of the ESDIRK4 steps'
linearisation with the adjoint's periodicity solved by Anderson-accelerated backward sweeps
(about 2.2 solves' time for 8 to 64 coefficients); ``method="tangent"``
(:mod:`~gaitsearch.full_model.sensitivity`) is the tangent-linear reference, one tangent per
coefficient.

*The spectral-element periodic state* (:mod:`~gaitsearch.full_model.periodic`): the same model
by Galerkin spectral elements on the control's own knots and Fourier collocation in time, the
periodic state solved directly by Newton-GMRES (:mod:`~gaitsearch.full_model.newton`), refined
until two levels agree to ``tol``; it converges exponentially (called with its ``tol``, 16 to
130 times faster than an independent Chebyshev-collocation reference at equal accuracy from
1e-4 to 1e-9 at eps = 0.5, ``benchmarks/bench_full_model_reference.py``), and its adjoint
(:mod:`~gaitsearch.full_model.periodic_adjoint`) is two linear solves whatever the number of
coefficients.  :func:`optimize` (:mod:`~gaitsearch.full_model.optimize`) runs on it: it
maximises the full model's <V> at fixed full-model cost and amplitude over a SegmentBasis (the
edge-resolving space; :func:`continuum_basis` gives the one that contains the continuum
optimum) or a Basis, from the weak optimum rescaled to that cost.  At large amplitude (a
density range of tens and more) its Newton solves cost far more than the time stepper's period
maps, which is why the finite-volume solver above stays the one behind :func:`periodic_state`.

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
from gaitsearch.full_model.grid import CellGrid, graded, uniform
from gaitsearch.full_model.resolution import default_grid
from gaitsearch.full_model.semidiscrete import (ESDIRK4_A, ESDIRK4_C, SDIRK4_A, SDIRK4_C,
                                                SemiDiscretisation)
from gaitsearch.full_model.control_space import continuum_basis
from gaitsearch.full_model.optimize import FullModelGait, optimize
from gaitsearch.full_model.sensitivity import Sensitivity, tangent_gradient
from gaitsearch.full_model.adjoint import adjoint_gradient, gradient
from gaitsearch.full_model.solver import (FullModelSolution, mean_velocity, periodic_state,
                                          weak_limit)

__all__ = ["mean_velocity", "periodic_state", "weak_limit", "default_grid", "FullModelSolution",
           "optimize", "FullModelGait", "continuum_basis", "gradient", "adjoint_gradient",
           "tangent_gradient", "Sensitivity",
           "SemiDiscretisation", "CellGrid", "graded", "uniform", "FullModelError",
           "DensityError", "DensityCollapseError", "DensityBlowUpError", "SolverError",
           "PeriodicStateError", "SDIRK4_A", "SDIRK4_C", "ESDIRK4_A", "ESDIRK4_C"]

from gaitsearch._lazy import submodules as _submodules  # noqa: E402

__getattr__ = _submodules(__name__)
