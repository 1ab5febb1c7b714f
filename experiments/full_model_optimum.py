"""The finite-amplitude optimum: the full model's best gait in the edge-resolving space.

At each lambda in :data:`LAMS` the space is the SegmentBasis that contains the continuum
optimum (:func:`gaitsearch.full_model.continuum_basis`: graded mesh, 158 to 318
coordinates), and along the eps ladder :data:`EPS` :func:`gaitsearch.full_model.optimize`
maximises the full model's <V> at full-model cost ``C / eps^2 = 1/2`` and amplitude <= 1, from
the optimum of the rung below (continuation: its ``guess``, :func:`_guess`) or from the
continuum optimum, each rescaled to that cost, whichever is faster there (``start``); the
rescaled continuum optimum is the comparison either way (``gain``).  The ladder of one
lambda stops at the first eps where no optimum is found (the rescaled start leaves the density
range, or the optimiser fails) or where one optimum takes more than :data:`CASE_CPU` seconds of
CPU (it is stopped there): the row records why.  Where no optimum was found, :data:`BISECTIONS`
more optima, each at the geometric mean of the largest eps with an optimum and the smallest
without (``ladder`` = "bisection"), narrow down the largest admissible eps.

Per case (``full_model_optimum.csv``): ``V_eps2 = <V>/eps^2`` of the optimum, ``P2_star`` (the
continuum optimum P2*(lambda)), ``weak_V_eps2`` (the rescaled continuum optimum), ``gain``; the
constraints reached, the KKT residual and the relative error estimate of <V> and the cost
(``error_estimate``, :class:`gaitsearch.full_model.FullModelGait`); and the structure of both
gaits from their own fields (:func:`structure`): the edge-layer width ``d50`` (the distance from
the edges within which half of the amplitude <f1^2 + u1^2> lies; over ``|kappa|^-1/2``, the weak
theory's layer), the chemical share of the amplitude and of the full-model cost, and the signed
travelling fractions of s1 and u1 (of their Fourier projections, L = 64).
``start`` says which start the optimum came from ("guess" or "weak") and ``guess_V_eps2``
the rescaled guess's ``<V>/eps^2``; ``gain`` is missing where it means nothing: where no multiple of the
continuum optimum has a periodic state there (``weak_V_eps2`` missing too) and where the
rescaled continuum optimum does not move forward (``weak_V_eps2 <= 0``; :func:`gains`); the
optimum stands either way, and the ladder goes on.  ``full_model_optimum_summary.csv``:
per eps the growth exponent of ``V_eps2`` in lambda (least squares over lambda = 1e4 .. 1e6,
and between neighbours) against P2*'s; per lambda the eps at which the gain reaches 1 % and
10 % (log-linear interpolation on the ladder), the largest eps with an optimum and the
smallest without, what ends the ladder (``stop``, ``stop_eps``, ``stop_reason``:
:func:`ladder_end`) and the trend of the optimum's density minimum over the last rungs, with
the eps where it would reach 0 (:func:`rho_trend`).  The figure: ``V_eps2`` against lambda per eps
with P2*; the gain against eps; the edge-layer width and the chemical share against eps.

Resolution (``GAITSEARCH_RESOLUTION``): full, the study (lambda = 1e2 .. 1e6, :data:`EPS`);
quick (the main job), one case (lambda = 1e2, eps = 0.5) into results/.  Every optimum's
control is kept in ``full_model_optimum_controls.json`` (key ``"lambda eps"``, the
:meth:`~gaitsearch.weak.segment.control.SegmentControl.to_json` of each), from which
``benchmarks/check_full_model_optimum.py`` evaluates them with the independent reference.
The lambdas run on :data:`WORKERS` processes (``--workers N``: up to one per lambda), the
largest first and then the others from the smallest (the cheap ladders end early); each row
records its CPU seconds.  ``--checkpoint PATH`` appends every case's row to a JSON-lines file
as it is done; ``--resume`` takes the cases found there instead of computing them, and
``--no-compute`` makes the tables of those cases alone (each ladder ending where its cases
do); ``--lams`` runs some of :data:`LAMS` only; ``--case-cpu S`` sets :data:`CASE_CPU`.
``--max-eps E`` ends the ladder at E (default: the whole of :data:`EPS`; 0 the same),
``--bisections N`` sets :data:`BISECTIONS`.  The density's
range (``rho_min``, ``rho_max``) is read from the solution's interpolant (:func:`density_range`),
``rho_min_nodes`` and ``rho_max_nodes`` are its extremes at the grid's own points.  Run:
``python experiments/full_model_optimum.py [--workers N] [--max-eps E] [--bisections N]``;
data/ through ``python experiments/run_all.py --full --write-data --only full_model_optimum``.
"""
import argparse
import json
import os
import signal
import time
from contextlib import contextmanager
from concurrent.futures import ProcessPoolExecutor

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from gaitsearch import full_model as fm  # noqa: E402
from gaitsearch import plots  # noqa: E402
from _resolution import resolution  # noqa: E402
from gaitsearch.controls import waves  # noqa: E402
from gaitsearch.full_model import continuum_basis  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402
from gaitsearch.weak.segment.control import SegmentControl  # noqa: E402
from gaitsearch.weak.segment.splines import gauss_rule  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

