"""The gradients of the full model's ``<V>`` and cost by the adjoint of the periodic Galerkin
equations (:mod:`~gaitsearch.full_model.newton`).

The periodic state is the solution X of ``R(X; theta) = 0`` (theta: the control data at the
element points, ``s'`` and ``u`` at every time point), and each functional is a function
``F(X; theta)`` (``<V> = mean V``; the cost, :func:`~gaitsearch.full_model.galerkin.
cost_terms`).  With the adjoint ``Lambda`` solving

    J^T Lambda = dF/dX        (J = dR/dX at the solution, the Newton matrix),

``dF/dtheta = partial F/partial theta - Lambda . partial R/partial theta``.  J^T is solved by
GMRES with the transpose of the Newton steps' preconditioner (the conjugate transposes of its
frequency blocks, :mod:`~gaitsearch.full_model.precondition`, or the sweeps run backwards,
:mod:`~gaitsearch.full_model.sweep`), the solution's own factorisation while it serves (the
rule of :mod:`~gaitsearch.full_model.newton`; else factored at the state): one linear solve
per functional,
no time stepping, whatever the number of coefficients.  The control data are time harmonics of
the control's amplitudes at the points (``s' = eps Re sum_k Sp_k e^{i k omega t}``, likewise u),
so ``dF = eps Re sum_k sum (dSp_k Zs_k + dU_k Zu_k)`` with ``Zs_k = sum_n (dF/ds'_n)
e^{i k omega t_n}`` (and Zu from u and d_t u): :class:`Sensitivity` holds Zs, Zu and contracts
them with a Fourier basis (:attr:`Sensitivity.grad_V`) or with any control direction
(:meth:`Sensitivity.directional`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitsearch.controls.control import Control
from gaitsearch.full_model import galerkin
from gaitsearch.full_model.errors import SolverError
from gaitsearch.full_model.krylov import gmres
from gaitsearch.full_model.newton import SpaceTime, serves
from gaitsearch.full_model.nodal_drive import node_harmonics, segment_synthesis
from gaitsearch.full_model.periodic import FullModelSolution, periodic_state
from gaitsearch.interrupts import interruptible
from gaitsearch.linalg.threads import single_threaded_blas

#: relative GMRES tolerance of the adjoint solves: the gradient is then exact to about it;
#: benchmarks/validate_full_model_gradient.py holds the gradient against finite differences
ADJOINT_TOL = 1e-10


@dataclass(frozen=True)
class Sensitivity:
    """``<V>`` and the full-model cost of a periodic state with their gradients.

    Attributes
    ----------
    solution : FullModelSolution
    fields : dict
        ``{"V": (Zs, Zu), "cost": (Zs, Zu)}``: per functional the complex (K, E, p + 1)
        sensitivities to the harmonic amplitudes of s1' and u1 at the element points (module
        docstring; eps included): ``dF = Re sum (dSp Zs + dU Zu)``.
    gmres_iterations : int
        GMRES iterations of the two adjoint solves.
    factorizations : int
        Preconditioner factorisations built: 0 where the solution's own served
        (:attr:`FullModelSolution.factorization`), else 1.
    """

    solution: FullModelSolution
    fields: dict
    gmres_iterations: int
    factorizations: int = 0

    def directional(self, direction, functional="V") -> float:
        """The derivative of ``<V>`` (or ``"cost"``) along a control direction (a Control or
        SegmentControl: the change of s1, u1 per unit of the parameter)."""
        Sp, U = node_harmonics(direction, self.solution.mesh)
        Zs, Zu = self.fields[functional]
        return float(np.real(np.sum(Sp * Zs) + np.sum(U * Zu)))

    def coefficient_gradient(self, functional="V") -> np.ndarray:
        """The gradient with respect to the control's own coefficients: ``ctrl.coeffs`` of a
        Fourier Control; of a SegmentControl the real vector ``[Re coefs.ravel(), Im
        coefs.ravel()]`` (the order of :meth:`gaitsearch.SegmentBasis.coefficients`)."""
        ctrl = self.solution.control
        if not isinstance(ctrl, Control):
            return self._segment_gradient(ctrl, functional)
        basis, mesh = ctrl.basis, self.solution.mesh
        L = basis.L
        ls = np.arange(-L, L + 1)
        y = mesh.node_side * (0.5 - mesh.node_dist)
        e = np.exp(2j * np.pi * ls[:, None, None] * y[None])              # (2L+1, E, p+1)
        Zs, Zu = self.fields[functional]
        Ws = np.einsum("kej,lej->kl", Zs, e) * (2j * np.pi * ls)[None, :]
        Wu = np.einsum("kej,lej->kl", Zu, e)
        G = basis.synthesis                                                # (2, K, 2L+1, P)
        return np.real(np.einsum("kl,klp->p", Ws, G[0]) + np.einsum("kl,klp->p", Wu, G[1]))

    def _segment_gradient(self, ctrl, functional):
        """``dF = Re sum_k W_k . dcoefs_k`` with ``W_k = Zs_k Ms_k + Zu_k Mu_k``
        (:func:`~gaitsearch.full_model.nodal_drive.segment_synthesis`): ``Re W`` on the real
        parts of the coefficients, ``-Im W`` on the imaginary ones."""
        Ms, Mu = segment_synthesis(ctrl, self.solution.mesh)
        Zs, Zu = self.fields[functional]
        W = np.stack([Zs[k].ravel() @ Ms[k] + Zu[k].ravel() @ Mu[k] for k in range(ctrl.K)])
        return np.concatenate([W.real.ravel(), -W.imag.ravel()])

    @property
    def grad_V(self) -> np.ndarray:
        """``d<V>/dc`` (:meth:`coefficient_gradient`)."""
        return self.coefficient_gradient("V")

    @property
    def grad_cost(self) -> np.ndarray:
        """``dC/dc`` (:meth:`coefficient_gradient`)."""
        return self.coefficient_gradient("cost")


@single_threaded_blas
def solution_gradient(sol: FullModelSolution, adjoint_tol=ADJOINT_TOL) -> Sensitivity:
    """The gradients of ``sol``'s ``<V>`` and cost (module docstring), on its own grid."""
    st = SpaceTime(sol.control, sol.lam, sol.eps, sol.mesh, sol.grid[0])
    X = st.pack(sol.deviation, sol.V)
    if not st.terms(X):
        raise SolverError("full model: the state has a non-positive density")
    reused = st.adopt(sol.factorization)
    if not reused:
        st.factor()
    Nt, N = sol.deviation.shape
    E, P1 = sol.mesh.E, sol.mesh.p + 1
    v, V = np.ascontiguousarray(sol.deviation), np.ascontiguousarray(sol.V)
    mech, chem = np.empty(Nt), np.empty(Nt)
    dmech, dchem, dchemV = np.empty((Nt, N)), np.empty((Nt, N)), np.empty(Nt)
    gsp, gu, gut = np.empty((2, Nt, E, P1)), np.empty((Nt, E, P1)), np.empty((Nt, E, P1))
    galerkin.cost_terms(v, V, st.sp, st.u, st.ut, st.Dref, st.wref, st.h, True, mech, chem,
                        dmech, dchem, dchemV, gsp, gu, gut)
    chem_on = 1.0 if st.lam else 0.0
    dF = {"V": st.pack(np.zeros((Nt, N)), np.full(Nt, 1.0 / Nt)),
          "cost": st.pack((dmech + chem_on * dchem) / Nt, chem_on * dchemV / Nt)}
    direct = {"V": (np.zeros((Nt, E, P1)), np.zeros((Nt, E, P1)), np.zeros((Nt, E, P1))),
              "cost": ((gsp[0] + chem_on * gsp[1]) / Nt, chem_on * gu / Nt,
                       chem_on * gut / Nt)}
    fields, iterations = {}, 0
    for name in ("V", "cost"):
        while True:
            lam_, k, rel = gmres(st.vjp, lambda q: st.psolve(q, transposed=True), dF[name],
                                 adjoint_tol)
            iterations += k
            if reused and not (rel <= 10 * adjoint_tol and serves(st.pre, k, rel, False, True)):
                st.factor()             # the solution's factorisation no longer serves
                reused = False
                if rel > 10 * adjoint_tol:
                    continue
            break
        if rel > 10 * adjoint_tol:
            raise SolverError(f"full model: the adjoint solve stalled at a relative residual "
                              f"{rel:.3g}")
        lv, lV, lmu = st.unpack(lam_)
        asp, au = np.empty((Nt, E, P1)), np.empty((Nt, E, P1))
        galerkin.control_adjoint(np.ascontiguousarray(lv), np.ascontiguousarray(lV), v,
                                 st.Dref, st.wref, st.h, st.lam, asp, au)
        if st.mass and st.lam:          # the solvability row's -mean_n sum w u
            au -= lmu * st.mesh.weights[None] / Nt
        Gsp, Gu, Gut = direct[name]
        Gsp, Gu = Gsp - asp, Gu - au
        fields[name] = _harmonic_sensitivities(st, Gsp, Gu, Gut)
    return Sensitivity(sol, fields, iterations, st.factorizations)


