"""Coupled actuation: what the crawler loses when one chemical drive sets both controls.

The model (:mod:`gaitsearch.controls.coupling`): one drive a(y, t) with ``s1 = cos(phi) a`` and
``tau d_t u1 + u1 = sin(phi) a``; K = 1 harmonic of omega = 4 pi^2, C2 = 1/2, amplitude <= 1, as
every other optimum of the package.  The delay is scanned as ``psi = atan(omega tau)`` in
[0, pi/2) (omega tau = tan psi; psi -> pi/2 filters the chemistry out).  Per harmonic the coupled
controls are those with ``u1 = r s1``, ``r = tan(phi) / (1 + i omega tau)``.

For each lambda (full: 0, 1e-2 ... 1e12, 19 values; quick: 3):

1. the landscape P2(phi, psi) of the coupled space ``SegmentBasis(p=P_SCAN)`` on the graded
   mesh of lambda (a fixed space: a lower bound of the coupled continuum optimum) on a grid;
   where C2 = 1/2 is out of reach at amplitude 1 the largest reachable C2 is recorded;
2. its maximum over (phi, psi): Nelder-Mead from the best grid point on an objective that is
   continuous across the feasibility boundary (inside: the optimum; outside, where the largest
   reachable C2 is h < 1/2: the P2 of the control that reaches it, times (2 h)^PENALTY, so the
   maximiser stays feasible and may sit on the boundary, where only the control of largest
   C2 per amplitude is feasible);
3. at that (phi*, tau*) the coupled continuum optimum (``gs.continuum_optimum(lam,
   coupling=...)``, tol 1e-4): the reported best coupled P2*, its error estimate, its fields;
4. references: the independent continuum optimum; the coupled ones at phi = 0 (mechanics only)
   and phi = pi/2, tau = 0 (chemistry only); the best over phi with tau = 0 (bounded Brent on
   the same objective); and, from the independent optimum's fields, the complex ratio ``r_fit``
   that best explains its u1 by its s1 in L2 (``U = r S + residual``), the coherence
   ``|<S, U>|^2 / (|S|^2 |U|^2)`` (1: u1 is exactly a multiple of s1 everywhere), the share of
   the residual within 3 lam^-1/2 of the edges, the (phi, omega tau) that reproduce r_fit
   (where a tau >= 0 does), and the P2, C2 and amplitude of the independent optimum with u1
   replaced by r_fit s1 (what the proportional part of the gait does on its own).

lambda = 0 is not scanned: there u1 drives nothing and only takes amplitude, so C2 = 1/2 is
reached only with u1 = 0 (phi = 0, any tau), and the optimum is the travelling wave 1/(4 pi)
(:func:`gaitsearch.continuum_optimum`, tested closed form of the largest C2 elsewhere).

Maps (full: 4 lambdas, 61 x 16; quick: 2 lambdas, 13 x 5) of the landscape, the same fixed
space.  Work runs on a pool of 2 processes (one thread each); results do not depend on it.

Writes OUT/coupling.csv (one row per lambda), OUT/coupling_maps.csv (one row per lambda, phi,
psi), OUT/coupling_summary.csv (quantity, value), OUT/coupling.png, OUT/coupling_maps.png.
Run: ``python experiments/study_coupling.py`` (``GAITSEARCH_RESOLUTION=full`` for data/);
``python experiments/study_coupling.py --figures`` redraws the figures from the tables.
"""
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.optimize import brentq, minimize, minimize_scalar  # noqa: E402

import gaitsearch as gs  # noqa: E402
from _resolution import resolution  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.controls.basis import OMEGA_PAPER  # noqa: E402
from gaitsearch.optimization.qcqp import Infeasible  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402
from gaitsearch.weak.segment.control import SegmentControl  # noqa: E402
from gaitsearch.weak.segment.forms import SegmentDiscretisation  # noqa: E402
from gaitsearch.weak.segment.splines import half_rule  # noqa: E402

