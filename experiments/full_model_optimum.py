"""The best gait of the full model against the weak optimum, over eps and lambda.

For Basis(L=1) (the paper's 8-coefficient ansatz) at lambda in {1e2, 1e4, 1e6} and eps in
{0.5, 1, 2}, and Basis(L=8) (64 coefficients, the most the optimiser takes) at lambda = 1e2 and
the same eps (quick: Basis(L=1) at two cases): :func:`gaitsearch.full_model.optimize`
(maximise the full model's <V> at full-model cost C/eps^2 = 1/2 and amplitude <= 1, from the
certified weak optimum, adjoint gradients), against the weak optimum at the same eps
(``weak_mean_V``) and rescaled to the same full-model cost (``gain``).  Records the gain, the
constraint values, the weak P2 of the full-model optimum, the iterations and rejected trial
steps; the figure shows the time-averaged actuation profiles <u1^2>(y) and <f1^2>(y) of both
gaits at the largest eps, per basis and lambda.

Writes ``full_model_optimum.csv`` and ``.png`` to the output folder (results/ by default;
data/ through ``gaitsearch reproduce --full --write-data``).  Run:
``python experiments/full_model_optimum.py`` (resolution from ``GAITSEARCH_RESOLUTION``; full:
about 10 minutes at load 11 on two cores, a third of it the lambda = 1e6, eps = 2 case; the
64-coefficient runs 20-33 s each).
"""
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import gaitsearch as gs  # noqa: E402
from gaitsearch import full_model as fm  # noqa: E402
from gaitsearch.cli import resolution  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402

OUT = output_dir()
ANSATZ, WIDE = gs.Basis(L=1), gs.Basis(L=8)
EPS = (0.5, 1.0, 2.0)


def cases(level):
    """``(basis, lambda, eps)`` of one level."""
    if level == "full":
        return ([(ANSATZ, lam, eps) for lam in (1e2, 1e4, 1e6) for eps in EPS]
                + [(WIDE, 1e2, eps) for eps in EPS])
    return [(ANSATZ, 1e2, 1.0), (ANSATZ, 1e6, 1.0)]


def profiles(ctrl, Ny=512):
    """Time-averaged <f1^2>(y) and <u1^2>(y), f1 = -d_y s1 (by differences of the samples)."""
    s1, u1 = ctrl.sample(32, Ny)
    f1 = -(np.roll(s1, -1, axis=-1) - np.roll(s1, 1, axis=-1)) * Ny / 2
    return (f1**2).mean(axis=0), (u1**2).mean(axis=0)


def plot(gaits, path):
    panels = sorted({(basis.size, lam): (basis, lam) for basis, lam, _ in gaits}.items())
    fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 3.6), squeeze=False)
    y = -0.5 + np.arange(512) / 512
    for ax, (_, (basis, lam)) in zip(axes[0], panels):
        eps = max(e for b, l_, e in gaits if b == basis and l_ == lam)
        g = gaits[(basis, lam, eps)]
        for ctrl, label, ls in ((gs.optimize(basis, lam).control, "weak optimum", "--"),
                                (g.control, f"full optimum, eps = {eps:g}", "-")):
            f2, u2 = profiles(ctrl)
            ax.plot(y, u2, ls, color="C0", label=f"<u1^2>, {label}")
            ax.plot(y, f2, ls, color="C1", label=f"<f1^2>, {label}")
        gain = "n/a" if g.gain is None else f"{g.gain:.3f}"
        ax.set(xlabel="y", title=f"L = {basis.L}, lambda = {lam:g} (gain {gain})")
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main():
    level = resolution()
    t0 = time.perf_counter()
    rows, gaits = [], {}
    for basis, lam, eps in cases(level):
        t1 = time.perf_counter()
        g = fm.optimize(basis, lam, eps)
        gaits[(basis, lam, eps)] = g
        rows.append(dict(L=basis.L, coefficients=basis.size, lam=lam, eps=eps, mean_V=g.mean_V,
                         weak_mean_V=g.weak_mean_V, V_over_weak=g.mean_V / g.weak_mean_V,
                         weak_mean_V_at_cost=g.weak_mean_V_at_cost, gain=g.gain, cost=g.cost,
                         amplitude=g.amplitude, weak_cost=g.weak_cost,
                         weak_amplitude_at_cost=g.weak_amplitude_at_cost, P2_of_full=g.P2,
                         P2_weak=gs.optimize(basis, lam).P2, iterations=g.iterations,
                         evaluations=g.evaluations, rejected=g.rejected, rounds=g.rounds,
                         Nt=g.solution.grid[0], Ny=g.solution.grid[1], success=g.success,
                         rho_min=g.solution.rho_min, rho_max=g.solution.rho_max,
                         seconds=time.perf_counter() - t1))
        print(f"L = {basis.L} ({basis.size} coefficients), lam = {lam:g}, eps = {eps:g}: <V> = "
              f"{g.mean_V:.5g}, weak optimum {g.weak_mean_V:.5g} (x{g.mean_V / g.weak_mean_V:.4f}),"
              f" at the same cost {g.weak_mean_V_at_cost} (gain {g.gain}); cost {g.cost:.6f}, "
              f"amplitude {g.amplitude:.6f}; {g.iterations} iterations, {g.rejected} rejected "
              f"[{rows[-1]['seconds']:.0f} s]", flush=True)
    table = pd.DataFrame(rows)
    OUT.mkdir(exist_ok=True)
    path = stamp(table, OUT / "full_model_optimum.csv", script=__file__,
                 params=dict(level=level, bases=[repr(ANSATZ), repr(WIDE)], cost=0.5,
                             amplitude=1.0))
    plot(gaits, OUT / "full_model_optimum.png")
    print("wrote", path, OUT / "full_model_optimum.png", f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
