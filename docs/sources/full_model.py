"""Finite amplitude: where the weak theory holds, and the full model at the continuum optima."""
from __future__ import annotations

from _lib import lam, sci, sig, table, tex

PAGE = "results/full-model.md"


def values(data):
    b10 = data("full_model_breakdown_eps10")
    b_rows = [[lam(r.lam), r.gait.replace("optimum ", ""), sig(r.correction_coeff, 3),
               sig(r.eps_10, 3)] for r in b10.itertuples()]
    rr = data("full_model_reranking")
    fl = data("full_model_lambda")
    fits = data("full_model_lambda_fits")
    big = fits[fits.lambda_from == 1e4].set_index("quantity")
    lam_rows = [[lam(r.lam), sig(r.P2, 4), sig(r.correction_coeff, 3), sig(r.eps_10, 3),
                 ("≥ " if r.eps_max_bound != "bisected" else "") + sig(r.eps_max, 3),
                 sig(r["V_at_C0.5"], 3), sig(r["weak_V_at_C0.5"], 3)]
                for _, r in fl.iterrows()]
    neg = fl[fl.correction_coeff < 0].lam
    pos = fl[fl.correction_coeff > 0].lam
    bounded = fl[fl.eps_max_bound == "lower"]
    solver = fl[fl.eps_max_bound == "solver"]
    ladder = data.meta("full_model_lambda")["params"]
    return dict(
        ladder_eps0=f"{ladder['eps0']:g}", rho_floor=tex(sci(ladder["rho_floor"], 1)),
        rho_ceiling=tex(sci(ladder["rho_ceiling"], 1)),
        breakdown_figure=data.figure("full_model_breakdown"),
        lambda_figure=data.figure("full_model_lambda"),
        breakdown_table=table([r"$\lambda$", "certified optimum of", r"$c$ in $1 + c\epsilon^2$",
                               r"$\epsilon$ where the weak prediction is 10% off"], b_rows),
        c_lo=sig(b10.correction_coeff.min(), 2), c_hi=sig(b10.correction_coeff.max(), 2),
        rerank_eps=", ".join(sig(e, 2) for e in sorted(rr.eps.unique())),
        rerank_gaits=rr.gait.nunique(),
        rerank_first=all(g.V_over_eps2.max() <= g[g.rank_P2 == 1].V_over_eps2.max()
                         for _, g in rr.groupby(["lam", "eps"])),
        rerank_cases=rr.groupby(["lam", "eps"]).ngroups,
        lam_table=table([r"$\lambda$", r"$P_2$", r"$c$", r"$\epsilon_{10}$", r"$\epsilon_{\max}$",
                         r"$\langle V\rangle$ at $C = 0.5$", r"weak $\epsilon^2 P_2$ at $C = 0.5$"],
                        lam_rows),
        n_lam=len(fl), c_neg_to=lam(neg.max()), c_pos_from=lam(pos.min()),
        bounded_to=lam(bounded.lam.max()), top_eps=sig(bounded.eps_max.max(), 3),
        solver_rows=", ".join(f"{lam(r.lam)} (≥ {sig(r.eps_max, 3)})"
                              for r in solver.itertuples()),
        eps10_exp=sig(big.loc["eps_10", "exponent"], 2), eps10_pref=sig(big.loc["eps_10", "prefactor"], 3),
        epsmax_exp=sig(big.loc["eps_max", "exponent"], 2), epsmax_pref=sig(big.loc["eps_max", "prefactor"], 2),
        V05_exp=sig(big.loc["V_at_C0.5", "exponent"], 3), V2_exp=sig(big.loc["V_at_C2", "exponent"], 3),
        P2_exp=sig(big.loc["P2", "exponent"], 3),
        peak_lo=sig(fl[fl.lam >= 1e3].eps_max_f1_peak.min(), 2),
        peak_hi=sig(fl[fl.lam >= 1e3].eps_max_f1_peak.max(), 2),
    )
