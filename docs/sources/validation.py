"""The Validation page: each solver, its independent reference, the measured error, its test."""
from __future__ import annotations

import math
import re

import numpy as np

from _lib import lam, sci, sig, table, tex, texlist

PAGE = "validation.md"

NUMBER = r"[-+]?[0-9][0-9.]*(?:e[-+]?[0-9]+)?"
MATH = [  # plain-text mathematics of the table's cells -> TeX, in this order
    (rf"\blambda = ({NUMBER}) to ({NUMBER})",
     lambda m: f"$\\lambda = {tex(m[1])}$ to ${tex(m[2])}$"),
    (rf"\blambda = ({NUMBER}(?:, {NUMBER})*)", lambda m: f"$\\lambda = {texlist(m[1])}$"),
    (rf"\beps = ({NUMBER}) to ({NUMBER})", lambda m: f"$\\epsilon = {m[1]}$ to ${m[2]}$"),
    (rf"\beps = ({NUMBER})", lambda m: f"$\\epsilon = {m[1]}$"),
    (r"\beps -> 0", lambda m: "$\\epsilon \\to 0$"),
    (r"O\((eps\^2|lambda)\)", lambda m: "$O(" + m[1].replace("eps", "\\epsilon")
     .replace("lambda", "\\lambda") + ")$"),
    (r"(\ba = )?-1/\(8 pi\^3\)", lambda m: f"${m[1] or ''}-1/(8\\pi^3)$"),
    (r"(P2 = )?1/\(4 pi\)", lambda m: f"${'P_2 = ' if m[1] else ''}1/(4\\pi)$"),
    (r"\b8 pi\^2\b", lambda m: "$8\\pi^2$"),
    (r"\bC2 = 1/2\b", lambda m: "$C_2 = 1/2$"),
    (r"\blambda\b", lambda m: "$\\lambda$"),
    (r"\bP2\b", lambda m: "$P_2$"),
]


def mathify(cell: str) -> str:
    """A table cell with its plain-text mathematics (``lambda = 1e4``, ``eps -> 0``,
    ``1/(4 pi)``) in TeX; code spans and math already in TeX are left as they are."""
    for pattern, to in MATH:               # each rule on the text no rule has made math yet
        parts = re.split(r"(`[^`]*`|\$[^$]*\$)", cell)
        parts[::2] = [re.sub(pattern, to, part) for part in parts[::2]]
        cell = "".join(parts)
    return cell


def fd_order(d, control="ansatz optimum"):
    """Observed order of the FD grid in h = dt: log2 of the error ratio of the last halving."""
    g = d[(d.control == control) & (d.method == "fd-grid")].copy()
    g = g[g.lam == g.lam.max()]
    g["n"] = g.setting.str.split("x").str[0].astype(int)
    g = g.sort_values("n")
    return float(np.log2(g.err_P2.iloc[-2] / g.err_P2.iloc[-1]))


def _grid_range(d):
    """The coarsest and finest finite-difference grids of the benchmark (points per side)."""
    n = d[d.method == "fd-grid"].setting.str.split("x").str[0].astype(int)
    return n.min(), n.max()


def _rates(orders, method):
    """The convergence rates of one method (decades of error per unit of size): 'a' or 'a to b'."""
    r = orders[orders.method == method].rate.dropna() / math.log(10)
    lo, hi = sig(r.min(), 2), sig(r.max(), 2)
    return lo if lo == hi else f"{lo} to {hi}"


def _range_of(values):
    """'a to b' of the values (two significant digits); '–' without any."""
    if not len(values):
        return "–"
    lo, hi = sig(values.min(), 2), sig(values.max(), 2)
    return lo if lo == hi else f"{lo} to {hi}"


def _larger_error(rows):
    """The largest relative error of <V> or of the cost over the rows."""
    return max(rows.V_rel_err.abs().max(), rows.cost_rel_err.abs().max())


