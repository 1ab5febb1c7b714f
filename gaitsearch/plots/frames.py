"""What a frame of a crawler movie shows, computed apart from any drawing.

:func:`gait_frames` samples one gait over a few periods: the density ``rho / rho_tilde`` at the
nodes of the full model's elements for the gait (graded towards the edges where the gait has an
edge layer, :func:`display_points`), the actuation ``s`` and ``u`` at the same points, the edge
velocity ``V(t)`` and the position of the body's centre.  :func:`lambda_frames` gives, for a list of lambdas, the continuum optimum's
fields over one period with their edge-layer profiles and wave measures.  Both return plain
arrays in dataclasses, so that a movie (:mod:`gaitsearch.plots.movies`), a figure or a web page
can draw the same frames.

Two models give the density:

* ``"full"``: the periodic state of the full nonlinear model (eqs. (12), (13) of
  arXiv:2405.09302) driven by ``eps s1`` and ``eps u1``
  (:func:`gaitsearch.full_model.periodic_state`);
* ``"first-order"``: the weak-actuation expansion at the same eps,
  ``rho / rho_tilde = 1 + eps (w1 - s1)`` with w1 the solution of eq. (21) (the linearised
  log-density ``q1 = w1 - s1``), ``V = eps V1 + eps**2 P2``.

The body's centre moves with the edges (the length is fixed), so its position is
``X(t) = integral of V`` from 0; it is integrated exactly for the trigonometric interpolant of
``V`` on the frames' times.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from gaitsearch.checks import integer, nonnegative_lam, positive_number
from gaitsearch.controls import waves
from gaitsearch.controls.control import Control
from gaitsearch.weak.segment.control import SegmentControl

MODELS = ("full", "first-order")
DISPLAY_DEGREE = 8
"""The degree whose element nodes the frames show the density at: a display choice, enough for a
smooth picture of an edge layer in a movie a few hundred pixels wide (the solve itself refines
its own degree to its tolerance)."""

__all__ = ["GaitFrames", "LambdaFrame", "gait_frames", "lambda_frames", "position", "MODELS"]


@dataclass(frozen=True)
class GaitFrames:
    """One gait sampled for a movie: frame n is the state at time ``t[n]``.

    Attributes
    ----------
    model : str
        ``"full"`` or ``"first-order"`` (module docstring).
    lam, eps : float
        Turnover ratio and actuation amplitude.
    period : float
        ``T = 2 pi / omega``.
    t : ndarray (n,)
        Frame times, ``periods * frames_per_period`` of them from 0 (step ``T / frames_per_period``).
    phase : ndarray (n,)
        ``t / T`` modulo 1, the phase within the period.
    y : ndarray (Ny,)
        Body coordinate of the display points (:func:`display_points`), in [-1/2, 1/2).
    faces : ndarray (Ny + 1,)
        Midpoints between them and the edges (for maps with ``pcolormesh``).
    rho : ndarray (n, Ny)
        Density ``rho / rho_tilde`` at ``(t[n], y[j])``.
    s, u : ndarray (n, Ny)
        The actuation ``eps s1`` and ``eps u1`` at ``(t[n], y[j])``.
    V : ndarray (n,)
        Edge velocity (the velocity of every point of the rigidly translated frame y).
    X : ndarray (n,)
        Position of the body's centre, ``X(0) = 0``, in body lengths.
    mean_V : float
        ``<V>`` over a period; ``mean_V / eps**2`` tends to P2 as eps -> 0.
    P2 : float
        ``mean_V / eps**2``.
    travelling : float
        Signed energy-weighted travelling fraction of s1 (+1: a wave travelling towards +y, 0:
        a standing wave; :func:`gaitsearch.controls.waves.travelling_fraction`), NaN for a zero
        s1.
    control : Control or SegmentControl
    """

    model: str
    lam: float
    eps: float
    period: float
    t: np.ndarray
    phase: np.ndarray
    y: np.ndarray
    faces: np.ndarray
    rho: np.ndarray
    s: np.ndarray
    u: np.ndarray
    V: np.ndarray
    X: np.ndarray
    mean_V: float
    P2: float
    travelling: float
    control: object = field(default=None, repr=False, compare=False)

    @property
    def n_frames(self) -> int:
        return self.t.size


def position(V, period, t):
    """``X(t) = integral_0^t V`` for a T-periodic V sampled at ``n T / N`` (n = 0..N-1),
    exact for its trigonometric interpolant: the mean drifts as ``<V> t``, each harmonic
    integrates in closed form."""
    V = np.asarray(V, dtype=float)
    N = V.size
    c = np.fft.rfft(V) / N
    k = np.arange(c.size)
    omega = 2 * math.pi / period
    t = np.asarray(t, dtype=float)
    X = c[0].real * t
    weight = np.full(c.size, 2.0)
    if N % 2 == 0:
        weight[-1] = 1.0                     # the Nyquist term is real, counted once
    for kk in k[1:]:
        X = X + weight[kk] * np.real(c[kk] * (np.exp(1j * kk * omega * t) - 1) / (1j * kk * omega))
    return X


def _check_control(ctrl):
    ctrl = getattr(ctrl, "control", ctrl)
    if not isinstance(ctrl, (Control, SegmentControl)):
        raise TypeError(f"expected a gaitsearch Control, SegmentControl or gait, got "
                        f"{type(ctrl).__name__}")
    return ctrl


def _travelling(ctrl) -> float:
    fourier = ctrl.to_control(32) if isinstance(ctrl, SegmentControl) else ctrl
    try:
        return float(waves.travelling_fraction(fourier, "s", signed=True))
    except ValueError:                                 # s1 = 0
        return float("nan")


def gait_frames(ctrl, lam, eps=0.5, *, model="full", periods=3, frames_per_period=24,
                **options) -> GaitFrames:
    """Sample a gait for a movie: density, actuation, velocity and position over ``periods``.

    Parameters
    ----------
    ctrl : Control, SegmentControl or a gait (anything with a ``control``)
        The first-order controls (s1, u1).
    lam : float >= 0
        Turnover ratio.
    eps : float > 0
        Actuation amplitude: the body is driven by ``eps s1`` and ``eps u1``.
    model : "full" or "first-order"
        Where the density comes from (module docstring).
    periods : int >= 1
        Periods shown (the state is periodic; the position drifts).
    frames_per_period : int >= 4
        Frames per period.
    **options
        Passed to :func:`gaitsearch.full_model.periodic_state` (``model="full"`` only).

    Returns
    -------
    GaitFrames

    Examples
    --------
    >>> import gaitsearch as gs
    >>> from gaitsearch.plots import gait_frames
    >>> fr = gait_frames(gs.limits.travelling_wave(), 0.0, 0.5, periods=2, frames_per_period=8)
    >>> fr.rho.shape[0], round(fr.P2, 3)          # P2 -> 1/(4 pi) = 0.0796 as eps -> 0
    (16, 0.079)
    """
    ctrl = _check_control(ctrl)
    lam = nonnegative_lam(lam)
    eps = positive_number("eps", eps)
    periods = integer("periods", periods, 1)
    fpp = integer("frames_per_period", frames_per_period, 4)
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    if options and model != "full":
        raise ValueError(f"options {sorted(options)} apply only to model='full'")
    T = ctrl.period
    step_t = np.arange(fpp) * T / fpp
    if model == "full":
        y, faces, rho1, V1 = _full_period(ctrl, lam, eps, fpp, options)
    else:
        y, faces, rho1, V1 = _first_order_period(ctrl, lam, eps, fpp)
    mean_V = float(np.mean(V1))
    t = np.arange(periods * fpp) * T / fpp
    idx = np.arange(t.size) % fpp
    s, u = ctrl.fields(step_t, y)
    return GaitFrames(
        model=model, lam=lam, eps=eps, period=T, t=t, phase=np.mod(t / T, 1.0), y=y,
        faces=faces, rho=rho1[idx], s=eps * s[idx], u=eps * u[idx], V=V1[idx],
        X=position(V1, T, t), mean_V=mean_V, P2=mean_V / eps**2, travelling=_travelling(ctrl),
        control=ctrl)


def display_points(ctrl, lam):
    """``(mesh, y, faces)``: the points the frames show the density at, the nodes of the full
    model's elements for this control at ``lam`` at degree :data:`DISPLAY_DEGREE` (graded into
    the edge layers where the control or the turnover has them), and the midpoints between them
    (for ``pcolormesh``)."""
    from gaitsearch.full_model.elements import mesh_for

    mesh = mesh_for(ctrl, DISPLAY_DEGREE, lam=lam)
    y = mesh.y
    return mesh, y, np.r_[-0.5, 0.5 * (y[1:] + y[:-1]), 0.5]


def _full_period(ctrl, lam, eps, fpp, options):
    """Density and V at ``fpp`` equally spaced times of the full model's periodic state: its
    element polynomials at the display points and its trigonometric interpolant in time (the
    discrete solution itself, :meth:`~gaitsearch.full_model.FullModelSolution.at_times`)."""
    from gaitsearch.full_model import periodic_state

    sol = periodic_state(ctrl, lam, eps, **options)
    mesh, y, faces = display_points(ctrl, lam)
    v, V = sol.at_times(np.arange(fpp) * ctrl.period / fpp)
    # V at the frames: the mean over fewer points than the solution's is set to <V>
    return y, faces, 1.0 + sol.mesh.interpolate(v, mesh), _with_mean(V, sol.mean_V)


def _with_mean(V, mean):
    """V's samples at the frames with their mean set to the period's ``<V>`` (the frames see
    fewer points than the steps; the position must drift at the model's <V>)."""
    return V - V.mean() + mean


def _first_order_period(ctrl, lam, eps, fpp):
    """``1 + eps (w1 - s1)`` and ``eps V1 + eps**2 P2`` at the display points."""
    from gaitsearch.weak.evaluation import evaluate

    _, y, faces = display_points(ctrl, lam)
    t = np.arange(fpp) * ctrl.period / fpp
    if isinstance(ctrl, SegmentControl):
        ctrl_lam = ctrl if ctrl.lam == lam else ctrl.at_lambda(lam)[0]
        W = ctrl_lam.first_order_fields(y)
        dW = ctrl_lam.first_order_fields(None, 1, [1.0], [0.0])
        et = np.exp(1j * ctrl.omega * np.outer(t, np.arange(1, ctrl.K + 1)))
        w1, V1 = np.real(et @ W), -np.real(et @ dW)[:, 0]
        P2 = ctrl_lam.values()["P2"]
    else:
        ev = evaluate(ctrl, lam)
        w1 = _w1_at(ctrl, lam, t, y)
        V1 = ev.V1(Nt=fpp)[1]
        P2 = ev.P2
    s1 = ctrl.fields(t, y)[0]
    return y, faces, 1.0 + eps * (w1 - s1), eps * V1 + eps**2 * P2


def _w1_at(ctrl: Control, lam, t, y):
    """w1 of a Fourier control at times t and points y: the spectral solution of eq. (21)
    (:func:`gaitsearch.weak.spectral.solver.first_order`) summed at y."""
    from gaitsearch.weak.spectral import solver as spectral

    S, U = spectral.spectra_of(ctrl)
    W = spectral.first_order(S, U, ctrl.omega, lam)[2]           # (K, Ny), FFT order in y
    _, q = spectral.wavenumbers(W.shape[-1])
    et = np.exp(1j * ctrl.omega * np.outer(t, np.arange(1, ctrl.basis.K + 1)))
    return np.real(et @ W @ np.exp(1j * np.outer(q, y)))


@dataclass(frozen=True)
class LambdaFrame:
    """The continuum optimum at one lambda, as a frame of the lambda movie.

    Attributes
    ----------
    lam, P2, P2_error : float
        The optimum (:func:`gaitsearch.continuum_optimum`) and its error estimate.
    C2_mech, C2_chem : float
        Its cost split (eq. (23)).
    period : float
        ``T = 2 pi / omega``.
    t : ndarray (Nt,)
        One period, ``n T / Nt``.
    y : ndarray (Ny,)
        Points in [-1/2, 1/2], graded towards both edges so that the layer of width
        ``lam**-1/2`` holds points at every lambda.
    s, u : ndarray (Nt, Ny)
        s1 and u1 at ``(t, y)``.
    d : ndarray (Nd,)
        Distances to the front edge y = 1/2, log-spaced from ``1e-4 lam**-1/2`` (at least
        1e-9) to 1/2.
    f_edge, u_edge : ndarray (Nd,)
        ``|F1|`` and ``|U1|``, the amplitudes of the first harmonic of f1 = -d_y s1 and of u1, at
        ``y = 1/2 - d``.
    travelling_s, travelling_u : float
        Signed travelling fractions of s1 and u1 (NaN for a zero field).
    theta_s : float
        theta / (1 - 1/sqrt 2) of s1 (1: travelling, 0: standing; section VIII).
    """

    lam: float
    P2: float
    P2_error: float
    C2_mech: float
    C2_chem: float
    period: float
    t: np.ndarray
    y: np.ndarray
    s: np.ndarray
    u: np.ndarray
    d: np.ndarray
    f_edge: np.ndarray
    u_edge: np.ndarray
    travelling_s: float
    travelling_u: float
    theta_s: float
    control: Optional[SegmentControl] = field(default=None, repr=False, compare=False)


def edge_graded_points(lam, n=161):
    """``n`` points in [-1/2, 1/2] (n odd), uniform in the middle and geometric towards both
    edges down to ``0.05 lam**-1/2`` from them: every lambda's edge layer gets points."""
    n = integer("n", n, 9)
    half = (n - 1) // 2
    d_min = min(0.05, 0.05 / math.sqrt(lam)) if lam > 0 else 0.05
    n_geo = half // 2
    geo = np.geomspace(d_min, 0.1, n_geo)              # distances to the edge
    lin = np.linspace(0.1, 0.5, half - n_geo + 1)[1:]
    d = np.concatenate([[0.0], geo, lin])              # 0 ... 1/2, half + 1 values
    right = 0.5 - d[::-1]                              # 0 ... 1/2
    return np.concatenate([-right[::-1][:-1], right])


def lambda_frames(lams, *, Nt=48, Ny=161, Nd=120, tol=1e-4, progress=None) -> list:
    """The continuum optimum at each lambda of ``lams`` as a :class:`LambdaFrame`.

    ``progress``, if given, is called with each lambda before its optimum is computed.

    Examples
    --------
    >>> from gaitsearch.plots import lambda_frames
    >>> fr = lambda_frames([0.0, 1e4], Nt=8, Ny=33, Nd=16)
    >>> [round(f.P2, 4) for f in fr]               # 1/(4 pi) at lambda = 0
    [0.0796, 1.8691]
    """
    from gaitsearch.optimization.continuum import continuum_optimum

    frames = []
    for lam in lams:
        lam = nonnegative_lam(lam)
        if progress is not None:
            progress(lam)
        g = continuum_optimum(lam, tol=tol)
        ctrl = g.control
        t = np.arange(Nt) * ctrl.period / Nt
        y = edge_graded_points(lam, Ny)
        s, u = ctrl.fields(t, y)
        d = np.geomspace(max(1e-9, 1e-4 / math.sqrt(max(lam, 1.0))), 0.5, Nd)
        side = np.ones_like(d)
        S1, _ = ctrl.complex_fields(None, 1, side, d)
        _, U = ctrl.complex_fields(None, 0, side, d)
        fourier = ctrl.to_control(32)
        frames.append(LambdaFrame(
            lam=lam, P2=g.P2, P2_error=g.error_estimate, C2_mech=g.C2_mech, C2_chem=g.C2_chem,
            period=ctrl.period, t=t, y=y, s=s, u=u, d=d, f_edge=np.abs(S1[0]), u_edge=np.abs(U[0]),
            travelling_s=_measure(waves.travelling_fraction, fourier, "s", signed=True),
            travelling_u=_measure(waves.travelling_fraction, fourier, "u", signed=True),
            theta_s=_measure(waves.theta_weighted, fourier, "s") / (1 - 1 / math.sqrt(2)),
            control=ctrl))
    return frames


def _measure(fn, ctrl, fieldname, **kw):
    try:
        return float(fn(ctrl, fieldname, **kw))
    except ValueError:                     # a zero field has no wave measure
        return float("nan")