OUT = output_dir()
LAMS = (1e2, 1e3, 1e4, 1e5, 1e6)
EPS = (0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0, 5.6, 8.0, 11.3, 16.0, 22.6, 32.0,
       45.3, 64.0)
QUICK = ((1e2, (0.5,)),)
COST, AMPLITUDE = 0.5, 1.0
WORKERS = 2
FIT_LAMS = (1e4, 1e5, 1e6)
GAINS = (0.01, 0.10)
#: bisections (in log eps) between the ladder's last optimum and its first failure
BISECTIONS = 3
#: the largest eps of the ladder by default (None: the whole of EPS)
MAX_EPS = None
#: CPU seconds one optimum may take (0: no limit): an optimum that reaches it is stopped and
#: ends its lambda's ladder (status "CPU limit", no bisections)
CASE_CPU = 600.0
#: converged ladder rungs the trend of the density's minimum is fitted on (:func:`rho_trend`)
RHO_TREND_POINTS = 3
#: Fourier modes of the projection the travelling fractions are measured on
TRAVEL_L = 64
#: the density's extremes are read from its interpolant at this many times the time points
#: and at the nodes of this degree on the solution's elements
RHO_TIME_FACTOR, RHO_DEGREE = 32, 40


def kappa_length(lam, omega) -> float:
    """``|kappa|^-1/2 = (lam^2 + omega^2)^-1/4``: the reaction-diffusion length of eq. (21) at
    the first harmonic, the width of the weak optima's edge layer."""
    return (lam * lam + omega * omega) ** -0.25


def structure(ctrl):
    """The structure measures of one SegmentControl from its own fields (module docstring):
    ``d50`` and its ratio to ``|kappa|^-1/2``, the chemical share of the amplitude, and the
    signed travelling fractions of s1 and u1."""
    D = ctrl.disc
    total_f, total_u = (_within(ctrl, 0.5, part) for part in (0, 1))
    total = total_f + total_u
    d50 = brentq(lambda d: _within(ctrl, d, 0) + _within(ctrl, d, 1) - 0.5 * total, 0.0, 0.5,
                 xtol=1e-14 * max(D.dnodes[1], 1e-300), rtol=1e-12)
    proj = ctrl.to_control(TRAVEL_L)
    return dict(d50=d50, d50_over_layer=d50 / kappa_length(ctrl.lam, ctrl.omega),
                chem_amplitude_share=total_u / total,
                s_travelling=_travelling(proj, "s"), u_travelling=_travelling(proj, "u"))


def _within(ctrl, dist, part):
    """The amplitude of f1 (part 0) or u1 (part 1) within ``dist`` of the edges: the time mean
    of the field squared, integrated over both halves by a Gauss rule exact on every element
    of the control's mesh (cut at dist)."""
    dn = ctrl.disc.dnodes
    nodes = np.r_[dn[dn < dist], dist]
    d, w = gauss_rule(nodes, ctrl.disc.p + 4)
    total = 0.0
    for side in (-1.0, 1.0):
        F = ctrl.complex_fields(None, 1 - part, np.full(d.size, side), d)[part]
        total += float(w @ np.sum(np.abs(F) ** 2, axis=0)) / 2
    return total


