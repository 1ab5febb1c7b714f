"""``evaluate``: cost, performance and amplitude of a control, and the result it returns."""
from __future__ import annotations

import math
from dataclasses import replace
from functools import partial

import numpy as np

from gaitsearch import diagnostics
from gaitsearch.checks import finite_outputs, nonnegative_lam
from gaitsearch.controls.control import Control, grid
from gaitsearch.interrupts import interruptible
from gaitsearch.weak.fd import single
from gaitsearch.weak.spectral import solver as spectral
from gaitsearch.weak.fd.solver import evaluate_fd
from gaitsearch.weak.result import Evaluation
from gaitsearch.weak.segment.control import SegmentControl
from gaitsearch.weak.segment.forms import round_off

__all__ = ["Evaluation", "evaluate", "scale_to_cost", "evaluate_spectral", "fourier_projection"]

PROJECTION_RTOL = 1e-2
"""Default tolerance of :func:`fourier_projection` on P2 (relative)."""


@interruptible
def evaluate(ctrl: Control, lam, method: str = "spectral", **options) -> Evaluation:
    """Cost C2 (eq. (23)), performance P2 (eqs. (26), (27)) and amplitude of a
    control at turnover ratio ``lam``.

    Parameters
    ----------
    ctrl : Control
    lam : float >= 0
    method : {"spectral", "fd"}
        "spectral" is exact for the (band-limited) control; "fd" is the finite-difference
        solver, with ``tol=`` or an explicit ``grid=(Nt, Ny)``.

    Examples
    --------
    >>> import gaitsearch as gs
    >>> ev = gs.evaluate(gs.limits.travelling_wave(), 0.0)
    >>> round(ev.P2 * 4 * 3.141592653589793, 12), round(ev.C2, 12), round(ev.amplitude, 12)
    (1.0, 0.5, 1.0)
    """
    if isinstance(ctrl, SegmentControl):
        return _doubts(_evaluate_segment(ctrl, nonnegative_lam(lam), method), ctrl)
    if not isinstance(ctrl, Control):
        raise TypeError(f"ctrl must be a gaitsearch.Control, got {type(ctrl).__name__}")
    lam = nonnegative_lam(lam)
    if method == "spectral":
        if options:
            raise TypeError(f"unexpected keyword argument(s) {', '.join(sorted(options))}: "
                            "method='spectral' (the default) takes no options; method='fd' "
                            "takes tol=, grid=, max_points= and estimate=")
        return _doubts(_finite(evaluate_spectral(ctrl, lam), ctrl, lam))
    if method == "fd":
        fast = single.fd_tol_values(ctrl, lam, options) if single.small(ctrl.basis) else None
        if fast is None:
            return _doubts(finite_outputs(evaluate_fd(ctrl, lam, **options), ctrl, lam))
        (P2, C2m, C2c, amp), est, grid = fast
        return _doubts(_finite(single.evaluation(P2, C2m, C2c, amp, lam, "fd", grid, est, ctrl,
                                                 partial(_fd_fields, ctrl, lam, grid)),
                               ctrl, lam))
    raise ValueError(f"method must be 'spectral' or 'fd', got {method!r}")


def _doubts(ev, segment=None):
    """``ev``, or the same with P2 = 0 where it lies at its round-off floor; warns
    (:class:`~gaitsearch.diagnostics.DoubtfulResult`) for that and for an error estimate above
    :data:`~gaitsearch.diagnostics.DOUBTFUL_FRACTION` of P2 (:mod:`gaitsearch.diagnostics`)."""
    error = ev.error_estimate * ev.amplitude
    if ev.round_off < abs(ev.P2) and not error:
        return ev                                   # the common case, in two comparisons
    where = f"at lam = {ev.lam:g}"
    P2, low = diagnostics.at_floor("P2", ev.P2, ev.round_off, why=where, stacklevel=4)
    if low:
        scale = ev.amplitude if ev.amplitude > 0 else 1.0
        return replace(ev, P2=P2, error_estimate=max(ev.error_estimate, ev.round_off / scale))
    where += (f" (error_estimate {ev.error_estimate:.3g} times the amplitude "
              f"{ev.amplitude:.3g})")
    why = where if segment is None or segment.lam == ev.lam else (
        f"{where}; a control found at lam = {segment.lam:g}, whose fit at this lambda "
        "(SegmentControl.at_lambda) is poor: evaluate its Fourier projection or find the "
        "control at this lambda")
    diagnostics.error_above("P2", ev.P2, error, why=why, stacklevel=4)
    return ev


def _finite(ev, ctrl, lam):
    """:func:`gaitsearch.checks.finite_outputs`, its (3 us) test skipped when all is finite."""
    if (math.isfinite(ev.P2) and math.isfinite(ev.C2_mech) and math.isfinite(ev.C2_chem)
            and math.isfinite(ev.amplitude)):
        return ev
    return finite_outputs(ev, ctrl, lam)


def _fd_fields(ctrl, lam, grid, what, **kw):
    """The fields of the tolerance mode's result: those of its finest grid."""
    return evaluate_fd(ctrl, lam, grid=grid, estimate=False)._fields(what, **kw)


def scale_to_cost(ctrl: Control, lam, cost: float = 0.5, method: str = "spectral", **options):
    """The control rescaled to ``C2 = cost`` (exact: C2 is quadratic).

    ValueError for a zero control or one whose cost is not positive (it cannot be normalised)."""
    with diagnostics.quiet():                   # only C2 is used: a doubtful P2 is no matter
        ev = evaluate(ctrl, lam, method, **options)
    if not ev.C2 > 0:
        raise ValueError(f"cannot rescale to C2 = {cost}: this control has C2 = {ev.C2!r} "
                         "(a zero control, or one that costs nothing at this lambda)")
    return ctrl.scaled(math.sqrt(cost / ev.C2))