OUT = output_dir()
HALF_PI = math.pi / 2
P_SCAN = 6
PENALTY = 50
TOL = 1e-4
PSI_MAX = 0.49 * math.pi          # omega tau = 32: the chemistry filtered to 3% of its gain
LAMS_FULL = [0.0, 1e-2, 0.1, 0.3, 1.0, 3.0, 6.0, 30.0, 60.0, 100.0, 300.0, 1e3, 1e4, 1e5,
             1e6, 1e8, 1e10, 1e12]          # and the dip and the crossover (landmarks)
SLOW, FAST = 1.0, 1e6                      # the maps' slow and fast turnover


def landmarks():
    """``(dip, crossover)`` of the independent continuum optimum: the lambda of its minimum
    over lambda (bounded Brent on log lambda in [5, 40]), and the lambda where its cost is
    shared equally, C2_chem = C2_mech (from mechanical to chemical actuation; brentq on log
    lambda in [5, 200])."""
    dip = minimize_scalar(lambda t: gs.continuum_optimum(math.exp(t), tol=TOL).P2,
                          bounds=(math.log(5.0), math.log(40.0)), method="bounded",
                          options=dict(xatol=1e-3)).x

    def share(t):
        g = gs.continuum_optimum(math.exp(t), tol=TOL)
        return g.C2_chem - g.C2_mech
    return math.exp(dip), math.exp(brentq(share, math.log(5.0), math.log(200.0), xtol=1e-3))


def coupling(phi, psi):
    return gs.Coupling(float(np.clip(phi, -HALF_PI, HALF_PI)),
                       math.tan(float(np.clip(psi, 0.0, PSI_MAX))) / OMEGA_PAPER)


def landscape(lam, phi, psi):
    """``(P2, largest C2 at amplitude 1 if C2 = 1/2 is out of reach else nan, boundary P2)``
    of the coupled space SegmentBasis(P_SCAN) at (phi, psi); boundary P2 is the P2 of the
    control of largest C2 per amplitude (scaled to its cost), where infeasible."""
    c = coupling(phi, psi)
    basis = gs.SegmentBasis(p=P_SCAN)
    try:
        return gs.optimize(basis, lam, coupling=c, estimate=False).P2, math.nan, math.nan
    except Infeasible as exc:
        h = exc.max_cost
    if not h > 0:
        return math.nan, 0.0, 0.0
    g = gs.optimize(basis, lam, cost=h * (1 - 1e-9), coupling=c, estimate=False)
    return math.nan, h, g.P2 * 0.5 / g.C2


def objective(lam, x):
    """The continuous objective of the module docstring (to be maximised)."""
    P, h, Pb = landscape(lam, *x)
    return P if math.isfinite(P) else Pb * (2 * h) ** PENALTY


def best_coupling(lam, grid):
    """Maximum of the landscape over (phi, psi): from the best of ``grid`` (rows phi, psi, P2,
    h, Pb), Nelder-Mead; and the best over phi with psi = 0."""
    f = np.where(np.isfinite(grid[:, 2]), grid[:, 2], grid[:, 4] * (2 * grid[:, 3]) ** PENALTY)
    i = int(np.nanargmax(f))
    dphi = np.diff(np.unique(grid[:, 0])).min()
    dpsi = np.diff(np.unique(grid[:, 1])).min()
    x0 = grid[i, :2]
    simplex = [x0, x0 + [dphi / 2, 0], x0 + [0, dpsi / 2 if x0[1] < PSI_MAX / 2 else -dpsi / 2]]
    res = minimize(lambda x: -objective(lam, x), x0, method="Nelder-Mead",
                   options=dict(initial_simplex=simplex, xatol=1e-5, fatol=1e-9 * abs(f[i]),
                                maxfev=150))
    x = np.array([np.clip(res.x[0], -HALF_PI, HALF_PI), np.clip(res.x[1], 0, PSI_MAX)])
    zero = grid[grid[:, 1] == 0]
    f0 = np.where(np.isfinite(zero[:, 2]), zero[:, 2], zero[:, 4] * (2 * zero[:, 3]) ** PENALTY)
    j = int(np.nanargmax(f0))
    lo, hi = zero[max(j - 1, 0), 0], zero[min(j + 1, len(zero) - 1), 0]
    r0 = minimize_scalar(lambda p: -objective(lam, (p, 0.0)), bounds=(lo, hi),
                         method="bounded", options=dict(xatol=1e-6))
    return x, res.nfev, r0.x, r0.nfev


