"""Direct finite-difference search, the design's path, beside the forms path and the certificate.

For the paper's ansatz ``Basis()`` and ``Basis(L=4, K=1)`` at lambda in {0.1, 3, 37, 1e3, 1e5},
runs ``gs.random_search`` on thousands of randomized controls with every candidate evaluated by
the Numba FD solver (``path="fd"``, tolerance mode ``fd_options=dict(tol=1e-6,
max_points=2**26)``: grids doubled and Richardson-extrapolated until the estimated error of P2,
C2_mech and C2_chem, divided by the amplitude, is below 1e-6 for every candidate; chunks of
candidates on a 2-thread executor, the kernels release the GIL), and, with the same seed, through
the assembled spectral quadratic forms (``path="forms"``); the certified optimum ``gs.optimize``
of the basis is the reference.

Strategies: "blind" (pure sampling of randomized controls: the design's path), "cem"
(derivative-free, so it needs nothing but FD values) and the default "ascent" (directions from
the spectral forms' gradients, every iterate evaluated and rescaled by FD).  In the FD path each
candidate is put on the FD cost sphere and its FD amplitude checked, so the constraint holds for
the solver that measured P2.

Cross-checks recorded per row: the best FD gait re-evaluated by the exact spectral evaluator
(``spectral_disagreement``: the largest |FD - spectral| of P2, C2_mech, C2_chem, amplitude over
the amplitude), its excess over the certificate's dual bound (``excess_over_bound``; P2 of a
control at C2 = 1/2 +- tol cannot exceed the bound by more than O(tol)), the grid the tolerance
reached on the kept gaits and the FD error estimate there.

Writes ``OUT/study_fd_search.csv`` (one row per basis, lambda, strategy and path) and
``OUT/study_fd_search.png``.  Resolution (``GAITSEARCH_RESOLUTION``): ``full``: 10,000
evaluations per "blind" and "cem" search, 3,000 per "ascent" (it converges in a few hundred
iterations); ``quick``: 1,000 evaluations, "blind" and "ascent".
Run: ``python experiments/study_fd_search.py``.
"""
from __future__ import annotations

import json
import time
from concurrent.futures import ThreadPoolExecutor

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import gaitsearch as gs  # noqa: E402
from gaitsearch.weak import fd  # noqa: E402
from gaitsearch.weak.spectral import solver as spectral
import _references as refs  # noqa: E402
from _resolution import resolution  # noqa: E402
from gaitsearch.optimization.certified import optimize  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402
from gaitsearch.search.driver import random_search  # noqa: E402

OUT = output_dir()
SEED = 20261215
BASES = {"ansatz": (1, 1), "L4K1": (4, 1)}
LAMS = [0.1, 3.0, 37.0, 1e3, 1e5]
FD_TOL = 1e-6
# The FD error estimate is conservative for a few random controls (for some rows at lam = 1e3 in
# L = 4 the h^2 term of C2_mech is exact to round-off, the next Richardson column is noise, and
# the estimate falls back to the unextrapolated column's |D|/3); with the default grid budget
# (Nt*Ny <= 2**22) one such row makes a whole chunk raise "not reachable": a larger budget lets
# the tolerance be met (the modal kernel's cost grows with Ny only).
FD_OPTIONS = dict(tol=FD_TOL, max_points=2**26)
THREADS = 2


def settings(level: str) -> dict:
    if level == "full":
        return dict(n_samples=dict(blind=10_000, cem=10_000, ascent=3_000),
                    strategies=["blind", "cem", "ascent"], lams=LAMS, bases=list(BASES),
                    fd_options=FD_OPTIONS)
    return dict(n_samples=dict(blind=1_000, ascent=1_000), strategies=["blind", "ascent"],
                lams=LAMS, bases=list(BASES), fd_options=FD_OPTIONS)


def pair_seed(basis_index: int, lam_index: int) -> int:
    """One seed per (basis, lambda), shared by the strategies and the two paths."""
    return int(np.random.SeedSequence([SEED, basis_index, lam_index]).generate_state(1)[0])


def spectral_values(basis, X, lam):
    S, U = spectral.batch_spectra(basis, np.atleast_2d(X))
    return spectral.evaluate_spectra(S, U, basis.omega, lam)


