"""The grid (Nt, cells) the full model uses by default, chosen from the control, lambda and a
tolerance on ``<V>`` (the resolution rule; measured by ``benchmarks/bench_full_model.py``,
``benchmarks/bench_full_model_continuum.py``, ``tests/test_full_model.py`` and
``tests/test_full_model_continuum.py``).

Cells.  The weak optima concentrate their actuation at the seam once the reaction-diffusion
length ``lam^-1/2`` is short (lambda >~ 10), in a layer no narrower than what the control's
highest mode L can draw: ``ell = 0.64 / L``, measured on the certified Fourier optima of
Basis(L=64), whose seam features have the width 0.01 at every lambda from 1e2 to 1e6 (grading
at ``ell = lam^-1/2 = 1e-3`` instead is 50 times worse at lambda = 1e6: the solution has no
feature the control does not draw, since the bulk is quasi-static, ``w ~ s + u``).  Where
``lam^-1/2 < 0.3`` and ``ell < 0.1`` the cells are graded
(:func:`gaitsearch.full_model.grid.graded`) with half of them in the layer (``A ell = 1/2``);
otherwise they are uniform.  The error of ``<V>`` is then ``~C_Y / N**2``
with ``C_Y = 20`` a bound on the gaits measured (at 634 cells, eps = 0.1: travelling wave at
lam = 0: 6.4; Fourier L = 64 optima, graded, lam = 1e2, 1e4, 1e6: 9.8, 1.4, 6.5), so ``N =
sqrt(C_Y / (tol / 2))``, at least 8 L (each mode l <= L needs 8 cells per wavelength in the
layer, 4 in the bulk of a graded grid) and even.

Segment controls.  A :class:`~gaitsearch.weak.segment.control.SegmentControl` (the continuum
optimum ``gs.continuum_optimum(lam).control``) has true edge layers: S = W - (W'' + lam U)/kappa
varies on the scale ``|kappa|^-1/2 = (lam^2 + omega^2)^-1/4`` (its own mesh is graded down to 0.3
times that), with ``f1 ~ lam^(1/4)`` at the edge.  Its cells are graded at every lambda with
``ell = 3 |kappa|^-1/2`` (at the larger of the control's and the solve's lambda) and ``A ell =
1/2``.  Measured at the continuum optima, eps = 0.1 (``benchmarks/bench_full_model_continuum.py``;
graded families of 64 .. 1024 cells, orders 1.96-2.01): ``err * N**2`` = 7.3 (lam = 0), 7.1 (3),
6.9 (10), 7.6 (30), 10.4 (1e2), 13.1 (300), 14.2 (1e3), 14.8 (1e4), 14.8 (1e6); grading at ``ell =
lam^-1/2`` instead is erratic (orders 0.5-4 at lam = 1e6: the control's layer reaches ~10
lam^-1/2), at ``10 lam^-1/2`` ten times worse (144), and uniform cells at lam = 300 are 3.5
times worse (45).  The same ``C_Y = 20`` bound then gives the cells.

Steps.  The stepper, ESDIRK4 (:data:`~gaitsearch.full_model.semidiscrete.ESDIRK4_A`: explicit
first stage, stage order 2), is fourth order in dt where the reaction is not stiff over a
step, and where it is (``x = lam dt`` above ~0.1) its order drops (order reduction) only to
about 3 for ``<V>`` and 2 for the cost (towards its stage order plus one and its stage order;
SDIRK4, stage order 1, drops to about 2.6 and 1.25).  The steps per
harmonic ``n = Nt / K`` are the fewest (at least 12) for which the error model

    E(n) = C_4 / n**4 + min(C_MID x**1.5, C_STIFF) / (n**2 s),

with ``s = lam T`` and ``x = lam dt = s / n``, is at most ``tol / 2`` (the other half is the
cells'), found by bisection (:func:`time_error_model`, :func:`steps_per_harmonic`).  It bounds
the time errors of both ``<V>`` and the cost C (the cost's chemical part in the form of
:meth:`~gaitsearch.full_model.semidiscrete.SemiDiscretisation.cost`).  Measured against 3072 K
steps (``benchmarks/bench_full_model_stepper.py --rule`` and its default run; continuum optima
at eps = 0.1 and 1, certified optima of Basis(L=8) at 1 and of Basis(L=4, K=2) at 0.5, Fourier
L = 64 optima and the travelling wave at 0.1; 634 cells; lambda = 0, 1, 10, 1e2, 1e3, 1e4,
1e5, 1e6; n = 12 .. 384; the reference within 2.2e-12 of ESDIRK4 on half its steps and 2e-7 of
SDIRK4 on as many), with E the larger of the two relative errors: at lam = 0 and 1, ``E n**4``
= 2.4-2.8 (order 4.00; the K = 2 gait 0.17 per harmonic), at lam = 10 up to 5.1, and at the
coarse end of the stiff range (n <= 24, x > 12) up to 6.9 (Basis(L=8), eps = 1, lam = 1e4:
the transport at eps = 1, which the reaction does not damp), hence the undamped ``C_4 = 8``;
what exceeds that term, times ``n**2 s``, is at most 0.28 ``x**1.5`` for x up to 12 (continuum
optima at eps = 0.1, lam = 1e3 and 1e4: the cost, order ~3 there; 0.08-0.3 for every K = 1
gait from lam = 1e2 to 1e4) and at most 12.0 beyond (continuum optimum, lam = 1e5, eps = 0.1,
n = 384; about 13 ``/ (n**2 s)`` is the cost's measured error at lam = 1e5 and 1e6 from n = 96
on: order 2, and 66 ``/ (n**3 s)`` that of <V>: order 3), hence ``C_MID = 0.3``, ``C_STIFF =
13`` (envelopes: every measured error is at most 0.95 of the model).  At the default ``tol =
1e-4`` that is 20 steps per harmonic at lam = 0, 21 at 1, 22 at 10, 23 at 1e2, 28 at 1e3, 23
at 1e4, 21 at 1e5 and 1e6 (SDIRK4's rule, ``E = 10 / (n**4 (1 + s)) + min(2.5 x**1.6, 26
x**0.25) / (n s)``, gave 22 at lam = 0, 72 at 10, 122 at 1e2, 207 at 1e3, 352 at 1e4, 113 at
1e5, 29 at 1e6).  At equal error ESDIRK4 takes 5 to 10 times fewer steps than SDIRK4 from
lambda = 10 to 1e4 (at 5e-5 on <V>: 13 against 65 at lam = 10, 15 against 101 at 1e2, 13
against 133 at 1e3, 12 against 77 to 124 at 1e4), about as many at lam = 0 (15 against 17) and
at 1e6 (both 12), at 1.0-1.1 times SDIRK4's CPU time per step (one explicit stage more).

Large amplitude.  These constants hold while the density varies little; at large eps the
density's log range ``D = log(rho_max / rho_min)`` grows about linearly in eps (0.43 eps at the
certified ansatz optimum ``gs.optimize(Basis(), 0)``, lambda = 0) and its troughs sharpen in
time.  Measured there with SDIRK4 at 48 steps (against 480, both on 63246 uniform cells): time
error of ``<V>`` 6.8e-7 at D = 0.34 (eps = 1), 4.9e-6 at D = 3.2 (eps = 8), 3.3e-5 at D = 6.9
(eps = 16), 2.1e-4 at D = 14 (eps = 32; 1.2e-5 at 96 steps: fourth order), i.e. the
small-amplitude value times ``(D / 1.56)**2.6``; the cell error at 634 cells stays 1.6e-5 to
2.2e-5 over the same range.  ESDIRK4 on 2536 cells (48 against 480 steps; SDIRK4 there within
1% of the values above): 4.5e-7, 7.8e-7, 1.2e-5, 1.5e-4 at the same D (8.5e-6 at 96 steps),
327 times its small-amplitude value at D = 14 against the factor's 306, and within the model
(``C_4 = 8`` is 3.3 times its ``E n**4`` at lambda = 0: 4.6e-4 modelled at D = 14).  So the model's steps are multiplied by :func:`time_sharpness` ``**(1/4)``, ``max(1, (D /
1.5)**2.6)**(1/4)``.  That holds where the time error is fourth order; in the stiff regime the
order is lower and the growth with D differs from gait to gait (continuum optima on those
steps, against 4 times as many: lambda = 1e6, eps = 2.4, D = 5.6: 3.3e-4 off; lambda = 1e4,
eps = 7.5, D = 8.3: 1.3e-6), so no a-priori factor fits both.  D is known only after a solve:
:func:`gaitsearch.full_model.periodic_state` solves on the default grid and, where D exceeds
1.5, :func:`gaitsearch.full_model.solver.resolve_steps` solves again on
``default_steps(ctrl, lam, tol, log_range=D)`` and then doubles the steps until ``<V>`` and
the cost change by at most ``tol / 2`` relative (step doubling: the finer solution is kept,
its error at most that change where the order is at least 1).
"""
from __future__ import annotations

