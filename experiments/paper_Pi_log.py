"""Fig. 2 of arXiv:2405.09302: mechanical and chemical costs of the certified optimum.

The optimum of the 8-coefficient ansatz (eq. (48)) at C2 = 1/2, amplitude <= 1, omega =
4 pi^2 on 91 log-spaced lambda from 1e-3 to 1e6: C2_mech = <mean(d_y w1 d_y s1)> and
C2_chem = lam <mean(u1 (s1 + u1 - w1))> (eq. (23)), whose sum is held at 1/2.  Writes
``OUT/Pi_log.csv``, ``OUT/Pi_log_summary.csv`` (where each cost changes sign, the limits) and
``OUT/Pi_log.png``.  Run: ``python experiments/paper_Pi_log.py``.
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


def sign_changes(basis, table, name):
    """lambdas where the optimum's ``name`` changes sign, refined between grid neighbours."""
    v, lam = table[name].to_numpy(), table.lam.to_numpy()
    idx = np.flatnonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)
    return [pf.log_crossing(basis, name, 0.0, lam[i], lam[i + 1]) for i in idx]


def main():
    basis = gs.Basis()
    table = pf.optimal_table(basis, pf.lam_grid())
    mech0 = sign_changes(basis, table, "C2_mech")
    chem0 = sign_changes(basis, table, "C2_chem")
    sw = gs.evaluate(gs.limits.standing_wave(), 1e12)       # the lambda -> infinity protocol
    rows = [("C2_mech changes sign at lambda", x) for x in mech0]
    rows += [("C2_chem changes sign at lambda", x) for x in chem0]
    rows += [("min C2_chem (grid)", float(table.C2_chem.min())),
             ("lambda of min C2_chem (grid)", float(table.lam[table.C2_chem.idxmin()])),
             ("C2_mech(lam=1e-3)", float(table.C2_mech.iloc[0])),
             ("C2_mech(lam=1e6)", float(table.C2_mech.iloc[-1])),
             ("C2_chem(lam=1e6)", float(table.C2_chem.iloc[-1])),
             ("standing wave C2_mech at lam=1e12", sw.C2_mech),
             ("standing wave C2_chem at lam=1e12", sw.C2_chem),
             ("max |C2 - 1/2|", float(np.abs(table.C2 - 0.5).max()))]
    summary = pd.DataFrame(rows, columns=["quantity", "value"])
    OUT.mkdir(parents=True, exist_ok=True)
    params = dict(basis=basis.to_dict(), cost=0.5, amplitude=1.0, lams="logspace(-3, 6, 91)")
    stamp(table[["lam", "C2_mech", "C2_chem", "C2", "P2", "amplitude", "theta"]],
          OUT / "Pi_log.csv", script=__file__, params=params)
    stamp(summary, OUT / "Pi_log_summary.csv", script=__file__, params=params)

    plots.style()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.semilogx(table.lam, table.C2_mech, "k-", lw=1.8,
                label=r"mechanical $\langle\Pi_2^m\rangle = C_2^{\mathrm{mech}}$")
    ax.semilogx(table.lam, table.C2_chem, "r-", lw=1.8,
                label=r"chemical $\langle\Pi_2^c\rangle = C_2^{\mathrm{chem}}$")
    ax.axhline(0.5, ls="--", color="0.5", lw=1, label=r"$C_2 = 1/2$ (their sum)")
    ax.axhline(0.0, ls=":", color="0.5", lw=0.8)
    big = table.lam[table.lam >= 1e3]
    ax.plot(big, np.full(len(big), sw.C2_mech), "--", color="k", lw=0.9, alpha=0.6,
            label=r"$\lambda\to\infty$: the standing wave's two costs")
    ax.plot(big, np.full(len(big), sw.C2_chem), "--", color="r", lw=0.9, alpha=0.6)
    for x in mech0:
        ax.axvline(x, color="k", lw=0.6, ls=":")
        ax.annotate(rf"$C_2^{{\mathrm{{mech}}}} = 0$ at $\lambda = {x:.1f}$", (x, 0.0), xytext=(12, 8),
                    textcoords="offset points", fontsize=8)
    ins = ax.inset_axes([0.09, 0.68, 0.33, 0.2])   # top left: above the curves
    near = pf.optimal_table(basis, np.logspace(-2, 0, 60))   # finer, for the zoom
    ins.semilogx(near.lam, 1e3 * near.C2_chem, "r-", lw=1.2)
    ins.axhline(0.0, ls=":", color="0.5", lw=0.8)
    for x in chem0:
        ins.axvline(x, color="r", lw=0.6, ls=":")
    ins.tick_params(labelsize=7)
    ins.set_title(r"$10^3\,C_2^{\mathrm{chem}}$: slightly negative below "
                  rf"$\lambda = {chem0[0]:.2f}$" if chem0 else r"$10^3\,C_2^{\mathrm{chem}}$",
                  fontsize=7)
    ax.set_xlabel(r"turnover $\lambda$")
    ax.set_ylabel(r"cost $C_2^{\mathrm{mech}}$, $C_2^{\mathrm{chem}}$")
    ax.set_title("costs of the ansatz optimum (arXiv:2405.09302, Fig. 2)")
    ax.legend(loc="lower left", fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(OUT / "Pi_log.png", dpi=150)
    plt.close(fig)
    with pd.option_context("display.float_format", "{:.10g}".format, "display.width", 120):
        print(summary.to_string(index=False))
    print(f"wrote {OUT / 'Pi_log.csv'}, {OUT / 'Pi_log_summary.csv'}, {OUT / 'Pi_log.png'}")


if __name__ == "__main__":
    main()
