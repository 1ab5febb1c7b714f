"""Certified optimal gaits in a control basis, and a local optimiser like the paper's.

The problem (section IV, eqs. (23), (27), (28)) in a basis with coefficients x is the
quadratically constrained quadratic programme

    maximise  P2 = x'Px   subject to   C2 = x'Cx = cost,   amplitude = x'Ax <= a,

with the forms of :mod:`gaitsearch.weak.forms`: A positive definite, C symmetric (positive
semi-definite for this model, singular at lam = 0, nearly singular at large lam; it is never
inverted) and P indefinite.  :func:`optimize` returns its global maximum together with a dual
bound that proves it (the paper's local optimiser, scipy's interior-point ``trust-constr`` from
random starts, is compared with it by ``experiments/paper_local_vs_certified.py``).

Why the dual bound is tight, and how the QCQP is solved: :mod:`gaitsearch.optimization.qcqp`.

Cost
----
Below 256 coefficients: one Cholesky factorisation of A, then extreme eigenpairs of n x n
matrices (LAPACK's subset driver), 3 to set up and 10 to 30 in the search for mu*.  From 256
coefficients, with the forms block-diagonal (:mod:`gaitsearch.linalg.blockdiag`): A factorised
and C whitened block by block, the search run on a subspace of products with P, and the bound
certified by one Cholesky factorisation (:mod:`gaitsearch.optimization.qcqp_blocks`): measured
0.37 (n = 512) and 0.10 (n = 2048) times one dense eigensolve of an n x n matrix, forms
included (benchmarks/bench_forms.py).  Dense linear algebra runs with one BLAS thread
(:mod:`gaitsearch.linalg.threads`).

Canonical phase
---------------
A time shift maps gaits onto gaits of equal P2, cost and amplitude, so optima come in circles.
The reported control is the representative in which a reference pair of coefficients has its
cosine coefficient positive and its sine partner zero: see
:func:`gaitsearch.controls.symmetry.canonical_phase`.
"""
from __future__ import annotations

import json
import math
import time as _time
from dataclasses import dataclass, field
from typing import Optional

import pandas as pd

from gaitsearch.checks import nonnegative_lam as check_lam
from gaitsearch.controls import waves
from gaitsearch.controls.basis import Basis
from gaitsearch.controls.control import Control
from gaitsearch.controls.coupling import Coupling, check_coupling, drive_matrix
from gaitsearch.controls.symmetry import canonical_phase
from gaitsearch.interrupts import interruptible
from gaitsearch.optimization.qcqp import FEASIBILITY_TOL, Infeasible, QCQPSolution, solve_qcqp
from gaitsearch.optimization.segment_optimum import (UnresolvedMesh, sequence_estimate,
                                                     space_optimum)
from gaitsearch.provenance import provenance
from gaitsearch.linalg.threads import single_threaded_blas
from gaitsearch.weak.coupled_forms import coupled_forms
from gaitsearch.weak.evaluation import evaluate
from gaitsearch.weak.forms import Forms, quadratic_forms
from gaitsearch.weak.result import Values
from gaitsearch.weak.segment.basis import SegmentBasis, canonical_coordinates

__all__ = ["Gait", "SegmentGait", "Infeasible", "QCQPSolution", "solve_qcqp", "optimize",
           "canonical_phase", "FEASIBILITY_TOL", "UnresolvedMesh"]