import math

from gaitsearch.checks import nonnegative_lam, positive_number
from gaitsearch.full_model import drive
from gaitsearch.full_model.grid import graded, uniform

C_Y = 20.0
SEGMENT_LAYER = 3.0
LAYER_PER_MODE = 0.64
GRADED_BELOW = 0.1
GRADED_REACH = 0.3
DEFAULT_TOL = 1e-4                # the tolerance on <V> of the default grid
C_4, C_MID, C_STIFF = 8.0, 0.3, 13.0
MID_POWER = 1.5
MIN_STEPS = 12
SHARP_RANGE = 1.5
SHARP_POWER = 2.6


def layer_width(ctrl, lam) -> float:
    """The width ell of the seam layer to grade for; infinity for none (uniform cells).

    A Fourier control: ``0.64 / L`` where its actuation concentrates at the seam (``lam^-1/2 <
    0.3``) and that is below 0.1.  A SegmentControl: ``3 |kappa|^-1/2`` (kappa = i omega +
    lambda, at the larger of the control's own lambda and the solve's; at most 0.48), at every
    lambda (module docstring, "Segment controls")."""
    lam = nonnegative_lam(lam)
    L = drive.fourier_modes(ctrl)
    if L is None:
        return SEGMENT_LAYER * kappa_length(max(ctrl.lam, lam), ctrl.omega)
    if lam * GRADED_REACH**2 <= 1.0 or LAYER_PER_MODE / max(L, 1) >= GRADED_BELOW:
        return math.inf
    return LAYER_PER_MODE / max(L, 1)


