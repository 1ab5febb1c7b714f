"""Where the fast and the reference routes differ beyond round-off: the same difference from
perturbing only the last bits of the input.

Run: ``python benchmarks/roundoff_amplification.py [--n-search N] [--seeds S]`` (about 5
minutes on an idle machine; prints the tables, writes nothing).

``benchmarks/check_routes.py`` finds three kinds of table entries that differ between the fast
routes and the reference routes (:mod:`gaitsearch.routes`) by more than round-off:

* **the search's best gaits** (``random_search`` in Basis(L=4, K=2), as in
  ``experiments/full_model_breakdown.py``'s re-ranking): an ascent stopped by its budget before
  it converged ends wherever its path has got to, and the path (subspace QCQPs, QR with a drop
  threshold, a stall test) carries round-off forward.  Here the search is run (a) as is,
  (b) with lambda moved by one ulp (forms perturbed at 1e-16) and (c) with the reference
  routes, and its best P2 compared; the certified optimum beside them says how far from
  converged the ascent is;
* **the certified optimum's maximiser x** (``optimize``): P2 is stationary at x, so the
  certificate fixes P2 to round-off but x only to about the square root of it along directions
  where P2 is flat; quantities read off x (C2_mech, theta, the fields of the maps, the controls
  handed to the full model) move with it.  Here x is computed (a) as is, (b) with lambda moved
  by one ulp, by each route, and (c) by the reference route;
* **the full model's <V>** (``full_model.periodic_state``), solved to a periodicity defect of
  ``tol eps**2`` (tol = 1e-9): does the solver amplify round-off, or do the two routes hand it
  different controls?  Here the certified optimum's control is solved (a) as is, (b) with every
  coefficient moved by one ulp and (c) as the reference routes' optimum.

When (b) differs from (a) by as much as (c) does, the difference is the amplification of
round-off by the method, not a route's error.

Last, the cross-entropy search of study_fd_search's most different row at lambda moved by 0,
1, 2 ulps, and the ascent's gap to the certificate over seeds on each route, the worst row of
study_convergence.
"""
from __future__ import annotations

import argparse

import numpy as np
import pandas as pd

import gaitsearch as gs
from gaitsearch import full_model as fm
from gaitsearch.routes import reference_routes

RICH, PAPER = gs.Basis(L=4, K=2), gs.Basis(L=1, K=1)


def _rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)) / np.abs(np.asarray(b))))


def search_rows(n_search, lams=(10.0, 100.0)):
    rows = []
    for lam in lams:
        def best(lam_, reference=False):
            with reference_routes(reference):
                t = gs.random_search(RICH, lam_, n_samples=n_search, seed=0, n_keep=6,
                                     distinct_rtol=0.0)
            return float(t["P2"].iloc[0])
        fast = best(lam)
        rows.append(dict(case=f"search lam={lam:g}, {n_search} evaluations", value=fast,
                         dev_last_bit=_rel(best(np.nextafter(lam, np.inf)), fast),
                         dev_reference=_rel(best(lam, True), fast),
                         below_optimum=1 - fast / gs.optimize(RICH, lam).P2))
    return rows


def cem_rows(ulps=3, basis=gs.Basis(L=4, K=1), lam=1e3, seed=3435286386, budget=10_000):
    """The cross-entropy search of study_fd_search's most different row (full resolution), at
    lambda moved by 0, 1, 2 ulps, each route: its elites are ranked by P2, so a near tie that
    round-off breaks either way sends the population to another gait."""
    rows = []
    for k in range(ulps):
        row = dict(case=f"cem L={basis.L} K={basis.K} lam={lam:g}+{k} ulp, {budget} evaluations")
        for name, reference in (("P2_fast", False), ("P2_reference", True)):
            with reference_routes(reference):
                t = gs.random_search(basis, lam, budget, seed=seed, strategy="cem")
            row[name] = float(t["P2"].iloc[0])
        rows.append(row)
        lam = np.nextafter(lam, np.inf)
    return rows