def fd_checks(basis, table, lam, fd_options, bound):
    """The kept FD gaits against the spectral evaluator and the dual bound."""
    X = np.array([json.loads(c) for c in table.coeffs])
    ref = spectral_values(basis, X, lam)
    amp = table.amplitude.to_numpy()
    dis = max(float(np.max(np.abs(ref[k] - table[k].to_numpy()) / amp))
              for k in ("P2", "C2_mech", "C2_chem", "amplitude"))
    again = fd.evaluate_batch(basis, X, lam, **fd_options)
    best = table.iloc[0]
    return dict(spectral_P2_of_best=float(ref["P2"][0]),
                spectral_C2_of_best=float(ref["C2_mech"][0] + ref["C2_chem"][0]),
                spectral_amplitude_of_best=float(ref["amplitude"][0]),
                spectral_disagreement=dis, excess_over_bound=float(best.P2 - bound),
                fd_grid=str(tuple(again["grid"])),
                fd_error_estimate=float(np.nanmax(again["error_estimate"])))


def search_row(basis, lam, strategy, path, cfg, seed, executor):
    t0 = time.perf_counter()
    table = random_search(basis, lam, cfg["n_samples"][strategy], seed=seed, strategy=strategy,
                          path=path,
                          fd_options=cfg["fd_options"] if path == "fd" else None,
                          executor=executor if path == "fd" else None)
    seconds = time.perf_counter() - t0
    best = table.iloc[0]
    return table, dict(strategy=strategy, path=path, P2=float(best.P2), C2=float(best.C2),
                       amplitude=float(best.amplitude), travelling_s=float(best.travelling_s),
                       n_evaluations=table.attrs["n_evaluations"],
                       acceptance_rate=table.attrs["acceptance_rate"],
                       feasible_map=table.attrs["feasible_map"],
                       recheck_max_error=table.attrs.get("recheck_max_error", np.nan),
                       seconds=seconds, controls_per_s=table.attrs["n_evaluations"] / seconds)


def fd_search_table(cfg: dict, threads=THREADS) -> pd.DataFrame:
    rows = []
    with ThreadPoolExecutor(max_workers=threads) as executor:
        for bi, name in enumerate(cfg["bases"]):
            L, K = BASES[name]
            basis = gs.Basis(L=L, K=K)
            for li, lam in enumerate(cfg["lams"]):
                g = optimize(basis, lam)
                seed = pair_seed(bi, li)
                for strategy in cfg["strategies"]:
                    per_path = {}
                    for path in ("forms", "fd"):
                        table, row = search_row(basis, lam, strategy, path, cfg, seed, executor)
                        row.update(basis=name, size=basis.size, lam=float(lam), seed=seed,
                                   P2_opt=g.P2, upper_bound=g.upper_bound,
                                   gap=(g.P2 - row["P2"]) / g.P2,
                                   fd_options=json.dumps(cfg["fd_options"]) if path == "fd" else "",
                                   tol=FD_TOL if path == "fd" else 1e-12)
                        if path == "fd":
                            row.update(fd_checks(basis, table, lam, cfg["fd_options"],
                                                 g.upper_bound))
                            row["fd_minus_forms"] = row["P2"] - per_path["forms"]["P2"]
                        else:
                            row["excess_over_bound"] = row["P2"] - g.upper_bound
                        per_path[path] = row
                        rows.append(row)
    cols = ["basis", "size", "lam", "strategy", "path", "P2", "P2_opt", "upper_bound", "gap",
            "excess_over_bound", "fd_minus_forms", "spectral_P2_of_best", "spectral_disagreement",
            "tol", "fd_options", "fd_grid", "fd_error_estimate", "C2", "amplitude",
            "spectral_C2_of_best", "spectral_amplitude_of_best", "travelling_s", "n_evaluations",
            "acceptance_rate", "feasible_map", "recheck_max_error", "seconds", "controls_per_s",
            "seed"]
    return pd.DataFrame(rows)[cols]