def kappa_length(lam, omega) -> float:
    """``|kappa|^-1/2 = (lam^2 + omega^2)^-1/4``: the reaction-diffusion length of eq. (21) at
    the first harmonic, the width of the weak optima's edge layer."""
    return (lam * lam + omega * omega) ** -0.25


def default_cells(ctrl, lam=0.0, tol=DEFAULT_TOL):
    """The cells of :func:`default_grid`."""
    tol = positive_number("tol", tol)
    L = drive.fourier_modes(ctrl) or 1
    N = max(8 * L, math.ceil(math.sqrt(C_Y / (tol / 2))))
    N += N % 2
    ell = layer_width(ctrl, lam)
    if math.isinf(ell):
        return uniform(N)
    return graded(N, ell, 0.5 / ell)


def time_sharpness(log_range) -> float:
    """The factor on the time error of ``<V>`` for a density of log range ``D = log(rho_max /
    rho_min)``: ``max(1, (D / 1.5)**2.6)`` (module docstring, "Large amplitude")."""
    if not (math.isfinite(log_range) and log_range >= 0):
        raise ValueError(f"log_range must be finite and >= 0, got {log_range!r}")
    return max(1.0, (log_range / SHARP_RANGE) ** SHARP_POWER)


def time_error_model(stiffness, n) -> float:
    """The modelled relative time error of ``<V>`` and the cost on ``n`` ESDIRK4 steps per
    harmonic at the stiffness ``s = lam T`` (module docstring, "Steps"): ``C_4 / n**4 +
    min(C_MID x**1.5, C_STIFF) / (n**2 s)`` with ``x = s / n``."""
    err = C_4 / n**4
    if stiffness > 0:
        x = stiffness / n
        err += min(C_MID * x**MID_POWER, C_STIFF) / (n * n * stiffness)
    return err


def steps_per_harmonic(stiffness, budget) -> int:
    """The fewest steps per harmonic, at least MIN_STEPS, with :func:`time_error_model` at most
    ``budget`` (the model decreases in n: bisection on the integers)."""
    lo, hi = MIN_STEPS - 1, MIN_STEPS
    while time_error_model(stiffness, hi) > budget:
        lo, hi = hi, 2 * hi
    while hi - lo > 1:                 # error(lo) > budget >= error(hi), or lo below MIN_STEPS
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if time_error_model(stiffness, mid) > budget else (lo, mid)
    return hi


def default_steps(ctrl, lam=0.0, tol=DEFAULT_TOL, log_range=0.0) -> int:
    """The steps per period of :func:`default_grid`: per harmonic the fewest with the modelled
    time error at most ``tol / 2`` (:func:`steps_per_harmonic`); ``log_range`` is the density's
    ``log(rho_max / rho_min)`` where known (more steps where it exceeds 1.5)."""
    lam, tol = nonnegative_lam(lam), positive_number("tol", tol)
    per = steps_per_harmonic(lam * float(ctrl.period), tol / 2)
    return int(math.ceil(per * drive.harmonics(ctrl) * time_sharpness(log_range) ** 0.25))


def default_grid(ctrl, lam=0.0, tol=DEFAULT_TOL, log_range=0.0):
    """``(Nt, cells)`` for ``<V>`` within about ``tol`` relative of its grid limit (module
    docstring): cells graded towards the seam where the control and lambda make a layer
    narrower than 0.1, about ``sqrt(40 / tol)`` of them (at least 8 L), and the steps per period
    that an error model of ESDIRK4 in the stiffness ``lam T`` gives for ``tol / 2``, more where
    the density's log range ``log_range = log(rho_max / rho_min)`` (known after a solve)
    exceeds 1.5.  A SegmentControl's
    cells are graded to ``3 |kappa|^-1/2`` at every lambda (module docstring)."""
    return default_steps(ctrl, lam, tol, log_range), default_cells(ctrl, lam, tol)