def continuum(lam, c):
    """(P2, error estimate, gait) of the coupled (or, for None, independent) continuum
    optimum; nan where C2 = 1/2 is out of reach."""
    try:
        g = gs.continuum_optimum(lam, coupling=c, tol=TOL)
    except Infeasible:
        return math.nan, math.nan, None
    return g.P2, g.error_estimate, g


def ratio_fit(ctrl):
    """(r_fit, coherence, layer share) of a segment control's first harmonic: U = r S +
    residual in L2; the share of the residual's L2 norm squared within 3 lam^-1/2 of the
    edges."""
    D = ctrl.disc
    side, d, w = half_rule(D.dnodes, D.p + 4)
    S, U = (a[0] for a in ctrl.complex_fields(None, 0, side, d))
    su, ss, uu = np.sum(w * np.conj(S) * U), np.sum(w * abs(S) ** 2), np.sum(w * abs(U) ** 2)
    r = su / ss
    res = w * abs(U - r * S) ** 2
    layer = d < 3 / math.sqrt(max(ctrl.lam, 1.0))
    return r, float(abs(su) ** 2 / (ss * uu)), float(res[layer].sum() / res.sum())


def proportional(ctrl, r):
    """The values (P2, C2, amplitude) of the control with the same s1 and u1 replaced by
    r s1 (fitted in the segment spaces of degree p + 2 on the same mesh: exact)."""
    def target(side, d):
        S0 = ctrl.complex_fields(None, 0, side, d)[0]
        return S0, ctrl.complex_fields(None, 1, side, d)[0], r * S0
    D = SegmentDiscretisation(ctrl.disc.dnodes, ctrl.disc.p + 2)
    v = SegmentControl.fit(D, ctrl.lam, ctrl.omega, target, ctrl.K)[0].values()
    return v["P2"], v["C2"], v["amplitude"]


def reproducing(r):
    """``(phi, omega tau)`` whose coupling has the ratio ``u1/s1 = r`` (K = 1): ``tan(phi) =
    |r|^2 / Re r``, ``omega tau = -tan(phi) Im r / |r|^2``; nan where no tau >= 0 gives it
    (u1 would have to lead s1: Re r and Im r of the same sign)."""
    if not (math.isfinite(r.real) and r.real != 0):
        return math.nan, math.nan
    t = abs(r) ** 2 / r.real
    # An imaginary part within round-off (1e-14 of |r|) is zero: u1 in phase with s1, tau = 0.
    wt = 0.0 if abs(r.imag) <= 1e-14 * abs(r) else -t * r.imag / abs(r) ** 2
    return (math.atan(t), wt) if wt >= 0 else (math.nan, math.nan)


def fields(g):
    """The optimum's amplitudes, costs and wave measure (K = 1)."""
    v = g.control.values()
    try:
        theta = gs.waves.theta(g.control.to_control(1), field="s")
    except ValueError:
        theta = math.nan
    return dict(C2_mech=g.C2_mech, C2_chem=g.C2_chem, amplitude=g.amplitude,
                amplitude_mech=v["amplitude_mech"], amplitude_chem=v["amplitude_chem"],
                theta_s=theta)


def grid_points(level, maps=False):
    if maps:
        n_phi, n_psi = (61, 16) if level == "full" else (13, 5)
    else:
        n_phi, n_psi = (37, 10) if level == "full" else (13, 4)
    phis = np.linspace(-HALF_PI, HALF_PI, n_phi)
    psis = np.linspace(0.0, PSI_MAX if maps else 0.45 * math.pi, n_psi)
    return phis, psis


