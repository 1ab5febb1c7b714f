"""Fig. 4 of arXiv:2405.09302: from a travelling to a standing wave.

(a) the order parameter theta(lambda) of section VIII (docs/paper-notes.md, note 10:
``theta = 1 - sigma_max(S)/|S|_F`` of the 2x2 block of s1 coefficients) of the certified optimum
of the 8-coefficient ansatz at C2 = 1/2, amplitude <= 1, omega = 4 pi^2, on 91 log-spaced
lambda from 1e-3 to 1e6, with the lambda where it falls below 0.01; (b) space-time maps of the
density variation ``w1 - s1 = log(rho/rho_tilde)`` at first order at four lambda values.
Writes ``OUT/TWtoSWtransition.csv`` (theta, also from the u1 block),
``OUT/TWtoSWtransition_maps.csv`` (long format: lam, t, y, w1_minus_s1),
``OUT/TWtoSWtransition_summary.csv`` and ``OUT/TWtoSWtransition.png``.
Run: ``python experiments/paper_TWtoSWtransition.py``.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import gaitsearch as gs  # noqa: E402
import _scans as pf  # noqa: E402
from gaitsearch.optimization.certified import optimize  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402

OUT = output_dir()
MAP_LAMS = (1e-3, 30.0, 100.0, 1e4)
NT, NY = 64, 64


def main():
    basis = gs.Basis()
    table = pf.optimal_table(basis, pf.lam_grid())
    table["theta_u"] = [gs.limits.theta(gs.Control(basis, row[pf.coefficient_names(basis)]
                                                   .to_numpy(float)), field="u")
                        for _, row in table.iterrows()]
    th = table.theta.to_numpy()
    i = int(np.flatnonzero(th < 0.01)[0])
    lam01 = pf.log_crossing(basis, "theta", 0.01, table.lam.iloc[i - 1], table.lam.iloc[i])
    half = gs.limits.THETA_TRAVELLING / 2
    j = int(np.flatnonzero(th < half)[0])
    lam_half = pf.log_crossing(basis, "theta", half, table.lam.iloc[j - 1], table.lam.iloc[j])
    maps, rows = {}, []
    for lam in MAP_LAMS:
        g = optimize(basis, lam)
        t, y, w1 = g.evaluate().w1(NT, NY)
        s1, _ = g.control.sample(NT, NY)
        maps[lam] = (t, y, w1 - s1, g.theta)
        tt, yy = np.meshgrid(t, y, indexing="ij")
        rows.append(pd.DataFrame(dict(lam=lam, t=tt.ravel(), y=yy.ravel(),
                                      w1_minus_s1=(w1 - s1).ravel())))
    summary = pd.DataFrame([
        ("theta travelling wave 1 - 1/sqrt(2)", gs.limits.THETA_TRAVELLING),
        ("theta(lam=1e-3)", float(th[0])),
        ("theta(lam=1e-3) - (1 - 1/sqrt 2)", float(th[0] - gs.limits.THETA_TRAVELLING)),
        ("lambda where theta = half its travelling value", lam_half),
        ("lambda where theta falls below 0.01", lam01),
        ("theta(lam=1e3)", float(table.theta[np.isclose(table.lam, 1e3)].iloc[0])),
        ("theta(lam=1e6)", float(th[-1])),
        ("max theta_u (u1 block) over the grid", float(table.theta_u.max())),
        *[(f"theta at map lambda {lam:g}", maps[lam][3]) for lam in MAP_LAMS],
    ], columns=["quantity", "value"])
    OUT.mkdir(parents=True, exist_ok=True)
    params = dict(basis=basis.to_dict(), cost=0.5, amplitude=1.0, lams="logspace(-3, 6, 91)",
                  map_lams=list(MAP_LAMS), grid=[NT, NY])
    stamp(table[["lam", "theta", "theta_u", "P2", "C2_mech", "C2_chem"]],
          OUT / "TWtoSWtransition.csv", script=__file__, params=params)
    stamp(pd.concat(rows, ignore_index=True), OUT / "TWtoSWtransition_maps.csv",
          script=__file__, params=params)
    stamp(summary, OUT / "TWtoSWtransition_summary.csv", script=__file__, params=params)

    plots.style()
    fig = plt.figure(figsize=(9.0, 6.6), layout="constrained")
    top, bottom = fig.subfigures(2, 1, height_ratios=[1.0, 1.15])
    ax = top.subplots()
    ax.semilogx(table.lam, table.theta, "k-", lw=1.8, label=r"$\theta$ of the optimum ($s_1$)")
    ax.axhline(gs.limits.THETA_TRAVELLING, ls="--", color="tab:blue", lw=1,
               label=r"travelling wave $1 - 1/\sqrt{2}$")
    ax.axhline(0.01, ls=":", color="tab:red", lw=1, label=r"$\theta = 0.01$")
    ax.axvline(lam01, ls=":", color="tab:red", lw=1)
    ax.annotate(rf"$\theta < 0.01$ for $\lambda > {lam01:.1f}$", (lam01, 0.01),
                xytext=(10, 30), textcoords="offset points", fontsize=8, color="tab:red")
    ax.plot(MAP_LAMS, [maps[lam][3] for lam in MAP_LAMS], "o", color="tab:orange", ms=4,
            label=r"the $\lambda$ of the maps (b)")
    ax.set_xlabel(r"turnover $\lambda$")
    ax.set_ylabel(r"order parameter $\theta$")
    ax.set_title(r"(a) travelling ($\theta = 1 - 1/\sqrt{2}$) to standing ($\theta = 0$) wave "
                 "(arXiv:2405.09302, Fig. 4)")
    ax.legend(loc="upper right", fontsize=8, frameon=False)
    axes = bottom.subplots(1, len(MAP_LAMS), sharey=True)
    for k, lam in enumerate(MAP_LAMS):
        t, y, field, theta = maps[lam]
        T = basis.period
        t2 = np.concatenate([t, t + T]) / T
        f2 = np.concatenate([field, field], axis=0)
        a = axes[k]
        vmax = np.abs(f2).max()
        mesh = a.pcolormesh(t2, y, f2.T, cmap="RdBu_r", vmin=-vmax, vmax=vmax, shading="auto")
        cbar = fig.colorbar(mesh, ax=a, pad=0.02)
        cbar.ax.tick_params(labelsize=6)
        a.set_title(rf"$\lambda = {plots.tex_number(lam)}$, $\theta = {theta:.3f}$", fontsize=8)
        a.set_xlabel(r"$t/T$", fontsize=8)
        if k == 0:
            a.set_ylabel(r"$y$", fontsize=8)
        a.tick_params(labelsize=7)
    bottom.suptitle(r"(b) density variation $w_1 - s_1$ over two periods "
                    "(colour scale per panel)", fontsize=10)
    fig.savefig(OUT / "TWtoSWtransition.png", dpi=150)
    plt.close(fig)
    with pd.option_context("display.float_format", "{:.10g}".format, "display.width", 120):
        print(summary.to_string(index=False))
    print(f"wrote {OUT / 'TWtoSWtransition.csv'}, ..._maps.csv, ..._summary.csv, "
          f"{OUT / 'TWtoSWtransition.png'}")


if __name__ == "__main__":
    main()
