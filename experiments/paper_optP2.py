"""Fig. 1 of arXiv:2405.09302: the certified optimal performance P2(lambda) of the 8-coefficient
ansatz (eq. (48)) at C2 = 1/2, amplitude <= 1, omega = 4 pi^2.

Writes ``OUT/optP2.csv`` (one row per lambda: lambda = 0 and 91 log-spaced values from 1e-3 to
1e6; P2, its dual upper bound and the gap, the costs, theta, the multipliers and the
coefficients in canonical phase), ``OUT/optP2_summary.csv`` (limits reached, the dip) and
``OUT/optP2.png``.  Run: ``python experiments/paper_optP2.py``.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import gaitsearch as gs  # noqa: E402
import _scans as pf  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402

OUT = output_dir()


def main():
    basis = gs.Basis()
    lams = pf.lam_grid()
    table = pf.optimal_table(basis, np.concatenate([[0.0], lams]))
    grid = table[table.lam > 0]
    i = int(grid.P2.to_numpy().argmin())
    lo, hi = grid.lam.iloc[max(i - 1, 0)], grid.lam.iloc[min(i + 1, len(grid) - 1)]
    dip_lam, dip_P2 = pf.log_minimum(basis, "P2", lo, hi)
    P0, Pinf = gs.limits.P2_slow_turnover, gs.limits.P2_fast_turnover
    at = lambda lam: float(table.loc[np.isclose(table.lam, lam), "P2"].iloc[0])  # noqa: E731
    summary = pd.DataFrame([
        ("P2_slow_turnover", P0), ("P2_fast_turnover", Pinf),
        ("P2(lam=0)", at(0.0)), ("P2(lam=0) - P2_slow_turnover", at(0.0) - P0),
        ("P2(lam=1e-3)", at(1e-3)), ("P2(lam=1e6)", at(1e6)),
        ("P2_fast_turnover - P2(lam=1e6)", Pinf - at(1e6)),
        ("dip lambda", dip_lam), ("dip P2", dip_P2), ("dip depth P2_slow - P2_min", P0 - dip_P2),
        ("dip depth relative", (P0 - dip_P2) / P0),
        ("lambda where P2 returns to P2_slow_turnover",
         pf.log_crossing(basis, "P2", P0, dip_lam, 1e3)),
        ("max |gap|", float(np.nanmax(np.abs(table.gap)))),
        ("max |gap| / P2", float(np.nanmax(np.abs(table.gap / table.P2)))),
        ("mean seconds per optimum", float(table.seconds.mean())),
    ], columns=["quantity", "value"])
    OUT.mkdir(parents=True, exist_ok=True)
    params = dict(basis=basis.to_dict(), cost=0.5, amplitude=1.0,
                  lams="0 and logspace(-3, 6, 91)")
    stamp(table, OUT / "optP2.csv", script=__file__, params=params)
    stamp(summary, OUT / "optP2_summary.csv", script=__file__, params=params)

    plots.style()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.semilogx(grid.lam, grid.P2, "k-", lw=1.8, label="certified optimum, 8-coefficient ansatz")
    ax.axhline(P0, ls="--", color="tab:blue", lw=1,
               label=r"$P_2^0 = 1/(4\pi)$ ($\lambda\to 0$)")
    ax.axhline(Pinf, ls="--", color="tab:red", lw=1,
               label=rf"$P_2^\infty = {Pinf:.6f}$ ($\lambda\to\infty$)")
    ax.plot([dip_lam], [dip_P2], "o", color="tab:orange", ms=6,
            label=rf"dip: $\lambda = {dip_lam:.1f}$, $P_2 = {dip_P2:.4f}$")
    ax.set_xlabel(r"turnover $\lambda$")
    ax.set_ylabel(r"optimal performance $P_2^*$")
    ax.set_title(r"the ansatz optimum $\max P_2$ at $C_2 = 1/2$, "
                 r"$\langle f_1^2 + u_1^2\rangle \leq 1$ (arXiv:2405.09302, Fig. 1)")
    ax.set_ylim(0.0, 0.5)
    ax.legend(loc="upper left", bbox_to_anchor=(0.0, 0.88), fontsize=8, frameon=False)
    ins = ax.inset_axes([0.1, 0.3, 0.38, 0.25])
    near = grid[(grid.lam > 1e-1) & (grid.lam < 3e2)]
    ins.semilogx(near.lam, near.P2, "k-", lw=1.2)
    ins.axhline(P0, ls="--", color="tab:blue", lw=0.8)
    ins.plot([dip_lam], [dip_P2], "o", color="tab:orange", ms=4)
    ins.set_ylim(0.05, 0.085)
    ins.set_xlim(1e-1, 3e2)
    ins.tick_params(labelsize=7)
    ins.set_title("zoom on the dip", fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "optP2.png", dpi=150)
    plt.close(fig)
    with pd.option_context("display.float_format", "{:.10g}".format, "display.width", 120):
        print(summary.to_string(index=False))
    print(f"wrote {OUT / 'optP2.csv'}, {OUT / 'optP2_summary.csv'}, {OUT / 'optP2.png'}")


if __name__ == "__main__":
    main()