def _harmonic_sensitivities(st, Gsp, Gu, Gut):
    """``(Zs, Zu)`` from the derivatives in the sampled data (module docstring)."""
    k = np.arange(1, st.K + 1)
    et = np.exp(1j * st.omega * np.outer(k, st.t))                      # (K, Nt)
    Zs = st.eps * np.tensordot(et, Gsp, axes=(1, 0))
    Zu = st.eps * (np.tensordot(et, Gu, axes=(1, 0))
                   + (1j * st.omega * k)[:, None, None] * np.tensordot(et, Gut, axes=(1, 0)))
    return Zs, Zu


@interruptible
def gradient(ctrl, lam, eps, **options) -> Sensitivity:
    """The periodic state of ``ctrl`` (:func:`~gaitsearch.full_model.periodic.periodic_state`,
    same options) and the adjoint gradients of its ``<V>`` and cost (module docstring).

    Examples
    --------
    >>> import gaitsearch as gs
    >>> from gaitsearch.full_model.periodic_adjoint import gradient
    >>> ctrl = gs.optimize(gs.Basis(L=1), 100.0).control
    >>> S = gradient(ctrl, 100.0, 0.5, grid=(9, 6))
    >>> S.grad_V.shape == (ctrl.basis.size,)
    True
    """
    return solution_gradient(periodic_state(ctrl, lam, eps, **options))
