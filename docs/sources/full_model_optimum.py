"""The full model's own optimum in the edge-resolving space, lambda = 1e2 .. 1e6."""
from __future__ import annotations

import re

import numpy as np
import pandas as pd

from _lib import lam, pct, sci, sig, table, tex

from gaitsearch.full_model import DEFAULT_TOL

PAGE = "results/full-model-optimum.md"
SHOWN_EPS = (0.05, 0.2, 0.5, 1.0, 1.4, 2.0, 2.8, 4.0, 5.6, 8.0, 11.3, 16.0, 22.6, 32.0, 45.3,
             64.0)


#: what a failed rung's reason (the exception the optimiser raised) means, in the page's words
FAILURES = (
    ("DensityCollapseError", "the density reaches the solver's floor ($\\rho/\\tilde\\rho \\le "
     "10^{-6}$) at every start"),
    ("DensityBlowUpError", "the density reaches the solver's ceiling ($10^6$) at every start"),
    ("PeriodicStateError", "no resolved periodic state of any start (the resolution levels do "
     "not agree to the tolerance)"),
    ("no admissible point", "no admissible point: every trial point of the optimiser is "
     "rejected"),
    ("SolverError", "no periodic state of any start (Newton's method fails)"),
)


def eps_str(e):
    """An eps of the ladder: two significant digits, three from 10 on (11.3)."""
    return sig(e, 3) if e >= 10 else sig(e, 2)


def top_lam_row(ok, pick):
    """The row of the largest lambda at its smallest (pick=min) or largest (max) eps."""
    g = ok[ok.lam == ok.lam.max()]
    return g[g.eps == pick(g.eps)].iloc[0]


def tex_lam(x):
    return f"10^{{{int(round(np.log10(x)))}}}"


