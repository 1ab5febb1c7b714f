"""Asymptotic limits of the optimum: small lam, omega -> 0, large lam.

K = 1 (and K = 2 where said), C2 = 1/2, amplitude <= 1, no uniform chemical mode.

* Small lam (:mod:`gaitsearch.asymptotics.small_lambda`): finite-difference slopes
  ``(P2*(lam) - 1/(4 pi))/lam`` of certified Fourier optima for lam = 1e-4 .. 1e-2 and L = 1 .. 64,
  against the derived ``a = -1/(8 pi^3)``.  Table ``data/asymptotics_small_lambda.csv``.
* omega -> 0 (:mod:`gaitsearch.asymptotics.quasi_static`): the limit problem solved directly;
  the approach ``P2*(omega) - P2*(0)`` of certified optima
  (``data/asymptotics_omega_approach.csv``);
  for a lam grid the sup over omega of the certified optimum with its argmax (0 = the limit),
  K = 1 and K = 2, L = 16, and at three lams L = 64 (``data/asymptotics_omega_sup.csv``).
* Large lam (:mod:`gaitsearch.asymptotics.edge_layer`): c of ``P2* ~ c lam^(1/4)`` and the
  optimum's parts (``data/asymptotics_edge_constant.csv``); the unreduced discretised inner
  problem under refinement (``data/asymptotics_edge_refinement.csv``); the leading-order control
  evaluated exactly at lam = 1e4 .. 10^8.5 (each resolved: L >= 40 sqrt(lam)) and certified
  Fourier optima at lam = 1e2 .. 1e5, L = 32 .. 128 with their amplitude and gain split
  (``data/asymptotics_edge_approach.csv``).

Figure ``data/asymptotics.png`` (with the rms f1 and u1 of the certified Fourier optimum near
the seam, in the stretched coordinate, against the leading-order optimum at lam = 1e4, 1e5).  Run: ``python experiments/study_asymptotics.py``
(``GAITSEARCH_RESOLUTION=full`` for the committed tables).
"""
import math
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import gaitsearch as gs  # noqa: E402
from gaitsearch.asymptotics import edge_layer as el  # noqa: E402
from gaitsearch.asymptotics import quasi_static as qs  # noqa: E402
from gaitsearch.asymptotics import small_lambda as sl  # noqa: E402
from _resolution import resolution  # noqa: E402
from gaitsearch.optimization.certified import Infeasible  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402

OUT = output_dir()
P2_0 = 1 / (4 * math.pi)


def small_lambda_table(Ls, lams):
    rows = []
    for L in Ls:
        for lam in lams:
            g = gs.optimize(gs.Basis(L=L), lam)
            rows.append(dict(L=L, lam=lam, P2=g.P2, slope=(g.P2 - P2_0) / lam,
                             a=sl.SLOPE, gap_certificate=g.gap))
    t = pd.DataFrame(rows)
    t["slope_minus_a"] = t.slope - t.a
    return t


def omega_approach_table(lams, ws, L):
    rows = []
    for lam in lams:
        try:
            P0 = qs.static_optimum(lam, L).P2
        except Infeasible:
            P0 = math.nan
        for w in ws:
            try:
                P = gs.optimize(gs.Basis(L=L, omega=w * gs.OMEGA_PAPER), lam).P2
            except Infeasible:
                P = math.nan
            rows.append(dict(lam=lam, L=L, omega_over_4pi2=w, P2=P, P2_limit=P0,
                             P2_minus_limit=P - P0))
    return pd.DataFrame(rows)


def omega_sup_table(lams, L, Ks):
    rows = []
    for lam in lams:
        row = dict(lam=lam, L=L,
                   P2_paper_omega=gs.optimize(gs.Basis(L=L), lam).P2)
        for K in Ks:
            r = qs.sup_over_omega(lam, L=L, K=K)
            row[f"P2_sup_K{K}"] = r["P2"]
            row[f"argmax_omega_over_4pi2_K{K}"] = r["omega"] / gs.OMEGA_PAPER
            row[f"P2_limit_K{K}"] = r["limit"]
        rows.append(row)
    t = pd.DataFrame(rows)
    t["argmax"] = np.where(t.argmax_omega_over_4pi2_K1 == 0.0, "omega -> 0", "interior")
    return t


def edge_refinement_table(levels):
    c = el.leading_constant()["c"]
    rows = []
    for n_layer, n_outer in levels:
        t0 = time.perf_counter()
        ch, sol = el.discretised_problem(n_layer, n_outer)
        rows.append(dict(n_layer=n_layer, n_outer=n_outer, c_h=ch, gap_certificate=sol.gap,
                         c_reduced=c, error=c - ch, seconds=time.perf_counter() - t0))
    t = pd.DataFrame(rows)
    t["richardson"] = np.r_[np.nan, 2 * t.c_h.values[1:] - t.c_h.values[:-1]]
    t["error_ratio"] = np.r_[np.nan, t.error.values[:-1] / t.error.values[1:]]
    return t