# --------------------------------------------------------------------------------------------
# the public optimiser
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Gait(Values):
    """A certified optimal gait of one basis at one lambda.

    Attributes
    ----------
    P2, C2_mech, C2_chem, amplitude : float
        Of ``control`` (eqs. (27), (23), (28)), from the quadratic forms.
    control : Control
        The optimum, in canonical phase (:func:`canonical_phase`).
    upper_bound : float
        Dual bound: no control of the basis with ``C2 = cost`` and amplitude within the bound
        has a larger P2.  ``upper_bound - P2`` is the certificate gap.
    lam, cost, amplitude_bound : float
        The problem: turnover ratio, imposed C2 and amplitude bound.
    basis : Basis
    mu, nu : float
        Multipliers: ``P - mu C - nu A`` is negative semidefinite, nu >= 0, and
        ``upper_bound = mu cost + nu amplitude_used``.
    amplitude_used : float
        The amplitude bound actually used (``amplitude_bound`` unless feasibility needed the
        1e-10 tolerance).
    case : str
        "amplitude active", "amplitude inactive" or "boundary".
    solver : str
        Which solver supplied the forms ("spectral", "fd", "fd+richardson").
    grid : tuple
        The forms' grid: ``(None, Ny)`` spectral (Ny: product grid), ``(Nt, Ny)`` FD.
    iterations : int
        Eigenvalue problems solved.
    seconds : float
        Wall time, forms included.
    coupling : Coupling or None
        The coupling of a coupled optimum (:mod:`gaitsearch.controls.coupling`): ``control``
        is then the (s1, u1) of one drive a.
    drive : Control or None
        For a coupled optimum in a Basis, the drive a, held as the ``s`` field of a control of
        :func:`~gaitsearch.controls.coupling.drive_basis` (``mu``, ``nu``, ``upper_bound`` and
        ``forms`` are those of the problem in its coefficients).
    """

    control: Control
    upper_bound: float
    lam: float
    basis: Basis
    cost: float
    amplitude_bound: float
    mu: float
    nu: float
    amplitude_used: float
    case: str
    solver: str
    grid: tuple
    iterations: int
    seconds: float = 0.0
    forms: Optional[Forms] = field(default=None, repr=False, compare=False)
    coupling: Optional[Coupling] = None
    drive: Optional[Control] = field(default=None, repr=False, compare=False)

    @property
    def amplitude_active(self) -> bool:
        """Whether the optimum uses the full amplitude bound (``case != "amplitude inactive"``)."""
        return self.case != "amplitude inactive"

    @property
    def gap(self) -> float:
        """Certificate gap ``upper_bound - P2``: round-off when the optimum is certified."""
        return self.upper_bound - self.P2

    @property
    def theta(self) -> float:
        """The order parameter of section VIII from the (k, l) = (1, 1) block of s1 (of u1 for a
        chemical-only basis or coupling)."""
        return waves.theta(self.control, field=_theta_field(self.basis.fields, self.coupling))

    def evaluate(self, method="spectral", **options):
        """Re-evaluate the control with :func:`gaitsearch.evaluate` (an independent check)."""
        return evaluate(self.control, self.lam, method=method, **options)

    def as_dict(self) -> dict:
        out = dict(lam=self.lam, P2=self.P2, upper_bound=self.upper_bound, gap=self.gap,
                   C2=self.C2, C2_mech=self.C2_mech, C2_chem=self.C2_chem,
                   amplitude=self.amplitude, mu=self.mu, nu=self.nu, case=self.case,
                   theta=self.theta)
        if self.coupling is not None:
            out.update(phi=self.coupling.phi, tau=self.coupling.tau)
        return out

    def to_frame(self) -> pd.DataFrame:
        """One-row DataFrame of :meth:`as_dict` with the coefficients as a JSON list
        (``coeffs``) and the basis (``basis``), as :func:`random_search` tables hold them."""
        return pd.DataFrame([{**self.as_dict(), "basis": self.control.basis.describe(),
                              "coeffs": json.dumps(self.control.coeffs.tolist())}])


def _theta_field(fields, coupling):
    """The field whose (1, 1) block gives theta: s1, unless the gait has none."""
    if coupling is not None:
        return "s" if coupling.mechanical != 0.0 else "u"
    return "s" if "s" in fields else "u"