def values(data):
    t = data("full_model_optimum")
    s = data("full_model_optimum_summary")
    ok = t[t.status == "converged"]
    lams = sorted(ok.lam.unique())
    star = ok.drop_duplicates("lam").set_index("lam").P2_star
    eps_rows = [e for e in sorted(ok.eps.unique()) if e in SHOWN_EPS]
    cell = {(r.lam, r.eps): r for r in ok.itertuples()}

    def vcell(x, e):
        r = cell.get((x, e))
        if r is None:
            return "–"
        return sig(r.V_eps2, 4) + ("" if _missing(r.gain) else f" ({pct(r.gain - 1, 2)})")

    v_rows = [[r"$P_2^*$"] + [sig(star[x], 4) for x in lams]]
    v_rows += [[eps_str(e)] + [vcell(x, e) for x in lams] for e in eps_rows]
    fitted = s[s.kind == "growth exponent"].dropna(subset=["exponent"])
    growth = fitted[fitted.lams == "10000 100000 1e+06"]          # all three lambdas
    pairs = list(zip(lams[:-1], lams[1:]))
    keys = [f"exponent_{a:g}_{b:g}" for a, b in pairs]
    fit = [x for x in (1e4, 1e5, 1e6) if x in star.index]
    star_fit = float(np.polyfit(np.log(fit), np.log(star[fit]), 1)[0])

    def pair_cell(r, k):
        return "–" if k not in r or _missing(r[k]) else sig(r[k], 3)

    g_rows = [[r"$P_2^*$", sig(star_fit, 3)]
              + [sig(np.log(star[b] / star[a]) / np.log(b / a), 3) for a, b in pairs]]
    g_rows += [[eps_str(r.eps), sig(r.exponent, 3) + (
        "" if r.lams == "10000 100000 1e+06"
        else " (" + ", ".join(lam(float(v)) for v in r.lams.split()) + ")")]
        + [pair_cell(r, k) for k in keys] for _, r in fitted.iterrows()]
    thr = s[s.kind == "gain threshold"]
    params = data.meta("full_model_optimum").get("params") or {}
    ladder_top = max(params.get("eps") or [float(t.eps.max())])
    case_cpu = params.get("case_cpu")
    ends = [dict(lam=lam(r.lam), stop=r.stop, eps=eps_str(r.stop_eps),
                 end=_end(r, case_cpu),
                 zero="–" if _missing(r.eps_rho_zero) else sig(r.eps_rho_zero, 2),
                 slope=sig(r.rho_min_slope, 2), power=sig(r.rho_min_power, 2),
                 slope_v=r.rho_min_slope, power_v=r.rho_min_power,
                 zero_v=None if _missing(r.eps_rho_zero) else r.eps_rho_zero)
            for _, r in thr.iterrows()]
    end_of = {r.lam: e for (_, r), e in zip(thr.iterrows(), ends)}
    grouped = {}
    for e in ends:
        grouped.setdefault(e["end"], []).append(e["lam"])
    end_groups = [dict(lams=_and([f"${lam_tex(x)}$" for x in xs]), end=end)
                  for end, xs in grouped.items()]
    t_rows = [[lam(r.lam), "–" if np.isnan(r["eps_gain_0.01"]) else sig(r["eps_gain_0.01"], 2),
               "–" if np.isnan(r["eps_gain_0.1"]) else sig(r["eps_gain_0.1"], 2),
               eps_str(r.largest_eps), _density_range(cell[(r.lam, r.largest_eps)]),
               end_of[r.lam]["end"], end_of[r.lam]["zero"]]
              for _, r in thr.iterrows()]
    st_rows = []
    for x in lams:
        for e in (0.05, 1.0, float(ok[ok.lam == x].eps.max())):
            r = cell.get((x, e))
            if r is None:
                continue
            st_rows.append([lam(x), eps_str(e), sig(r.d50_over_layer, 3),
                            pct(r.chem_amplitude_share, 2), pct(r.chem_cost_share, 2),
                            sig(r.s_travelling, 2), sig(r.u_travelling, 2)])
    top = growth.iloc[-1] if len(growth) else None
    top_eps = float(ok.eps.max())
    top_rows = ok[ok.eps == top_eps]
    all_top = all(e["stop"] == "ladder top" for e in ends)
    cpu_stops = [e for e in ends if e["stop"] == "CPU limit"]
    other_stops = [e for e in ends
                   if e["stop"] not in ("ladder top", "CPU limit", "not computed")]
    not_computed = [e for e in ends if e["stop"] == "not computed"]
    g6 = ok[(ok.lam == ok.lam.max()) & (ok.ladder == "ladder")]
    rho_1e6 = g6[g6.eps.isin([1.0, 2.0, float(g6.eps.max())])].sort_values("eps")
    with_weak = g6[g6.weak_cost.notna()]
    weak_row = with_weak[with_weak.eps == with_weak.eps.max()].iloc[0]
    weak_none = g6[g6.weak_cost.isna()]
    ratio = ok[ok.eps == 1.0].set_index("lam")
    at1 = growth[growth.eps == 1.0]
    back = ok[pd.to_numeric(ok.weak_V_eps2, errors="coerce") <= 0].sort_values("eps")
    backwards = [rf"$\lambda = {tex_lam(x)}$ from $\epsilon = {eps_str(g.eps.iloc[0])}$ "
                 rf"(there ${tex(sci(g.weak_V_eps2.iloc[0], 2))}$)"
                 for x, g in back.groupby("lam")]
    no_weak = ok[ok.weak_V_eps2.isna()]
    last = growth.sort_values("eps").tail(3)
    drops = [rf"{sig(a.exponent - b.exponent, 2)} from $\epsilon = {eps_str(a.eps)}$ to "
             rf"{eps_str(b.eps)}" for (_, a), (_, b) in zip(last.iloc[:-1].iterrows(),
                                                             last.iloc[1:].iterrows())]
    return dict(
        c_edge=sig(float(data("asymptotics_edge_constant").iloc[0].c), 4),
        solver_tol=tex(sci(DEFAULT_TOL, 1)),
        exp_drops="; ".join(drops) if drops else "–",
        exp_faster=len(last) == 3 and (last.exponent.iloc[1] - last.exponent.iloc[2]
                                       > last.exponent.iloc[0] - last.exponent.iloc[1]),
        top_exp_ratio=pct(top.exponent / star_fit, 3) if top is not None else "–",
        backwards=_and(backwards) if backwards else "",
        rho_low=(lambda r: rf"{sig(r.rho_min, 2)} of $\tilde\rho$, at $\lambda = "
                 rf"{tex_lam(r.lam)}$, $\epsilon = {eps_str(r.eps)}$")(
            ok.loc[ok.rho_min.idxmin()]),
        no_weak=_and([rf"$\lambda = {tex_lam(x)}$ at $\epsilon = "
                      rf"{', '.join(eps_str(e) for e in g.eps)}$"
                      for x, g in no_weak.groupby("lam")]) if len(no_weak) else "",
        figure=data.figure("full_model_optimum"),
        v_table=table([r"$\epsilon$ \ $\lambda$"] + [lam(x) for x in lams], v_rows),
        growth_table=table([r"$\epsilon$", r"exponent, $10^4 \ldots 10^6$"]
                           + [rf"${tex_lam(a)} \to {tex_lam(b)}$" for a, b in pairs], g_rows),
        star_exp=sig(star_fit, 3),
        threshold_table=table([r"$\lambda$", "gain 1 %", "gain 10 %", r"largest $\epsilon$",
                               r"$\rho/\tilde\rho$ there (min to max)",
                               "what ends the ladder",
                               r"$\epsilon$ where the trend of $\rho_{\min}$ reaches 0"],
                          t_rows),
        structure_table=table([r"$\lambda$", r"$\epsilon$", r"$d_{50}/\lvert\kappa\rvert^{-1/2}$",
                               "chemical share of the amplitude", "chemical cost / cost",
                               r"travelling $s_1$", r"travelling $u_1$"], st_rows),
        ends=ends, end_groups=end_groups, top_eps=eps_str(top.eps) if top is not None else "–",
        top_exp=sig(top.exponent, 3) if top is not None else "–",
        top_ratio=_span(list((lambda r: r.V_eps2 / r.P2_star)(
            ok[(ok.eps == (top.eps if top is not None else -1)) & ok.lam.isin([1e4, 1e5, 1e6])]))),
        d50_top_fit=_span(list(ok[(ok.eps == (top.eps if top is not None else -1))
                                  & ok.lam.isin([1e4, 1e5, 1e6])].d50_over_layer)),
        d50_eps1_fit=_span(list(ok[(ok.eps == 1.0) & ok.lam.isin([1e4, 1e5, 1e6])]
                                .d50_over_layer)),
        **_d50_exponents(ok),
        d50_small_fit=_span(list(ok[(ok.eps == 0.05) & ok.lam.isin([1e4, 1e5, 1e6])]
                                 .d50_over_layer)),
        chem_cost_top=_span([100 * v for v in ok[ok.eps == (top.eps if top is not None
                                                            else -1)].chem_cost_share]),
        ratio_lo=sig((ratio.V_eps2 / ratio.P2_star).min(), 3),
        ratio_hi=sig((ratio.V_eps2 / ratio.P2_star).max(), 3),
        n_lo=int(ok.dimension.min()), n_hi=int(ok.dimension.max()),
        kkt_max=sci(ok.kkt_residual.max(), 1), cost_err=sci(ok.cost_error.max(), 1),
        cpu_1e6=_at(ok, 1e6, 1.0, "cpu_s"), it_1e6=_at(ok, 1e6, 1.0, "iterations"),
        cpu_1e6_top=_at(ok, 1e6, float(top_lam_row(ok, max).eps), "cpu_s"),
        it_1e6_top=_at(ok, 1e6, float(top_lam_row(ok, max).eps), "iterations"),
        slope_range=_span([-e["slope_v"] for e in ends]),
        power_range=_span([e["power_v"] for e in ends]),
        zero_range=_span([e["zero_v"] for e in ends]),
        eps_all_top=eps_str(top_eps), all_top=all_top, cpu_stops=cpu_stops,
        other_stops=other_stops, not_computed=not_computed, case_cpu=sig(case_cpu, 3) if case_cpu else None,
        bisections=params.get("bisections", "–"),
        ladder_top=sig(ladder_top, 2),
        rho_top_lo=sig(top_rows.rho_min.min(), 2),
        rho_top_hi=sig(top_rows.rho_max.max(), 2),
        rho1e6=", ".join(f"{sig(r.rho_min, 2)} to {sig(r.rho_max, 2)} at $\\epsilon = "
                         f"{eps_str(r.eps)}$" for r in rho_1e6.itertuples()),
        n_runs=len(ok),
        n_guess=int((ok.start == "guess").sum()) if "start" in ok else 0,
        d50_lo_eps=sig(top_lam_row(ok, min).d50_over_layer, 2),
        d50_hi_eps=sig(top_lam_row(ok, max).d50_over_layer, 2),
        hi_eps=eps_str(top_lam_row(ok, max).eps),
        chem_lo_eps=pct(top_lam_row(ok, min).chem_amplitude_share, 2),
        chem_hi_eps=pct(top_lam_row(ok, max).chem_amplitude_share, 2),
        travel_max=sig(ok[ok.lam >= 1e4][["s_travelling", "u_travelling"]].abs().max().max(), 2),
        travel_list="; ".join(_travel(ok[ok.lam == x], x) for x in lams if x < 1e4),
        exp_eps1=sig(at1.exponent.iloc[0], 3) if len(at1) else "–",
        gain_top_pct=pct(ratio.gain.loc[1e6] - 1, 3) if 1e6 in ratio.index else "–",
        est_max=sci(ok.error_estimate.max(), 1) if "error_estimate" in ok else "–",
        cpu_eps1=_cpu_range(ok, 1.0), cpu_top=_cpu_range(ok, float(ok.eps.max())),
        it_eps1=_range(ok[ok.eps == 1.0].iterations.astype(int)),
        it_top=_range(ok[ok.eps == ok.eps.max()].iterations.astype(int)),
        nt_eps1=_range(ok[ok.eps == 1.0].Nt.astype(int)),
        nt_top=_range(ok[ok.eps == ok.eps.max()].Nt.astype(int)),
        weak_cost_top=sig(weak_row.weak_cost, 3), weak_cost_eps=eps_str(weak_row.eps),
        weak_amp_top=sig(weak_row.weak_amplitude_at_cost, 2),
        weak_none_eps=sig(weak_none.eps.min(), 2) if len(weak_none) else None,
        all_active=bool(ok.amplitude_active.astype(str).eq("True").all()),
    )


