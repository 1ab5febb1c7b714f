"""The continuum optimum P2*(lambda): its values, laws, dip, crossover and mechanism."""
from __future__ import annotations

import numpy as np

from _lib import lam, loglog_slope, nearest, sci, sig, table

PAGE = "results/continuum.md"

SHOWN = (0.0, 1e-2, 1.4, 17, 89, 1.06e3, 1.27e4, 1.8e6, 1.1e8, 7e9, 1e12)
CORRECTION_RANGE = (1e3, 1e10)     # where P2*/(c lam^1/4) - 1 stands well above the error bars


def crossing(x, y, level, log_y=False):
    """The x where y first falls below level, interpolated linearly in log x (and in log y)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    i = int(np.argmax(y < level))
    if i == 0:
        raise ValueError("no crossing")
    if log_y:
        y, level = np.log(np.maximum(y, 1e-300)), np.log(level)
    t = (y[i - 1] - level) / (y[i - 1] - y[i])
    return float(np.exp(np.log(x[i - 1]) + t * (np.log(x[i]) - np.log(x[i - 1]))))


def ansatz_at(ansatz, lams, plateau):
    """The ansatz optimum at lams: log-interpolated on its own grid, its plateau beyond it."""
    a = ansatz[ansatz.lam > 0]
    out = []
    for x in lams:
        if x == 0:
            out.append(float(ansatz.P2.iloc[0]))
        elif x > a.lam.max():
            out.append(plateau)
        else:
            out.append(float(np.exp(np.interp(np.log(x), np.log(a.lam), np.log(a.P2)))))
    return out


def values(data):
    d = data("continuum")
    edge = data("asymptotics_edge_constant").iloc[0]
    ansatz = data("optP2")
    c, c_err = float(edge.c), float(edge.c_refinement_error)
    plateau = data.value("optP2_summary", "P2_fast_turnover")
    slow = data.value("optP2_summary", "P2_slow_turnover")

    rows = [nearest(d, "lam", x) for x in SHOWN]
    ans = ansatz_at(ansatz, [r.lam for r in rows], plateau)
    value_rows = [[lam(r.lam), sig(r.P2, 6), sci(r.P2_error), sig(a, 4), sig(r.P2 / a, 3),
                   "" if r.lam == 0 else sig(r.P2 / (c * r.lam ** 0.25), 4)]
                  for r, a in zip(rows, ans)]

    big = d[(d.lam >= CORRECTION_RANGE[0]) & (d.lam <= CORRECTION_RANGE[1])]
    dev = big.P2 / (c * big.lam ** 0.25) - 1
    last2 = d.iloc[-2:]
    local_exponent = float(np.log(last2.P2.iloc[1] / last2.P2.iloc[0])
                           / np.log(last2.lam.iloc[1] / last2.lam.iloc[0]))
    top = d.iloc[-1]

    dip = {q: data.value("continuum_summary", f"dip_{q}")
           for q in ("lam", "P2", "P2_error", "relative_depth")}
    adip = {"lam": data.value("optP2_summary", "dip lambda"),
            "P2": data.value("optP2_summary", "dip P2"),
            "relative_depth": data.value("optP2_summary", "dip depth relative")}

    pos = d[d.lam > 0]
    theta_rise = float(np.max(np.diff(pos.theta_s.to_numpy())))
    travel_rise = float(np.max(np.diff(pos.travelling_s.to_numpy())))
    steps = np.abs(np.diff(pos.travelling_s.to_numpy()))
    i = int(np.argmax(steps))
    cross = pos[(pos.lam > 1) & (pos.lam < 1e3)]
    crossover_rows = [[lam(r.lam), sig(r.theta_s, 3), sig(r.travelling_s, 3), sig(r.C2_mech, 3),
                       sig(r.C2_chem, 3), sig(r.u_jump, 3)] for r in cross.itertuples()]

    split_rows = [[lam(r.lam), sig(r.P2_s_only / r.P2, 3), sig(r.P2_u_only / r.P2, 3),
                   sig(r.P2_cross / r.P2, 3), sig(r.amplitude_chem, 3)]
                  for r in (nearest(d, "lam", x) for x in (1.4, 17, 89, 1.06e3, 1.27e4, 1.8e6,
                                                          1.1e8, 1e12))]
    fast = d[d.lam >= 1e6]
    jump = d[d.lam >= 1e6]
    e = data("continuum_edge")
    e_big = e[e.lam >= 1e8]
    profile = []
    for xi in (1e-3, 0.1, 1.0, 3.0):
        at = e_big.groupby("lam").apply(lambda g: g.iloc[int(np.argmin(np.abs(np.log(g.xi / xi))))],
                                        include_groups=False)
        f = at.abs_f1.to_numpy() * at.index.to_numpy() ** -0.25
        profile.append([sig(float(at.xi.iloc[0]), 2), sig(f.min(), 4), sig(f.max(), 4),
                        sig(at.abs_u1.min(), 3), sig(at.abs_u1.max(), 3)])
    return dict(
        n=len(d), lam_max=lam(d.lam.max()), all_converged=bool((d.status == "converged").all()),
        worst_rel=sci((d.P2_error / d.P2).max()), worst_rel_lam=lam(d.lam[(d.P2_error / d.P2).idxmax()]),
        figure=data.figure("continuum"),
        edge_figure=data.figure("continuum_edge"),
        value_table=table([r"$\lambda$", r"$P_2^*$", "estimated error", "8-coefficient ansatz",
                           r"$P_2^*$ / ansatz", r"$P_2^*/(c\lambda^{1/4})$"], value_rows),
        c=sig(c, 6), c_err=sci(c_err, 1), beta=sig(edge.beta, 3),
        top_lam=lam(top.lam), top_P2=sig(top.P2, 6), top_err=sci(top.P2_error, 1),
        top_ratio=sig(top.P2 / ans[-1], 3), plateau=sig(plateau, 6), slow=sig(slow, 6),
        local_exponent=sig(local_exponent, 5),
        last_lams=f"{lam(last2.lam.iloc[0])}, {lam(last2.lam.iloc[1])}",
        corr_lo=lam(CORRECTION_RANGE[0]), corr_hi=lam(CORRECTION_RANGE[1]),
        corr_exponent=sig(loglog_slope(big.lam, dev), 3),
        corr_coefficient=sig(float(np.median(dev * np.sqrt(big.lam))), 3),
        corr_spread=sig(float(np.ptp(dev * np.sqrt(big.lam))), 2),
        dip_lam=sig(dip["lam"], 5), dip_P2=sig(dip["P2"], 6), dip_err=sci(dip["P2_error"], 1),
        dip_depth=sig(100 * dip["relative_depth"], 4),
        adip_lam=sig(adip["lam"], 4), adip_P2=sig(adip["P2"], 4),
        adip_depth=sig(100 * adip["relative_depth"], 3),
        half_travel=sig(crossing(pos.lam, pos.travelling_s, 0.5), 3),
        theta_001=sig(crossing(pos.lam, pos.theta_s, 0.01, log_y=True), 3),
        travel_09=lam(crossing(pos.lam, pos.travelling_s, 0.9)),
        travel_01=lam(crossing(pos.lam, pos.travelling_s, 0.1)),
        travel_decades=sig(np.log10(crossing(pos.lam, pos.travelling_s, 0.1)
                                    / crossing(pos.lam, pos.travelling_s, 0.9)), 2),
        fourier_theta=", ".join(f"{sig(r.theta_below_001_lambda, 4)} (L = {r.L})"
                                for r in data("study_bases_transitions").itertuples()),
        ansatz_theta_001=sig(data.value("TWtoSWtransition_summary",
                                        "lambda where theta falls below 0.01"), 4),
        theta_rise=sci(max(theta_rise, 0.0), 1), travel_rise=sci(max(travel_rise, 0.0), 1),
        biggest_step=sig(steps[i], 2),
        step_from=lam(pos.lam.iloc[i]), step_to=lam(pos.lam.iloc[i + 1]),
        step_decades=sig(np.log10(pos.lam.iloc[i + 1] / pos.lam.iloc[i]), 2),
        crossover_table=table([r"$\lambda$", r"$\theta$ of $s_1$", r"travelling fraction of $s_1$",
                               r"$C_{2,\mathrm{mech}}$", r"$C_{2,\mathrm{chem}}$",
                               r"seam jump of $u_1$"], crossover_rows),
        split_table=table([r"$\lambda$", r"$s_1$ alone", r"$u_1$ alone", "cross term",
                           r"share of the amplitude in $u_1$"], split_rows),
        amp_mech=sig(fast.amplitude_mech.min(), 3),
        amp_chem=sig(fast.amplitude_chem.max(), 2),
        C2_chem_inf=sig(top.C2_chem, 3), C2_mech_inf=sig(top.C2_mech, 3),
        u_share=pct_of(top.P2_u_only / top.P2), cross_share=pct_of(top.P2_cross / top.P2),
        jump_exponent=sig(loglog_slope(jump.lam, jump.u_jump), 3),
        jump_max=sig(d.u_jump.max(), 2), jump_max_lam=lam(d.lam[d.u_jump.idxmax()]),
        jump_top=sig(top.u_jump, 2),
        profile_table=table([r"$\xi$", r"$\lvert f_1\rvert\,\lambda^{-1/4}$: least",
                             "largest", r"$\lvert u_1\rvert$: least", "largest"], profile),
        profile_n=e_big.lam.nunique(), profile_lo=lam(e_big.lam.min()), Ubar=sig(edge.Ubar, 3),
    )


def pct_of(x):
    return f"{sig(100 * float(x), 3)}%"