def density_range(sol, time_factor=RHO_TIME_FACTOR, degree=RHO_DEGREE):
    """``(min, max)`` of ``rho / rho_tilde`` over the period and the body, from the discrete
    solution's own interpolant (trigonometric in t, the element polynomials in y) sampled at
    ``time_factor`` times its time points and at the nodes of ``degree`` on its elements
    (the extremes at its own nodes move with the grid)."""
    Nt = sol.grid[0]
    t = np.arange(time_factor * Nt) * (sol.t[1] / time_factor)
    dev, _ = sol.at_times(t)
    fine = sol.mesh.interpolate(dev, sol.mesh.with_degree(max(degree, sol.mesh.p)))
    return 1.0 + float(fine.min()), 1.0 + float(fine.max())


def _travelling(ctrl, field):
    """The signed travelling fraction of ``field``; None where the field is zero."""
    try:
        return waves.travelling_fraction(ctrl, field, signed=True)
    except ValueError:
        return None


class CPULimit(Exception):
    """An optimum reached :data:`CASE_CPU`."""


@contextmanager
def cpu_limit(seconds):
    """Raise :class:`CPULimit` in the block once the process has used ``seconds`` of CPU in it
    (``ITIMER_PROF``: user and system time of all its threads); the returned list says
    whether it fired (an exception raised inside a compiled call's callback may surface as
    another one).  No limit where ``seconds`` is 0 or None."""
    fired = []
    if not seconds:
        yield fired
        return

    def expire(signum, frame):
        fired.append(True)
        raise CPULimit(f"stopped at the CPU limit of one optimum ({seconds:g} s)")

    old = signal.signal(signal.SIGPROF, expire)
    signal.setitimer(signal.ITIMER_PROF, float(seconds))
    try:
        yield fired
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0.0)
        signal.signal(signal.SIGPROF, old)


def run_lambda(job):
    """The eps ladder of one lambda, and the bisections at its end: a list of rows (module
    docstring).  ``done`` maps ``(eps, ladder)`` to rows of a checkpoint, taken instead of
    computed; with ``compute`` False the ladder ends where they do."""
    lam, ladder, bisections, checkpoint, done, compute, *rest = job
    case_cpu = rest[0] if rest else CASE_CPU
    basis = continuum_basis(lam) if compute else None
    rows, weak_shape = [], {}
    ok = failed = None
    last = {}                              # the optimum at ok: the next case's guess

    def case(eps, kind):
        gait = None
        if (eps, kind) in done:
            rows.append(done[(eps, kind)])
        elif compute:
            row, gait = _case(basis, lam, eps, weak_shape, ladder=kind, case_cpu=case_cpu,
                              guess=_guess(last, eps))
            rows.append(row)
            if checkpoint:
                with open(checkpoint, "a") as f:
                    f.write(json.dumps(rows[-1], default=_plain) + "\n")
        else:
            return None
        converged = rows[-1]["status"] == "converged"
        if converged:
            last.update(eps=eps, gait=gait, control=rows[-1].get("control"))
        return converged

    for eps in ladder:
        converged = case(eps, "ladder")
        if converged is None:
            return rows
        if not converged:
            if rows[-1]["status"] != "CPU limit":
                failed = eps
            break
        ok = eps
    for _ in range(bisections if failed is not None and ok is not None else 0):
        eps = float(f"{np.sqrt(ok * failed):.3g}")
        if not ok < eps < failed:
            break
        converged = case(eps, "bisection")
        if converged is None:
            break
        if converged:
            ok = eps
        else:
            failed = eps
    return rows


def _guess(last, eps):
    """The continuation start of the case at eps: the optimum at the last converged eps (its
    FullModelGait, with its state, where this process computed it; else its control from
    the checkpoint, scaled by ``eps_last / eps`` so that the model sees the same drive);
    None before the first."""
    if last.get("gait") is not None:
        return last["gait"]
    if not isinstance(last.get("control"), str):
        return None
    c = SegmentControl.from_dict(json.loads(last["control"]))
    return SegmentControl(c.disc, c.lam, c.omega, (last["eps"] / eps) * c.coefs)