def fourier_projection(ctrl: SegmentControl, lam, rtol=PROJECTION_RTOL, L_max=256):
    """``(control, L, error)``: the Fourier projection ``ctrl.to_control(L)`` for the smallest L
    in 16, 32, ..., ``L_max`` whose exact P2 at ``lam`` (spectral) is within ``rtol`` of the
    segment control's exact P2 (relative ``error``).

    Why P2 and why 1e-2 by default: a control jumping across the seam projects with an O(1/L)
    error on its functionals (P2 of the continuum optimum at lam = 100: -2.7e-2 at L = 64,
    -1.3e-2 at L = 128; at lam = 1e4: -7.1e-2 at L = 128; at lam = 1: 7e-7 at L = 64), so a
    Fourier solver (the full model) sees another control; P2 is the quantity the full model is
    compared with (<V>/eps^2 -> P2), and 1e-2 is what L <= 256 reaches up to about lam = 1e3.
    ValueError when ``L_max`` does not reach ``rtol`` (the message gives the error reached)."""
    lam = nonnegative_lam(lam)
    if not 0 < rtol < 1:
        raise ValueError(f"rtol must be in (0, 1), got {rtol!r}")
    exact = evaluate(ctrl, lam).P2
    L, error = 16, math.inf
    while L <= L_max:
        proj = ctrl.to_control(L)
        error = abs(evaluate_spectral(proj, lam).P2 - exact) / max(abs(exact), 1e-300)
        if error <= rtol:
            return proj, L, error
        L *= 2
    raise ValueError(f"the Fourier projection of {ctrl!r} misses its P2 at lam = {lam:g} by "
                     f"{error:.2g} (relative) at L = {L // 2}, above rtol = {rtol:g}: a control "
                     "that jumps across the seam converges like 1/L; raise rtol or L_max")


def _evaluate_segment(ctrl: SegmentControl, lam: float, method: str) -> Evaluation:
    """A segment control: exact at its own lambda (gaitsearch.weak.segment.forms); at another
    lambda through :meth:`SegmentControl.at_lambda`, whose fit residual r (the amplitude of
    the difference between the control evaluated and the control given) gives
    ``error_estimate = 2 sqrt(r)`` (relative, by Cauchy-Schwarz on amplitude-bounded forms)."""
    if method not in ("spectral", "segment"):
        raise ValueError(f"a SegmentControl is evaluated by method='segment', got {method!r}")
    residual = 0.0
    if lam != ctrl.lam:
        ctrl, residual = ctrl.at_lambda(lam)
    v = ctrl.values()
    return Evaluation(P2=v["P2"], C2_mech=v["C2_mech"], C2_chem=v["C2_chem"],
                      amplitude=v["amplitude"], lam=lam, method="segment",
                      grid=(None, len(ctrl.disc.nodes) - 1),
                      error_estimate=2 * math.sqrt(residual),
                      round_off=round_off(lam, 0.0) * v["amplitude"])


def evaluate_spectral(ctrl: Control, lam: float) -> Evaluation:
    """The exact spectral evaluation (see :mod:`gaitsearch.spectral`): one compiled call for a
    small basis (:mod:`gaitsearch.weak.fd.single`), else the array route."""
    if not single.small(ctrl.basis):
        return _spectral_route(ctrl, lam)
    P2, C2m, C2c, amp, floor = single.spectral_values(ctrl, lam)
    return single.evaluation(P2, C2m, C2c, amp, lam, "spectral",
                             (None, spectral.fft_size(ctrl.basis.L)), 0.0, ctrl,
                             partial(_lazy_spectral_fields, ctrl, lam), floor)


def _lazy_spectral_fields(ctrl, lam, what, **kw):
    return _spectral_route(ctrl, lam)._fields(what, **kw)


def _spectral_route(ctrl: Control, lam: float) -> Evaluation:
    """The array route of :mod:`gaitsearch.weak.spectral.solver` (any basis; the fields)."""
    S, U = spectral.spectra_of(ctrl)
    out = spectral.evaluate_spectra(S, U, ctrl.omega, lam, round_off=True)
    Ny = out["Ny"]
    return Evaluation(
        P2=float(out["P2"]), C2_mech=float(out["C2_mech"]), C2_chem=float(out["C2_chem"]),
        amplitude=float(out["amplitude"]), lam=lam, method="spectral", grid=(None, Ny),
        control=ctrl, _fields=lambda what, **kw: _spectral_fields(ctrl, out, lam, what, **kw),
        round_off=float(out["P2_round_off"]))


def _spectral_fields(ctrl, out, lam, what, Nt=None, Ny=None):
    K = ctrl.basis.K
    ks = np.arange(1, K + 1)
    Nf = out["Ny"]
    ls, q = spectral.wavenumbers(Nf)
    if what == "V1":
        t, _ = grid(Nt, 1, ctrl.period)
        return t, np.real(np.exp(1j * ctrl.omega * np.outer(t, ks)) @ out["V"])
    if what == "w1":
        t, y = grid(Nt, Ny, ctrl.period)
        field = np.exp(1j * ctrl.omega * np.outer(t, ks)) @ out["W"] @ np.exp(1j * np.outer(q, y))
        return t, y, np.real(field)
    if what == "w2":
        _, y = grid(1, Ny, 1.0)
        Rhat = spectral.second_order_rhs(*spectral.spectra_of(ctrl, Nf), ctrl.omega, lam)
        What = np.zeros_like(Rhat)
        nz = (ls != 0) | (lam > 0)
        What[nz] = Rhat[nz] / (q[nz] ** 2 + lam)
        return y, np.real(np.exp(1j * np.outer(y, q)) @ What)
    raise ValueError(what)