def verdicts(table: pd.DataFrame) -> dict:
    """The FD path's two claims: it agrees with the spectral evaluation to its tolerance, and
    no search exceeds the certified bound."""
    fdr = table[table.path == "fd"]
    forms = table[table.path == "forms"]
    return dict(
        fd_agrees_with_spectral=bool((fdr.spectral_disagreement <= fdr.tol).all()),
        worst_spectral_disagreement=float(fdr.spectral_disagreement.max()),
        fd_never_above_bound=bool((fdr.excess_over_bound <= fdr.tol).all()),
        worst_fd_excess=float(fdr.excess_over_bound.max()),
        forms_never_above_bound=bool((forms.excess_over_bound <= 1e-12).all()),
        worst_fd_minus_forms=float(np.abs(fdr.fd_minus_forms).max()))


PATH_LABELS = {"fd": "finite differences", "spectral": "spectral"}


def figure(table: pd.DataFrame, path):
    """Per basis: the best P2 the search finds through each solver against the certificate;
    last panel: the finite-difference best re-evaluated spectrally."""
    names = list(dict.fromkeys(table.basis))
    colors = {"blind": "tab:red", "cem": "tab:blue", "ascent": "tab:green"}
    plots.style()
    fig, axes = plt.subplots(1, len(names) + 1, figsize=(4.4 * (len(names) + 1), 4.2),
                             layout="constrained")
    for ax, name in zip(axes, names):
        sub = table[table.basis == name]
        cert = sub.drop_duplicates("lam")
        ax.semilogx(cert.lam, cert.P2_opt, "k-", lw=1, label=r"certified optimum $P_2^*$")
        for (strategy, p), grp in sub.groupby(["strategy", "path"]):
            ax.semilogx(grp.lam, grp.P2, "o" if p == "fd" else "x", color=colors[strategy],
                        mfc="none" if p == "fd" else None, ms=7 if p == "fd" else 5,
                        label=f"{refs.STRATEGY_LABELS[strategy]}, {PATH_LABELS.get(p, p)}")
        ax.set(xlabel=r"turnover $\lambda$", ylabel=r"best $P_2$ found",
               title=f"{refs.basis_label(name)} ({int(sub['size'].iloc[0])} coefficients)")
        ax.legend(fontsize=7)
    ax = axes[-1]
    fdr = table[table.path == "fd"]
    for (name, strategy), grp in fdr.groupby(["basis", "strategy"]):
        ax.loglog(grp.lam, np.maximum(grp.spectral_disagreement, 1e-17), marker="o",
                  color=colors[strategy], ls="-" if name == "ansatz" else "--", ms=4,
                  label=f"{refs.basis_label(name)}, {refs.STRATEGY_LABELS[strategy]}")
    ax.axhline(FD_TOL, color="k", ls=":", lw=0.8,
               label=rf"finite-difference tolerance ${plots.tex_number(FD_TOL)}$")
    ax.set(xlabel=r"turnover $\lambda$",
           ylabel=r"$|P_2^{\mathrm{FD}} - P_2^{\mathrm{spectral}}|$ / amplitude",
           title="the finite-difference best, re-evaluated spectrally")
    ax.legend(fontsize=6)
    plots.panel_labels(axes)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main():
    level = resolution()
    cfg = settings(level)
    t0 = time.perf_counter()
    table = fd_search_table(cfg)
    v = verdicts(table)
    OUT.mkdir(parents=True, exist_ok=True)
    stamp(table, OUT / "study_fd_search.csv", script=__file__,
          params=dict(level=level, **cfg, bases_LK=BASES, threads=THREADS, omega=gs.OMEGA_PAPER,
                      cost=0.5, amplitude=1.0, verdicts=v),
          seeds=dict(root=SEED, rule="SeedSequence([root, basis_index, lam_index])"
                     ".generate_state(1)[0], shared by strategies and paths"))
    figure(table, OUT / "study_fd_search.png")
    show = table[["basis", "lam", "strategy", "path", "P2", "P2_opt", "gap",
                  "spectral_disagreement", "excess_over_bound", "fd_grid", "seconds"]]
    with pd.option_context("display.width", 180, "display.max_rows", 200):
        print(show.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    print("verdicts:", json.dumps(v))
    assert v["fd_agrees_with_spectral"] and v["fd_never_above_bound"], v
    assert v["forms_never_above_bound"], v
    print(f"study_fd_search ({level}): {len(table)} searches in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