def _plain(v):
    """A numpy scalar as the Python number JSON writes."""
    return v.item()


def _checkpointed(path):
    """Rows of a checkpoint file by lambda: ``{lam: {(eps, ladder): row}}``."""
    out = {}
    if path and os.path.exists(path):
        with open(path) as f:
            for line in f:
                if line.strip():
                    r = json.loads(line)
                    out.setdefault(r["lam"], {})[(r["eps"], r["ladder"])] = r
    return out


def _case(basis, lam, eps, weak_shape, ladder="ladder", case_cpu=CASE_CPU, guess=None):
    """One optimum: ``(row, gait)`` (module docstring; gait None where there is none);
    ``weak_shape`` caches the structure of the weak start (the same at every eps), ``guess``
    is the continuation start (:func:`_guess`).  An optimum that reaches ``case_cpu`` seconds
    of CPU is stopped (status "CPU limit")."""
    c0 = time.process_time()
    row = dict(lam=lam, eps=eps, ladder=ladder, p=basis.p)
    try:
        with cpu_limit(case_cpu) as fired:
            g = fm.optimize(basis, lam, eps, cost=COST, amplitude=AMPLITUDE, guess=guess)
    except Exception as exc:
        if not fired and not isinstance(exc, fm.FullModelError):
            raise
        status = "CPU limit" if fired else "no admissible start"
        row.update(status=status, reason=(f"more than {case_cpu:g} s of CPU" if fired
                                          else f"{type(exc).__name__}: {exc}"),
                   cpu_s=time.process_time() - c0)
        print(f"lambda = {lam:g}, eps = {eps:g}: {row['status']} ({row['reason'][:200]})",
              flush=True)
        return row, None
    if not weak_shape:
        weak_shape.update(structure(g.weak_control))
    sol = g.solution
    status = "converged" if g.success else "not converged"
    row.update(
        status=status, reason="" if g.success else g.message, dimension=g.dimension,
        V_eps2=g.mean_V / eps**2, P2_star=g.weak_P2,
        weak_V_eps2=(None if g.weak_mean_V_at_cost is None
                     else g.weak_mean_V_at_cost / eps**2),
        gain=g.gain, V_over_P2=g.mean_V / eps**2 / g.weak_P2, P2_of_optimum=g.P2,
        start=g.started_from,
        guess_V_eps2=(None if g.guess_mean_V_at_cost is None
                      else g.guess_mean_V_at_cost / eps**2),
        cost=g.cost, cost_error=g.cost_error, amplitude=g.amplitude,
        weak_cost=g.weak_cost, weak_amplitude_at_cost=g.weak_amplitude_at_cost,
        kkt_residual=g.kkt_residual, mu=g.mu, nu=g.nu, amplitude_active=g.amplitude_active,
        error_estimate=g.error_estimate,
        chem_cost_share=sol.cost_chem / sol.cost,
        **structure(g.control),
        **{f"weak_{k}": v for k, v in weak_shape.items()},
        **dict(zip(("rho_min", "rho_max"), density_range(sol))),
        rho_min_nodes=sol.rho_min, rho_max_nodes=sol.rho_max, Nt=sol.grid[0],
        degree=sol.mesh.p, iterations=g.iterations, evaluations=g.evaluations,
        curvature_solves=g.curvature_solves, rejected=g.rejected,
        rounds=g.rounds, message=g.message, cpu_s=time.process_time() - c0,
        control=g.control.to_json())
    print(f"lambda = {lam:g}, eps = {eps:g}: {status}, <V>/eps^2 = {row['V_eps2']:.6g}, "
          f"gain {row['gain'] if row['gain'] is None else round(row['gain'], 5)}, "
          f"{g.iterations} iterations from the {g.started_from} start, "
          f"{row['cpu_s']:.1f} s CPU", flush=True)
    return row, g


