"""The paper's results reproduced on its 8-coefficient ansatz."""
from __future__ import annotations

from _lib import lam, pct, sci, sig

PAGE = "results/ansatz.md"


def values(data):
    v = lambda name, q: data.value(name, q)          # noqa: E731
    loc = data("local_vs_certified_summary")
    hits = int(loc.hits.sum())
    starts = int(loc.n_starts.sum())
    stalled = loc[loc.stopped > 0]
    return dict(
        figures={n: data.figure(n) for n in ("optP2", "Pi_log", "mechchem", "TWtoSWtransition",
                                             "local_vs_certified")},
        P2_0_err=sci(abs(v("optP2_summary", "P2(lam=0) - P2_slow_turnover")), 1),
        P2_1e6=sig(v("optP2_summary", "P2(lam=1e6)"), 6),
        P2_inf=sig(v("optP2_summary", "P2_fast_turnover"), 6),
        deficit_1e6=sci(v("optP2_summary", "P2_fast_turnover - P2(lam=1e6)"), 2),
        dip_lam=sig(v("optP2_summary", "dip lambda"), 4), dip_P2=sig(v("optP2_summary", "dip P2"), 5),
        dip_depth=pct(v("optP2_summary", "dip depth relative"), 3),
        back_lam=sig(v("optP2_summary", "lambda where P2 returns to P2_slow_turnover"), 3),
        max_gap=sci(v("optP2_summary", "max |gap| / P2"), 1),
        mech_sign=sig(v("Pi_log_summary", "C2_mech changes sign at lambda"), 4),
        mech_1e6=sig(v("Pi_log_summary", "C2_mech(lam=1e6)"), 5),
        chem_1e6=sig(v("Pi_log_summary", "C2_chem(lam=1e6)"), 5),
        chem_sign=sig(v("Pi_log_summary", "C2_chem changes sign at lambda"), 4),
        chem_min=sci(v("Pi_log_summary", "min C2_chem (grid)"), 3),
        mo_1e3=sci(v("mechchem_summary", "mechanical only P2(lam=1e3)"), 2),
        co_infeasible=sig(v("mechchem_summary", "chemical only: infeasible below lambda"), 4),
        co_zero=sig(v("mechchem_summary", "chemical only: P2 = 0 for every control at lambda"), 4),
        co_zero_err=sci(abs(v("mechchem_summary", "that lambda - 8 pi^2")), 1),
        co_overtakes=sig(v("mechchem_summary", "chemical only overtakes mechanical only at lambda"), 4),
        co_1e6_deficit=sci(v("mechchem_summary", "1/(4 pi) - chemical only P2(lam=1e6)"), 2),
        theta_half=sig(v("TWtoSWtransition_summary",
                         "lambda where theta = half its travelling value"), 3),
        theta_001=sig(v("TWtoSWtransition_summary", "lambda where theta falls below 0.01"), 4),
        hits=hits, starts=starts, n_lams=len(loc), n_stopped=int(loc.stopped.sum()),
        stalled=", ".join(lam(x) for x in stalled.lam),
        n_inside=int(loc.inside_bound.sum()),
        inside=", ".join(lam(x) for x in loc[loc.inside_bound > 0].lam),
        n_other=int(loc.other_maximum.sum()),
    )
