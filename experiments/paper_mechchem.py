"""Fig. 3 of arXiv:2405.09302: optimal P2 with the restricted ansatz.

Mechanical only (u1 = 0, ``Basis(fields="s")``) and chemical only (s1 = 0, ``Basis(fields="u")``),
at C2 = 1/2, amplitude <= 1, omega = 4 pi^2, on 91 log-spaced lambda from 1e-3 to 1e6 (and lambda =
0), beside the full 8-coefficient ansatz.  The chemical-only problem is infeasible below the lambda
where its largest reachable C2 at amplitude 1 is 1/2 (C2 <= lambda * amplitude;
docs/paper-notes.md, note 9): those rows are kept, marked infeasible, and the range is shaded in
the figure.  Writes ``OUT/mechchem.csv``, ``OUT/mechchem_summary.csv`` and ``OUT/mechchem.png``.
Run: ``python experiments/paper_mechchem.py``.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import scipy.optimize as so  # noqa: E402

import gaitsearch as gs  # noqa: E402
import _scans as pf  # noqa: E402
from gaitsearch.optimization.certified import optimize  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402

OUT = output_dir()
KEEP = ["lam", "feasible", "P2", "upper_bound", "gap", "C2_mech", "C2_chem", "amplitude",
        "theta", "case", "max_cost"]


def main():
    lams = np.concatenate([[0.0], pf.lam_grid()])
    tables = {name: pf.optimal_table(gs.Basis(fields=f), lams)[KEEP].assign(ansatz=name)
              for name, f in (("mechanical only", "s"), ("chemical only", "u"),
                              ("both", "su"))}
    table = pd.concat(tables.values(), ignore_index=True)
    mech, chem, both = (tables[k] for k in ("mechanical only", "chemical only", "both"))
    lam_c = pf.feasibility_threshold(gs.Basis(fields="u"), 0.1, 10.0)
    P0 = gs.limits.P2_slow_turnover
    # where the chemical-only optimum overtakes the mechanical-only one
    m, c = mech.set_index("lam").P2, chem.set_index("lam").P2
    diff = (c - m).dropna()
    j = int(np.flatnonzero(np.diff(np.sign(diff.to_numpy())) != 0)[0])
    lo, hi = diff.index[j], diff.index[j + 1]
    def d(s):
        lam = 10.0**s
        return optimize(gs.Basis(fields="u"), lam).P2 - optimize(gs.Basis(fields="s"), lam).P2
    overtake = 10.0 ** so.brentq(d, np.log10(lo), np.log10(hi), xtol=1e-10)
    # The chemical-only optimum touches P2 = 0 between its two standing-wave branches: there
    # the whole P form of the chemical-only ansatz vanishes (found at 8 pi^2 = 2 (2 pi)^2).
    probe = gs.Control(gs.Basis(fields="u"), [1.0, 1.0, 0.0, 0.0])
    still = 10.0 ** so.brentq(lambda s: gs.evaluate(probe, 10.0**s).P2, 1.0, 2.5, xtol=1e-13)
    at = lambda t, lam: float(t.loc[np.isclose(t.lam, lam), "P2"].iloc[0])  # noqa: E731
    summary = pd.DataFrame([
        ("mechanical only P2(lam=0)", at(mech, 0.0)),
        ("mechanical only P2(lam=0) - 1/(4 pi)", at(mech, 0.0) - P0),
        ("mechanical only theta(lam=0)", float(mech.theta.iloc[0])),
        ("mechanical only P2(lam=1e3)", at(mech, 1e3)),
        ("mechanical only P2(lam=1e6)", at(mech, 1e6)),
        ("chemical only: infeasible below lambda", lam_c),
        ("chemical only: largest C2 at amplitude 1, lam=0.1", float(
            chem.loc[np.isclose(chem.lam, 0.1), "max_cost"].iloc[0])),
        ("chemical only P2 at first feasible grid lambda", float(chem.P2.dropna().iloc[0])),
        ("first feasible grid lambda (chemical only)",
         float(chem.lam[chem.feasible].iloc[0])),
        ("chemical only P2(lam=1e6)", at(chem, 1e6)),
        ("1/(4 pi) - chemical only P2(lam=1e6)", P0 - at(chem, 1e6)),
        ("chemical only overtakes mechanical only at lambda", overtake),
        ("chemical only: P2 = 0 for every control at lambda", still),
        ("that lambda - 8 pi^2", still - 8 * np.pi**2),
        ("max |gap| (all three ansatz)", float(np.nanmax(np.abs(table.gap)))),
    ], columns=["quantity", "value"])
    OUT.mkdir(parents=True, exist_ok=True)
    params = dict(cost=0.5, amplitude=1.0, lams="0 and logspace(-3, 6, 91)",
                  bases={k: gs.Basis(fields=f).to_dict() for k, f in
                         (("mechanical only", "s"), ("chemical only", "u"), ("both", "su"))})
    stamp(table, OUT / "mechchem.csv", script=__file__, params=params)
    stamp(summary, OUT / "mechchem_summary.csv", script=__file__, params=params)

    plots.style()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    g = lambda t: t[t.lam > 0]  # noqa: E731
    ax.semilogx(g(both).lam, g(both).P2, "-", color="0.75", lw=1.2, label="both (full ansatz)")
    ax.semilogx(g(mech).lam, g(mech).P2, "r-", lw=1.8, label=r"mechanical only ($u_1 = 0$)")
    ax.semilogx(g(chem).lam, g(chem).P2, "g-", lw=1.8, label=r"chemical only ($s_1 = 0$)")
    ax.axvspan(1e-3 / 1.5, lam_c, color="g", alpha=0.08, lw=0)
    ax.axvline(lam_c, color="g", lw=0.8, ls=":")
    ax.text(np.sqrt(1e-3 * lam_c), 0.03, "chemical only\ninfeasible:\n"
            rf"$\max C_2 < 1/2$ for $\lambda < {lam_c:.3f}$", color="g", fontsize=8, ha="center")
    ax.axhline(P0, ls="--", color="0.3", lw=1, label=r"$P_2^0 = 1/(4\pi)$")
    ax.annotate(r"$P_2 \equiv 0$ at $\lambda = 8\pi^2$", (still, 0.0), xytext=(-15, 22),
                textcoords="offset points", fontsize=7, color="g", ha="right",
                arrowprops=dict(arrowstyle="->", color="g", lw=0.6))
    ax.set_ylim(0, 0.1)
    ax.set_xlim(1e-3 / 1.5, 1.5e6)
    ax.set_xlabel(r"turnover $\lambda$")
    ax.set_ylabel(r"optimal performance $P_2^*$")
    ax.set_title("restricted actuation (arXiv:2405.09302, Fig. 3)")
    ax.legend(loc="center right", fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(OUT / "mechchem.png", dpi=150)
    plt.close(fig)
    with pd.option_context("display.float_format", "{:.10g}".format, "display.width", 120):
        print(summary.to_string(index=False))
    print(f"wrote {OUT / 'mechchem.csv'}, {OUT / 'mechchem_summary.csv'}, {OUT / 'mechchem.png'}")


if __name__ == "__main__":
    main()