def _d50_exponents(ok):
    """The exponent q of ``d50 ~ lambda^q`` (least squares over lambda = 1e4 .. 1e6) along the
    ladder: the list at a few eps (``d50_q_list``), the eps where q is closest to the
    reaction-diffusion length's -1/2 (``d50_q_best``) and q at the largest eps (``d50_q_top``)."""
    lad = ok[(ok.ladder == "ladder") & ok.lam.isin([1e4, 1e5, 1e6])]
    q = {}
    for e, g in lad.groupby("eps"):
        if len(g) == 3:
            q[float(e)] = float(np.polyfit(np.log(g.lam), np.log(g.d50), 1)[0])
    if not q:
        return dict(d50_q_list="–", d50_q_best="–", d50_q_top=-0.5, d50_q_range="–")
    top = max(q)
    shown = [e for e in (0.05, 1.0, 4.0, 8.0, 16.0) if e in q and e < top] + [top]
    best = min(q, key=lambda e: abs(q[e] + 0.5))
    return dict(
        d50_q_list=", ".join(f"{sig(q[e], 2)} at $\\epsilon = {eps_str(e)}$" for e in shown),
        d50_q_best=f"$\\epsilon = {eps_str(best)}$ ($q = {sig(q[best], 2)}$)",
        d50_q_top=q[top], d50_q_range=_span(list(q.values())))