def gains(table):
    """The table with ``gain`` kept where the rescaled continuum optimum moves forward
    (``weak_V_eps2 > 0``) and missing elsewhere: the rule of
    :attr:`gaitsearch.full_model.FullModelGait.gain`, for the rows of a checkpoint too."""
    weak = pd.to_numeric(table.weak_V_eps2, errors="coerce")
    return table.assign(gain=pd.to_numeric(table.gain, errors="coerce").where(weak > 0))


def summary(table, ladder_top=None):
    """Growth exponents per eps and, per lambda, the gain thresholds, what ends the ladder
    (:func:`ladder_end`, ``ladder_top`` the ladder's largest eps) and the trend of the
    density's minimum (:func:`rho_trend`) (module docstring)."""
    ok = table[table.status == "converged"]
    rows = []
    star = ok.drop_duplicates("lam").set_index("lam").P2_star
    fit = [lam for lam in FIT_LAMS if lam in star.index]
    star_exp = float(np.polyfit(np.log(fit), np.log(star[fit]), 1)[0]) if len(fit) > 1 else None
    ladder = ok[ok.ladder == "ladder"] if "ladder" in ok else ok
    for eps, g in ladder.groupby("eps"):
        g = g.set_index("lam").sort_index()
        have = [lam for lam in FIT_LAMS if lam in g.index]
        row = dict(kind="growth exponent", eps=eps, lams=" ".join(f"{v:g}" for v in have),
                   exponent=(float(np.polyfit(np.log(have), np.log(g.V_eps2[have]), 1)[0])
                             if len(have) > 1 else None),
                   P2_star_exponent=star_exp)
        lams = g.index.to_numpy()
        for a, b in zip(lams[:-1], lams[1:]):
            row[f"exponent_{a:g}_{b:g}"] = float(np.log(g.V_eps2[b] / g.V_eps2[a])
                                                 / np.log(b / a))
        rows.append(row)
    for lam, g in ok.groupby("lam"):
        g = g.sort_values("eps")
        failed = table[(table.lam == lam) & (table.status != "converged")].sort_values("eps")
        row = dict(kind="gain threshold", lam=lam, largest_eps=float(g.eps.max()),
                   failed_eps=float(failed.eps.iloc[0]) if len(failed) else None,
                   failed_status=failed.status.iloc[0] if len(failed) else None,
                   **ladder_end(table[table.lam == lam], ladder_top),
                   **rho_trend(g[g.ladder == "ladder"] if "ladder" in g else g))
        for q in GAINS:
            row[f"eps_gain_{q:g}"] = _crossing(g.eps.to_numpy(), g.gain.to_numpy() - 1.0, q)
        rows.append(row)
    return pd.DataFrame(rows)


def ladder_end(rows, ladder_top=None):
    """What ends the ladder of one lambda: ``stop`` is "ladder top" (an optimum at the
    ladder's largest eps ``ladder_top``), "not computed" (the rows end on an optimum below
    it: the study was stopped there), or the status of its first case without an optimum
    ("CPU limit", "no admissible start", "not converged", ...); ``stop_eps`` and
    ``stop_reason`` say where and why."""
    rows = rows.sort_values("eps")
    lad = rows[rows.ladder == "ladder"] if "ladder" in rows else rows
    bad = lad[lad.status != "converged"]
    if len(bad):
        first = bad.iloc[0]
        reason = first.get("reason", "")
        return dict(stop=first.status, stop_eps=float(first.eps),
                    stop_reason="" if not isinstance(reason, str) else reason[:300])
    top = float(lad.eps.max())
    end = "ladder top" if ladder_top is None or top >= ladder_top else "not computed"
    return dict(stop=end, stop_eps=top, stop_reason="")


def rho_trend(ok, points=RHO_TREND_POINTS):
    """The trend of the optimum's density minimum along the last ``points`` converged rungs
    of one ladder: ``rho_min = a + b ln eps`` by least squares (``rho_min_slope`` = b) and the
    eps where that line reaches 0 (``eps_rho_zero``, an extrapolation; None where the minimum
    does not fall), and the local power ``d ln rho_min / d ln eps`` (``rho_min_power``) on
    the same rungs."""
    g = ok.sort_values("eps").tail(points)
    if len(g) < 2 or "rho_min" not in g:
        return dict(rho_min_slope=None, eps_rho_zero=None, rho_min_power=None)
    le, r = np.log(g.eps.to_numpy(float)), g.rho_min.to_numpy(float)
    b, a = np.polyfit(le, r, 1)
    power = float(np.polyfit(le, np.log(r), 1)[0])
    return dict(rho_min_slope=float(b), eps_rho_zero=float(np.exp(-a / b)) if b < 0 else None,
                rho_min_power=power)