def edge_approach_table(lams_ctrl, L_ctrl, lams_fourier, Ls):
    c = el.leading_constant()["c"]
    rows = []
    for lam in lams_ctrl:
        L = L_ctrl(lam)
        S, U = el.asymptotic_control(lam, L)
        r = el.evaluate_amplitudes(S, U, lam, gs.OMEGA_PAPER, split=True)
        rows.append(dict(kind="leading-order control", lam=lam, L=L, **r))
    for lam in lams_fourier:
        for L in Ls:
            g = gs.optimize(gs.Basis(L=L), lam)
            rows.append(dict(kind="certified Fourier optimum", lam=lam, L=L, P2=g.P2,
                             C2=g.C2_mech + g.C2_chem, amplitude=g.amplitude,
                             **el.fourier_optimum_split(g)))
    t = pd.DataFrame(rows)
    for col in ("P2", "P2_s_only", "P2_u_only", "P2_cross"):
        t[col + "_scaled"] = t[col] / t.lam**0.25
    t["c"] = c
    t["relative_difference"] = (c * t.lam**0.25 - t.P2) / (c * t.lam**0.25)
    return t


def _profiles(S, U, lam, n=4096, widths=12.0):
    """rms f1 and u1 (time average) on X = sqrt(lam)(y - 1/2) in [-widths, widths] from the
    harmonic-1 amplitudes S, U (modes -L..L)."""
    L = (len(S) - 1) // 2
    X = np.linspace(-widths, widths, n)
    y = 0.5 + X / math.sqrt(lam)
    l = np.arange(-L, L + 1)
    E = np.exp(2j * math.pi * np.outer(y, l))
    f = E @ (-2j * math.pi * l * S)
    u = E @ U
    return X, np.abs(f) / math.sqrt(2), np.abs(u) / math.sqrt(2)


def profile_panel(a, lam, L):
    """Fourier optimum against the leading-order optimum near the seam, stretched."""
    g = gs.optimize(gs.Basis(L=L), lam)
    spec = g.control.spectrum
    for (S, U), style, name in (((spec[0, 0], spec[1, 0]), "-", f"Fourier optimum $L = {L}$"),
                                (el.asymptotic_control(lam, 4096), "--", "leading order")):
        X, f, u = _profiles(S, U, lam)
        a.plot(X, f * lam**-0.25, "C0" + style, label=rf"$f_1\,\lambda^{{-1/4}}$, {name}")
        a.plot(X, u, "C3" + style, label=rf"$u_1$, {name}")
    a.set(xlabel=r"$X = \sqrt{\lambda}\,(y - 1/2)$, wrapped at the seam",
          ylabel="rms amplitude",
          title=rf"the optimum near the seam, $\lambda = {plots.tex_number(lam)}$")
    a.legend(fontsize=7)