def scan_row(job):
    """One psi row of a landscape grid: rows (lam, phi, psi, P2, h, Pb), and its CPU seconds."""
    lam, phis, psi = job
    t0 = time.process_time()
    rows = [(lam, phi, psi, *landscape(lam, phi, psi)) for phi in phis]
    return rows, time.process_time() - t0


def case(job):
    """One lambda of coupling.csv (module docstring, steps 1-4)."""
    lam, grid = job
    t0, c0 = time.perf_counter(), time.process_time()
    P_ind, e_ind, g_ind = continuum(lam, None)
    P_mech, _, _ = continuum(lam, gs.Coupling(0.0))
    P_chem, _, _ = continuum(lam, gs.Coupling(HALF_PI))
    if lam > 0:
        r_fit, coherence, layer_share = ratio_fit(g_ind.control)
        P_prop, C_prop, A_prop = proportional(g_ind.control, r_fit)
    else:
        r_fit, coherence = complex(math.nan), math.nan
        layer_share = P_prop = C_prop = A_prop = math.nan
    phi_fit, wt_fit = reproducing(r_fit)
    row = dict(lam=lam, P2_independent=P_ind, P2_independent_error=e_ind, P2_mech_only=P_mech,
               P2_chem_only=P_chem, independent_r_re=r_fit.real, independent_r_im=r_fit.imag,
               independent_coherence=coherence, phi_reproducing=phi_fit,
               omega_tau_reproducing=wt_fit, residual_layer_share=layer_share,
               proportional_P2=P_prop, proportional_C2=C_prop, proportional_amplitude=A_prop)
    if lam == 0:
        c = gs.Coupling(0.0)
        x, nfev, phi0, nfev0, P_scan, on_boundary = np.zeros(2), 0, 0.0, 0, math.nan, True
        P_tau0 = P_mech
    else:
        x, nfev, phi0, nfev0 = best_coupling(lam, grid)
        c = coupling(*x)
        P_scan, h, _ = landscape(lam, *x)
        on_boundary = not math.isfinite(P_scan) or _on_boundary(lam, c)
        P_tau0 = continuum(lam, coupling(phi0, 0.0))[0]
    P, e, g = continuum(lam, c)
    ratio = c.ratio(1, OMEGA_PAPER) if c.mechanical else complex(math.inf, 0)
    row.update(P2_coupled=P, P2_coupled_error=e, ratio_to_independent=P / P_ind, phi=c.phi,
               tau=c.tau, omega_tau=c.tau * OMEGA_PAPER, r_re=ratio.real, r_im=ratio.imag,
               on_boundary=bool(on_boundary), P2_coupled_scan=P_scan, P2_tau0=P_tau0,
               phi_tau0=phi0, ratio_tau0=P_tau0 / P_ind, nelder_mead_evaluations=nfev + nfev0,
               **(fields(g) if g is not None else {}), seconds=time.perf_counter() - t0,
               cpu_seconds=time.process_time() - c0)
    return row


def _on_boundary(lam, c):
    """Whether the optimum's space reaches C2 only just: the largest C2 at amplitude 1 of
    SegmentBasis(P_SCAN) within 1e-6 of 1/2 (the optimum is then the control of largest
    C2 per amplitude, with nothing left to choose)."""
    try:
        gs.optimize(gs.SegmentBasis(p=P_SCAN), lam, cost=0.5 * (1 + 1e-6), coupling=c,
                    estimate=False)
    except Infeasible:
        return True
    return False


def _one_thread():
    os.environ["NUMBA_NUM_THREADS"] = "1"
    try:
        import threadpoolctl
        threadpoolctl.threadpool_limits(1)
    except ImportError:       # pragma: no cover
        pass


