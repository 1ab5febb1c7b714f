"""The best gait of the full model against the weak optimum, over eps and lambda.

For Basis(L=8) (64 coefficients, the most the optimiser takes) at lambda in {0, 1e2, 1e4, 1e6}
and eps in {0.5, 1, 2} (quick: lambda = 0 and 1e6 at eps = 0.5): :func:`gaitsearch.full_model.optimize` (maximise the full model's <V> at full-model
cost C/eps^2 = 1/2 and amplitude <= 1, from the certified weak optimum, adjoint gradients),
against the weak optimum at the same eps (``weak_mean_V``) and rescaled to the same full-model
cost (``gain``).  A case whose weak start leaves the density range, whose optimiser stops short
of convergence, or whose rescaled weak optimum leaves the density range is kept in the table
with its ``status`` and the reason (``gain`` empty, never a NaN presented as a number).

Shape: per case, measured on both controls (:func:`shape`): the chemical share of the amplitude
<u1^2> / <f1^2 + u1^2>, the share of the amplitude within ``edge_width(lam)`` of the edges, the
peaks max|f1| and max|u1|, the signed travelling fractions of s1 and u1, and the distance of
the full-model optimum from the weak one in the amplitude norm.  The figure: gain against eps;
the space-time maps of s1 and u1 of both gaits at lambda = :data:`MAP_LAMBDA` and the largest
eps; the time-averaged <f1^2>(y) and <u1^2>(y) of both near the edge.

Writes ``full_model_optimum.csv`` (one row per case) and ``full_model_optimum_shape.csv`` (one
row per case and gait) and ``full_model_optimum.png`` to the output folder (results/ by default;
data/ through ``gaitsearch reproduce --full --write-data``).  The cases run side by side on
:data:`WORKERS` processes, longest first; each row records its wall and CPU seconds.  Run:
``python experiments/full_model_optimum.py`` (resolution from ``GAITSEARCH_RESOLUTION``; full:
111 s wall, 92 s CPU at load 2-5 with the kernels' first compilation, the longest cases
lambda = 1e4 and 1e6 at eps = 2, 26-28 s CPU each; quick: 8-30 s).
"""
import os
import time
from concurrent.futures import ProcessPoolExecutor

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import gaitsearch as gs  # noqa: E402
from gaitsearch import full_model as fm  # noqa: E402
from gaitsearch import plots  # noqa: E402
from _resolution import resolution  # noqa: E402
from gaitsearch.controls import waves  # noqa: E402
from gaitsearch.controls.control import Control  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402
from gaitsearch.weak.forms import spectral_forms  # noqa: E402

OUT = output_dir()
WIDE = gs.Basis(L=8)
EPS = (0.5, 1.0, 2.0)
LAMS = (0.0, 1e2, 1e4, 1e6)
COST, AMPLITUDE = 0.5, 1.0
#: SLSQP iterations per run (the default 30 stops lambda = 1e6, eps = 2 short of convergence)
MAX_ITER = 60
MAP_LAMBDA = 1e4
WORKERS = 2
NT_SAMPLES, NY_SAMPLES = 64, 1024
#: a field whose peak is below ZERO times the other's is round-off (no wave measure)
ZERO = 1e-9


def cases(level):
    """``(basis, lambda, eps)`` of one level, the expensive ones (large eps, lambda) first."""
    if level == "full":
        return [(WIDE, lam, eps) for eps in EPS[::-1] for lam in LAMS[::-1]]
    return [(WIDE, 1e6, 0.5), (WIDE, 0.0, 0.5)]


def edge_width(lam):
    """The edge zone of the shape measures: two edge-layer widths ``2 lambda^-1/2``, at most
    0.1 (lambda <= 400, where the layer is not thinner than the body's modes)."""
    return min(0.1, 2.0 / np.sqrt(lam)) if lam > 0 else 0.1


def profiles(ctrl):
    """``y`` and the time averages <f1^2>(y), <u1^2>(y), and max|f1|, max|u1| on the samples;
    f1 = -d_y s1 by central differences (periodic in y)."""
    s1, u1 = ctrl.sample(NT_SAMPLES, NY_SAMPLES)
    f1 = -(np.roll(s1, -1, axis=-1) - np.roll(s1, 1, axis=-1)) * NY_SAMPLES / 2
    y = -0.5 + np.arange(NY_SAMPLES) / NY_SAMPLES
    return y, (f1**2).mean(axis=0), (u1**2).mean(axis=0), np.abs(f1).max(), np.abs(u1).max()