def seed_rows(n_seeds, basis=gs.Basis(L=6, K=2), lam=1e3, budget=3000):
    """The ascent's gap to the certificate over seeds, each route (the worst row of
    study_convergence at quick resolution): do the routes differ beyond the scatter?"""
    opt = gs.optimize(basis, lam).P2
    rows = []
    for seed in range(n_seeds):
        row = dict(case=f"ascent L={basis.L} K={basis.K} lam={lam:g} {budget} evaluations",
                   seed=seed)
        for name, reference in (("gap_fast", False), ("gap_reference", True)):
            with reference_routes(reference):
                t = gs.random_search(basis, lam, budget, seed=seed, strategy="ascent")
            row[name] = 1 - float(t["P2"].iloc[0]) / opt
        rows.append(row)
    return rows


def maximiser_rows(cases=((PAPER, 100.0), (PAPER, 79.43282347242814), (RICH, 100.0))):
    """The certified optimum's P2 and maximiser x: one ulp of lambda against the other route."""
    rows = []
    for basis, lam in cases:
        def opt(lam_, reference=False):
            with reference_routes(reference):
                return gs.optimize(basis, lam_)
        up = np.nextafter(lam, np.inf)
        fast, fast_up, ref, ref_up = opt(lam), opt(up), opt(lam, True), opt(up, True)
        x = lambda r: r.control.coeffs  # noqa: E731
        dx = lambda r: float(np.abs(x(r) - x(fast)).max() / np.abs(x(fast)).max())  # noqa: E731
        rows.append(dict(case=f"optimum L={basis.L} K={basis.K}, lam={lam:.4g}", P2=fast.P2,
                         P2_dev_reference=_rel(ref.P2, fast.P2),
                         x_dev_last_bit_fast=dx(fast_up), x_dev_reference=dx(ref),
                         x_dev_last_bit_reference=float(np.abs(x(ref_up) - x(ref)).max()
                                                        / np.abs(x(ref)).max())))
    return rows


def full_model_rows(cases=((100.0, PAPER, 9.050967), (100.0, RICH, 7.610926))):
    rows = []
    for lam, basis, eps in cases:
        ctrl = gs.optimize(basis, lam).control
        with reference_routes():
            ref = gs.optimize(basis, lam).control
        bumped = gs.Control(basis, ctrl.coeffs * (1 + np.finfo(float).eps))
        V = [fm.periodic_state(c, lam, eps, grid=(96, 256)).P2_estimate
             for c in (ctrl, bumped, ref)]
        rows.append(dict(case=f"<V>/eps^2 of the L={basis.L} K={basis.K} optimum, lam={lam:g}, "
                         f"eps={eps:.3g}", value=V[0], dev_last_bit=_rel(V[1], V[0]),
                         dev_reference=_rel(V[2], V[0]),
                         control_dev=float(np.abs(ref.coeffs - ctrl.coeffs).max()
                                           / np.abs(ctrl.coeffs).max())))
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n-search", type=int, default=500)
    p.add_argument("--seeds", type=int, default=10, help="seeds of the ascent comparison")
    args = p.parse_args(argv)
    pd.set_option("display.width", 200)
    print(pd.DataFrame(maximiser_rows()).to_string(index=False, float_format="%.3g"))
    print(pd.DataFrame(search_rows(args.n_search)).to_string(index=False, float_format="%.3g"))
    print(pd.DataFrame(full_model_rows()).to_string(index=False, float_format="%.3g"))
    print(pd.DataFrame(cem_rows()).to_string(index=False, float_format="%.6f"))
    seeds = pd.DataFrame(seed_rows(args.seeds))
    print(seeds.to_string(index=False, float_format="%.3g"))
    print(f"median gap: fast {seeds.gap_fast.median():.3g}, reference "
          f"{seeds.gap_reference.median():.3g}; fast smaller in "
          f"{int((seeds.gap_fast < seeds.gap_reference).sum())} of {len(seeds)} seeds")


if __name__ == "__main__":
    main()
