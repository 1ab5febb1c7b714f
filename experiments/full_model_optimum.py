"""The best gait of the full model against the weak optimum, over eps and lambda.

For Basis(L) (L = 1: the paper's 8-coefficient ansatz; quick: fewer cases) at lambda in
{1e2, 1e4, 1e6} and eps in {0.5, 1, 2}: :func:`gaitsearch.full_model.optimize` (maximise the
full model's <V> at full-model cost C/eps^2 = 1/2 and amplitude <= 1, from the certified weak
optimum), against the weak optimum rescaled to the same full-model cost.  Records the gain, the
constraint values, the weak P2 of the full-model optimum, the iterations and rejected trial
steps; the figure shows the time-averaged actuation profiles <u1^2>(y) and <f1^2>(y) of both
gaits at the largest eps.

Writes ``data/full_model_optimum.csv`` and ``data/full_model_optimum.png``.  Run:
``python experiments/full_model_optimum.py`` (resolution from ``GAITSEARCH_RESOLUTION``; full:
about 5 minutes on one core).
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
BASIS = gs.Basis(L=1)


def cases(level):
    if level == "full":
        return [(lam, eps) for lam in (1e2, 1e4, 1e6) for eps in (0.5, 1.0, 2.0)]
    return [(1e2, 1.0), (1e6, 1.0)]


def profiles(ctrl, Ny=512):
    """Time-averaged <f1^2>(y) and <u1^2>(y), f1 = -d_y s1 (by differences of the samples)."""
    s1, u1 = ctrl.sample(32, Ny)
    f1 = -(np.roll(s1, -1, axis=-1) - np.roll(s1, 1, axis=-1)) * Ny / 2
    return (f1**2).mean(axis=0), (u1**2).mean(axis=0)


def plot(gaits, path):
    lams = sorted({lam for lam, _ in gaits})
    fig, axes = plt.subplots(1, len(lams), figsize=(4.5 * len(lams), 3.6), squeeze=False)
    y = -0.5 + np.arange(512) / 512
    for ax, lam in zip(axes[0], lams):
        eps = max(e for l_, e in gaits if l_ == lam)
        g = gaits[(lam, eps)]
        for ctrl, label, ls in ((gs.optimize(BASIS, lam).control, "weak optimum", "--"),
                                (g.control, f"full optimum, eps = {eps:g}", "-")):
            f2, u2 = profiles(ctrl)
            ax.plot(y, u2, ls, color="C0", label=f"<u1^2>, {label}")
            ax.plot(y, f2, ls, color="C1", label=f"<f1^2>, {label}")
        ax.set(xlabel="y", title=f"lambda = {lam:g} (gain {g.gain:.3f})")
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main():
    level = resolution()
    t0 = time.perf_counter()
    rows, gaits = [], {}
    for lam, eps in cases(level):
        t1 = time.perf_counter()
        g = fm.optimize(BASIS, lam, eps)
        gaits[(lam, eps)] = g
        rows.append(dict(lam=lam, eps=eps, mean_V=g.mean_V, weak_mean_V=g.weak_mean_V,
                         weak_mean_V_at_cost=g.weak_mean_V_at_cost, gain=g.gain, cost=g.cost,
                         amplitude=g.amplitude, weak_cost=g.weak_cost,
                         weak_amplitude_at_cost=g.weak_amplitude_at_cost, P2_of_full=g.P2,
                         P2_weak=gs.optimize(BASIS, lam).P2, iterations=g.iterations,
                         evaluations=g.evaluations, rejected=g.rejected, success=g.success,
                         rho_min=g.solution.rho_min, rho_max=g.solution.rho_max,
                         seconds=time.perf_counter() - t1))
        print(f"lam = {lam:g}, eps = {eps:g}: <V> = {g.mean_V:.5g}, weak optimum at the same "
              f"cost {g.weak_mean_V_at_cost:.5g} (gain {g.gain:.4f}); cost {g.cost:.6f}, "
              f"amplitude {g.amplitude:.6f}; {g.iterations} iterations, {g.rejected} rejected "
              f"[{rows[-1]['seconds']:.0f} s]", flush=True)
    table = pd.DataFrame(rows)
    OUT.mkdir(exist_ok=True)
    path = stamp(table, OUT / "full_model_optimum.csv", script=__file__,
                 params=dict(level=level, basis=repr(BASIS), cost=0.5, amplitude=1.0))
    plot(gaits, OUT / "full_model_optimum.png")
    print("wrote", path, OUT / "full_model_optimum.png", f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
