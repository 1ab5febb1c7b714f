"""The explorer page: what it shows, how to make it, its table, size and speed."""
from __future__ import annotations

import numpy as np

from _lib import lam, nearest, sci, sig, tex

PAGE = "results/explorer.md"


def values(data):
    rows = data("explorer")
    bench = data("bench_explorer").set_index("quantity")["value"]
    positive = rows[rows.lam > 0]
    dense = positive[(positive.lam > 3) & (positive.lam < 1.001e3)]
    dip = rows.loc[rows.P2.idxmin()]
    rel = rows.P2_error / rows.P2
    top = rows.iloc[-1]
    edge = nearest(rows, "lam", 1e4)
    half = positive[positive.travelling_s < 0.5].iloc[0]
    return dict(
        screenshot=data.figure("explorer_screenshot"),
        n=len(rows), n_dense=len(dense), dense_lo=lam(dense.lam.min()),
        dense_hi=lam(dense.lam.max()),
        dip_lam=lam(dip.lam), dip_P2=sig(dip.P2, 6),
        worst_rel=sci(rel.max(), 2), worst_rel_lam=lam(rows.lam[rel.idxmax()]),
        table_cpu=sig(rows.cpu_seconds.sum(), 2), row_cpu_max=sig(rows.cpu_seconds.max(), 2),
        bench_table_cpu=sig(bench["table_cpu"], 2),
        bench_table_diff=("exactly" if bench["table_max_rel_diff"] == 0 else
                          f"to ${tex(sci(bench['table_max_rel_diff'], 1))}$ relative"),
        top_P2=sig(top.P2, 5), top_ratio=sig(top.P2 / top.P2_ansatz, 3),
        example=f"λ = 1e4, P2* = {edge.P2:.5g}", edge_lam=lam(edge.lam), edge_width=sig(edge.edge_width, 3),
        edge_scaled=sig(edge.edge_width * np.sqrt(edge.lam), 3),
        half_lam=lam(half.lam),
        page_mb=sig(bench["page_bytes"] / 1e6, 2), plotly_mb=sig(bench["plotly_bytes"] / 1e6, 2),
        data_mb=sig(bench["data_bytes"] / 1e6, 2),
        build_cpu=sig(bench["page_build_cpu"], 2),
        load_wall=sig(bench["browser_load_wall"], 2), load_cpu=sig(bench["browser_load_cpu"], 2),
        step_ms=sig(bench["slider_step"], 2), step_cpu=sig(bench["slider_step_cpu"], 2), outside=int(bench["requests_outside"]),
    )
