"""The Performance page: one table per benchmark table ``data/bench_*.csv``.

Adding a benchmark's table to the page is one entry in :data:`BENCHMARKS`: the table's name,
a title, the command that writes it, a sentence saying what is measured, and a function that
turns its DataFrame into the rows shown.  ``tests/test_docs_pages.py`` fails while a
``data/bench_*.csv`` has no entry here.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Callable

import pandas as pd

from markdown.extensions.toc import slugify

from _lib import lam, sci, sig, table

PAGE = "performance.md"


@dataclass(frozen=True)
class Benchmark:
    table: str                                   # data/<table>.csv
    title: str
    command: str
    what: str                                    # one or two sentences: what is timed, how
    rows: Callable[[pd.DataFrame], tuple[list, list]]   # DataFrame -> (header, rows)
    figure: str | None = None                    # data/<figure>.png drawn from the table


def us(seconds) -> str:
    return f"{sig(float(seconds) * 1e6, 3)} us"


def secs(seconds) -> str:
    s = float(seconds)
    if s < 1e-3:
        return us(s)
    return f"{sig(s * 1e3, 3)} ms" if s < 1 else f"{sig(s, 3)} s"


def spectral_rows(d):
    return (["basis", "coefficients", "one `gs.evaluate` (wall)", "per control, batched (wall)"],
            [[f"L = {r.L}, K = {r.K}", str(r.size), f"{sig(r.single_us, 3)} us",
              f"{sig(r.batched_us, 3)} us"] for r in d.itertuples()])


def fd_rows(d):
    d = d[d.lam == d.lam.max()]
    picks = [("spectral", None), ("fd-grid", "1024x1024"), ("fd-tol", "tol=1e-06"),
             ("ivp", "Ny=256 rtol=1e-09")]
    out = []
    for control, g in d.groupby("control", sort=False):
        for method, setting in picks:
            h = g[g.method == method]
            if setting is not None:
                h = h[h.setting == setting]
            if len(h):
                r = h.iloc[0]
                out.append([control, method, r.setting, us(r.time_s) if r.time_s < 1e-2
                            else secs(r.time_s), sci(r.err_P2, 2)])
    return ["control", "method", "setting", "wall time per evaluation", "error in P2"], out


def search_rows(d):
    out = []
    for r in d.itertuples():
        if pd.isna(r.controls_per_s) and r.measure == "throughput":
            continue                                   # the forms' one-off set-up row
        rate = (f"{sci(r.controls_per_s, 2)} /s" if r.measure == "throughput"
                else secs(r.seconds))
        out.append([r.measure, f"{r.basis} ({r.size})", r.path, r.method, str(r.threads),
                    f"{r.n:,}", rate, sci(r.max_error, 1) if not pd.isna(r.max_error) else ""])
    return (["measure", "basis (coefficients)", "path", "method", "threads", "calls or rows",
             "throughput or time (wall)", "largest error"], out)


def scaling_rows(d):
    return (["function", "L", "K", "coefficients", "wall time", "peak memory growth",
             "necessary memory (forms)"],
            [[r.what, str(r.L), str(r.K), f"{r.n:,}", secs(r.seconds), f"{sig(r.rss_MB, 3)} MB",
              "" if pd.isna(r.necessary_MB) else f"{sig(r.necessary_MB, 3)} MB"]
             for r in d.itertuples()])


def scaling_fit_rows(d):
    return (["function", "time in L (ideal)", "time in K (ideal)", "memory in L (ideal)",
             "memory in K (ideal)", "largest L: wall time, peak memory", "agreement"],
            [[r.what, f"{sig(r.time_L, 3)} ({r.ideal_time_L})", f"{sig(r.time_K, 3)} ({r.ideal_time_K})",
              f"{sig(r.memory_L, 3)} ({r.ideal_memory_L})", f"{sig(r.memory_K, 3)} ({r.ideal_memory_K})",
              f"{secs(r.largest_seconds)}, {sig(r.largest_rss_MB, 3)} MB", str(r.agreement)]
             for r in d.itertuples()])


def continuum_floor_rows(d):
    return (["lambda", "p", "n", "`gs.continuum_optimum`", "one eigen-solve (numpy / scipy)",
             "ratio: median of the rounds (quartiles)", "ratio of the fastest calls",
             "rounds x calls", "load (start, end)"],
            [[lam(r.lam), str(r.p), str(r.n), secs(r.optimum_s),
              f"{secs(r.numpy_eigh_s)} / {secs(r.scipy_eigh_s)}",
              f"{sig(r.ratio, 3)} ({sig(r.ratio_q1, 3)} .. {sig(r.ratio_q3, 3)})",
              sig(r.ratio_best, 3), f"{r.rounds} x {r.calls_per_round}",
              f"{r.load_1min_start:.1f}, {r.load_1min_end:.1f}"] for r in d.itertuples()])


def continuum_table_rows(d):
    slow = d.loc[d.cpu_s.idxmax()]
    return (["optima", "lambda", "workers", "wall time of the table", "CPU of the optima",
             "slowest optimum"],
            [[str(len(d)), f"{lam(d.lam.min())} ... {lam(d.lam.max())}", str(d.workers.iloc[0]),
              secs(d.table_wall_s.iloc[0]), secs(d.cpu_s.sum()),
              f"{secs(slow.cpu_s)} (lambda = {lam(slow.lam)})"]])


def import_rows(d):
    return (["import", "statement", "CPU time", "ratio to the dependencies"],
            [[r.what, f"`{r.statement}`", secs(r.cpu_s), sig(r.ratio, 3)]
             for r in d.itertuples()])


EXPLORER_QUANTITIES = {
    "page_bytes": "the page (`gaitsearch explore --out`)",
    "plotly_bytes": "of which Plotly's bundle",
    "data_bytes": "of which the table and the optima's fields",
    "figures_bytes": "of which the figures' specifications",
    "page_build_cpu": "writing the page (CPU)",
    "table_cpu": "the table: 65 continuum optima and their readouts (CPU)",
    "table_max_row_cpu": "its slowest value of lambda (CPU)",
    "table_max_rel_diff": "its P2* against the committed table (largest relative difference)",
    "browser_load_wall": "headless Chromium: open from disk and draw (wall)",
    "browser_load_cpu": "the same, CPU of every Chromium process",
    "slider_step_cpu": "one move of the slider, everything redrawn (Chromium's CPU)",
    "slider_step": "the same, wall time (median over the 65 values)",
    "requests_outside": "requests to anything but the page itself",
}


def explorer_rows(d):
    def shown(r):
        if r.unit == "bytes":
            return f"{sig(r.value / 1e6, 3)} MB"
        if r.unit == "s":
            return secs(r.value)
        if r.unit == "ms":
            return f"{sig(r.value, 3)} ms"
        if r.unit == "requests":
            return str(int(r.value))
        return sci(r.value, 2)
    return (["quantity", "value"],
            [[EXPLORER_QUANTITIES.get(r.quantity, r.quantity), shown(r)] for r in d.itertuples()])


def main_job_rows(d):
    return (["run", "CPU time", "CPU over the warm run"],
            [[r.run, secs(r.cpu_s), sig(r.over_warm, 3)] for r in d.itertuples()])


def setup_command(command) -> str:
    """The command as the README gives it (the benchmark's temporary output folder left out)."""
    command = command.split(" --out ")[0]
    return f"`python {command}`"


def setup_rows(d):
    return (["what", "command", "wall time", "CPU time", "tests passed", "load average"],
            [[r.what, setup_command(r.command), secs(r.wall_seconds), secs(r.cpu_seconds),
              "" if pd.isna(r.tests) else f"{int(r.tests):,}",
              f"{sig(r.load_before, 2)} to {sig(r.load_after, 2)}"] for r in d.itertuples()])


def suite_rows(d):
    return (["run", "tests", "left out (slow)", "CPU time", "wall time", "load average"],
            [[str(r.run), str(r.tests), str(r.deselected), secs(r.cpu_seconds),
              secs(r.wall_seconds), f"{sig(r.load_before, 2)} to {sig(r.load_after, 2)}"]
             for r in d.itertuples()])


def full_model_reference_summary_rows(d):
    return (["gait", "lambda", "target error", "solver, fixed grid", "solver, `tol` = target",
             "reference", "ratio (fixed grid)", "ratio (`tol`)"],
            [[r.gait, lam(r.lam), sci(r.target, 1),
              f"{secs(r.solver_fixed_s)} ({r.solver_fixed})",
              secs(r.solver_tol_s) + ("" if r.solver_tol_within else " (outside)"),
              f"{secs(r.reference_s)} ({r.reference})", sig(r.ratio_fixed, 3),
              sig(r.ratio_tol, 3)] for r in d.itertuples()])


def full_model_reference_rows(d):
    out = []
    for (gait, x), g in d.groupby(["gait", "lam"], sort=False):
        default = g[(g.method == "solver, tol") & (g.tol == 1e-4)].iloc[0]
        finest = g[g.method == "reference"].iloc[-1]
        out.append([gait, lam(x), f"{int(default.Nt)} x {int(default.degree)}",
                    secs(default.cpu_s), sci(default.error, 2), sci(default.error_estimate, 2),
                    sci(default.cost_error, 2), f"{secs(finest.cpu_s)} ({finest.setting})",
                    sci(finest.truth_gap, 2)])
    return (["gait", "lambda", "default grid (Nt x degree)", "CPU time", "error in $\\langle V\\rangle$",
             "error estimate", "error in the cost", "reference's finest run",
             "its distance to the solver's truth"], out)


def full_model_gradient_rows(d):
    return (["gait", "lambda", "tol", "grid (Nt x degree)", "one solve on that grid",
             "the `tol` solve", "gradient ($\\langle V\\rangle$ and cost)", "gradient / solve",
             "adjoint GMRES iterations"],
            [[r.gait, lam(r.lam), sci(r.tol, 1), f"{r.Nt} x {r.degree}", secs(r.solve_s),
              secs(r.tol_solve_s), secs(r.gradient_s), sig(r.gradient_over_solve, 2),
              str(r.adjoint_gmres)] for r in d.itertuples()])


def full_model_amplitude_rows(d):
    out = []
    for r in d.itertuples():
        out.append([sci(r.tol, 1), sig(r.eps, 3), r.preconditioner, secs(r.cpu_s),
                    f"{r.newton_iterations} / {r.gmres_iterations} / {r.factorizations}",
                    str(r.levels), f"{r.Nt} x {r.degree}, {r.elements}",
                    f"{sig(r.rho_min, 2)} .. {sig(r.rho_max, 3)}", sig(r.V_over_eps2, 6)])
    return (["tol", "eps", "preconditioner", "CPU time",
             "Newton / GMRES iterations / factorisations", "levels",
             "grid (Nt x degree, elements)", "density range", "$\\langle V\\rangle/\\epsilon^2$"], out)


def full_model_optimum_rows(d):
    return (["lambda", "eps", "basis degree p", "coordinates n", "SQP iterations",
             "trial solves + Hessian products", "CPU time", "solves + adjoints per iteration",
             "rest per iteration", "KKT residual"],
            [[lam(r.lam), sig(r.eps, 2), str(r.p), str(r.n), str(r.iterations),
              f"{r.evaluations} + {r.curvature_solves}", secs(r.cpu_total_s),
              secs(r.per_iteration_model_s), secs(r.per_iteration_rest_s),
              sci(r.kkt_residual, 1)] for r in d.itertuples()])


def segment_basis_rows(d):
    out = []
    for r in d.itertuples():
        search = r.call.startswith("random_search")
        out.append([lam(r.lam), f"`{r.call}`" if search else f"`optimize`, p = {r.p}",
                    "" if search else str(int(r.size)), secs(r.cpu_s),
                    "" if search else secs(r.bare_cpu_s), sig(r.P2, 8),
                    "" if search else sci(r.estimate, 1), sci(r.actual, 1)])
    return (["lambda", "call", "dimension", "CPU time", "CPU without the error estimate", "P2",
             "error estimate (relative)", "below the reference (relative)"], out)


def single_rows(d):
    return (["basis", "coefficients", "method", "compiled single-call path", "`gs.evaluate`",
             "array route", "ratio"],
            [[f"L = {r.L}, K = {r.K}", str(r.size), r.method, "yes" if r.single_call else "no",
              us(r.new_cpu_us / 1e6), us(r.array_route_cpu_us / 1e6),
              sig(r.array_route_cpu_us / r.new_cpu_us, 3)] for r in d.itertuples()])


def single_search_rows(d):
    return (["what", "wall time", "CPU time"],
            [[r.what, secs(r.seconds), "" if pd.isna(r.cpu_seconds) else secs(r.cpu_seconds)]
             for r in d.itertuples()])


def continuum_rows(d):
    out = []
    for r in d.itertuples():
        if not r.converged:
            out.append([lam(r.lam), r.method, r.setting, "not converged", "", "", ""])
            continue
        out.append([lam(r.lam), r.method, r.setting, secs(r.cpu_s),
                    "" if pd.isna(r.estimate) else sci(r.estimate, 1), sci(r.error, 1),
                    "" if pd.isna(r.extrapolated_error) else sci(r.extrapolated_error, 1)])
    return (["lambda", "method", "setting", "CPU time", "error estimate", "error",
             "error of 2 P2*(L) - P2*(L/2)"], out)


def memory_rows(d):
    return (["function", "L", "K", "coefficients", "wall time", "peak memory growth",
             "one dense n x n matrix"],
            [[f"`{r.what}`", str(r.L), str(r.K), f"{int(r.n):,}", secs(r.seconds),
              f"{sig(r.peak_MB, 3)} MB", f"{sig(r.dense_nxn_MB, 3)} MB"]
             for r in d.itertuples()])


def memory_budget_rows(d):
    out = []
    for r in d.itertuples():
        refused = isinstance(r.refused, str) and r.refused
        out.append([r.case, r.budget, secs(r.seconds), f"{sig(r.traced_MB, 3)} MB",
                    f"{sig(r.rss_MB, 3)} MB", "refused" if refused else "ran",
                    "" if pd.isna(r.max_rel_difference_to_default)
                    else sci(r.max_rel_difference_to_default, 1)])
    return (["case", "budget", "wall time", "traced peak", "resident-set growth", "outcome",
             "largest difference to the default budget (relative)"], out)


def workers_rows(d):
    return (["sweep", "tasks", "samples each", "workers", "start", "wall time", "CPU time",
             "serial / this", "same table", "processes left"],
            [[r.spec, str(r.tasks), f"{r.n_samples:,}", str(r.workers), r.start, secs(r.wall_s),
              secs(r.cpu_s), sig(r.speedup, 3), "yes" if r.tables_identical else "no",
              str(r.left)] for r in d.itertuples()])


def compiled_small_rows(d):
    names = {"qcqp": "certified QCQP", "ascent": "search ascent, 4,000 samples"}
    return (["what", "coefficients", "compiled (CPU)", "Python (CPU)", "Python / compiled",
             "difference of the optima"],
            [[names.get(r.pair, r.pair), str(r.n), secs(r.compiled_ms / 1e3),
              secs(r.python_ms / 1e3), sig(r.python_over_compiled, 3),
              sci(r.value_difference, 1) if r.value_difference else "0"]
             for r in d.itertuples()])


def forms_rows(d):
    out = []
    for r in d.itertuples():
        if r.case == "floor":
            out.append(["`optimize` against one `eigh`", str(r.L), f"{int(r.n):,}",
                        f"optimize {secs(r.optimize_s)}, QCQP {secs(r.qcqp_s)}, "
                        f"eigh {secs(r.eigh_s)}",
                        f"{sig(r.optimize_over_eigh, 3)} (QCQP {sig(r.qcqp_over_eigh, 3)})"])
        else:
            out.append([f"`{r.what}`, peak memory", str(r.L), f"{int(r.n):,}",
                        f"{secs(r.seconds)}, peak {sig(r.peak_GB, 3)} GB (imports "
                        f"{sig(r.after_imports_GB, 2)} GB), forms {sig(r.necessary_GB, 3)} GB",
                        f"peak / forms {sig(r.ratio, 3)}"])
    return ["case", "L", "coefficients", "measured (wall times)", "ratio"], out


def fault_soak_rows(d):
    return (["fault", "trials", "survived", "lost", "median stop", "longest stop"],
            [[r.fault, str(r.trials), str(r.survived), str(r.lost),
              "" if pd.isna(r.median_stop_s) else secs(r.median_stop_s),
              "" if pd.isna(r.max_stop_s) else secs(r.max_stop_s)] for r in d.itertuples()])


def interrupt_latency_rows(d):
    return (["workload", "trials", "interrupted", "median stop", "longest stop"],
            [[f"`{r.workload}`", str(r.trials), str(r.interrupted),
              "" if pd.isna(r.median_stop_s) else secs(r.median_stop_s),
              "" if pd.isna(r.max_stop_s) else secs(r.max_stop_s)] for r in d.itertuples()])


BENCHMARKS = [
    Benchmark("bench_setup", "The two set-up commands", "python benchmarks/bench_setup.py",
              "The README's main job (`python experiments/run_all.py`, quick resolution) and "
              "test suite, in a fresh clone of the repository with an empty kernel cache (the "
              "package installed beforehand; the time of `pip install` is not counted): the "
              "main job's first run compiles the kernels, its second run loads them, and the "
              "suite runs after both.  Wall time, and CPU time of every process (user and "
              "system); the machine's load average before and after each run.  On a shared "
              "machine the wall time measures the load; the CPU time is the commands' own "
              "work.", setup_rows),
    Benchmark("bench_spectral", "Exact spectral evaluation", "python benchmarks/bench_spectral.py",
              "Time per control of the exact spectral evaluator: one compiled `gs.evaluate` call "
              "after warm-up, and per control in a batch.", spectral_rows),
    Benchmark("bench_fd", "Finite differences: speed against error",
              "python benchmarks/bench_fd.py",
              "Time per evaluation and error in P2 against the exact value, at the largest "
              "lambda of the table: the spectral evaluator, the finite-difference grid at "
              "1024 x 1024, its tolerance mode at 1e-6, and a method-of-lines baseline "
              "(scipy `solve_ivp`, BDF).  The full table has every grid and tolerance; the "
              "figure draws it.",
              fd_rows, figure="bench_fd"),
    Benchmark("bench_search", "Search throughput", "GAITSEARCH_RESOLUTION=full python benchmarks/bench_search.py",
              "Controls evaluated per second on each path of `gs.random_search` (best wall time of "
              "repeated calls), and the time of whole searches of 10,000 evaluations.", search_rows),
    Benchmark("bench_scaling", "Scaling with the basis size", "python benchmarks/bench_scaling.py",
              "Time (best of the calls) and growth of the resident memory peak of one call, each "
              "case in a child process, as the number of spatial (L) and temporal (K) harmonics "
              "grows.", scaling_rows),
    Benchmark("bench_scaling_fit", "Scaling exponents", "python benchmarks/bench_scaling.py",
              "Least-squares exponents of the times and memory of the scaling table against the "
              "ideal ones derived from what each call must do (the script's docstring).",
              scaling_fit_rows),
    Benchmark("bench_continuum_floor", "The continuum optimum against one eigen-solve",
              "python benchmarks/bench_continuum_floor.py",
              "CPU time of `gs.continuum_optimum(lam)` at its defaults (it runs on one BLAS thread) "
              "against the floor of its finest space: one dense eigen-solve of its n x n "
              "matrix P - mu C, the faster of numpy's (divide and conquer) and scipy's "
              "(relatively robust representations), in rounds that alternate the optimum and "
              "the eigen-solve call by call; the ratio is the median of the rounds' ratios "
              "(the machine's 1-minute load average at the start and end of each lambda "
              "alongside).",
              continuum_floor_rows),
    Benchmark("bench_continuum_table", "A table of continuum optima",
              "python benchmarks/bench_continuum_floor.py",
              "The 61 continuum optima of lambda = 0 ... 1e12 (a third of them between 2 and "
              "200, around the dip and the crossover) at default settings on two worker "
              "processes: the wall time of the whole table, start-up included, and the CPU "
              "time of the optima.", continuum_table_rows),
    Benchmark("bench_import", "Import time", "python benchmarks/bench_import.py",
              "CPU time of a fresh interpreter running each statement (best of alternated "
              "runs): `import gaitsearch` imports its names on first use, so it costs less than "
              "its dependencies; the first use of the core names adds the package's own "
              "modules.", import_rows),
    Benchmark("bench_explorer", "The explorer page", "python benchmarks/bench_explorer.py",
              "The size of the [explorer](results/explorer.md) page, what it costs to write, "
              "to open in headless Chromium and to move its slider, and the table behind it "
              "recomputed (CPU time with `time.process_time`; Chromium's with psutil over all "
              "its processes; best of 3).", explorer_rows),
    Benchmark("bench_main_job", "The main job, compiled once per machine",
              "python benchmarks/bench_main_job.py",
              "CPU time (user and system of every process) of the main job, "
              "`python experiments/run_all.py` at its default settings, in fresh copies of the "
              "repository sharing one kernel cache that starts empty: the first run on the "
              "machine compiles the kernels, a second copy's first run and its second run "
              "load them.", main_job_rows),
    Benchmark("bench_suite", "The quick test suite", "python benchmarks/bench_suite.py",
              "The developer's quick suite, `python -m pytest -q -m \"not slow\"`, with the "
              "compiled kernels cached (after one warm-up run): CPU seconds of its processes "
              "(one, as pytest runs the tests in one process: on idle cores its wall time) and "
              "the wall time, with the machine's load average before and after each run.",
              suite_rows),
    Benchmark("bench_full_model_reference_summary",
              "Full model: the spectral-element solver against its independent reference",
              "python benchmarks/bench_full_model_reference.py",
              "CPU time (one core, best of 3; the reference best of 2, alternated) to reach each "
              "target relative error in $\\langle V\\rangle$ and in the cost at eps = 0.5: the spectral-element "
              "periodic state (`gaitsearch.full_model.periodic`) on the cheapest fixed grid "
              "that reaches it, the same called with `tol` equal to the target, and the "
              "independent reference of `tests/full_model_reference.py` (Chebyshev collocation "
              "in log density, scipy Radau, nothing compiled) on the cheapest rung of its "
              "ladder; errors against the solver at degree 20.",
              full_model_reference_summary_rows),
    Benchmark("bench_full_model_reference", "Full model: the default tolerance and the truth",
              "python benchmarks/bench_full_model_reference.py",
              "For each gait, the solver at its default `tol` = 1e-4 (its grid, CPU time, true "
              "errors in $\\langle V\\rangle$ and the cost, and the error estimate it returns), and the "
              "reference's finest run with its distance to the solver's degree-20 truth.  The "
              "full table has every rung of the three ladders.", full_model_reference_rows),
    Benchmark("bench_full_model_reference_gradient", "Full model: the adjoint gradient",
              "python benchmarks/bench_full_model_reference.py",
              "CPU time (best of 5) of the adjoint gradient of $\\langle V\\rangle$ and of the cost "
              "(`solution_gradient`, two linear solves) against one Newton solve of the periodic "
              "state on the same grid from rest and against the tolerance-driven solve.",
              full_model_gradient_rows),
    Benchmark("bench_full_model_amplitude", "Full model: large amplitude",
              "python benchmarks/bench_full_model_amplitude.py",
              "CPU time (one core, best of 2, the two preconditioners alternated rung by rung) "
              "of `gs.full_model.periodic_state` along the eps ladder of the continuum optimum "
              "at lambda = 1e4, each rung started from the one below: with the default "
              "preconditioner (the periodic implicit-Euler sweep where the density's log range "
              "exceeds 1.5; its factorisation kept while it serves), the same factored afresh "
              "at every Newton iteration, and the time-averaged Jacobian only (up to the first "
              "rung over 5 s).",
              full_model_amplitude_rows),
    Benchmark("bench_full_model_optimum",
              "The full-model optimiser against the space's size and the amplitude",
              "python benchmarks/bench_full_model_optimum.py",
              "CPU time (one process, one BLAS thread) of one `gs.full_model.optimize` call: at "
              "eps = 1 on `SegmentBasis(p)`, and at eps = 1, 2, 2.8 on the space of the "
              "finite-amplitude study; split into the model's part (the periodic-state solves "
              "of the trial points and of the Hessian products, and the adjoint gradients, "
              "which do not see the number of coordinates) and the rest (the SQP steps, "
              "O(n^2) per CG iteration, the pull-back of the gradients, the start).",
              full_model_optimum_rows),
    Benchmark("bench_single", "One evaluation: the single-call path",
              "python benchmarks/bench_single.py",
              "CPU time per call (best of alternated rounds, after warm-up) of `gs.evaluate` "
              "at lambda = 37 on random controls, spectral and finite differences at tol = "
              "1e-6, against the array routes it uses for bases too large for the compiled "
              "single-call path.", single_rows),
    Benchmark("bench_single_search", "Small solves and the default search",
              "python benchmarks/bench_single.py",
              "The cost of building a result, the certified QCQP on 6 x 6 problems compiled "
              "and in Python (per solve), and the default `random_search(Basis(), lam, "
              "10_000)` after a warm-up at that lambda (best of 3).", single_search_rows),
    Benchmark("bench_continuum", "The continuum optimum: time against error",
              "OMP_NUM_THREADS=1 python benchmarks/bench_continuum.py --no-grid",
              "CPU time (one core) of `gs.continuum_optimum` at three tolerances, its returned "
              "error estimate and its actual error against a tol = 1e-8 reference, beside "
              "certified Fourier optima `gs.optimize(Basis(L))` and their 1/L extrapolation.",
              continuum_rows),
    Benchmark("bench_segment_basis", "SegmentBasis through the public calls",
              "python benchmarks/bench_segment_basis.py",
              "CPU time of `gs.optimize(SegmentBasis(p))` with and without its error estimate "
              "(the spaces p - 2 and p - 1 solved too), its estimate and its distance to a "
              "tol = 1e-7 continuum optimum, and `gs.random_search` of 1,000 samples in "
              "SegmentBasis(p = 6), forms included.", segment_basis_rows),
    Benchmark("bench_memory", "Peak memory of the certified optimum",
              "python benchmarks/bench_memory.py",
              "Wall time and growth of the resident memory peak (`ru_maxrss` after the "
              "imports) of `gs.optimize(Basis(L), 1.0)`, one child process per case, against "
              "the size of one dense n x n matrix.", memory_rows),
    Benchmark("bench_memory_budget", "The memory budget at work",
              "python benchmarks/bench_memory_budget.py",
              "Chunked work under a small budget against the default one (tracemalloc's peak, "
              "the resident-set growth, and the largest difference of the values), and the "
              "time to refuse work that cannot fit in the budget, one child process per case.",
              memory_budget_rows),
    Benchmark("bench_workers", "Sweeps on two worker processes",
              "python benchmarks/bench_workers.py --quick",
              "`gaitsearch sweep` from the command line, serially and with `--workers 2` "
              "(`--quick`: the short spec, one run each; without it the long spec too, best "
              "of 2), with the CPU time of the driver and its workers: the tables must be "
              "identical and no process may outlive its sweep.  On a shared machine the "
              "wall-time ratio measures the free cores.", workers_rows),
    Benchmark("bench_forms", "The block-diagonal forms against the machine",
              "python benchmarks/bench_forms.py --memory-L 1000",
              "`gs.optimize(Basis(L), 1.0)` and its QCQP alone against one dense "
              "`scipy.linalg.eigh` of the same size (one BLAS thread, best of 3, "
              "interleaved), the spectral forms' time, and the peak memory of `optimize` and "
              "`random_search` against the forms' necessary size (one child process each).",
              forms_rows),
    Benchmark("bench_compiled_small", "The compiled small-size routes",
              "python benchmarks/bench_compiled_small.py",
              "Where the package keeps a compiled route beside a general Python one, the two "
              "timed in one process, alternating, in CPU time (best of 3 rounds, BLAS on one "
              "thread): the certified QCQP on the spectral forms of `Basis(L, K)` at lambda = "
              "1 (the compiled solver, used up to `qcqp.SMALL_N` coefficients, against the "
              "dense Python solver), and the ascent of `random_search(Basis(L, K), 5.0, 4000)` "
              "(compiled starts, used up to `strategies.COMPILED_ASCENT_MAX` coefficients, "
              "against the Python climber); the difference of the two routes' optima.",
              compiled_small_rows),
    Benchmark("bench_fault_soak", "Faults injected into the command line",
              "python benchmarks/bench_fault_soak.py --trials 12 --seed 1",
              "Each trial injects one fault into one real command: SIGINT or SIGTERM to its "
              "process group at a random moment (imports included) of each long command, a "
              "damaged compiled-kernel cache file, a damaged gait file, a full disk, two runs "
              "at once on one output.  Survived: the documented exit status with one line, no "
              "traceback, every output whole; lost: results that ended nowhere or "
              "half-written.  Stop: wall seconds from the signal to the exit.",
              fault_soak_rows),
    Benchmark("bench_interrupt_latency", "How long a signal waits for compiled work",
              "python benchmarks/bench_interrupt_latency.py --trials 6",
              "SIGINT from another process at random moments of long calls in one Python "
              "process; stop: wall seconds from the signal to the KeyboardInterrupt in the "
              "caller: the longest stretch of that work a signal cannot cut (the workloads and "
              "their sizes are listed in the script's docstring).",
              interrupt_latency_rows),
]


def machine(meta: dict) -> str:
    params = meta.get("params") or {}
    cores = params.get("cpu_count")
    parts = [meta.get("platform", "unknown platform"), f"Python {meta.get('python', '?')}"]
    if cores:
        parts.append(f"{cores} cores")
    return ", ".join(parts)


def values(data):
    sections = []
    for b in BENCHMARKS:
        d = data(b.table)
        meta = data.meta(b.table)
        header, rows = b.rows(d)
        sections.append(dict(title=b.title, anchor=slugify(b.title, "-"), table_name=b.table, command=b.command, what=b.what,
                             machine=machine(meta), commit=(meta.get("params") or {}).get("measured_commit",
                                                                    meta.get("commit", ""))[:12],
                             written=meta.get("written", "")[:10], table=table(header, rows),
                             figure=data.figure(b.figure) if b.figure else None))
    record = json.loads((data.folder / "reproduce.json").read_text())
    data.read.add("reproduce.json")
    scripts = sorted(record["scripts"], key=lambda s: -s.get("cpu_seconds", s["seconds"]))
    reproduce = table(["script", "CPU seconds", "wall seconds", "run on"],
                      [[f"`experiments/{s['script']}`",
                        sig(s["cpu_seconds"], 3) if "cpu_seconds" in s else "",
                        sig(s["seconds"], 3), s["finished"][:10]] for s in scripts])
    return dict(sections=sections, reproduce=reproduce, n_scripts=len(scripts),
                resolution=record["resolution"], reproduce_python=record.get("python", "?"))