def shape(ctrl, lam):
    """The shape measures of one control (module docstring)."""
    y, f2, u2, f_peak, u_peak = profiles(ctrl)
    edge = 0.5 - np.abs(y) <= edge_width(lam)
    total = f2 + u2
    return dict(u_share=u2.sum() / total.sum(), edge_share=total[edge].sum() / total.sum(),
                f1_peak=f_peak, u1_peak=u_peak,
                s_travelling=_travelling(ctrl, "s", f_peak > ZERO * u_peak),
                u_travelling=_travelling(ctrl, "u", u_peak > ZERO * f_peak))


def _travelling(ctrl, field, present):
    """The signed travelling fraction of ``field``; None where it is zero or round-off
    (no wave: at lambda = 0 the optimum has no u1)."""
    return waves.travelling_fraction(ctrl, field, signed=True) if present else None


def run_case(case):
    """One optimisation: ``(row, shape rows, (weak coefficients, full coefficients))``; a case
    that fails keeps its row with the status and the reason."""
    basis, lam, eps = case
    t0, c0 = time.perf_counter(), time.process_time()
    row = dict(L=basis.L, coefficients=basis.size, lam=lam, eps=eps)
    weak = gs.optimize(basis, lam)
    try:
        g = fm.optimize(basis, lam, eps, cost=COST, amplitude=AMPLITUDE, max_iter=MAX_ITER)
    except fm.FullModelError as exc:
        row.update(status="weak start leaves the density range",
                   reason=f"{type(exc).__name__}: {exc}", wall_s=time.perf_counter() - t0,
                   cpu_s=time.process_time() - c0)
        return row, [], None
    if not g.success:
        status, reason = "not converged", g.message
    elif g.gain is None:
        status, reason = ("no equal-cost comparison",
                          "the weak optimum rescaled to the full-model cost leaves the density "
                          "range")
    else:
        status, reason = "converged", ""
    A = np.asarray(spectral_forms(basis, lam).A)
    dc = g.control.coeffs - weak.control.coeffs
    row.update(status=status, reason=reason, gain=g.gain, mean_V=g.mean_V,
               weak_mean_V=g.weak_mean_V, V_over_weak=g.mean_V / g.weak_mean_V,
               weak_mean_V_at_cost=g.weak_mean_V_at_cost, cost=g.cost, amplitude=g.amplitude,
               weak_cost=g.weak_cost, weak_amplitude_at_cost=g.weak_amplitude_at_cost,
               P2_of_full=g.P2, P2_weak=weak.P2,
               distance=np.sqrt(dc @ A @ dc / (weak.control.coeffs @ A @ weak.control.coeffs)),
               iterations=g.iterations, evaluations=g.evaluations, rejected=g.rejected,
               rounds=g.rounds, Nt=g.solution.grid[0], cells=len(g.solution.cells.y),
               rho_min=g.solution.rho_min, rho_max=g.solution.rho_max, message=g.message,
               wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0)
    shapes = [dict(lam=lam, eps=eps, gait=name, **shape(ctrl, lam))
              for name, ctrl in (("weak", weak.control), ("full", g.control))]
    return row, shapes, (weak.control.coeffs, g.control.coeffs)


def gain_table(table):
    """The gain as text, eps by lambda, with the status where the case did not converge."""
    def cell(r):
        gain = f"{r.gain:.4f}" if pd.notna(r.get("gain")) else "-"
        return gain if r.status == "converged" else f"{gain} ({r.status})"
    return table.assign(text=table.apply(cell, axis=1)).pivot(index="eps", columns="lam",
                                                               values="text")


def _power(lam):
    """``lam`` as math text: 0 or a power of ten."""
    return "0" if lam == 0 else f"10^{{{np.log10(lam):.0f}}}"