def _crossing(eps, excess, level):
    """The eps where ``excess`` first reaches ``level`` (log-linear in eps between ladder
    points); None where it never does."""
    for i in range(1, len(eps)):
        if excess[i] >= level > excess[i - 1]:
            t = (level - excess[i - 1]) / (excess[i] - excess[i - 1])
            return float(np.exp(np.log(eps[i - 1]) + t * np.log(eps[i] / eps[i - 1])))
    return float(eps[0]) if len(eps) and excess[0] >= level else None


def _power(lam):
    return f"10^{{{np.log10(lam):.0f}}}"


def plot(table, path):
    plots.style()
    ok = table[table.status == "converged"]
    fig, grid = plt.subplots(2, 2, figsize=(12.5, 9.5), layout="constrained")
    axes = grid.ravel()
    ax = axes[0]
    star = ok.drop_duplicates("lam").sort_values("lam")
    ax.loglog(star.lam, star.P2_star, "k-", lw=2, label=r"$P_2^*(\lambda)$ (weak)")
    cmap = plt.get_cmap("viridis")
    eps_all = sorted((ok[ok.ladder == "ladder"] if "ladder" in ok else ok).eps.unique())
    for i, eps in enumerate(eps_all):
        g = ok[ok.eps == eps].sort_values("lam")
        ax.loglog(g.lam, g.V_eps2, "o-", ms=3, color=cmap(i / max(len(eps_all) - 1, 1)),
                  label=rf"$\varepsilon = {eps:g}$")
    ax.set(xlabel=r"$\lambda$", ylabel=r"optimal $\langle V\rangle/\varepsilon^2$",
           title=r"full-model optimum at $C/\varepsilon^2 = 1/2$")
    ax.legend(fontsize=7, ncol=2)
    ax = axes[1]
    for lam, g in ok.groupby("lam"):
        ax.semilogx(g.eps, g.gain, "o-", ms=3, label=rf"$\lambda = {_power(lam)}$")
    for q in GAINS:
        ax.axhline(1 + q, color="0.6", lw=0.6, ls=":")
    ax.set(xlabel=r"$\varepsilon$", yscale="log", title="gain at equal full-model cost",
           ylabel="gain over the rescaled weak optimum (where it moves forward)")
    ax.legend(fontsize=8)
    ax = axes[2]
    for i, (lam, g) in enumerate(ok.groupby("lam")):
        ax.semilogx(g.eps, g.d50_over_layer, "o-", ms=3, color=f"C{i}",
                    label=rf"$d_{{50}}/|\kappa|^{{-1/2}}$, $\lambda = {_power(lam)}$")
        ax.semilogx(g.eps, 10 * g.chem_amplitude_share, "s--", ms=3, color=f"C{i}", alpha=0.6)
    ax.set(xlabel=r"$\varepsilon$", ylabel=r"edge width $d_{50}/|\kappa|^{-1/2}$ (solid); "
           r"10 $\times$ chemical share (dashed)", title="structure of the optimum")
    ax.legend(fontsize=7)
    ax = axes[3]
    for i, (lam, g) in enumerate(ok.groupby("lam")):
        ax.semilogx(g.eps, g.rho_min, "o-", ms=3, color=f"C{i}",
                    label=rf"$\lambda = {_power(lam)}$")
        ax.semilogx(g.eps, 1.0 / g.rho_max, "s--", ms=3, color=f"C{i}", alpha=0.6)
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set(xlabel=r"$\varepsilon$", ylim=(-0.05, 1.05),
           ylabel=r"$\min \rho/\tilde\rho$ (solid); $1/\max \rho/\tilde\rho$ (dashed)",
           title="density range of the optimum (admissible while $\\rho > 0$)")
    ax.legend(fontsize=8)
    plots.panel_labels(axes)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=WORKERS,
                    help=f"processes, one lambda each at a time (default {WORKERS})")
    ap.add_argument("--max-eps", type=float, default=MAX_EPS,
                    help="end the ladder at this eps (default and 0: the whole of EPS)")
    ap.add_argument("--bisections", type=int, default=BISECTIONS,
                    help=f"bisections after the ladder's first failure (default {BISECTIONS})")
    ap.add_argument("--case-cpu", type=float, default=CASE_CPU,
                    help=f"CPU seconds one optimum may take, 0 no limit (default {CASE_CPU:g})")
    ap.add_argument("--lams", default=None,
                    help="comma-separated lambdas of LAMS to run (default: all)")
    ap.add_argument("--checkpoint", default=None,
                    help="append each case's row to this JSON-lines file as it is done")
    ap.add_argument("--resume", action="store_true",
                    help="take the cases found in the checkpoint instead of computing them")
    ap.add_argument("--no-compute", action="store_true",
                    help="the tables of the checkpoint's cases only (each ladder ends where "
                         "they do)")
    args = ap.parse_args(argv)
    workers = max(1, args.workers)
    level = resolution()
    t0, c0 = time.perf_counter(), time.process_time()
    max_eps = args.max_eps or None
    ladder = tuple(e for e in EPS if max_eps is None or e <= max_eps)
    done = _checkpointed(args.checkpoint) if args.resume or args.no_compute else {}
    lams = (LAMS[-1],) + LAMS[:-1]
    if args.lams:
        wanted = {float(v) for v in args.lams.split(",")}
        lams = tuple(lam for lam in lams if lam in wanted)
    cases = [(lam, ladder) for lam in lams] if level == "full" else list(QUICK)
    jobs = [(lam, eps, args.bisections, args.checkpoint, done.get(lam, {}),
             not args.no_compute, args.case_cpu) for lam, eps in cases]
    with ProcessPoolExecutor(min(workers, len(jobs))) as pool:
        rows = [r for rs in pool.map(run_lambda, jobs) for r in rs]
    table = pd.DataFrame(rows).sort_values(["lam", "eps"]).reset_index(drop=True)
    controls = {f"{r.lam:g} {r.eps:g}": json.loads(r.control) for r in table.itertuples()
                if isinstance(r.control, str)}
    table = gains(table.drop(columns="control"))
    summ = summary(table, ladder_top=max(ladder))
    OUT.mkdir(exist_ok=True)
    params = dict(level=level, lams=[j[0] for j in jobs], eps=list(jobs[0][1]), cost=COST,
                  checkpoint=bool(args.checkpoint), no_compute=args.no_compute,
                  amplitude=AMPLITUDE, max_eps=max_eps, bisections=args.bisections,
                  case_cpu=args.case_cpu,
                  workers=workers, fit_lams=list(FIT_LAMS),
                  travel_L=TRAVEL_L, machine=f"{os.cpu_count()} cores")
    paths = [stamp(table, OUT / "full_model_optimum.csv", script=__file__, params=params),
             stamp(summ, OUT / "full_model_optimum_summary.csv", script=__file__,
                   params=params)]
    (OUT / "full_model_optimum_controls.json").write_text(json.dumps(controls))
    plot(table, OUT / "full_model_optimum.png")
    cols = ["lam", "eps", "status", "V_eps2", "P2_star", "weak_V_eps2", "gain", "kkt_residual",
            "d50_over_layer", "chem_amplitude_share", "s_travelling", "iterations", "cpu_s"]
    with pd.option_context("display.width", 200, "display.max_columns", 40):
        print(table[[c for c in cols if c in table]].to_string(
            index=False, na_rep="-", float_format=lambda v: f"{v:.5g}"))
        print(summ.to_string(index=False, na_rep="-", float_format=lambda v: f"{v:.4g}"))
    print("wrote", *paths, OUT / "full_model_optimum.png")
    print(f"done in {time.perf_counter() - t0:.0f} s wall, "
          f"{table.cpu_s.sum():.0f} s CPU in the workers + {time.process_time() - c0:.0f} s here")


if __name__ == "__main__":
    main()
