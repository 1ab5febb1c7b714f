"""Coupled actuation: the fields of the best coupled gait against those of the independent one.

For a few lambdas of ``OUT/coupling.csv`` (written by ``study_coupling.py``, which runs first;
full: lambda = 1, the crossover, 100, 1e6; quick: the lambdas it has), the independent continuum
optimum and the coupled one at the table's best ``(phi*, tau*)`` (``gs.continuum_optimum``,
tol 1e-4), and their first-harmonic amplitudes ``S(y)``, ``U(y)`` (``s1 = Re S e^{i omega t}``) on
the body and, for the edge layer, against the distance to the front edge.  The coupled gait has
``U = r S`` with one complex ``r = tan(phi*) / (1 + i omega tau*)``; the independent one's local
ratio ``U(y) / S(y)`` shows where on the body it wants another ratio.

Writes OUT/coupling_fields.csv (lam, gait, where, x, y, S_re, S_im, U_re, U_im) and
OUT/coupling_fields.png.  Run: ``python experiments/study_coupling.py`` first, then this script
(``python experiments/run_all.py --only study_coupling study_coupling_fields``); ``--figures``
redraws the figure from the table.
"""
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import gaitsearch as gs  # noqa: E402
from _resolution import resolution  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402

OUT = output_dir()
TOL = 1e-4
N_BODY, N_LAYER = 201, 81


def wanted(table, level):
    """The lambdas to show: the nearest rows of the table to 1, the crossover, 100 and 1e6."""
    pos = table[table.lam > 0]
    if level != "full":
        return list(pos.lam)
    cross = pos.lam.iloc[(pos.lam - 23.243).abs().argmin()]
    return [float(pos.lam.iloc[(np.log(pos.lam) - math.log(x)).abs().argmin()])
            for x in (1.0, cross, 100.0, 1e6)]


def sampled(ctrl, lam):
    """Rows of the first harmonic on the body (uniform y) and in the front edge layer (distance
    d to y = 1/2, log-spaced from 1e-3 lam^-1/2 to 1/2)."""
    rows = []
    y = np.linspace(-0.5, 0.5, N_BODY)
    S, U = (a[0] for a in ctrl.complex_fields(y))
    rows += [("body", yy, yy, s, u) for yy, s, u in zip(y, S, U)]
    d = np.geomspace(1e-3 / math.sqrt(max(lam, 1.0)), 0.5, N_LAYER)
    S, U = (a[0] for a in ctrl.complex_fields(None, 0, np.ones_like(d), d))
    rows += [("layer", dd, 0.5 - dd, s, u) for dd, s, u in zip(d, S, U)]
    return rows


def main():
    level = resolution()
    table = pd.read_csv(OUT / "coupling.csv")
    rows = []
    for lam in wanted(table, level):
        r = table[np.isclose(table.lam, lam)].iloc[0]
        for gait, coupling in (("independent", None), ("coupled", gs.Coupling(r.phi, r.tau))):
            g = gs.continuum_optimum(lam, coupling=coupling, tol=TOL)
            rows += [dict(lam=lam, gait=gait, where=w, x=x, y=y, S_re=s.real, S_im=s.imag,
                          U_re=u.real, U_im=u.imag, P2=g.P2, phi=r.phi, omega_tau=r.omega_tau)
                     for w, x, y, s, u in sampled(g.control, lam)]
        print(f"lam={lam:g}: fields of the independent and the coupled optimum", flush=True)
    df = pd.DataFrame(rows)
    OUT.mkdir(exist_ok=True)
    stamp(df, OUT / "coupling_fields.csv", __file__, dict(resolution=level, tol=TOL,
                                                           n_body=N_BODY, n_layer=N_LAYER))
    figure(df, OUT / "coupling_fields.png")


def figure(df, path):
    """One column per lambda: |S| and |U| on the body (top) and against the distance to the
    front edge (middle), the independent optimum solid and the best coupled one dashed; the
    independent optimum's ratio U/S along the body against the coupled r (bottom)."""
    plots.style()
    lams = sorted(df.lam.unique())
    fig, axes = plt.subplots(3, len(lams), figsize=(3.6 * len(lams), 8.6), squeeze=False,
                             layout="constrained")
    for j, lam in enumerate(lams):
        m = df[df.lam == lam]
        ind = m[m.gait == "independent"]
        cpl = m[m.gait == "coupled"]
        for i, (where, xs) in enumerate((("body", "linear"), ("layer", "log"))):
            a = axes[i, j]
            for g, ls in ((ind, "-"), (cpl, "--")):
                w = g[g["where"] == where]
                a.plot(w.x, np.hypot(w.S_re, w.S_im), color="C0", ls=ls)
                a.plot(w.x, np.hypot(w.U_re, w.U_im), color="C3", ls=ls)
            a.set_xscale(xs)
            a.set(xlabel="$y$" if where == "body" else r"distance to the front edge $1/2 - y$",
                  ylabel="first-harmonic amplitude" if j == 0 else None)
            if i == 0:
                a.set_title(rf"$\lambda = {plots.tex_number(lam)}$; coupled: "
                            rf"{cpl.P2.iloc[0] / ind.P2.iloc[0]:.3f} of $P_2^*$")
        a = axes[2, j]
        w = ind[ind["where"] == "body"]
        ratio = ((w.U_re.to_numpy() + 1j * w.U_im.to_numpy())
                 / (w.S_re.to_numpy() + 1j * w.S_im.to_numpy()))
        a.plot(w.x, ratio.real, "k-", lw=1.2)
        a.plot(w.x, ratio.imag, "k:", lw=1.2)
        r = math.tan(cpl.phi.iloc[0]) / (1 + 1j * cpl.omega_tau.iloc[0])
        a.axhline(r.real, color="C2", ls="-", lw=1)
        a.axhline(r.imag, color="C2", ls=":", lw=1)
        a.set(xlabel="$y$", ylim=(-3, 2), ylabel=r"$U/S$" if j == 0 else None)
    handles = [plt.Line2D([], [], color="C0"), plt.Line2D([], [], color="C3"),
               plt.Line2D([], [], color="0.3", ls="-"), plt.Line2D([], [], color="0.3", ls="--"),
               plt.Line2D([], [], color="k"), plt.Line2D([], [], color="k", ls=":"),
               plt.Line2D([], [], color="C2")]
    fig.legend(handles, ["$|S|$ (stress)", "$|U|$ (chemistry)", "independent optimum",
                         "best coupled", r"Re $U/S$, independent",
                         r"Im $U/S$, independent", r"the coupled $r$ (Re solid, Im dotted)"],
               loc="outside lower center", ncol=7, frameon=False)
    plots.panel_labels(axes.ravel())
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    if sys.argv[1:] == ["--figures"]:           # the figure again from the table
        figure(pd.read_csv(OUT / "coupling_fields.csv"), OUT / "coupling_fields.png")
    else:
        main()
