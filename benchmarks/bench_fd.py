"""Speed against error of the finite-difference solver, on one set of controls.

Run: ``python benchmarks/bench_fd.py`` (about 1-2 minutes; ``--quick`` for a smoke run);
writes ``data/bench_fd.csv`` (with ``bench_fd.meta.json``) and ``data/bench_fd.png`` and prints
the table and the speed ratios.

Controls: the ansatz optimum at each lambda (``gs.optimize(gs.Basis(), lam).control`` when the
optimiser is available, else the travelling and standing waves of :mod:`gaitsearch.limits`),
the travelling and standing waves, a random L = 4, K = 2 control (seed 0, amplitude 1) and the
discontinuous "square wave" control ``s1 = a sq(omega t) sin(2 pi y)``,
``u1 = sign(cos 2 pi y) cos(omega t)`` (a = 1/(2 pi), amplitude 1), at lambda in {1, 37}.

Methods, each timed per evaluation (best of several repeats for the fast ones):

* ``fd-grid``: :func:`gaitsearch.weak.fd.solver.evaluate_fd` (or ``evaluate_functions`` for the square
  wave) on square grids N x N, no error estimate;
* ``fd-tol``: the tolerance-driven FD at tol in {1e-3, 1e-6, 1e-9} (1e-3 only for the square
  wave, whose convergence is algebraic);
* ``spectral``: ``gs.evaluate(ctrl, lam)`` (exact for band-limited controls; for the square wave,
  its Fourier series truncated at K = L = 15, 63, 255, 1023 modes);
* ``ivp``: the baseline a user would otherwise write: method of lines with second-order central
  differences in y (the same z = w1 - s1 - u1 formulation, which spares it the large-lambda
  cancellation and the delta functions of d_t s1 for the square wave), integrated from z = 0 by
  ``scipy.integrate.solve_ivp(method="BDF")`` with the analytic (constant, sparse) Jacobian,
  period after period until z(t + T) agrees with z(t) to 1e-3 of rtol, then sampled at 256
  points of the last period for the time averages; P2 from the same screened Poisson problem
  with central differences.  Ny in {16, ..., 256} with rtol = atol tied to Ny.

Errors: ``|P2 - P2_ref| / amplitude`` with P2_ref from the spectral evaluator (smooth controls) or
from the Fourier series of the square-wave control with its analytic tail corrections (as in
tests/test_fd.py).

Every mode is run once before any timing (grid and tol modes, modal and sampled routes: the
first tol-mode call compiles the extrapolation kernels, seconds that would otherwise count as a
tol-mode run), and the fast methods are timed as the best of at least two calls.

Batches: ``python benchmarks/bench_fd.py --batch [--quick]`` times
:func:`gaitsearch.weak.fd.batch.evaluate_batch` (:mod:`gaitsearch.weak.fd.rows`: the circulant
systems solved mode by mode, the fields synthesised from their modes) on 512 random controls of
``Basis()`` (8 coefficients) and ``Basis(L=6, K=2)`` (96) at lambda = 37, grids (8, 32),
(64, 256), (256, 1024) and tol = 1e-6, on 1 and 2 threads (4 chunks on a ThreadPoolExecutor),
alternating in one process, best of 5 in wall time and, on one thread, in CPU time
(``process_time``: on a busy machine the wall time mostly measures the scheduler, the CPU time
the work).  Prints the times and the load average before and after; writes
``bench_fd_batch.csv`` to
:func:`gaitsearch.provenance.output_dir` (results/), not to data/.  Then the synthesis of the
fields from their modes (six real fields a harmonic) on each grid: the kernel's mode sums
against ``scipy.fft.irfft`` of the same coefficients (one transform per field, batched over
the rows), CPU time per row, node and field (``bench_fd_synthesis.csv``).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.fft as sfft
import scipy.integrate as si
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.special import polygamma

import gaitsearch as gs
from gaitsearch.kernel_cache import njit
from gaitsearch.provenance import output_dir, stamp
from gaitsearch.weak import fd
from gaitsearch.weak.fd import rows as fd_rows
from gaitsearch.weak.spectral import solver as spectral

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "data"
OMEGA = gs.OMEGA_PAPER
A_SQ = 1.0 / (2.0 * math.pi)


# --------------------------------------------------------------------------------------------
# controls
# --------------------------------------------------------------------------------------------
def ansatz_optimum(lam):
    opt = getattr(gs, "optimize", None)
    if not callable(opt):       # absent, or the submodule gaitsearch.optimize itself
        try:
            from gaitsearch.optimization.certified import optimize as opt
        except Exception:  # noqa: BLE001 - the optimiser is someone else's work in progress
            opt = None
    if opt is None:
        return None
    try:
        return opt(gs.Basis(), lam).control
    except Exception as exc:  # noqa: BLE001
        print(f"  (no ansatz optimum at lam = {lam:g}: {type(exc).__name__}: {exc})",
              file=sys.stderr)
        return None


def random_control(seed=0):
    basis = gs.Basis(L=4, K=2)
    c = gs.Control(basis, np.random.default_rng(seed).standard_normal(basis.size))
    return c.scaled(1.0 / math.sqrt(gs.evaluate(c, 0.0).amplitude))


def _sgn(x):
    """Sign with the mean of the one-sided limits at a jump (as the Fourier series)."""
    return np.where(np.abs(x) < 1e-9, 0.0, np.sign(x))


def square_s(t, y):
    return A_SQ * _sgn(np.sin(OMEGA * t)) * np.sin(2 * np.pi * y)


def square_u(t, y):
    return _sgn(np.cos(2 * np.pi * y)) * np.cos(OMEGA * t)


def _odd_tail2(L):
    """sum of 1/l^2 over odd l > L (L odd) = psi'((L + 1)/2 + 1/2) / 4."""
    return float(polygamma(1, (L + 1) // 2 + 0.5)) / 4.0


def square_spectral(lam, K, L, tails=True):
    """P2, C2_mech, C2_chem, amplitude of the square-wave control from its Fourier series
    sq(x) = (4/pi) sum_{k odd} sin(k x)/k, sign(cos 2 pi y) = (4/pi) sum_{l odd}
    (-1)^((l-1)/2) cos(2 pi l y)/l, truncated at harmonics K and modes L (odd), by the exact
    spectral evaluator; harmonics add up, so harmonic 1 (s and u) and harmonics 3..K (s only)
    are evaluated separately.  ``tails=True`` adds the analytic tails of <f1^2> (to C2_mech)
    and of lam <u1^2> (to C2_chem) and uses the exact amplitude; see tests/test_fd.py for the
    bounds on what remains."""
    q = 2 * np.pi
    Ny = spectral.fft_size(L)
    S = np.zeros((1, Ny), complex)
    U = np.zeros((1, Ny), complex)
    b1 = A_SQ * 4 / np.pi
    S[0, 1], S[0, -1] = -b1 / 2, b1 / 2
    ls = np.arange(1, L + 1, 2)
    c = (4 / np.pi) * (-1.0) ** ((ls - 1) // 2) / ls
    U[0, ls], U[0, Ny - ls] = c / 2, c / 2
    A = spectral.evaluate_spectra(S, U, OMEGA, lam)
    out = np.array([float(A[n]) for n in ("P2", "C2_mech", "C2_chem", "amplitude")])
    if K >= 3:
        ks = np.arange(3, K + 1, 2)
        S = np.zeros((K, 5), complex)
        bk = A_SQ * 4 / (np.pi * ks)
        S[ks - 1, 1], S[ks - 1, -1] = -bk / 2, bk / 2
        B = spectral.evaluate_spectra(S, np.zeros_like(S), OMEGA, lam)
        out += np.array([float(B[n]) for n in ("P2", "C2_mech", "C2_chem", "amplitude")])
    if tails:
        out[1] += q**2 / 4 * (16 * A_SQ**2 / np.pi**2) * _odd_tail2(K)
        out[2] += lam * (4 / np.pi**2) * _odd_tail2(L)
        out[3] = (q * A_SQ) ** 2 / 2 + 0.5
    return out


# --------------------------------------------------------------------------------------------
# the solve_ivp baseline
# --------------------------------------------------------------------------------------------
class Baseline:
    """Method of lines for z = w1 - s1 - u1 on Ny points, BDF through the transient."""

    def __init__(self, s_fn, u_fn, dtu_fn, lam, Ny, rtol):
        self.s_fn, self.u_fn, self.dtu_fn = s_fn, u_fn, dtu_fn
        self.lam, self.Ny, self.rtol = lam, Ny, rtol
        self.h = 1.0 / Ny
        self.y = -0.5 + np.arange(Ny) / Ny
        e = np.ones(Ny)
        D2 = sp.diags([e[:-1], -2 * e, e[:-1]], [-1, 0, 1], format="lil")
        D2[0, Ny - 1] = D2[Ny - 1, 0] = 1.0
        self.D2 = (D2 / self.h**2).tocsr()
        self.J = (self.D2 - lam * sp.identity(Ny, format="csr")).tocsc()

    def rhs(self, t, z):
        s, u = self.s_fn(t, self.y), self.u_fn(t, self.y)
        return self.D2 @ z - self.lam * z - self.dtu_fn(t, self.y) + self.D2 @ (s + u)

    def run(self, T, max_periods=60):
        z = np.zeros(self.Ny)
        t0 = 0.0
        kw = dict(method="BDF", jac=self.J, rtol=self.rtol, atol=self.rtol)
        for _ in range(max_periods):
            sol = si.solve_ivp(self.rhs, (t0, t0 + T), z, **kw)
            znew = sol.y[:, -1]
            done = np.max(np.abs(znew - z)) <= 1e-3 * self.rtol * max(1.0, np.max(np.abs(znew)))
            z, t0 = znew, t0 + T
            if done:
                break
        ts = t0 + np.arange(256) * (T / 256)
        sol = si.solve_ivp(self.rhs, (t0, t0 + T), z, t_eval=ts, **kw)
        return self.functionals(ts, sol.y.T)

    def functionals(self, ts, Z):
        h, lam, y = self.h, self.lam, self.y
        S = np.array([self.s_fn(t, y) for t in ts])
        U = np.array([self.u_fn(t, y) for t in ts])
        W = Z + S + U
        dc = lambda F: (np.roll(F, -1, axis=1) - np.roll(F, 1, axis=1)) / (2 * h)  # noqa: E731
        V = -(W[:, 1] - W[:, -1]) / (2 * h)
        rho = Z + U
        C2m = np.mean(dc(W) * dc(S))
        C2c = -lam * np.mean(U * Z)
        amp = np.mean(dc(S) ** 2 + U**2)
        R = np.mean((dc(W) + V[:, None]) * dc(rho), axis=0) + 0.5 * lam * np.mean(
            rho * (U + 3 * Z), axis=0)
        n = self.Ny - 1            # Dirichlet problem with W(seam) = 0 (see gaitsearch.fd)
        ab = np.zeros((3, n))
        ab[0, 1:] = ab[2, :-1] = -1.0
        ab[1] = 2.0 + lam * h * h
        X = sla.solve_banded((1, 1), ab, h * h * R[1:])
        return np.array([-(X[0] - X[-1]) / (2 * h), C2m, C2c, amp])


def modal_fns(ctrl):
    """Vectorised s1(t, y), u1(t, y) and d_t u1 of a modal control (for the baseline)."""
    K, L = ctrl.basis.K, ctrl.basis.L
    A = ctrl.spectrum
    ks = np.arange(1, K + 1)
    ls = np.arange(-L, L + 1)

    def make(f, deriv):
        def fn(t, y):
            et = np.exp(1j * ctrl.omega * ks * t) * ((1j * ctrl.omega * ks) if deriv else 1.0)
            return np.real((et @ A[f]) @ np.exp(2j * np.pi * np.outer(ls, y)))
        return fn

    return make(0, False), make(1, False), make(1, True)


def square_dtu(t, y):
    return -OMEGA * _sgn(np.cos(2 * np.pi * y)) * np.sin(OMEGA * t)


# --------------------------------------------------------------------------------------------
# timing
# --------------------------------------------------------------------------------------------
def timed(fn, min_time=0.05, max_repeat=200):
    """(result, seconds per call): best of repeated calls totalling at least min_time, and at
    least two calls when min_time > 0."""
    t0 = time.perf_counter()
    res = fn()
    best = time.perf_counter() - t0
    total, n = best, 1
    while (total < min_time or (n < 2 and min_time > 0)) and n < max_repeat:
        t0 = time.perf_counter()
        fn()
        dt = time.perf_counter() - t0
        best, total, n = min(best, dt), total + dt, n + 1
    return res, best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer grids and baseline runs")
    ap.add_argument("--batch", action="store_true",
                    help="only the batch timings (one and two threads) and the field synthesis")
    args = ap.parse_args(argv)
    if args.batch:
        return batch_main(args.quick)
    lams = (1.0, 37.0)
    grids = [16, 32, 64, 128, 256] if args.quick else [16, 32, 64, 128, 256, 512, 1024]
    ivp = [(16, 1e-5), (32, 1e-6), (64, 1e-7)] if args.quick else \
        [(16, 1e-5), (32, 1e-6), (64, 1e-7), (128, 1e-8), (256, 1e-9)]
    rows = []
    warm_up()
    for lam in lams:
        controls = []
        opt = ansatz_optimum(lam)
        if opt is not None:
            controls.append(("ansatz optimum", opt))
        controls += [("travelling wave", gs.limits.travelling_wave()),
                     ("standing wave", gs.limits.standing_wave()),
                     ("random L4 K2", random_control(0))]
        for name, ctrl in controls:
            ref = gs.evaluate(ctrl, lam)
            amp = ref.amplitude

            def add(method, setting, vals, secs, grid=None, est=np.nan):
                rows.append(dict(control=name, lam=lam, method=method, setting=setting,
                                 grid=grid, time_s=secs, P2=vals[0],
                                 err_P2=abs(vals[0] - ref.P2) / amp,
                                 err_max=max(abs(vals[0] - ref.P2), abs(vals[1] - ref.C2_mech),
                                             abs(vals[2] - ref.C2_chem)) / amp,
                                 error_estimate=est))

            ev, secs = timed(lambda: gs.evaluate(ctrl, lam))
            add("spectral", "exact", (ev.P2, ev.C2_mech, ev.C2_chem), secs)
            for N in grids:
                ev, secs = timed(lambda: fd.evaluate_fd(ctrl, lam, grid=(N, N), estimate=False))
                add("fd-grid", f"{N}x{N}", (ev.P2, ev.C2_mech, ev.C2_chem), secs, ev.grid)
            for tol in (1e-3, 1e-6, 1e-9):
                ev, secs = timed(lambda: fd.evaluate_fd(ctrl, lam, tol=tol))
                add("fd-tol", f"tol={tol:g}", (ev.P2, ev.C2_mech, ev.C2_chem), secs, ev.grid,
                    ev.error_estimate)
            s_fn, u_fn, dtu_fn = modal_fns(ctrl)
            for Ny, rtol in ivp:
                b = Baseline(s_fn, u_fn, dtu_fn, lam, Ny, rtol)
                vals, secs = timed(lambda: b.run(ctrl.period), min_time=0.0)
                add("ivp", f"Ny={Ny} rtol={rtol:g}", vals, secs, (None, Ny))
            print(f"  done: {name}, lam = {lam:g}", file=sys.stderr)
        # the discontinuous control
        name = "square wave"
        refv = square_spectral(lam, 8001, 8001)
        amp = refv[3]

        def add_sq(method, setting, vals, secs, grid=None, est=np.nan):
            rows.append(dict(control=name, lam=lam, method=method, setting=setting, grid=grid,
                             time_s=secs, P2=vals[0], err_P2=abs(vals[0] - refv[0]) / amp,
                             err_max=float(np.max(np.abs(np.asarray(vals[:3]) - refv[:3])) / amp),
                             error_estimate=est))

        for KL in (15, 63, 255, 1023):
            vals, secs = timed(lambda: square_spectral(lam, KL, KL, tails=False))
            add_sq("spectral", f"K=L={KL} (truncated)", vals, secs)
        for N in grids:
            ev, secs = timed(lambda: fd.evaluate_functions(square_s, square_u, OMEGA, lam,
                                                           grid=(N, N), estimate=False))
            add_sq("fd-grid", f"{N}x{N}", (ev.P2, ev.C2_mech, ev.C2_chem), secs, ev.grid)
        ev, secs = timed(lambda: fd.evaluate_functions(square_s, square_u, OMEGA, lam, tol=1e-3))
        add_sq("fd-tol", "tol=0.001", (ev.P2, ev.C2_mech, ev.C2_chem), secs, ev.grid,
               ev.error_estimate)
        for Ny, rtol in ivp[:3]:
            b = Baseline(square_s, square_u, square_dtu, lam, Ny, rtol)
            vals, secs = timed(lambda: b.run(2 * np.pi / OMEGA), min_time=0.0)
            add_sq("ivp", f"Ny={Ny} rtol={rtol:g}", vals, secs, (None, Ny))
        print(f"  done: square wave, lam = {lam:g}", file=sys.stderr)

    table = pd.DataFrame(rows)
    ratios = speed_ratios(table)
    with pd.option_context("display.width", 200, "display.max_rows", 500):
        print(table[["control", "lam", "method", "setting", "grid", "time_s", "err_P2",
                     "err_max", "error_estimate"]].to_string(index=False, float_format="%.3g"))
        print()
        print(ratios.to_string(index=False, float_format="%.3g"))
    OUT.mkdir(exist_ok=True)
    stamp(table, OUT / "bench_fd.csv", script=__file__,
          params=dict(lams=lams, grids=grids, ivp=ivp, quick=args.quick))
    figure(table, OUT / "bench_fd.png")
    return table, ratios


def warm_up():
    """Compile (or load) every kernel outside the timings: grid and tol modes of the modal and
    sampled routes, and the batch route."""
    tw = gs.limits.travelling_wave()
    fd.evaluate_fd(tw, 1.0, grid=(16, 16))
    fd.evaluate_fd(tw, 1.0, tol=1e-6)
    fd.evaluate_functions(square_s, square_u, OMEGA, 1.0, grid=(16, 16))
    fd.evaluate_functions(square_s, square_u, OMEGA, 1.0, tol=1e-3)
    fd.evaluate_batch(tw.basis, np.vstack([tw.coeffs] * 3), 1.0, tol=1e-6)


# --------------------------------------------------------------------------------------------
# batches: the batch route on one and two threads, and the synthesis of the fields
# --------------------------------------------------------------------------------------------
def _batch(basis, X, options, executor=None):
    """evaluate_batch in 4 chunks (the chunks of the threaded run)."""
    return fd.evaluate_batch(basis, X, BATCH_LAM, executor=executor,
                             chunk_size=max(1, -(-len(X) // 4)), **options)


BATCH_LAM = 37.0
BATCH_OPTIONS = {"grid (8, 32)": dict(grid=(8, 32)), "grid (64, 256)": dict(grid=(64, 256)),
                 "grid (256, 1024)": dict(grid=(256, 1024)), "tol 1e-6": dict(tol=1e-6)}


def _load():
    return float(Path("/proc/loadavg").read_text().split()[0]) if Path("/proc/loadavg").exists() \
        else float("nan")


def batch_main(quick=False):
    n, repeats = (128, 3) if quick else (512, 5)
    warm_up()
    rows = []
    pool = ThreadPoolExecutor(2)
    for name, (L, K) in {"ansatz (8)": (1, 1), "L6K2 (96)": (6, 2)}.items():
        basis = gs.Basis(L=L, K=K)
        X = np.random.default_rng(4).standard_normal((n, basis.size))
        for setting, options in BATCH_OPTIONS.items():
            if basis.K * 2 >= options.get("grid", (99,))[0]:
                continue
            before = _load()
            _batch(basis, X, options)                          # warm on this case
            t_one = t_two = c_one = np.inf
            for _ in range(repeats):
                t0, c0 = time.perf_counter(), time.process_time()
                one = _batch(basis, X, options)
                t1, c1 = time.perf_counter(), time.process_time()
                two = _batch(basis, X, options, executor=pool)
                t2 = time.perf_counter()
                t_one, t_two, c_one = min(t_one, t1 - t0), min(t_two, t2 - t1), min(c_one, c1 - c0)
            same_threads = all(np.array_equal(one[q], two[q]) for q in ("P2", "C2_mech"))
            rows.append(dict(basis=name, setting=setting, n=n, one_thread_us=1e6 * t_one / n,
                             cpu_us=1e6 * c_one / n, two_threads_us=1e6 * t_two / n,
                             two_over_one=t_one / t_two, threads_identical=same_threads,
                             load_before=before, load_after=_load()))
            r = rows[-1]
            print(f"{name:10s} {setting:17s} {r['one_thread_us']:8.2f} us/row (CPU "
                  f"{r['cpu_us']:8.2f}), 2 threads {r['two_threads_us']:8.2f} "
                  f"({r['two_over_one']:.2f}x of 1), load {before:.2f} -> {r['load_after']:.2f}",
                  flush=True)
    pool.shutdown()
    table = pd.DataFrame(rows)
    out = output_dir()
    out.mkdir(parents=True, exist_ok=True)
    stamp(table, out / "bench_fd_batch.csv", script=__file__,
          params=dict(n=n, repeats=repeats, lam=BATCH_LAM, quick=quick))
    synth = synthesis_timings(gs.Basis(L=6, K=2), n, repeats)
    stamp(synth, out / "bench_fd_synthesis.csv", script=__file__,
          params=dict(n=n, repeats=repeats, quick=quick))
    return table


@njit(nogil=True)
def _direct_synthesis(A, phi, mc, F, t):
    """The kernel's synthesis (:func:`gaitsearch.weak.fd.rows._synthesise`) of the six fields
    of every row of A (n, 6, m)."""
    for r in range(A.shape[0]):
        fd_rows._synthesise(A[r], phi, mc, F, t)


def synthesis_timings(basis, n, repeats):
    """CPU time per row, node and field of the synthesis of six fields from their m modes: the
    kernel's mode sums against an inverse real FFT of the same coefficients (batched over the
    rows and fields, ``scipy.fft.irfft``; the phases of the grid's offset y_0 = -1/2 and the
    packing into the FFT's layout are not timed)."""
    rng = np.random.default_rng(5)
    rows = []
    for Ny in (32, 256, 1024):
        idx, phi, mc, ev, Om = fd.grid._row_tables(basis, 16, Ny)
        m = phi.shape[0]
        A = rng.standard_normal((n, 6, m))
        F = np.empty((6, Ny + 1))
        t = np.empty((2, min(phi.shape[1], Ny)))
        C = np.zeros((n * 6, Ny // 2 + 1), dtype=complex)
        C[:, 1:basis.L + 1] = rng.standard_normal((n * 6, basis.L)) + 1j * rng.standard_normal(
            (n * 6, basis.L))
        C[:, 0] = rng.standard_normal(n * 6)
        _direct_synthesis(A, phi, mc, F, t)
        t_direct = t_fft = np.inf
        for _ in range(repeats):
            c0 = time.process_time()
            _direct_synthesis(A, phi, mc, F, t)
            c1 = time.process_time()
            sfft.irfft(C, n=Ny, axis=1)
            c2 = time.process_time()
            t_direct, t_fft = min(t_direct, c1 - c0), min(t_fft, c2 - c1)
        per = 1e9 / (n * Ny * 6)
        rows.append(dict(Ny=Ny, modes=m, direct_ns=t_direct * per, fft_ns=t_fft * per,
                         fft_over_direct=t_fft / t_direct, load=_load()))
        print(f"synthesis Ny={Ny:5d} ({m} modes): direct {t_direct * per:.2f} ns, irfft "
              f"{t_fft * per:.2f} ns per row, node and field ({t_fft / t_direct:.2f}x)",
              flush=True)
    return pd.DataFrame(rows)


def speed_ratios(table):
    """Per (control, lam): at each baseline point, the time of the fastest FD run (any grid or
    tol) with an error no larger and the ratio ``ivp_over_fd``, the same restricted to the
    tol-driven runs (which carry their own error estimate) ``ivp_over_fd_tol``; and the FD
    tol=1e-6 time over the spectral time."""
    out = []
    for (name, lam), g in table.groupby(["control", "lam"], sort=False):
        fdr = g[g.method.isin(["fd-grid", "fd-tol"])]
        spec = g[g.method == "spectral"]
        tolr = g[g.method == "fd-tol"]
        for _, b in g[g.method == "ivp"].iterrows():
            ok = fdr[fdr.err_P2 <= max(b.err_P2, 1e-15)]
            t_fd = ok.time_s.min() if len(ok) else np.nan
            ok_tol = tolr[tolr.err_P2 <= max(b.err_P2, 1e-15)]
            t_tol = ok_tol.time_s.min() if len(ok_tol) else np.nan
            out.append(dict(control=name, lam=lam, baseline=b.setting, err_P2=b.err_P2,
                            ivp_s=b.time_s, fd_s=t_fd, ivp_over_fd=b.time_s / t_fd,
                            ivp_over_fd_tol=b.time_s / t_tol))
        tol6 = g[(g.method == "fd-tol") & (g.setting == "tol=1e-06")]
        if len(tol6) and len(spec):
            out.append(dict(control=name, lam=lam, baseline="fd tol=1e-6 vs spectral",
                            err_P2=float(tol6.err_P2.iloc[0]), ivp_s=np.nan,
                            fd_s=float(tol6.time_s.iloc[0]),
                            fd_over_spectral=float(tol6.time_s.iloc[0] / spec.time_s.iloc[0])))
    return pd.DataFrame(out)


def figure(table, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gaitsearch import plots

    plots.style()
    labels = {"fd-grid": "finite differences, one grid", "fd-tol": "finite differences, tol",
              "spectral": "spectral", "ivp": "solve_ivp (BDF) baseline"}
    groups = list(table.groupby(["control", "lam"], sort=False))
    ncol = 5 if len(groups) > 8 else 4
    nrow = math.ceil(len(groups) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4 * ncol, 3.4 * nrow), squeeze=False,
                             layout="constrained")
    style = {"fd-grid": ("o-", "C0"), "fd-tol": ("s", "C3"), "spectral": ("*", "k"),
             "ivp": ("^-", "C2")}
    for ax, ((name, lam), g) in zip(axes.flat, groups):
        for method, (marker, color) in style.items():
            m = g[g.method == method]
            if len(m):
                ax.loglog(m.time_s, np.maximum(m.err_P2, 1e-17), marker, color=color,
                          label=labels[method], ms=6)
        ax.set_title(rf"{name}, $\lambda = {plots.tex_number(lam)}$", fontsize=9)
        ax.set_xlabel("time per evaluation [s]")
        ax.set_ylabel(r"$|P_2 - P_2^{\mathrm{ref}}|$ / amplitude")
        ax.grid(True, which="both", alpha=0.3)
    for ax in list(axes.flat)[len(groups):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(r"finite differences against the spectral solver and the solve_ivp baseline "
                 r"(errors at round-off drawn at $10^{-17}$)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
