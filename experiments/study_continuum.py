"""The continuum optimum P2*(lambda): every admissible control, edges resolved.

K = 1, omega = 4 pi^2, C2 = 1/2, amplitude <= 1, no uniform mode, by
:func:`gaitsearch.continuum_optimum` (p-refinement on a mesh graded towards both edges, see
gaitsearch/optimization/continuum.py) at lambda = 0 and 40 values log-spaced from 1e-2 to 1e12
(quick: 12 values).  Where the refinement cannot reach the tolerance (the forms lose accuracy
above lambda ~ 1e7, module docstring of gaitsearch.optimization.continuum) the row says so
(status, P2 empty) instead of giving an unconverged number.

Columns: lam, P2 (extrapolated), P2_error (absolute estimate), P2_discrete (certified optimum of
the finest space, a lower bound), p, C2_mech, C2_chem, amplitude_mech (<f1^2>),
amplitude_chem (<u1^2>), at_floor (refinement stopped at the round-off floor), the split of P2
itself, P2_s_only (u1 set to zero), P2_u_only (s1 set to zero), P2_cross = P2 - both
(SegmentControl.parts on the finest space's control; split_residual the fits' residual), theta and travelling fractions of s1 and u1 (gaitsearch.controls.waves on
the Fourier projection L = 32 of the optimum), u_jump (|U(1/2) - U(-1/2)|), seconds, status.
Also the optimal |F1| = |S'| and |U| of harmonic 1 near the edge y = 1/2 against the stretched
coordinate xi = sqrt(lam) (1/2 - y), for lam = 1e4 ... 1e7 (data/continuum_edge.csv).

The dip: Brent's method on the continuum optimum (tol 1e-8) between the table's neighbours of its
smallest P2, written to data/continuum_summary.csv (lambda of the minimum, P2 there, depth
below 1/(4 pi)).

The headline figure, continuum.png (:func:`gaitsearch.plots.headline`): P2* with its error
bars against the 8-coefficient ansatz optimum (optP2.csv), the asymptote c lambda^(1/4)
(c from asymptotics_edge_constant.csv) and the small-lambda law 1/(4 pi) + a lambda (a from
asymptotics_small_lambda.csv), those tables read from the output folder where this run's
scripts wrote them, else from data/; continuum_edge.png: the edge profiles.

Writes data/continuum.csv, data/continuum_edge.csv, data/continuum_summary.csv,
data/continuum.png, data/continuum_edge.png.
Run: ``python experiments/study_continuum.py`` (GAITSEARCH_RESOLUTION=quick for CI).
"""
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.optimize import minimize_scalar  # noqa: E402

import gaitsearch as gs  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.controls import waves  # noqa: E402
from _resolution import resolution  # noqa: E402
from gaitsearch.optimization.continuum import NotConverged  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402

OUT = output_dir()
DATA = Path(__file__).resolve().parents[1] / "data"


def row(lam, tol=1e-4):
    t0 = time.perf_counter()
    try:
        g = gs.continuum_optimum(lam, tol=tol, p_max=14)
    except (NotConverged, gs.search.feasible.Infeasible) as exc:
        return dict(lam=lam, status=f"not converged: {str(exc)[:120]}",
                    seconds=time.perf_counter() - t0), None
    v = g.control.values()
    F = g.control.to_control(32)
    mech, chem, split_residual = g.control.parts()
    P2_s, P2_u = mech.values()["P2"], chem.values()["P2"]
    return dict(lam=lam, P2=g.P2, P2_error=g.error_estimate, P2_discrete=g.P2_discrete,
                at_floor=g.at_floor, P2_s_only=P2_s, P2_u_only=P2_u,
                P2_cross=v["P2"] - P2_s - P2_u, split_residual=split_residual,
                p=g.sequence[-1][0], C2_mech=g.C2_mech, C2_chem=g.C2_chem,
                amplitude_mech=v["amplitude_mech"], amplitude_chem=v["amplitude_chem"],
                theta_s=_wave(waves.theta_weighted, F, "s"),
                theta_u=_wave(waves.theta_weighted, F, "u"),
                travelling_s=_wave(waves.travelling_fraction, F, "s"),
                travelling_u=_wave(waves.travelling_fraction, F, "u"),
                u_jump=float(abs(g.control.seam_jump()[0])),
                seconds=time.perf_counter() - t0, status="converged"), g


def _wave(measure, F, field):
    """A wave measure of one field, NaN where the field is zero (lambda = 0: u1 = 0 exactly)."""
    try:
        return measure(F, field)
    except ValueError:
        return float("nan")


