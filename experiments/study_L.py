"""Does the optimum converge as the basis grows?  L-sequences of certified optima at fixed lambda.

For ``Basis(L, K=1)`` with L = 1, 2, 4, ..., 128 (quick: up to 64) at lambda in
{1, 10, 100, 1e3, 1e4, 1e5}, records the certified optimum P2*(L), the increments between
successive L, their ratio (1/2 means P2*(L) = P2*(inf) - c/L), a Richardson estimate of the
L -> infinity limit ``2 P2*(L) - P2*(L/2)`` (valid once the ratio is near 1/2), and where the
optimum puts its energy: the energy-weighted mean spatial mode and the width of the region near
the crawler's edges (the seam y = +-1/2) holding half of <u1^2>.  The layer of eq.
(26) at the seam has width lambda**-0.5, i.e. modes up to l ~ sqrt(lambda)/(2 pi):
the L-sequence can only settle once L is well above that.

Writes ``OUT/study_L.csv`` and ``OUT/study_L.png``.  Run: ``python experiments/study_L.py``.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import gaitsearch as gs  # noqa: E402
from gaitsearch.controls import waves  # noqa: E402
import _references as refs  # noqa: E402
from _resolution import resolution  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402

OUT = output_dir()
LAMS = (1.0, 10.0, 100.0, 1e3, 1e4, 1e5)


def edge_width(ctrl, Ny=4096):
    """Distance from the seam within which half of the time-averaged <u1^2> lies."""
    _, u1 = ctrl.sample(16, Ny)
    y = -0.5 + np.arange(Ny) / Ny
    w = (u1**2).mean(axis=0)
    d = 0.5 - np.abs(y)                      # distance to the nearest edge
    order = np.argsort(d)
    cum = np.cumsum(w[order]) / w.sum()
    return float(d[order][np.searchsorted(cum, 0.5)])


def main():
    level = resolution()
    Ls = [2**j for j in range(8 if level == "full" else 7)]
    rows, profiles = [], {}
    for lam in LAMS:
        prev = []
        for L in Ls:
            g = gs.optimize(gs.Basis(L=L), lam)
            pro, retro = waves.block_energies(g.control, "u")
            e = (pro + retro).sum(axis=0)
            prev.append(g.P2)
            inc = prev[-1] - prev[-2] if len(prev) > 1 else np.nan
            ratio = inc / (prev[-2] - prev[-3]) if len(prev) > 2 and prev[-2] != prev[-3] else np.nan
            rows.append(dict(lam=lam, L=L, P2=g.P2, gap_certificate=g.gap, increment=inc,
                             increment_ratio=ratio,
                             richardson_limit=2 * prev[-1] - prev[-2] if len(prev) > 1 else np.nan,
                             mean_l_u=float((np.arange(e.size) * e).sum() / e.sum()),
                             edge_half_width=edge_width(g.control), layer_width=lam**-0.5,
                             seconds=g.seconds))
            if L == Ls[-1]:
                _, u1 = g.control.sample(16, 2048)
                profiles[lam] = (u1**2).mean(axis=0)
        print(f"lam={lam:g}: P2*(L) = " + ", ".join(f"{p:.5f}" for p in prev), flush=True)
    table = pd.DataFrame(rows)
    OUT.mkdir(parents=True, exist_ok=True)
    stamp(table, OUT / "study_L.csv", script=__file__, params=dict(level=level, Ls=Ls, lams=LAMS))
    with pd.option_context("display.width", 180, "display.max_rows", 200):
        print(table.to_string(index=False, float_format=lambda v: f"{v:.5g}"))
    figure(table, profiles, Ls)


def figure(table, profiles, Ls):
    """(a) P2*(L) at each lambda against the continuum optimum (dashed); (b) the L -> infinity
    estimates against the continuum optimum and its law c lambda^(1/4); (c) <u1^2>(y)."""
    plots.style()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4), layout="constrained")
    for k, (lam, grp) in enumerate(table.groupby("lam")):
        colour = f"C{k}"
        axes[0].plot(grp.L, grp.P2, "o-", ms=3, color=colour,
                     label=rf"$\lambda = {plots.tex_number(lam)}$")
        axes[0].axhline(gs.continuum_optimum(lam).P2, color=colour, ls="--", lw=0.9)
    axes[0].plot([], [], "k--", lw=0.9, label="continuum optimum (every control)")
    axes[0].set_xscale("log", base=2)
    axes[0].set(yscale="log", xlabel=r"$L$ ($K = 1$)",
                ylabel=r"certified optimum $P_2^*(L)$", title="the optimum as the basis grows")
    axes[0].xaxis.set_major_formatter(plt.FuncFormatter(lambda v, _: f"{v:g}"))
    last = table[table.L == Ls[-1]]
    lams, cont = refs.continuum_curve(last.lam.min(), last.lam.max())
    c = refs.edge_constant()
    axes[1].plot(lams, cont, "-", color="0.4", lw=1.4, label=r"continuum optimum $P_2^*$")
    big = lams[lams >= 1e2]
    axes[1].plot(big, c * big**0.25, ":", color="C3", lw=1.6,
                 label=rf"asymptote $c\,\lambda^{{1/4}}$, $c = {c:.4f}$")
    axes[1].plot(last.lam, last.richardson_limit, "o", ms=5, color="C0",
                 label=rf"$2P_2^*({Ls[-1]}) - P_2^*({Ls[-2]})$ (Richardson)")
    axes[1].plot(last.lam, last.P2, "s", ms=4, mfc="none", color="C1",
                 label=rf"$P_2^*(L = {Ls[-1]})$")
    axes[1].axhline(gs.limits.P2_fast_turnover, color="0.6", lw=0.8, ls="-.",
                    label=rf"ansatz plateau $P_2^\infty = {gs.limits.P2_fast_turnover:.4f}$")
    axes[1].set(xscale="log", yscale="log", xlabel=r"$\lambda$", ylabel=r"$P_2^*$",
                title=r"the $L \to \infty$ limit against the continuum")
    y = -0.5 + np.arange(2048) / 2048
    for k, (lam, prof) in enumerate(profiles.items()):
        axes[2].semilogy(y, prof / prof.max(), color=f"C{k}",
                         label=rf"$\lambda = {plots.tex_number(lam)}$")
    axes[2].set(xlabel=r"$y$ (edges at $\pm 1/2$)",
                ylabel=r"$\langle u_1^2\rangle(y)\,/\,\max$", ylim=(1e-4, 1.5),
                title=rf"where the optimum acts ($L = {Ls[-1]}$)")
    for ax in axes:
        ax.legend(fontsize=7)
    plots.panel_labels(axes)
    fig.savefig(OUT / "study_L.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