def summary(table, dip, crossover):
    """Quantities the results page quotes (all from the table)."""
    t = table[table.lam > 0]
    big = t[t.lam >= 1e6]
    c_coupled = float(np.exp(np.mean(np.log(big.P2_coupled / big.lam ** 0.25))))
    c_ind = float(np.exp(np.mean(np.log(big.P2_independent / big.lam ** 0.25))))
    slope = (float(np.polyfit(np.log(big.lam), np.log(big.P2_coupled), 1)[0])
             if len(big) > 1 else math.nan)
    worst = t.loc[t.ratio_to_independent.idxmin()]
    free = t[t.ratio_to_independent >= 0.999]
    delay = t.loc[(t.ratio_to_independent - t.ratio_tau0).idxmax()]
    rows = [("c_coupled", c_coupled), ("c_independent", c_ind), ("slope_coupled", slope),
            ("ratio_at_lam_max", float(t.ratio_to_independent.iloc[-1])),
            ("worst_ratio", float(worst.ratio_to_independent)), ("worst_lam", float(worst.lam)),
            ("worst_phi", float(worst.phi)), ("worst_omega_tau", float(worst.omega_tau)),
            ("free_lam_max", float(free.lam.max()) if len(free) else math.nan),
            ("delay_gain_lam", float(delay.lam)),
            ("delay_gain", float(delay.ratio_to_independent - delay.ratio_tau0)),
            ("delay_omega_tau", float(delay.omega_tau)),
            ("large_lam_phi", float(big.phi.mean())),
            ("large_lam_tan_phi", float(np.tan(big.phi).mean())),
            ("large_lam_independent_r", float(big.independent_r_re.mean())),
            ("n_boundary", int(t.on_boundary.sum())), ("n_lam", len(table)),
            ("dip_lam", dip), ("crossover_lam", crossover),
            ("cpu_seconds_cases", float(table.cpu_seconds.sum()))]
    return pd.DataFrame(rows, columns=["quantity", "value"])