def plot(df, ed, summary):
    """The headline figure (continuum.png: gaitsearch.plots.headline, from this run's tables
    and, for the ansatz and the limit laws, the output folder's or else data/'s), and the edge
    profiles in the stretched coordinate (continuum_edge.png)."""
    tables = plots.headline_tables(OUT, DATA)
    tables.update(continuum=df, summary=summary)
    fig = plots.headline(**tables)
    fig.savefig(OUT / "continuum.png", dpi=130)
    plt.close(fig)
    if not len(ed):
        return
    plots.style()
    fig, ax = plt.subplots(1, 2, figsize=(9.0, 3.6), layout="constrained")
    lams = sorted(ed.lam.unique())
    for lam in [x for x in lams if abs(np.log10(x) - round(np.log10(x))) < 0.2][::2]:
        grp = ed[ed.lam == lam]
        label = rf"$\lambda = {plots.tex_number(lam)}$"
        ax[0].plot(grp.xi, grp.abs_f1 * lam**-0.25, label=label)
        ax[1].plot(grp.xi, grp.abs_u1, label=label)
    ax[0].set(xscale="log", xlabel=r"$\xi = \sqrt{\lambda}\,(1/2 - y)$",
              ylabel=r"$|F_1|\,\lambda^{-1/4}$ (harmonic 1)",
              title=r"active force $f_1$ in the edge layer")
    ax[1].set(xscale="log", xlabel=r"$\xi = \sqrt{\lambda}\,(1/2 - y)$",
              ylabel=r"$|U_1|$ (harmonic 1)", title=r"chemical control $u_1$")
    for a in ax:
        a.legend(fontsize=7)
    plots.panel_labels(ax)
    fig.savefig(OUT / "continuum_edge.png", dpi=130)
    plt.close(fig)


def main():
    full = resolution() == "full"
    lams = [0.0] + list(np.logspace(-2, 12, 40 if full else 12))
    rows, edge = [], []
    for lam in lams:
        r, g = row(float(lam))
        rows.append(r)
        print(f"lam={lam:.3g} P2={r.get('P2', float('nan')):.8g} err={r.get('P2_error', float('nan')):.2g} "
              f"{r['seconds']:.2f}s {r['status'][:60]}", flush=True)
        if g is not None and 1e4 <= lam:
            xi = np.logspace(-3, 1.5, 200)
            y = 0.5 - xi / np.sqrt(lam)
            S1, _ = g.control.complex_fields(y, 1)
            _, U = g.control.complex_fields(y, 0)
            edge += [dict(lam=lam, xi=a, abs_f1=abs(b), abs_u1=abs(c)) for a, b, c in
                     zip(xi, S1[0], U[0])]
    df = pd.DataFrame(rows)
    OUT.mkdir(exist_ok=True)
    stamp(df, OUT / "continuum.csv", __file__, {"resolution": resolution()})
    stamp(pd.DataFrame(edge), OUT / "continuum_edge.csv", __file__, {"resolution": resolution()})
    ok = df[df.status == "converged"]
    print(f"{len(ok)} of {len(df)} converged; total {df.seconds.sum():.1f} s")
    summary = pd.DataFrame([dict(quantity=k, value=v) for k, v in dip(ok).items()])
    stamp(summary, OUT / "continuum_summary.csv", __file__, {"resolution": resolution()})
    print(summary.to_string(index=False))
    plot(df, pd.DataFrame(edge), summary)


def dip(ok, tol=1e-8):
    """The continuum dip: Brent's method (bounded, on log10 lambda) on the continuum optimum at
    ``tol``, bracketed by the smallest P2 of the table and its neighbours."""
    i = int(np.argmin(ok.P2.values))
    lo, hi = np.log10(ok.lam.values[max(i - 1, 1)]), np.log10(ok.lam.values[i + 1])
    t0 = time.perf_counter()
    res = minimize_scalar(lambda t: gs.continuum_optimum(10.0**t, tol=tol).P2, bounds=(lo, hi),
                          method="bounded", options=dict(xatol=1e-4))
    g = gs.continuum_optimum(10.0**res.x, tol=tol)
    return dict(dip_lam=10.0**res.x, dip_P2=g.P2, dip_P2_error=g.error_estimate,
                dip_depth=1 / (4 * np.pi) - g.P2, dip_relative_depth=1 - 4 * np.pi * g.P2,
                dip_log10_lam_xatol=1e-4, dip_evaluations=res.nfev,
                dip_seconds=time.perf_counter() - t0)


if __name__ == "__main__":
    main()