def _outside(rows):
    """': lambda = .., eps = ..; ...' of the rows (empty without rows)."""
    cases = [f"$\\lambda$ = {lam(r.lam)}, $\\epsilon$ = {sig(r.eps, 2)}" for r in rows.itertuples()]
    return ": " + "; ".join(cases) if cases else ""


ORDER_METHODS = {"package degree":
                 "package: degree p on the control's elements (fine time grid), against the "
                 "reference's finest",
                 "package time points":
                 "package: Nt time points (degree 14), against the reference's finest",
                 "reference degree": "reference: degree n, against its degree 20"}


def values(data):
    rows = []
    refs = data("validation_references")
    for r in refs.itertuples():
        text = getattr(r, "tolerance_text", "")
        tol = text if isinstance(text, str) and text \
            else sci(r.tolerance, 1)
        worst = sci(r.worst_error, 2)
        if isinstance(text, str) and text:       # a tolerance of its own: the ratio says more
            worst += f" ({sig(r.worst_over_tolerance, 2)} of that tolerance)"
        rows.append([r.route, r.reference.replace("naive Chebyshev reference (tests/naive.py)",
                                                  "naive reference (`tests/naive.py`)"),
                     f"{r.cases} cases", worst, tol,
                     f"`{r.test.replace('tests/', '')}`"])
    fd = data("bench_fd")
    tolmode = fd[fd.method == "fd-tol"].copy()
    tolmode["tol"] = tolmode.setting.str.replace("tol=", "").astype(float)
    honest = float((tolmode.err_P2 / tolmode.tol).max())
    rows.append(["finite differences, one grid", "exact spectral evaluation (`data/bench_fd.csv`)",
                 "grids {} to {}".format(*_grid_range(fd)), f"observed order {sig(fd_order(fd), 3)}",
                 "order 2",
                 "`test_fd.py::test_second_order_in_h`, `::test_second_order_in_dt`"])
    rows.append(["finite differences, tolerance mode", "exact spectral evaluation",
                 f"{len(tolmode)} cases", f"error at most {sig(honest, 2)} of the tolerance",
                 "the tolerance", "`test_fd.py::test_hard_cases_lambda`, `::test_hard_cases_omega`"])
    opt = data.value("optP2_summary", "max |gap| / P2")
    bases = data("study_bases")
    gap = float((bases.gap_certificate / bases.P2_opt).abs().max())
    rows.append(["certified optimum (`gs.optimize`)", "its own dual bound (S-lemma certificate)",
                 f"{len(bases)} optima up to {int(bases['size'].max())} coefficients",
                 f"gap {sci(gap, 2)} relative (ansatz: {sci(opt, 1)})", "1e-9",
                 "`test_optimize.py::test_certificate`"])
    excess = float((bases.P2_search - bases.upper_bound).max())
    rows.append(["random search (`gs.random_search`)", "the certified bound",
                 f"{len(bases)} searches", f"excess over the bound {sci(max(excess, 0), 1)}",
                 "round-off", "`test_search.py`"])
    cont = data("continuum")
    edge = data("asymptotics_edge_constant").iloc[0]
    top = cont.iloc[-1]
    dev = abs(top.P2 / (edge.c * top.lam ** 0.25) - 1)
    rows.append(["continuum optimum (`gs.continuum_optimum`)",
                 f"the derived edge-layer constant c at lambda = {lam(top.lam)}",
                 "1 case", f"{sci(dev, 2)} relative", f"its error bar {sci(top.P2_error / top.P2, 1)}",
                 "`test_continuum.py::test_large_lambda_approaches_edge_layer_constant`"])
    small = data("asymptotics_small_lambda")
    lowest = small[small.lam == small.lam.min()]
    rows.append(["certified Fourier optima at small lambda", "the derived slope a = -1/(8 pi^3)",
                 f"L = 1 to {int(small.L.max())}", f"slope - a = {sci(lowest.slope_minus_a.max(), 2)} "
                 f"at lambda = {lam(small.lam.min())} (the O(lambda) term)", "",
                 "`test_asymptotics.py::test_certified_optima_have_the_derived_slope`"])
    ref = data("asymptotics_edge_refinement")
    rows.append(["edge-layer constant (reduced problem)", "finite elements on the stretched line, "
                 "without the reductions", f"{len(ref)} refinements",
                 f"{sci(ref.error.iloc[-1], 2)}, halving per refinement "
                 f"(ratio {sig(ref.error_ratio.iloc[-1], 3)})", "",
                 "`test_asymptotics.py::test_leading_constant_and_its_unreduced_discretisation`"])
    fmr = data("bench_full_model_reference")
    default = fmr[(fmr.method == "solver, tol") & (fmr.tol == 1e-4)]
    rows.append(["full model (`gs.full_model`), default tolerance 1e-4",
                 "an independent Chebyshev-collocation solver with scipy Radau "
                 "(`tests/full_model_reference.py`)",
                 f"{len(default)} gaits, lambda = 0 to {lam(default.lam.max())}, eps = 0.5",
                 f"error in $\\langle V\\rangle$ at most {sci(default.error.max(), 2)}, in the cost at most "
                 f"{sci(default.cost_error.max(), 2)}", "1e-4",
                 "`test_full_model_periodic.py::test_agrees_with_the_independent_reference`, "
                 "`test_full_model_reference.py`"])
    rows.append(["full model as eps -> 0", "the exact weak P2 (closed form at lambda = 0, "
                 "spectral and segment forms)", "travelling wave, L = 4 optimum, continuum "
                 "optima at lambda = 1e2, 1e4, 1e6", "O(eps^2) correction; Richardson limit "
                 "within 1e-6 of P2", "",
                 "`test_full_model.py::test_travelling_wave_at_lam0_tends_to_P2`, "
                 "`test_full_model_continuum.py::test_eps_limit_is_the_continuum_P2_with_a_"
                 "second_order_correction`"])
    rows.append(["full model at tiny turnover",
                 "lambda = 0 times the derived mass $\\langle\\int dy/r_0\\rangle$; the slope of "
                 "$\\langle V\\rangle$ in lambda from the independent reference at lambda = 1e-5",
                 "travelling wave, lambda = 1e-14, 1e-11, 1e-8, eps = 0.5",
                 "density within 1e-15 + 10 lambda, $\\langle V\\rangle - \\langle V\\rangle(0)$ "
                 "within 1e-3 of lambda times the slope", "",
                 "`test_full_model_periodic.py::test_tiny_turnover_tends_to_"
                 "lambda_zero_with_its_derived_limit_and_slope`"])
    fo = data("full_model_optimum_reference")
    rows.append(["full model on its own optima (edge-layer gaits)",
                 "spectral-element collocation in log density, scipy Radau "
                 "(`tests/full_model_reference.py`, degree {}, rtol {}; "
                 "`data/full_model_optimum_reference.csv`)".format(int(fo.ref_degree.iloc[0]),
                                                                 sci(fo.ref_rtol.iloc[0], 1)),
                 f"{len(fo)} optima, lambda = {lam(fo.lam.min())} to {lam(fo.lam.max())}, "
                 f"eps = {sig(fo.eps.min(), 2)} to {sig(fo.eps.max(), 2)}",
                 f"$\\langle V\\rangle$ within {sci(fo.V_rel_diff.abs().max(), 2)}, cost within "
                 f"{sci(fo.cost_rel_diff.abs().max(), 2)}",
                 "1e-4 (the default tolerance) and each optimum's error estimate",
                 "`test_full_model_reference.py::"
                 "test_package_default_keeps_its_tolerance_against_the_reference`"])
    ca = data("check_full_model_amplitude")
    err = np.maximum(ca.error_V, ca.error_cost)
    resolved = ca[err > ca.reference_change]
    split = (resolved.error_time + resolved.error_space) / np.maximum(resolved.error_V,
                                                                     resolved.error_cost)
    above = ca[err > ca.error_estimate]
    rows.append(["full model at large amplitude (density up to "
                 f"{sig(ca.rho_max.max(), 2)})",
                 "spectral-element collocation in log density, scipy Radau "
                 f"(`tests/full_model_reference.py`, degree {int(ca.reference_n.iloc[0])}, "
                 f"rtol {sci(ca.reference_rtol.iloc[0], 1)}, on the control's knots with the "
                 "elements cut twice as often; `data/check_full_model_amplitude.csv`)",
                 "the continuum optimum at "
                 + ", ".join(f"lambda = {lam(x)}, eps = {sig(e, 3)}"
                             for x, e in ca[["lam", "eps"]].drop_duplicates().itertuples(
                                 index=False))
                 + ", tol = " + " and ".join(sci(t, 1) for t in sorted(set(ca.tol))[::-1]),
                 f"$\\langle V\\rangle$ within {sci(ca.error_V.max(), 2)}, cost within "
                 f"{sci(ca.error_cost.max(), 2)} (the reference's own change from degree "
                 f"{int(ca.reference_n.iloc[0]) - 2}: up to {sci(ca.reference_change.max(), 2)}"
                 f"); at most {sig((err / ca.error_estimate).max(), 2)} times the error "
                 "estimate"
                 + (" (above it: " + ", ".join(
                     f"lambda = {lam(r.lam)}, eps = {sig(r.eps, 3)}, tol = {sci(r.tol, 1)}, "
                     f"where the error in time is {sig(r.error_time / r.error_space, 2)} times "
                     "that in space" for r in above.itertuples()) + ")" if len(above) else "")
                 + "; the errors in time and in space apart (`gs.full_model."
                 f"resolution_errors`) add up to {sig(split.min(), 2)} to "
                 f"{sig(split.max(), 2)} times the error against the reference (where that "
                 "exceeds the reference's change)",
                 "each solve's error estimate; the sum of the two parts",
                 "`test_full_model_resolution.py::test_the_time_and_space_errors_add_up_to_"
                 "the_error_against_the_reference`"])
    grad = data("validation_full_model_gradient")
    rows.append(["full-model adjoint gradient (`gs.full_model.gradient`)",
                 grad.reference.iloc[0].replace("central differences",
                                                "central differences of the periodic state"),
                 f"a control of {int(grad.coefficients.max())} coefficients at lambda = "
                 + ", ".join(lam(x) for x in grad.lam),
                 f"$\\langle V\\rangle$: {sci(grad.error_V.max(), 2)}, cost: {sci(grad.error_cost.max(), 2)} of "
                 "the largest component", "1e-6 relative",
                 "`test_full_model_periodic.py::test_adjoint_gradient_matches_finite_differences`"])
    closed = [
        ["P2 of the ansatz optimum at lambda = 0", "1/(4 pi)",
         sci(abs(data.value("optP2_summary", "P2(lam=0) - P2_slow_turnover")), 1)],
        ["chemical-only P2 vanishes at lambda", "8 pi^2",
         sci(abs(data.value("mechchem_summary", "that lambda - 8 pi^2")), 1)],
        ["mechanical-only optimum at lambda = 0", "P2 = 1/(4 pi)",
         sci(abs(data.value("mechchem_summary", "mechanical only P2(lam=0) - 1/(4 pi)")), 1)],
        ["sum of the costs along the ansatz scan", "C2 = 1/2",
         sci(data.value("Pi_log_summary", "max |C2 - 1/2|"), 1)],
    ]
    vc = data("validation_continuum")
    continuum_rows = [[lam(r.lam), str(r.p), sig(r.P2, 7), sci(r.error_estimate, 2),
                       sci(r.distance, 2), sig(r.estimate_over_distance, 2)]
                      for r in vc.itertuples()]
    orders = data("full_model_optimum_reference_orders")
    order_rows = []
    for (x, e, method), g in orders.groupby(["lam", "eps", "method"], sort=False):
        errs = "; ".join(f"{int(r.size)}: {sci(abs(r.V_rel_err), 1)} / {sci(abs(r.cost_rel_err), 1)}"
                         for r in g.itertuples())
        rate = g.rate.iloc[0]
        order_rows.append([lam(x), sig(e, 2), ORDER_METHODS[method], errs,
                           sig(rate / math.log(10), 2) if math.isfinite(rate) else "–"])
    fe = fo.dropna(subset=["error_estimate"]) if "error_estimate" in fo else fo.iloc[:0]
    return dict(fm_orders=table([r"$\lambda$", r"$\epsilon$", "discretisation",
                                 r"size: relative error in $\langle V\rangle$ / in the cost",
                                 "decades per unit of size"], order_rows),
                fm_degree_rate=_rates(orders, "package degree"),
                fm_time_rate=_rates(orders, "package time points"),
                fm_est_n=len(fe), fm_est_within=int(fe.within_estimate.astype(bool).sum()),
                fm_est_max=sci(fe.error_estimate.max(), 1) if len(fe) else "–",
                fm_ref_err=sci(orders[(orders.method == "reference degree")
                                      & (orders["size"] == 16)].V_rel_err.abs().max(), 1),
                fm_ref_check=sci(_larger_error(orders[(orders.method == "reference degree")
                                 & (orders["size"] == int(fo.ref_degree.iloc[0]))]), 1),
                fm_ref_degree=int(fo.ref_degree.iloc[0]),
                fm_est_ratio=_range_of(fe.error_estimate / _best_difference(fe)),
                fm_V_within=bool((fo.V_rel_diff.abs() <= 1e-4).all()), fm_n=len(fo),
                fm_V_sign=("low" if (fo.V_rel_diff < 0).all() else
                           "high" if (fo.V_rel_diff > 0).all() else "of either sign"),
                fm_cost_out=int((fo.cost_rel_diff.abs() > 1e-4).sum()),
                fm_cost_where=_outside(fo[fo.cost_rel_diff.abs() > 1e-4]),
                fm_worst_V=sci(fo.V_rel_diff.abs().max(), 2),
                **_fine_reference(fo),
                fm_worst_cost=sci(fo.cost_rel_diff.abs().max(), 2),
                continuum=table([r"$\lambda$", "degree p", r"$P_2^*$", "error estimate",
                                 "distance to degree p + 3", "estimate / distance"],
                                continuum_rows),
                continuum_min_ratio=sig(vc.estimate_over_distance.min(), 2),
                continuum_covers=bool((vc.estimate_over_distance > 1).all()),
                table=table(["solver or route", "independent reference", "cases", "measured error",
                             "tolerance of the test", "test"],
                            [[mathify(c) for c in r] for r in rows]),
                closed=table(["quantity", "closed form", "deviation"],
                             [[mathify(c) for c in r] for r in closed]),
                refs_meta=data.meta("validation_references"))


def _fine_reference(fo):
    """The finer reference of the large-amplitude optima (elements halved, a higher degree):
    how many, its own change and the package's largest difference from it."""
    if "ref_change" not in fo:
        return dict(fm_fine_n=0)
    f = fo.dropna(subset=["ref_change"])
    worst = np.maximum(f.V_rel_diff_fine.abs(), f.cost_rel_diff_fine.abs())
    return dict(fm_fine_n=len(f), fm_fine_eps=sig(f.eps.min(), 2) if len(f) else "–",
                fm_fine_change=sci(f.ref_change.max(), 1) if len(f) else "–",
                fm_fine_worst=sci(worst.max(), 1) if len(f) else "–",
                fm_fine_within=int((worst <= 1e-4).sum()))


def _best_difference(fo):
    """The larger relative difference of <V> and the cost against the best reference of each
    optimum: the finer one where it was run, else the degree-12 one."""
    coarse = np.maximum(fo.V_rel_diff.abs(), fo.cost_rel_diff.abs())
    if "V_rel_diff_fine" not in fo:
        return coarse
    fine = np.maximum(fo.V_rel_diff_fine.abs(), fo.cost_rel_diff_fine.abs())
    return fine.where(fo.V_rel_diff_fine.notna(), coarse)