def figure(table, maps, path_main, path_maps):
    """Two figures: (a) the best coupled P2* against the independent continuum optimum and the
    two single-control limits, (b) their ratio, (c) the coupling angle and (d) the delay of the
    best coupled gait; and the maps of the landscape over (phi, omega tau), one per lambda."""
    plots.style()
    t = table[table.lam > 0]
    fig, ax = plt.subplots(2, 2, figsize=(11, 7.5), layout="constrained")
    a = ax[0, 0]
    a.loglog(t.lam, t.P2_independent, "k-", lw=2, label=r"independent $s_1$, $u_1$")
    a.loglog(t.lam, t.P2_coupled, "C3o-", ms=4, label=r"coupled, best $(\phi, \tau)$")
    a.loglog(t.lam, t.P2_mech_only, "C0--", label=r"$\phi = 0$ (mechanics only)")
    a.loglog(t.lam, t.P2_chem_only, "C2:", label=r"$\phi = \pi/2$, $\tau = 0$ (chemistry only)")
    big = t[t.lam >= 1e6]
    if len(big):
        c = float(np.exp(np.mean(np.log(big.P2_coupled / big.lam ** 0.25))))
        a.loglog(t.lam[t.lam >= 1e3], c * t.lam[t.lam >= 1e3] ** 0.25, "C3:", lw=1,
                 label=rf"${c:.3f}\,\lambda^{{1/4}}$ (coupled, $\lambda \geq 10^6$)")
    a.set(xlabel=r"$\lambda$", ylabel=r"$P_2^*$", title="the best coupled optimum")
    a.legend()
    a = ax[0, 1]
    a.semilogx(t.lam, t.ratio_to_independent, "C3o-", ms=4, label=r"best $(\phi, \tau)$")
    a.semilogx(t.lam, t.ratio_tau0, "C1s--", ms=3, label=r"best $\phi$ at $\tau = 0$")
    a.axhline(1, color="0.4", lw=0.8, ls="--")
    a.set(xlabel=r"$\lambda$", ylabel=r"coupled $P_2^*$ / independent $P_2^*$",
          ylim=(0, 1.05), title="what the coupling costs")
    a.legend()
    a = ax[1, 0]
    a.semilogx(t.lam, t.phi, "C3o-", ms=4, label=r"$\phi^*$")
    a.semilogx(t.lam, t.phi_reproducing, "k+--", lw=1,
               label=r"reproducing $u_1/s_1$ of the independent optimum")
    bd = t[t.on_boundary]
    a.semilogx(bd.lam, bd.phi, "kx", ms=8, label="on the feasibility boundary")
    a.set(xlabel=r"$\lambda$", ylabel=r"$\phi^*$ (rad)", ylim=(-HALF_PI, HALF_PI),
          title="the coupling angle of the best coupled gait")
    a.legend()
    a = ax[1, 1]
    a.semilogx(t.lam, t.omega_tau, "C3o-", ms=4, label=r"$\omega \tau^*$")
    a.semilogx(t.lam, t.omega_tau_reproducing, "k+--", lw=1,
               label=r"reproducing $u_1/s_1$ of the independent optimum")
    a.set_yscale("symlog", linthresh=0.1)
    a.set(xlabel=r"$\lambda$", ylabel=r"$\omega\tau^*$",
          title="the delay of the best coupled gait")
    a.legend()
    plots.panel_labels(ax.ravel())
    fig.savefig(path_main, dpi=110)
    plt.close(fig)

    lams = sorted(maps.lam.unique())
    fig, axes = plt.subplots(1, len(lams), figsize=(3.9 * len(lams), 3.6), squeeze=False,
                             layout="constrained")
    fig.suptitle(rf"coupled $P_2^*$ of the segment space $p = {P_SCAN}$ over the independent "
                 r"continuum optimum (grey: $C_2 = 1/2$ out of reach at amplitude 1; star: the "
                 "best coupled gait)", fontsize=9)
    cmap = plt.get_cmap("viridis").copy()
    cmap.set_bad("0.85")
    for a, lam in zip(axes[0], lams):
        m = maps[maps.lam == lam]
        phis, psis = np.unique(m.phi), np.unique(m.psi)
        Z = m.pivot(index="psi", columns="phi", values="P2").loc[psis, phis].to_numpy()
        ind = float(table.loc[np.isclose(table.lam, lam), "P2_independent"].iloc[0])
        im = a.pcolormesh(phis, psis, np.ma.masked_invalid(Z / ind), shading="nearest",
                          cmap=cmap, vmin=0, vmax=1)
        row = table[np.isclose(table.lam, lam)]
        if len(row):
            a.plot(row.phi, np.arctan(row.omega_tau), "*", color="C3", mec="w", ms=12)
        ticks = [0, 0.3, 1, 3, 10]
        a.set_yticks(np.arctan(ticks), [f"{v:g}" for v in ticks])
        a.set(xlabel=r"$\phi$ (rad)", ylabel=r"$\omega\tau$",
              title=rf"$\lambda = {plots.tex_number(lam)}$")
    fig.colorbar(im, ax=axes[0], label=r"coupled / independent $P_2^*$", shrink=0.9)
    plots.panel_labels(axes[0])
    fig.savefig(path_maps, dpi=110)
    plt.close(fig)