@interruptible
@single_threaded_blas
def optimize(basis: Basis, lam, cost=0.5, amplitude=1.0, solver="spectral", tol=FEASIBILITY_TOL,
             canonical=True, coupling=None, **solver_options) -> Gait:
    """Certified global optimum of P2 at ``C2 = cost``, ``amplitude <= amplitude`` in ``basis``.

    Maximises P2 (eqs. (26), (27)) over the controls of ``basis`` subject to the
    cost C2 of eq. (23) equal to ``cost`` and the amplitude of eq. (28) at most
    ``amplitude``.  The problem is a QCQP in the coefficients (:mod:`gaitsearch.weak.forms`); its
    global maximum is found with a dual bound proving it (module docstring: the bound is tight
    for two quadratic constraints one of which is positive definite).

    Parameters
    ----------
    basis : Basis or SegmentBasis
        A SegmentBasis returns a :class:`SegmentGait` (its ``error_estimate`` is the distance to
        the continuum optimum estimated from the degrees p - 2, p - 1; ``rtol=`` raises
        :class:`UnresolvedMesh` when it exceeds ``rtol * P2``; ``estimate=False`` skips it:
        two more, smaller, solves); ``solver`` does not apply to it.
    lam : float >= 0
    cost : float > 0
        The imposed C2; the paper's value is C2^0 = 1/2 (section V).
    amplitude : float > 0
        Bound on ``<mean(f1**2 + u1**2)>``; the paper's value is 1 (eq. (28)).
    solver : {"spectral", "fd"}
        Which solver supplies the quadratic forms (:func:`gaitsearch.weak.forms.quadratic_forms`).
    tol : float
        Feasibility tolerance on the amplitude (default 1e-10, see the module docstring).
    canonical : bool
        Put the control in canonical phase (:func:`canonical_phase`).
    coupling : Coupling, optional
        Drive both controls by one field a (:class:`~gaitsearch.controls.coupling.Coupling`):
        the optimum over the coupled controls of the basis, i.e. over the drives a of
        :func:`~gaitsearch.controls.coupling.drive_basis` (a Basis: the forms pulled back to
        a, :mod:`gaitsearch.weak.coupled_forms`; it must have ``fields="su"``) or of the
        coupled segment space (a SegmentBasis, :mod:`gaitsearch.weak.segment.coupled`).
        ``gait.control`` is the (s1, u1) control, evaluated like any other.
    **solver_options
        Passed to the solver: for "fd", ``grid=(Nt, Ny)`` and ``richardson=``
        (:func:`gaitsearch.weak.forms.fd_forms`).

    Returns
    -------
    Gait

    Raises
    ------
    Infeasible
        When no control of the basis reaches the cost within the amplitude bound, e.g. the
        chemical-only ansatz below lambda of about 1/2 (docs/paper-notes.md, note 9) or at lam = 0
        (C2 = 0 identically: docs/paper-notes.md, note 6).  With FD forms at small lambda
        (below about 1e-2 for the ansatz, where the largest C2 at amplitude 1 exceeds 1/2 by
        only ~0.013 lambda^2) the truncation error can decide feasibility: the message says so,
        and ``tol=`` of the FD error's size lifts it.
        With a ``coupling`` the same holds of the coupled controls: the message names the
        largest C2 they reach at the amplitude bound (at lam = 0 every phi != 0 is short of
        amplitude/2, since u1 takes amplitude and drives nothing there).

    Examples
    --------
    >>> import gaitsearch as gs
    >>> g = gs.optimize(gs.Basis(), 0.0)
    >>> round(g.P2 * 4 * 3.141592653589793, 10), abs(g.gap) < 1e-14
    (1.0, True)
    """
    coupling = check_coupling(coupling)
    if isinstance(basis, SegmentBasis):
        if solver != "spectral":
            raise ValueError(f"solver={solver!r} does not apply to a SegmentBasis: its forms are "
                             "exact in its space (gaitsearch.weak.segment.forms)")
        return _optimize_segment(basis.coupled(coupling), lam, cost, amplitude, tol, canonical,
                                 **solver_options)
    if not isinstance(basis, Basis):
        raise TypeError("basis must be a gaitsearch.Basis or SegmentBasis, got "
                        f"{type(basis).__name__}")
    lam = check_lam(lam)
    t0 = _time.perf_counter()
    if coupling is None:
        F = quadratic_forms(basis, lam, solver=solver, **solver_options)
    else:                       # the forms pulled back to the drive's coefficients
        F = coupled_forms(basis, lam, coupling, solver=solver, **solver_options)
    try:
        sol = solve_qcqp(F.P, F.C, F.A, cost, amplitude, tol=tol)
    except Infeasible as exc:
        hint = ""
        if F.solver != "spectral" and exc.max_cost >= cost * (1 - 1e-4):
            hint = (f" (the {F.solver} forms on grid {F.grid} carry a discretisation error that "
                    "can exceed the feasibility tolerance this close to the boundary: pass a "
                    "larger tol= or use solver='spectral')")
        where = basis.describe() + ("" if coupling is None else f" {coupling.describe()}")
        raise Infeasible(f"{where} at lam = {lam:g}: {exc}{hint}", cost=exc.cost,
                         max_cost=exc.max_cost) from None
    x = Control(F.basis, sol.x)             # the control, or the drive of a coupled one
    if canonical:
        x = canonical_phase(x)
    ctrl = x if coupling is None else Control(basis, drive_matrix(basis, coupling) @ x.coeffs)
    v = F.values(x.coeffs)
    return Gait(P2=float(v["P2"]), C2_mech=float(v["C2_mech"]), C2_chem=float(v["C2_chem"]),
                amplitude=float(v["amplitude"]), control=ctrl, upper_bound=sol.upper_bound,
                lam=lam, basis=basis, cost=float(cost), amplitude_bound=float(amplitude),
                mu=sol.mu, nu=sol.nu, amplitude_used=sol.amplitude_used, case=sol.case,
                solver=F.solver, grid=F.grid, iterations=sol.iterations,
                seconds=_time.perf_counter() - t0, forms=F, coupling=coupling,
                drive=None if coupling is None else x)


