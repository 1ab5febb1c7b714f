"""Coupled actuation: one chemical drive for both controls, and what the crawler loses."""
from __future__ import annotations

import math

import numpy as np

from _lib import lam, pct, sci, sig, table, tex

PAGE = "results/coupling.md"


def _wt(x):
    return "0" if x == 0 else sig(x, 3)


def values(data):
    d = data("coupling")
    s = lambda q: data.value("coupling_summary", q)  # noqa: E731
    pos = d[d.lam > 0]
    rows = []
    for r in d.itertuples():
        rows.append([lam(r.lam), sig(r.P2_independent, 6), sig(r.P2_coupled, 6),
                     sci(r.P2_coupled_error, 1), sig(r.ratio_to_independent, 4),
                     sig(r.phi, 4), _wt(r.omega_tau), sig(r.ratio_tau0, 4),
                     "" if r.lam == 0 else sig(r.independent_coherence, 4)])
    fields = []
    for r in pos.itertuples():
        fields.append([lam(r.lam), f"{sig(r.independent_r_re, 4)} {'+' if r.independent_r_im >= 0 else '-'} "
                       f"{sig(abs(r.independent_r_im), 2)}i",
                       "unreachable" if not math.isfinite(r.phi_reproducing) else
                       f"{sig(r.phi_reproducing, 4)}, {_wt(r.omega_tau_reproducing)}",
                       f"{sig(r.r_re, 4)} {'+' if r.r_im >= 0 else '-'} {sig(abs(r.r_im), 2)}i",
                       sig(r.proportional_C2, 3), sig(r.proportional_P2 / r.P2_independent, 3),
                       sig(r.residual_layer_share, 3) if 3 / math.sqrt(r.lam) < 0.5 else "",
                       sig(r.amplitude_chem, 2)])
    fast = pos[pos.lam >= 1e6]
    slow = pos[pos.lam <= 0.1]
    free = pos[pos.ratio_to_independent >= 0.999]
    delayed = pos[pos.ratio_to_independent - pos.ratio_tau0 > 1e-3]   # the delay gains
    worst = pos.loc[pos.ratio_to_independent.idxmin()]
    maps = data("coupling_maps")
    infeasible = maps.groupby("lam").feasible.apply(lambda f: 1 - f.mean())
    ind_P2 = {k: float(d.loc[np.isclose(d.lam, k), "P2_independent"].iloc[0])
              for k in maps.lam.unique()}
    half = {k: float((m.P2 / ind_P2[k] > 0.5).mean()) for k, m in maps.groupby("lam")}
    top = max(maps.lam.unique())
    m_top = maps[(maps.lam == top) & (maps.P2 / ind_P2[top] > 0.5)]
    big = pos[pos.lam >= 1e4]
    return dict(
        figure=data.figure("coupling"), maps_figure=data.figure("coupling_maps"),
        fields_figure=data.figure("coupling_fields"),
        fields_lams=", ".join(lam(x) for x in sorted(data("coupling_fields").lam.unique())),
        n=len(d), lam_max=lam(d.lam.max()), p_scan=int(data.meta("coupling")["params"]["p_scan"]),
        grid=" x ".join(str(v) for v in data.meta("coupling")["params"]["grid"]),
        map_grid=" x ".join(str(v) for v in data.meta("coupling")["params"]["map_grid"]),
        table=table([r"$\lambda$", "independent $P_2^*$", "best coupled $P_2^*$", "error",
                     "ratio", r"$\phi^*$", r"$\omega\tau^*$", r"ratio at $\tau = 0$",
                     "coherence of the independent optimum"], rows),
        fields_table=table([r"$\lambda$", r"$u_1/s_1$ of the independent optimum",
                            r"$(\phi, \omega\tau)$ reproducing it", r"$u_1/s_1$ of the best coupled",
                            r"$C_2$ with $u_1 := r s_1$", r"$P_2$ with $u_1 := r s_1$, relative",
                            "rest of $u_1$ in the layers", "amplitude share of $u_1$, coupled"],
                           fields),
        slow_max=lam(slow.lam.max()), slow_worst=sig(slow.ratio_to_independent.min(), 6),
        free_max=lam(free.lam.max()) if len(free) else "none",
        n_free=len(free),
        delay_from=lam(delayed.lam.min()) if len(delayed) else "none",
        delay_to=lam(delayed.lam.max()) if len(delayed) else "none",
        delay_gain=pct(s("delay_gain"), 3), delay_gain_lam=lam(s("delay_gain_lam")),
        delay_wt=sig(s("delay_omega_tau"), 3),
        worst_ratio=sig(worst.ratio_to_independent, 3), worst_lam=lam(worst.lam),
        worst_loss=pct(1 - worst.ratio_to_independent, 3),
        worst_phi=sig(worst.phi, 4), worst_wt=_wt(worst.omega_tau),
        worst_coherence=sig(worst.independent_coherence, 3),
        c_coupled=sig(s("c_coupled"), 4), c_independent=sig(s("c_independent"), 4),
        c_ratio=sig(s("c_coupled") / s("c_independent"), 3), slope=sig(s("slope_coupled"), 4),
        fast_ratio_lo=sig(fast.ratio_to_independent.min(), 3),
        fast_ratio_hi=sig(fast.ratio_to_independent.max(), 3),
        fast_phi=sig(fast.phi.mean(), 4), fast_tan=sig(np.tan(fast.phi).mean(), 4),
        fast_r=sig(fast.independent_r_re.mean(), 4),
        fast_coherence=sig(1 - fast.independent_coherence.min(), 1),
        mid_coherence=sig(pos[(pos.lam >= 10) & (pos.lam <= 100)].independent_coherence.min(), 2),
        mid_coherence_lam=lam(pos.loc[pos[(pos.lam >= 10) & (pos.lam <= 100)].independent_coherence.idxmin(), 'lam']),
        worst_prop_C2=sig(worst.proportional_C2, 2),
        worst_prop_P2=sig(worst.proportional_P2 / worst.P2_independent, 2),
        worst_r=f"{sig(worst.independent_r_re, 3)} {'+' if worst.independent_r_im >= 0 else '-'} "
                f"{sig(abs(worst.independent_r_im), 2)}i",
        worst_layer=pct(worst.residual_layer_share, 2),
        big_prop_C2_lo=sig(big.proportional_C2.min(), 3),
        big_prop_C2_hi=sig(big.proportional_C2.max(), 3),
        big_prop_P2=pct(1 - (big.proportional_P2 / big.P2_independent).mean(), 2),
        big_layer=pct(big.residual_layer_share.min(), 3),
        n_boundary=int(pos.on_boundary.sum()),
        boundary_lams=", ".join(lam(x) for x in pos.lam[pos.on_boundary]) or "none",
        dip=lam(s("dip_lam")), crossover=lam(s("crossover_lam")),
        map_lams=", ".join(lam(x) for x in sorted(maps.lam.unique())),
        infeasible=", ".join(f"{pct(v, 2)} at $\\lambda = {tex(lam(k))}$"
                             for k, v in infeasible.items()),
        cpu=sig(s("cpu_seconds_total") / 60, 2),
        half=", ".join(f"{pct(v, 2)} at $\\lambda = {tex(lam(k))}$" for k, v in half.items()),
        top_lam=lam(top), top_phi_lo=sig(m_top.phi.min(), 3), top_phi_hi=sig(m_top.phi.max(), 3),
    )
