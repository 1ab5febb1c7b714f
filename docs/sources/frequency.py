"""The frequency of the optimal gait: sup over omega, and the quasi-static limit omega -> 0."""
from __future__ import annotations

import math

import numpy as np

from _lib import lam, pct, sci, sig, table, tex

PAGE = "results/frequency.md"


def argmax_text(row):
    if row.argmax == "omega -> 0":
        return r"$\omega \to 0$"
    return rf"${sig(row.argmax_omega / (4 * math.pi ** 2), 3)} \times 4\pi^2$"


def values(data):
    d = data("continuum_omega")
    k1 = d[d.K == 1]
    rows = [[lam(r.lam), argmax_text(r), sig(r.sup_P2, 6), sig(r.P2_at_4pi2, 6),
             pct(r.gain_over_4pi2, 2)] for r in k1.itertuples()]
    k2 = d[d.K == 2]
    static = k1[k1.argmax == "omega -> 0"]
    interior = k1[k1.argmax != "omega -> 0"]
    sup = data("asymptotics_omega_sup")
    approach = data("asymptotics_omega_approach")
    slopes = []
    for x, g in approach.groupby("lam"):
        g = g[g.omega_over_4pi2 <= 1e-2]
        slopes.append((x, float(np.polyfit(np.log(g.omega_over_4pi2),
                                           np.log(np.abs(g.P2_minus_limit)), 1)[0])))
    s16 = sup[sup.L == 16]
    s64 = sup[sup.L == 64]
    k2_dev = np.nanmax(np.abs(s16.P2_sup_K2 - s16.P2_sup_K1) / s16.P2_sup_K1)
    fourier_rows = [[lam(r.lam), str(r.L), "$\\omega \\to 0$" if r.argmax == "omega -> 0"
                     else f"${sig(r.argmax_omega_over_4pi2_K1, 3)} \\times 4\\pi^2$",
                     pct(r.P2_sup_K1 / r.P2_paper_omega - 1, 2)] for r in sup.itertuples()]
    return dict(
        table=table([r"$\lambda$", r"best $\omega$", r"$\sup_\omega P_2^*$",
                     r"$P_2^*$ at $\omega = 4\pi^2$", "gain"], rows),
        static_from=lam(static.lam.min()), interior_to=lam(interior.lam.max()),
        max_gain=pct(k1.gain_over_4pi2.max(), 3), max_gain_lam=lam(k1.lam[k1.gain_over_4pi2.idxmax()]),
        top_gain=sci(k1.gain_over_4pi2.iloc[-1], 1), top_lam=lam(k1.lam.iloc[-1]),
        k2_lams=", ".join(lam(x) for x in k2.lam), k2_worst=sci(np.nanmax(np.abs(k2.gain_K2)), 1),
        threshold=sig(4 * math.pi ** 2 / (1 + 8 * math.pi ** 2), 5),
        slopes=", ".join(f"{sig(s, 3)} ($\\lambda = {tex(lam(x))}$)" for x, s in slopes),
        fourier_table=table([r"$\lambda$", "L", r"best $\omega$", r"gain over $4\pi^2$"],
                            fourier_rows),
        k2_fourier=sci(k2_dev, 1), n_fourier=len(s16), L64=", ".join(lam(x) for x in s64.lam),
    )