@dataclass(frozen=True)
class SegmentGait(Gait):
    """A certified optimal gait of a :class:`~gaitsearch.weak.segment.basis.SegmentBasis`.

    The attributes of :class:`Gait` (``control`` a
    :class:`~gaitsearch.weak.segment.control.SegmentControl` at ``lam``, ``basis`` the
    SegmentBasis, ``solver = "segment"``, ``grid = (None, elements)``, ``forms`` in whitened
    coordinates), and

    Attributes
    ----------
    error_estimate : float
        Estimate of ``P2* - P2``, P2* the continuum optimum (absolute;
        :func:`gaitsearch.optimization.segment_optimum.sequence_estimate`); inf when the
        degrees p - 2, p - 1, p allow none.
    sequence : tuple of (p, P2)
        The optima of those degrees on the same mesh.
    """

    error_estimate: float = math.inf
    sequence: tuple = ()

    @property
    def theta(self) -> float:
        """Section VIII's theta of the (k, l) = (1, 1) block of s1 (of u1 for a chemistry-only
        coupling): the L2 projection on that Fourier block (:meth:`SegmentControl.to_control`,
        exact for any L)."""
        return waves.theta(self.control.to_control(1), field=_theta_field("su", self.coupling))

    def fourier(self, L: int) -> Control:
        """The L2 projection of the control on ``Basis(L, K, omega)``."""
        return self.control.to_control(L)

    def as_dict(self) -> dict:
        return {**super().as_dict(), "error_estimate": self.error_estimate}

    def to_frame(self) -> pd.DataFrame:
        """One-row DataFrame of :meth:`as_dict` with the basis and the spline coefficients
        (``coeffs``, JSON, :meth:`SegmentBasis.coefficients`), as segment search tables."""
        return pd.DataFrame([{**self.as_dict(), "basis": self.basis.describe(),
                              "coeffs": json.dumps(self.basis.coefficients(self.control))}])

    def save(self, path, metadata=None):
        """Write the control (:meth:`SegmentControl.save`) with lam, cost, amplitude (the
        bound), the basis, the result (:meth:`as_dict`), the provenance and the entries of
        ``metadata``; read back by :func:`gaitsearch.weak.segment.basis.load_gait`."""
        meta = {"lam": self.lam, "cost": self.cost, "amplitude": self.amplitude_bound,
                "basis": self.basis.to_dict(), **(metadata or {}),
                "result": {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                           for k, v in self.as_dict().items()},
                "provenance": provenance([])}
        return self.control.save(path, metadata=meta)


def _optimize_segment(basis, lam, cost, amplitude, tol, canonical, rtol=None, estimate=True):
    """:func:`optimize` on a SegmentBasis (``estimate=False`` skips the error estimate)."""
    lam = check_lam(lam)
    if rtol is not None and not (isinstance(rtol, (int, float)) and 0 < rtol < 1):
        raise ValueError(f"rtol must be a number in (0, 1), got {rtol!r}")
    t0 = _time.perf_counter()
    try:
        sol, _, vals, F = space_optimum(basis, lam, cost, amplitude, tol)
    except Infeasible as exc:
        hint = ("" if basis.coupling is not None else
                " (as lam -> 0 only controls near the l = 1 travelling modes reach C2 = "
                "amplitude/2; see 'Notes on the paper', note 9, in the documentation: raise p, "
                "e.g. p = 8 at lam = 1e-3, or use Basis(L=1) at lam = 0)")
        raise Infeasible(f"{basis.describe()} at lam = {lam:g}: {exc}{hint}", cost=exc.cost,
                         max_cost=exc.max_cost) from None
    x = canonical_coordinates(basis, lam, sol.x) if canonical else sol.x
    v = F.values(x)
    err, seq = (sequence_estimate(basis, lam, sol.value, cost, amplitude) if estimate
                else (math.inf, ()))
    if rtol is not None and not err <= rtol * abs(sol.value):
        raise UnresolvedMesh(
            f"{basis.describe()} does not resolve lam = {lam:g} at rtol = {rtol:g}: the "
            f"estimated distance to the continuum optimum is {err:.3g} on P2 = {sol.value:.6g} "
            f"(degrees {[q for q, _ in seq]}: {[f'{P:.8g}' for _, P in seq]}); raise p, use "
            "the default graded mesh (mesh=None) or gaitsearch.continuum_optimum")
    return SegmentGait(
        P2=float(v["P2"]), C2_mech=float(v["C2_mech"]), C2_chem=float(v["C2_chem"]),
        amplitude=float(v["amplitude"]), control=basis.control(lam, x),
        upper_bound=sol.upper_bound, lam=lam, basis=basis, cost=float(cost),
        amplitude_bound=float(amplitude), mu=sol.mu, nu=sol.nu,
        amplitude_used=sol.amplitude_used, case=sol.case, solver=F.solver, grid=F.grid,
        iterations=sol.iterations, seconds=_time.perf_counter() - t0, forms=F,
        coupling=basis.coupling, error_estimate=err, sequence=tuple(seq))