def main(workers=2):
    level = resolution()
    t0, c0 = time.perf_counter(), time.process_time()
    dip, crossover = landmarks()
    print(f"dip lam = {dip:.5g}, crossover lam = {crossover:.5g}", flush=True)
    if level == "full":
        lams = sorted(LAMS_FULL + [dip, crossover])
        map_lams = [SLOW, dip, crossover, FAST]
    else:
        lams = [SLOW, dip, 1e4]
        map_lams = [dip, 1e4]
    phis, psis = grid_points(level)
    mphis, mpsis = grid_points(level, maps=True)
    scan_jobs = [(lam, phis, psi) for lam in lams if lam > 0 for psi in psis]
    map_jobs = [(lam, mphis, psi) for lam in map_lams for psi in mpsis]
    with ProcessPoolExecutor(workers, initializer=_one_thread) as ex:
        done = list(ex.map(scan_row, scan_jobs + map_jobs, chunksize=1))
        scans, scan_cpu = [d[0] for d in done], sum(d[1] for d in done)
        rows = np.array([r for rs in scans[:len(scan_jobs)] for r in rs])
        grids = {lam: rows[rows[:, 0] == lam][:, 1:] for lam in lams}
        table = pd.DataFrame(list(ex.map(case, [(lam, grids[lam]) for lam in lams],
                                         chunksize=1)))
    maps = pd.DataFrame([r for rs in scans[len(scan_jobs):] for r in rs],
                        columns=["lam", "phi", "psi", "P2", "max_C2", "P2_boundary"])
    maps["omega_tau"] = np.tan(maps.psi)
    maps["tau"] = maps.omega_tau / OMEGA_PAPER
    maps["feasible"] = np.isfinite(maps.P2)
    for _, r in table.iterrows():
        print(f"lam={r.lam:<8g} P2*={r.P2_coupled:.6g} ({r.ratio_to_independent:.4f} of "
              f"{r.P2_independent:.6g}) phi*={r.phi:+.4f} omega tau*={r.omega_tau:.4g} "
              f"boundary={r.on_boundary} tau=0: {r.ratio_tau0:.4f}", flush=True)
    # checks that can fail: no coupled optimum above the independent one; phi = 0 and the
    # chemistry-only limit below the best; every map value below the independent optimum
    t = table[table.lam > 0]
    assert np.all(table.P2_coupled <= table.P2_independent + table.P2_independent_error
                  + table.P2_coupled_error), "a coupled optimum above the independent one"
    assert np.all(t.P2_coupled >= t.P2_mech_only * (1 - 1e-4)), "phi = 0 beats the best"
    for lam, m in maps.groupby("lam"):
        ind = gs.continuum_optimum(lam, tol=TOL)
        assert np.nanmax(m.P2) <= ind.P2 + ind.error_estimate, f"map above P2* at {lam}"
    params = dict(resolution=level, dip_lam=dip, crossover_lam=crossover, p_scan=P_SCAN, penalty=PENALTY, tol=TOL, psi_max=PSI_MAX,
                  grid=[len(phis), len(psis)], map_grid=[len(mphis), len(mpsis)],
                  workers=workers, omega=OMEGA_PAPER)
    OUT.mkdir(exist_ok=True)
    stamp(table, OUT / "coupling.csv", __file__, params)
    stamp(maps, OUT / "coupling_maps.csv", __file__, params)
    main_cpu = time.process_time() - c0          # landmarks and checks, in this process
    cpu = pd.DataFrame([("cpu_seconds_scans", scan_cpu), ("cpu_seconds_main", main_cpu),
                        ("cpu_seconds_total",
                         scan_cpu + main_cpu + float(table.cpu_seconds.sum())),
                        ("seconds_wall", time.perf_counter() - t0)], columns=["quantity", "value"])
    stamp(pd.concat([summary(table, dip, crossover), cpu], ignore_index=True),
          OUT / "coupling_summary.csv", __file__, params)
    figure(table, maps, OUT / "coupling.png", OUT / "coupling_maps.png")
    print(f"study_coupling: {len(lams)} lambdas, {len(maps)} map points in "
          f"{time.perf_counter() - t0:.0f} s", flush=True)


def redraw():
    """The two figures again from the tables in the output folder (``--figures``)."""
    figure(pd.read_csv(OUT / "coupling.csv"), pd.read_csv(OUT / "coupling_maps.csv"),
           OUT / "coupling.png", OUT / "coupling_maps.png")


if __name__ == "__main__":
    redraw() if sys.argv[1:] == ["--figures"] else main()