def plot(table, coeffs, basis, path):
    plots.style()
    fig = plt.figure(figsize=(13, 7.2), layout="constrained")
    grid = fig.add_gridspec(2, 3)
    ax = fig.add_subplot(grid[0, 0])
    for lam, g in table[table.status == "converged"].groupby("lam"):
        ax.plot(g.eps, g.gain, "o-", label=rf"$\lambda = {_power(lam)}$")
    ax.axhline(1.0, color="0.6", lw=0.6)
    ax.set(xlabel=r"$\varepsilon$", ylabel="gain at equal cost",
           title=f"gain, {basis.size} coefficients")
    ax.legend()
    axes = [ax]
    maps = [k for k in coeffs if k[0] == MAP_LAMBDA] or list(coeffs)
    if maps:
        lam, eps = max(maps, key=lambda k: (k[0] == MAP_LAMBDA, k[1]))
        weak, full = (Control(basis, c) for c in coeffs[(lam, eps)])
        for col, field in ((1, "s"), (2, "u")):
            index = 0 if field == "s" else 1
            vmax = max(np.abs(c.sample(64, 256)[index]).max() for c in (weak, full))
            for row_, (ctrl, name) in enumerate(((weak, "weak optimum"),
                                                 (full, "full-model optimum"))):
                a = fig.add_subplot(grid[row_, col])
                plots.space_time(ctrl, field, ax=a, vmax=vmax)
                a.set_title(rf"{name}, $\lambda = {_power(lam)}$, $\varepsilon = {eps:g}$")
                axes.append(a)
        a = fig.add_subplot(grid[1, 0])
        zone = 0.5 - 2.5 * edge_width(lam)
        for ctrl, name, ls in ((weak, "weak", "--"), (full, "full", "-")):
            y, f2, u2, _, _ = profiles(ctrl)
            keep = y >= zone
            a.plot(y[keep], f2[keep], ls, color="C1", label=rf"$\langle f_1^2\rangle$, {name}")
            a.plot(y[keep], u2[keep], ls, color="C0", label=rf"$\langle u_1^2\rangle$, {name}")
        a.set(xlabel=r"$y$", title=r"near the edge $y = 1/2$")
        a.legend()
        axes.insert(1, a)
    plots.panel_labels(axes)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main():
    level = resolution()
    t0, c0, load0 = time.perf_counter(), time.process_time(), os.getloadavg()
    todo = cases(level)
    with ProcessPoolExecutor(WORKERS) as pool:
        results = list(pool.map(run_case, todo))
    table = pd.DataFrame([r for r, _, _ in results])
    shapes = pd.DataFrame([s for _, rows, _ in results for s in rows])
    coeffs = {(r["lam"], r["eps"]): c for r, _, c in results if c is not None}
    table = table.sort_values(["lam", "eps"]).reset_index(drop=True)
    if len(shapes):
        shapes = shapes.sort_values(["lam", "eps", "gait"], ascending=[True, True, False])
    basis = todo[0][0]
    OUT.mkdir(exist_ok=True)
    params = dict(level=level, basis=repr(basis), lams=sorted({c[1] for c in todo}),
                  eps=sorted({c[2] for c in todo}), cost=COST, amplitude=AMPLITUDE,
                  max_iter=MAX_ITER, workers=WORKERS, edge_width="min(0.1, 2 lambda^-1/2)")
    paths = [stamp(table, OUT / "full_model_optimum.csv", script=__file__, params=params),
             stamp(shapes, OUT / "full_model_optimum_shape.csv", script=__file__, params=params)]
    plot(table, coeffs, basis, OUT / "full_model_optimum.png")
    with pd.option_context("display.width", 220, "display.max_columns", 40,
                           "display.max_colwidth", 60):
        print(table.drop(columns=["reason", "message"], errors="ignore").to_string(
            index=False, na_rep="-", float_format=lambda v: f"{v:.5g}"))
        print("gain at equal cost (eps by lambda):")
        print(gain_table(table).to_string())
        for r in table.itertuples():
            if r.status != "converged":
                print(f"lambda = {r.lam:g}, eps = {r.eps:g}: {r.status}: {r.reason}")
        if len(shapes):
            print(shapes.to_string(index=False, na_rep="-", float_format=lambda v: f"{v:.4g}"))
    children = sum(r["cpu_s"] for r, _, _ in results)
    print("wrote", *paths, OUT / "full_model_optimum.png")
    print(f"done in {time.perf_counter() - t0:.0f} s wall, {children:.0f} s CPU in the workers "
          f"+ {time.process_time() - c0:.0f} s here; load {load0[0]:.1f} at the start, "
          f"{os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
