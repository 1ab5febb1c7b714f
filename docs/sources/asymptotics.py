"""The derived limits of the optimum: small lambda and the edge layer at large lambda."""
from __future__ import annotations

import math

import numpy as np

from _lib import lam, sci, sig, table

PAGE = "results/asymptotics.md"


def values(data):
    small = data("asymptotics_small_lambda")
    a = float(small.a.iloc[0])
    top_L = int(small.L.max())
    best = small[small.L == top_L].sort_values("lam")
    l1, l2 = best.lam.iloc[0], best.lam.iloc[1]
    s1, s2 = best.slope.iloc[0], best.slope.iloc[1]
    a_richardson = s1 - (s2 - s1) / (l2 - l1) * l1          # slope = a + b lam + O(lam^2)
    b = float(np.median(small[small.L >= 8].slope_minus_a / small[small.L >= 8].lam))
    lowest = small[small.lam == small.lam.min()]
    small_rows = [[str(r.L), sci(r.slope_minus_a, 3), sci(r.slope_minus_a / r.lam, 4)]
                  for r in lowest.itertuples()]

    edge = data("asymptotics_edge_constant").iloc[0]
    ref = data("asymptotics_edge_refinement")
    ref_rows = [[f"{r.n_layer} / {r.n_outer}", sig(r.c_h, 6), sci(r.error, 2),
                 "" if np.isnan(r.error_ratio) else sig(r.error_ratio, 3),
                 "" if np.isnan(r.richardson) else sig(r.richardson, 6)] for r in ref.itertuples()]
    app = data("asymptotics_edge_approach")
    lead = app[app.kind == "leading-order control"]
    lead_rows = [[lam(r.lam), sig(r.P2_scaled, 5), sci(r.relative_difference, 2), sig(r.C2, 4),
                  sig(r.amplitude, 5)] for r in lead.itertuples()]
    lead_slope = float(np.polyfit(np.log(lead.lam), np.log(lead.relative_difference), 1)[0])
    four = app[app.kind == "certified Fourier optimum"]
    four_rows = [[lam(r.lam), str(r.L), sig(r.P2_scaled, 4), sig(r.f_total, 3), sig(r.u_seam, 3),
                  sig(r.P2_s_only / r.P2, 2), sig(r.P2_u_only / r.P2, 2), sig(r.P2_cross / r.P2, 2)]
                 for r in four.itertuples()]
    return dict(
        figure=data.figure("asymptotics"),
        a=sig(a, 6), a_exact=sig(-1 / (8 * math.pi ** 3), 6), top_L=top_L,
        a_richardson_error=sci(abs(a_richardson - a), 1), b=sci(b, 4),
        lam_lo=lam(small.lam.min()), lam_hi=lam(small.lam.max()),
        Ls=", ".join(str(x) for x in sorted(small.L.unique())),
        small_table=table(["L", r"slope $-\,a$", r"(slope $-\,a$) / $\lambda$"], small_rows),
        beta=sig(edge.beta, 3), c=sig(edge.c, 6), c_err=sci(edge.c_refinement_error, 1),
        eps=sig(edge.eps, 3), Ubar=sig(edge.Ubar, 3),
        layer_cost=sig(edge.layer_cost, 3), outer_cost=sig(edge.outer_cost, 3),
        layer_amp=sig(edge.layer_amplitude, 3), outer_amp_f=sig(edge.outer_amplitude_f, 3),
        outer_amp_u=sig(edge.outer_amplitude_u, 2),
        refinement_table=table(["layer / outer elements", r"$c_h$", r"$c - c_h$", "error ratio",
                                "Richardson"], ref_rows),
        lead_table=table([r"$\lambda$", r"$P_2/\lambda^{1/4}$", r"$1 - P_2/(c\lambda^{1/4})$",
                          r"$C_2$", "amplitude"], lead_rows),
        lead_slope=sig(lead_slope, 3),
        fourier_L=int(four.L.max()),
        fourier_table=table([r"$\lambda$", "L", r"$P_2/\lambda^{1/4}$", "share of the amplitude in $f_1$",
                             r"$\lvert u_1\rvert$ at the seam", r"$s_1$ alone", r"$u_1$ alone",
                             "cross term"], four_rows),
    )