def figure(small, approach, sup, refine, edge, path, L_profile):
    """Six panels: the small-lambda slope, the omega -> 0 approach, the sup over omega, the
    approach to c lambda^(1/4) (against the continuum optimum), the optimum near the seam."""
    sup = sup[sup.L == sup.L.iloc[0]]
    plots.style()
    fig, ax = plt.subplots(2, 3, figsize=(15, 8.2), layout="constrained")
    profile_panel(ax[0, 2], 1e4, L_profile)
    profile_panel(ax[1, 2], 1e5, L_profile)
    a = ax[0, 0]
    for L, grp in small.groupby("L"):
        a.semilogx(grp.lam, grp.slope * 1e3, "o-", ms=3, label=rf"$L = {L}$")
    a.axhline(sl.SLOPE * 1e3, color="k", ls="--", label=r"derived $a = -1/(8\pi^3)$")
    a.set(xlabel=r"$\lambda$", ylabel=r"$10^3\,(P_2^* - 1/(4\pi))/\lambda$",
          title=r"slow turnover: the slope of certified optima")
    a.legend(fontsize=7)
    a = ax[0, 1]
    for lam, grp in approach.groupby("lam"):
        d = np.abs(grp.P2_minus_limit)
        a.loglog(grp.omega_over_4pi2, d, "o-", ms=3,
                 label=rf"$\lambda = {plots.tex_number(lam)}$")
    w = np.array([1e-4, 1e-1])
    a.loglog(w, 0.05 * w**2, "k:", label=r"$\propto \omega^2$")
    a.set(xlabel=r"$\omega / (4\pi^2)$", ylabel=r"$|P_2^*(\omega) - P_2^*(0)|$",
          title=r"$\omega \to 0$: the approach to the quasi-static problem")
    a.legend(fontsize=7)
    a = ax[1, 0]
    a.axhline(1.0, color="0.6", lw=0.8, ls="--")
    a.semilogx(sup.lam, sup.P2_sup_K1 / sup.P2_paper_omega, "o-",
               label=r"$\sup_\omega P_2^*$ / at $4\pi^2$")
    lim = sup.P2_limit_K1 / sup.P2_paper_omega
    a.semilogx(sup.lam, lim, "s--", ms=4, label=r"$\omega \to 0$ limit / at $4\pi^2$")
    a2 = a.twinx()
    a2.semilogx(sup.lam, np.where(sup.argmax_omega_over_4pi2_K1 > 0,
                                  sup.argmax_omega_over_4pi2_K1, np.nan), "r^", ms=4)
    a2.set_ylabel(r"$\arg\max\,\omega / (4\pi^2)$ (none: $\omega \to 0$)", color="r")
    a.set(xlabel=r"$\lambda$", ylabel="ratio",
          title=rf"the sup over $\omega$ ($L = {sup.L.iloc[0]}$, $K = 1$)")
    a.legend(fontsize=7, loc="upper left")
    a = ax[1, 1]
    c = el.leading_constant()["c"]
    lams = np.logspace(2, 9, 15)
    cont = np.array([gs.continuum_optimum(lam).P2 for lam in lams])
    a.loglog(lams, np.abs(1 - cont / (c * lams**0.25)), "-", color="0.4", lw=1.6,
             label="continuum optimum (every control)")
    ctrl = edge[edge.kind == "leading-order control"]
    a.loglog(ctrl.lam, np.abs(ctrl.relative_difference), "ko-", ms=3,
             label="leading-order control (exact evaluation)")
    four = edge[edge.kind == "certified Fourier optimum"]
    for L, grp in four.groupby("L"):
        a.loglog(grp.lam, np.abs(grp.relative_difference), "o-", ms=3,
                 label=rf"Fourier optimum $L = {L}$")
    ref = lams[lams >= 1e3]
    a.loglog(ref, lams[-1] ** 0.5 * abs(1 - cont[-1] / (c * lams[-1] ** 0.25)) * ref**-0.5,
             "k:", label=r"$\propto \lambda^{-1/2}$")
    a.set(xlabel=r"$\lambda$", ylabel=r"$|1 - P_2 / (c\,\lambda^{1/4})|$",
          title=rf"fast turnover: $P_2^* \sim c\,\lambda^{{1/4}}$, $c = {c:.5f}$")
    a.legend(fontsize=7)
    plots.panel_labels([ax[0, 0], ax[0, 1], ax[0, 2], ax[1, 0], ax[1, 1], ax[1, 2]])
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main():
    full = resolution() == "full"
    t0 = time.perf_counter()
    small = small_lambda_table((1, 2, 4, 8, 16, 32, 64) if full else (1, 4, 16),
                               (1e-4, 3e-4, 1e-3, 3e-3, 1e-2) if full else (1e-4, 1e-3, 1e-2))
    approach = omega_approach_table((1.0, 10.0, 100.0, 1e3, 1e4),
                                    np.logspace(-4, 0, 9 if full else 5), 16 if full else 8)
    sup = omega_sup_table(np.logspace(-2, 5, 15 if full else 4), 16 if full else 8,
                          (1, 2) if full else (1,))
    if full:   # the same sup with the layer better resolved, where omega -> 0 wins at L = 16
        sup = pd.concat([sup, omega_sup_table((10**1.5, 1e3, 1e4), 64, (1,))], ignore_index=True)
    refine = edge_refinement_table([(20, 40), (40, 80), (80, 160), (160, 320)] if full
                                   else [(20, 40), (40, 80)])
    edge = edge_approach_table(
        np.logspace(4, 8.5, 10) if full else np.logspace(4, 7, 3),
        lambda lam: int(min(2**20, max(2**14, 2 ** math.ceil(math.log2(40 * math.sqrt(lam)))))),
        (1e2, 1e3, 1e4, 1e5) if full else (1e3, 1e4), (32, 64, 128) if full else (16, 32))
    p = el.leading_constant()
    const = pd.DataFrame([dict(beta=el.BETA, **p,
                               c_refined=refine.richardson.iloc[-1],
                               c_refinement_error=abs(refine.richardson.iloc[-1] - p["c"]))])
    params = dict(resolution=resolution())
    for name, table in (("small_lambda", small), ("omega_approach", approach),
                        ("omega_sup", sup), ("edge_refinement", refine),
                        ("edge_approach", edge), ("edge_constant", const)):
        stamp(table, OUT / f"asymptotics_{name}.csv", __file__, params)
    figure(small, approach, sup, refine, edge, OUT / "asymptotics.png", 128 if full else 32)
    print(const.T.to_string())
    print(sup.to_string())
    print(refine.to_string())
    print(edge.to_string())
    print(f"{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
