"""The answer in one figure: the continuum optimum P2*(lambda) against the 8-coefficient ansatz
and the two limit laws.

:func:`headline` draws from tables (the columns of ``data/continuum.csv``,
``data/optP2.csv``, ``data/asymptotics_edge_constant.csv``, ``data/asymptotics_small_lambda.csv``
and ``data/continuum_summary.csv``), so the figure is redrawn whenever those tables are:
(a) P2* with its error bars over lambda = 1e-2 ... 1e12 (log-log), the ansatz optimum with its
plateau ``1/(1/pi + 12 pi - 4 sqrt(1 + 8 pi^2))``, the travelling-wave value 1/(4 pi) and the
asymptote ``c lambda^(1/4)``; (b) the small-lambda side on a linear scale: the law
``1/(4 pi) + a lambda`` and the dip of P2*.
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from gaitsearch.plots.fields import panel_labels, style

__all__ = ["headline", "headline_tables", "HEADLINE_TABLES"]

#: the tables the headline figure reads, by role
HEADLINE_TABLES = {"continuum": "continuum.csv", "ansatz": "optP2.csv",
                   "edge_constant": "asymptotics_edge_constant.csv",
                   "small_lambda": "asymptotics_small_lambda.csv",
                   "summary": "continuum_summary.csv"}


def headline_tables(*folders) -> dict:
    """The tables of :func:`headline` as DataFrames, each from the first of ``folders`` that
    holds it (e.g. a run's output folder, then the committed ``data/``)."""
    out = {}
    for role, name in HEADLINE_TABLES.items():
        for folder in folders:
            path = Path(folder) / name
            if path.exists():
                out[role] = pd.read_csv(path)
                break
        else:
            raise FileNotFoundError(f"{name} is in none of {[str(f) for f in folders]}")
    return out


def _summary_value(summary, quantity):
    row = summary[summary.quantity == quantity]
    return float(row.value.iloc[0]) if len(row) else float("nan")


def headline(continuum, ansatz, edge_constant, small_lambda, summary=None):
    """The headline figure (module docstring) from the tables' DataFrames; returns the figure.

    ``c`` is the ``c_refined`` column of ``edge_constant`` (the constant of
    ``P2* ~ c lambda^(1/4)``), ``a`` the ``a`` column of ``small_lambda`` (the slope of
    ``P2* = 1/(4 pi) + a lambda + ...``), the dip the ``dip_lam``, ``dip_P2`` rows of
    ``summary``.
    """
    style()
    ok = continuum[(continuum.status == "converged") & (continuum.lam > 0)].sort_values("lam")
    ans = ansatz[ansatz.lam > 0].sort_values("lam")
    c = float(edge_constant.c_refined.iloc[0])
    a = float(small_lambda.a.iloc[0])
    P_tw = 1 / (4 * math.pi)
    P_inf = 1 / (1 / math.pi + 12 * math.pi - 4 * math.sqrt(1 + 8 * math.pi**2))
    rel = float((ok.P2_error / ok.P2).max())
    fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.0), layout="constrained",
                             width_ratios=[1.35, 1.0])

    ax = axes[0]
    lam = np.geomspace(ok.lam.min(), ok.lam.max(), 400)
    ax.axhline(P_tw, color="0.75", lw=0.8, zorder=0)
    ax.axhline(P_inf, color="0.75", lw=0.8, ls="-.", zorder=0)
    ax.errorbar(ok.lam, ok.P2, yerr=ok.P2_error, fmt="o-", ms=3.5, lw=1.2, capsize=2,
                color="C0", label=rf"continuum optimum $P_2^*$ (error bars $\leq$ "
                                  rf"{_sci(rel)} relative)")
    ax.plot(ans.lam, ans.P2, "--", color="C1", lw=1.4, label="8-coefficient ansatz optimum")
    big = lam[lam >= 10.0]
    ax.plot(big, c * big**0.25, ":", color="C3", lw=1.8, zorder=5,
            label=rf"asymptote $c\,\lambda^{{1/4}}$, $c = {c:.4f}$")
    ax.set(xscale="log", yscale="log", xlim=(0.3 * ok.lam.min(), 3 * ok.lam.max()),
           xlabel=r"$\lambda$ (turnover / friction time scales)",
           ylabel=r"$P_2$ at $C_2 = 1/2$, $\langle f_1^2 + u_1^2\rangle \leq 1$",
           title=r"the optimum over every admissible control")
    ax.text(ok.lam.max(), P_tw * 0.93, r"travelling wave at $\lambda = 0$: $1/(4\pi)$",
            fontsize=8, color="0.35", va="top", ha="right")
    ax.text(ok.lam.max(), P_inf * 1.08, rf"ansatz plateau ${P_inf:.4f}$", fontsize=8,
            color="0.35", va="bottom", ha="right")
    ax.legend(loc="upper left", fontsize=8)

    ax = axes[1]
    small = ok[ok.lam <= 1e3]
    lam_s = np.geomspace(small.lam.min(), 1e3, 300)
    ax.axhline(P_tw, color="0.75", lw=0.8, zorder=0)
    ax.errorbar(small.lam, small.P2, yerr=small.P2_error, fmt="o-", ms=3.5, lw=1.2, capsize=2,
                color="C0", label=r"$P_2^*$")
    ans_s = ans[ans.lam <= 1e3]
    ax.plot(ans_s.lam, ans_s.P2, "--", color="C1", lw=1.4, label="ansatz")
    law = lam_s[lam_s <= 15.0]
    ax.plot(law, P_tw + a * law, "-", color="C2", lw=1.2,
            label=rf"$1/(4\pi) + a\lambda$, $a = -1/(8\pi^3) = {a:.3g}$")
    if summary is not None:
        dip_lam, dip_P2 = _summary_value(summary, "dip_lam"), _summary_value(summary, "dip_P2")
        if np.isfinite(dip_lam):
            ax.plot([dip_lam], [dip_P2], "v", color="C3", ms=7,
                    label=rf"dip: $\lambda = {dip_lam:.3g}$, $P_2^* = {dip_P2:.4f}$")
    ax.set(xscale="log", ylim=(0.0, 0.32), xlim=(small.lam.min(), 1e3), xlabel=r"$\lambda$",
           ylabel=r"$P_2$", title="slow turnover: the dip and the crossover")
    ax.legend(loc="upper left", fontsize=8)
    panel_labels(axes)
    return fig


def _sci(x):
    """``x`` as math text: 4e-5 -> 4 \\times 10^{-5}."""
    e = math.floor(math.log10(x))
    m = x / 10.0**e
    return rf"${m:.0f} \times 10^{{{e}}}$" if round(m) != 10 else rf"$10^{{{e + 1}}}$"