def _travel(g, x):
    """'from a at eps = e0 to b at e1 at lambda = x': the travelling fraction of s1 along the
    ladder of one lambda."""
    g = g.sort_values("eps")
    lo, hi = g.iloc[0], g.iloc[-1]
    return (rf"from {sig(lo.s_travelling, 2)} at $\epsilon = {eps_str(lo.eps)}$ to "
            rf"{sig(hi.s_travelling, 2)} at ${eps_str(hi.eps)}$ at $\lambda = {tex_lam(x)}$")


def _at(ok, lam_, eps, column):
    """``column`` of the optimum at (lam_, eps): a count whole, else two digits; "–" where
    there is none."""
    r = ok[(ok.lam == lam_) & (ok.eps == eps)]
    if not len(r):
        return "–"
    v = r[column].iloc[0]
    return str(int(v)) if column == "iterations" else sig(v, 2)


def lam_tex(label):
    """A lambda label of the tables ("100", "1e3") in TeX (100, 10^{3})."""
    return label if "e" not in label else f"10^{{{int(label.split('e')[1])}}}"


def _and(items):
    """'a', 'a and b', 'a, b and c'."""
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def _span(values):
    """'a to b' (two digits) of the values that are not missing; "–" where none is."""
    v = [x for x in values if not _missing(x)]
    if not v:
        return "–"
    lo, hi = sig(min(v), 2), sig(max(v), 2)
    return lo if lo == hi else f"{lo} to {hi}"


def _missing(v):
    return v is None or (isinstance(v, float) and np.isnan(v))


def _end(r, case_cpu):
    """The "what ends the ladder" cell of one lambda (the summary's stop columns)."""
    e = eps_str(r.stop_eps)
    if r.stop == "ladder top":
        return f"nothing: an optimum at the ladder's last $\\epsilon$ ({e})"
    if r.stop == "CPU limit":
        m = re.search(r"more than ([0-9.]+) s", "" if _missing(r.stop_reason) else r.stop_reason)
        return f"one optimum over {m.group(1) if m else sig(case_cpu, 3)} s of CPU at {e}"
    if r.stop == "not computed":
        return f"the run stopped after {e}"
    reason = "" if _missing(r.stop_reason) else str(r.stop_reason)
    kind = next((text for name, text in FAILURES if name in reason), None)
    if kind is None:
        kind = r.stop + (f" ({reason.split(':')[0]})" if reason else "")
    bracket = ("" if _missing(r.failed_eps) else
               f"; the largest admissible $\\epsilon$ between {eps_str(r.largest_eps)} and "
               f"{eps_str(r.failed_eps)}")
    return f"{kind} at {e}{bracket}"


def _density_range(row):
    return f"{sig(row.rho_min, 2)} to {sig(row.rho_max, 2)}"


def _range(values):
    """'a to b' of the values, two digits (counts whole)."""
    whole = np.issubdtype(values.dtype, np.integer)
    lo, hi = ((str(int(values.min())), str(int(values.max()))) if whole
              else (sig(values.min(), 2), sig(values.max(), 2)))
    return lo if lo == hi else f"{lo} to {hi}"


def _cpu_range(ok, eps):
    """'a to b' CPU seconds of the optima at eps (over lambda)."""
    return _range(ok[ok.eps == eps].cpu_s)
