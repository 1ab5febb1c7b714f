"""Richer Fourier bases, and the random search against the certified optimum."""
from __future__ import annotations

import numpy as np

from _lib import lam, nearest, pct, sci, sig, table, tex

PAGE = "results/bases.md"

SHOWN = (0.01, 1.1, 16.2, 121, 1.78e3, 1.33e4, 1e5)


def values(data):
    s = data("study_bases_summary")
    Ls = [c for c in s.columns if c.startswith("P2_L") and c.endswith("_K1")]
    rows = []
    for x in SHOWN:
        r = nearest(s, "lam", x)
        rows.append([lam(r.lam)] + [sig(r[c], 4) for c in Ls] + [sig(r.gain_over_ansatz, 3)])
    L_header = [f"L = {c[4:-3]}" for c in Ls]
    study_L = data("study_L")
    ratios = study_L[(study_L.L >= 16)].groupby("lam").increment_ratio.median()
    b = data("study_bases")
    per_basis = b.groupby(["L", "K"]).search_gap.max()
    worst = per_basis.idxmax()
    conv = data("study_convergence_summary")
    last = conv[conv.budget == conv.budget.max()]
    sizes = last.groupby("basis")["size"].first().sort_values()
    blind = last.pivot(index="lam", columns="basis", values="gap_blind")[sizes.index]
    blind_rows = [[lam(x)] + [sig(v, 2) for v in blind.loc[x]] for x in blind.index]
    ascent = last.groupby("basis").gap_ascent.max()
    fd = data("study_fd_search")
    fdr, forms = fd[fd.path == "fd"], fd[fd.path == "forms"]
    ext = data("study_extensions")
    um = ext[(ext.part == "u_mean") & ext.u_mean.astype(str).eq("True")]
    um_gain = {int(L): g.sort_values("lam").iloc[-1] for L, g in um.groupby("L")}
    thr = data("study_extensions_thresholds")
    thr = thr[(thr.basis == "ansatz") & (thr.kind == "feasible above")]
    ident = ext[ext.part == "cost_ratio"].identity_rel_error
    return dict(
        figures={n: data.figure(n) for n in ("study_bases", "study_L", "study_maps",
                                             "study_convergence", "study_fd_search",
                                             "study_extensions", "study_omega")},
        n_optima=len(b), max_size=int(b["size"].max()),
        bases_table=table([r"$\lambda$"] + L_header + ["best relative gain over the ansatz"], rows),
        ratio_lams=", ".join(f"{sig(v, 2)} ($\\lambda = {tex(lam(x))}$)" for x, v in ratios.items()),
        gap_cert=sci((b.gap_certificate / b.P2_opt).abs().max(), 2),
        search_excess=sci(max((b.P2_search - b.upper_bound).max(), 0), 1),
        worst_gap=pct(per_basis.max(), 2), worst_basis=f"L = {worst[0]}, K = {worst[1]}",
        under_1pct="; ".join(f"L = {L}, K = {K}" for (L, K), v in per_basis.items() if v > 0.01),
        budget=f"{int(conv.budget.max()):,}", n_cells=len(conv),
        ascent_wins=int((conv.winner == "ascent").sum()),
        blind_table=table([r"$\lambda$"] + [f"{int(n)} coefficients" for n in sizes], blind_rows),
        ascent_worst=", ".join(f"{sci(max(ascent[k], 0), 1)} ({int(sizes[k])} coefficients)"
                               for k in sizes.index),
        fd_agree=sci(fdr.spectral_disagreement.max(), 1), fd_tol=sci(fdr.tol.max(), 1),
        fd_excess=sci(max(fdr.excess_over_bound.max(), 0), 1),
        forms_excess=sci(max(forms.excess_over_bound.max(), 0), 1),
        um_rows=", ".join(f"{pct(g.gain, 3)} (L = {L})" for L, g in um_gain.items()),
        um_lam=lam(max(g.lam for g in um_gain.values())),
        thresholds=", ".join(f"$C_2 = {sig(r.cost, 2)}$ below $\\lambda = {sig(r.lam_threshold, 4)}$"
                             for r in thr.itertuples()),
        identity=sci(ident.max(), 1), n_identity=int(ident.notna().sum()),
    )
