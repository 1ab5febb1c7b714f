"""Random search for good gaits in any control basis: ``random_search``.

Every candidate is a coefficient vector of a :class:`Basis`, put on the cost sphere C2 = cost by
exact rescaling (C2 is quadratic) and kept only if its amplitude is within the bound
(``amplitude <= bound (1 + 1e-10)``).  Where fewer than 1% of blindly rescaled samples are
feasible (small lambda: the feasible set shrinks to its boundary), the documented map of
:class:`gaitsearch.search.feasible.FeasibleMap` carries every sample onto the feasible set; the
acceptance rate of blind rescaling is reported either way (``table.attrs``).

Evaluation paths (``path=``):

* ``"forms"``: the assembled quadratic forms of :mod:`gaitsearch.weak.forms`
  (``solver="spectral"`` or ``"fd"``): millions of samples;
* ``"spectral"``: the batched exact spectral evaluator, one control at a time in spirit;
* ``"fd"``: the batched Numba finite-difference solver (the design's direct path).

In the direct paths each candidate's cost is recomputed by that solver and the candidate rescaled
to that solver's cost sphere, so the constraint holds for the solver that measured P2.  Whatever
the path, the kept gaits are re-evaluated by the exact spectral evaluator and the largest
deviation, divided by the amplitude, is ``attrs["recheck_max_error"]``: round-off for the
spectral forms, the FD error (to compare with the FD tolerance) otherwise.

Strategies (``strategy=``):

* ``"blind"``: pure sampling from ``sampler`` (see :mod:`gaitsearch.samplers`);
* ``"cem"``: a cross-entropy method over directions: a Gaussian population is mapped onto the
  feasible set and evaluated; its best elites (aligned first to the best gait so far by the
  symmetries of the problem, a time shift and a sign, so that equivalent gaits do not average
  out) refit the Gaussian's mean and covariance.  Derivative-free: it needs only P2 values, so
  it is the strategy for a solver without forms;
* ``"ascent"`` (the default, the best measured: ``experiments/study_convergence.py``): random
  restarts followed by Krylov-subspace ascent on the constraint set, using the gradients of the
  quadratic forms (see :func:`gaitsearch.search.strategies.ascent`).

Distinct gaits.  A search finds each optimum many times (every restart of the ascent that
converges to it, its images under the symmetries, the samples around it), so the table keeps
one row per gait: the best ``max(10 n_keep, 100)`` feasible evaluations are the candidates, and
a candidate is kept when it is not the same gait as a better one, up to every symmetry that
keeps P2, the costs and the amplitude (time shifts and the sign; at lam = 0 also space shifts
and ``(t, y) -> (-t, -y)``: :func:`gaitsearch.controls.symmetry.symmetry_group`).  For the
ascent, "the same gait" means the same local optimum: candidates are polished by further ascent
steps until they meet an earlier optimum's points (:mod:`gaitsearch.search.distinct`), so an
unconverged ascent still returns one row per optimum.  For ``"blind"`` and ``"cem"`` it means
within ``distinct_rtol`` (default 2%) of an image of a better candidate
(:func:`gaitsearch.controls.symmetry.distinct_gaits`).  The first ``n_keep`` distinct gaits
are the rows.

``n_samples`` counts control evaluations.  Candidates are drawn in the calling process from
``numpy.random.SeedSequence(seed)``, and evaluated in chunks, optionally through an executor, so
the table is the same whatever the number of workers.  Chunks are sized from the memory budget
(:mod:`gaitsearch.memory`; :func:`memory_plan`), at most 2048 rows per
evaluation (FORMS_CHUNK through the forms) and 8192 per blind draw: under the default budget
these caps decide.  A smaller
budget changes the table only by round-off (tested), except where it cannot hold the first
draw (4096 rows at most, about three coefficient rows of memory each: the acceptance estimate,
the ascent's starts), which then holds fewer rows, and for the ``"sparse"`` sampler, whose
blind draws come in smaller pieces (the Gaussian samplers draw the same numbers in any
pieces).
"""
from __future__ import annotations

import json
from typing import Optional

import numpy as np
import pandas as pd
from tqdm import tqdm

from gaitsearch import checks, memory
from gaitsearch.checks import nonnegative_lam as check_lam
from gaitsearch.controls.basis import Basis
from gaitsearch.controls.coupling import check_coupling, drive_basis
from gaitsearch.controls.symmetry import DISTINCT_RTOL
from gaitsearch.interrupts import interruptible
from gaitsearch.search import segment_gaits
from gaitsearch.search.strategies import STRATEGIES, ascent, blind, cem, cem_sizes
from gaitsearch.search.feasible import FeasibleMap, Infeasible
from gaitsearch.search.pool import _Pool
from gaitsearch.search.tables import gaits, save_gaits, wave_measures
from gaitsearch.controls.samplers import SAMPLERS, sample_coefficients
from gaitsearch.linalg.threads import single_threaded_blas
from gaitsearch.weak import fd
from gaitsearch.weak.spectral import solver as spectral
from gaitsearch.linalg.blockdiag import quad_many
from gaitsearch.weak.coupled_forms import coupled_forms
from gaitsearch.weak.forms import quadratic_forms
from gaitsearch.weak.segment.basis import SegmentBasis

DEFAULT_STRATEGY = "ascent"
PATHS = ("forms", "spectral", "fd")
#: CHUNK, PROBE, MAP_THRESHOLD and MIN_FEASIBLE: tuned, see docs/tuning.md
CHUNK = 2048        # most rows per evaluation chunk (the memory budget may ask for fewer)
PROBE = 4096        # rows of the first draw (the acceptance estimate and the ascent's starts)
#: most rows per call of the forms path (32 bytes of output each: 8 MB): whole batches go to
#: one call, whose row blocks a ThreadPoolExecutor's threads share (waking a worker costs
#: ~0.7 ms, so 8192-row calls gain only 1.3x on 2 threads, 30,000-row ones 1.8x:
#: benchmarks/bench_search.py)
FORMS_CHUNK = 2**18
MAP_THRESHOLD = 0.01    # acceptance below which candidates go through the feasible map (_use_map)
MIN_FEASIBLE = 8    # blind rescaling must be expected to give at least this many feasible rows
POOL_FACTOR, POOL_MIN = 10, 100     # candidates examined for distinct gaits: max(10 n_keep, 100)


def _use_map(acceptance, threshold, strategy, n_samples):
    """Whether candidates go through the feasible map rather than blind rescaling: below the
    acceptance ``threshold``, or when the rows rescaling would see (the ascent's first tenth
    of the budget, else the whole budget) are expected to hold fewer than MIN_FEASIBLE
    feasible ones (at 1% acceptance a 400-evaluation ascent's 40 starts held none)."""
    first = min(max(n_samples // 10, 1), 2048) if strategy == "ascent" else n_samples
    return acceptance < threshold or acceptance * first < MIN_FEASIBLE


# --- evaluators -------------------------------------------------------------------------------
FORMS_KEYS = ("P2", "C2_mech", "C2_chem", "amplitude")


def _forms_chunk(forms, X, out=None, executor=None):
    """The four quadratic forms of every row of X (each block's rows of X read once), written
    into ``out`` (4, m) when given (:func:`gaitsearch.linalg.blockdiag.quad_many`; a
    ``ThreadPoolExecutor`` shares large batches among its threads)."""
    mats = (forms.P, forms.C_mech, forms.C_chem, forms.A)
    return dict(zip(FORMS_KEYS, quad_many(mats, X, out, executor)))


def _spectral_chunk(basis, lam, X):
    return spectral.evaluate_rows(basis, X, lam)


def _fd_chunk(basis, lam, fd_options, X):
    out = fd.evaluate_batch(basis, X, lam, **fd_options)
    return {k: np.asarray(out[k]) for k in ("P2", "C2_mech", "C2_chem", "amplitude")}


def memory_plan(basis, path, n_samples, executor=None):
    """``(probe, draw, chunk)``: rows of the first draw, of each blind draw and of each
    evaluation chunk, within the memory budget (:func:`gaitsearch.memory.rows_per_chunk`).

    Fixed: the four n x n forms the search holds and ``memory.SLACK``; then the first draw
    (about three (n,) rows per sample: the draw, its rescaled copy, masks; at most 4096 rows),
    which is kept.  What is left is shared in halves by a blind draw (about eight (n,) rows per
    sample: the generalised-eigen coordinates, their weights, the mapped and rescaled copies;
    at most 8192 rows) and the evaluation chunks it is cut into (at most 2048 rows), split
    among the executor's workers; per evaluated row: the four values of the forms path (its
    kernels' temporaries are per block of rows, :func:`gaitsearch.linalg.blockdiag.block_rows`,
    not per row; its chunks of up to FORMS_CHUNK rows are shared among threads in one output), the
    spectral evaluator's temporaries (:func:`gaitsearch.weak.spectral.solver.row_bytes`) or the
    finite-difference batch's (:func:`gaitsearch.weak.fd.batch.row_bytes`)."""
    n, where = basis.size, basis.describe()
    fixed = 4 * 8.0 * n * n + memory.SLACK
    probe = memory.rows_per_chunk(f"the search's first draw in {where}", 3 * 8.0 * n, fixed,
                                  min(n_samples, PROBE))
    fixed += 8.0 * n * probe
    half = max(0.0, (memory.budget() - fixed) / 2)
    draw = memory.rows_per_chunk(f"the search's draws in {where}", 8 * 8.0 * n, fixed + half,
                                 4 * CHUNK)
    if path == "forms":
        chunk = memory.rows_per_chunk(f"the search's evaluations in {where}", 4 * 8.0,
                                      fixed + half, FORMS_CHUNK)
        return probe, draw, chunk
    per_row = {"spectral": spectral.row_bytes(basis), "fd": fd.row_bytes(basis)}[path]
    workers = max(1, int(getattr(executor, "_max_workers", 1) or 1)) if executor else 1
    chunk = memory.rows_per_chunk(f"the search's evaluations in {where}", per_row * workers,
                                  fixed + half, CHUNK)
    return probe, draw, chunk


class _Evaluator:
    """Evaluates coefficient rows through one path, in chunks of ``rows``
    (:func:`memory_plan`), optionally on an executor.  The forms path writes every chunk into
    one preallocated output (no temporaries per row; a ``ThreadPoolExecutor`` shares the rows
    of large chunks among its threads, other executors are not used by it)."""

    def __init__(self, basis, lam, path, forms, fd_options, executor, rows):
        self.path, self.executor = path, executor
        if path == "forms":
            self.fn, self.args = _forms_chunk, (forms,)
        elif path == "spectral":
            self.fn, self.args = _spectral_chunk, (basis, lam)
        else:
            self.fn, self.args = _fd_chunk, (basis, lam, dict(fd_options or {}))
        self.rows = rows
        self.count = 0

    def __call__(self, X):
        self.count += len(X)
        if self.path == "forms":
            out = np.empty((len(FORMS_KEYS), len(X)))
            for i in range(0, len(X), self.rows):
                self.fn(*self.args, X[i:i + self.rows], out[:, i:i + self.rows],
                        self.executor)
            return dict(zip(FORMS_KEYS, out))
        chunks = [X[i:i + self.rows] for i in range(0, len(X), self.rows)]
        if self.executor is None or len(chunks) == 1:
            parts = [self.fn(*self.args, c) for c in chunks]
        else:
            parts = list(self.executor.map(_call, [(self.fn, self.args, c) for c in chunks]))
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _call(job):
    fn, args, X = job
    return fn(*args, X)


# --- the search -------------------------------------------------------------------------------
@interruptible
@single_threaded_blas
def random_search(basis: Basis, lam, n_samples: int = 10_000, seed: int = 0,
                  strategy: Optional[str] = None, *, cost: float = 0.5, amplitude: float = 1.0,
                  sampler: str = "gaussian", smoothness: float = 1.0, density: float = 0.25,
                  path: str = "forms", solver: str = "spectral", fd_options=None,
                  n_keep: int = 10, distinct_rtol: float = DISTINCT_RTOL, executor=None,
                  recheck: bool = True, progress: bool = False, coupling=None) -> pd.DataFrame:
    """Search ``basis`` for the gait of largest P2 at ``C2 = cost``, ``amplitude <= amplitude``.

    Parameters
    ----------
    basis : Basis or SegmentBasis
        A :class:`~gaitsearch.weak.segment.basis.SegmentBasis` is searched in its whitened
        coordinates through its forms (:func:`_segment_search`).
    lam : float >= 0
    n_samples : int
        Number of control evaluations.
    seed : int
        Seed of the ``numpy.random.SeedSequence`` that draws every candidate.
    strategy : {"blind", "cem", "ascent"} or None
        None selects the default, ``"ascent"``.
    sampler, smoothness, density :
        The blind sampler and the initial distribution (see :mod:`gaitsearch.samplers`).
    path : {"forms", "spectral", "fd"}
        How candidates are evaluated (module docstring).  ``solver`` picks the forms' solver.
    n_keep : int
        Most rows in the returned table: the best ``n_keep`` distinct gaits (module docstring);
        fewer when the search found fewer.
    distinct_rtol : float >= 0
        Candidates within this fraction of their norm of an image of a better one (under the
        symmetries) are one gait (:func:`gaitsearch.controls.symmetry.distinct_gaits`; for the
        ascent along polished paths too, :mod:`gaitsearch.search.distinct`).
    executor : concurrent.futures.Executor, optional
        Evaluates chunks of candidates in parallel (the FD kernels release the GIL, so a
        ``ThreadPoolExecutor(2)`` uses both cores; the forms path shares the rows of large
        batches among a ``ThreadPoolExecutor``'s threads and runs serially with any other
        executor); the table does not depend on it.
    recheck : bool
        Re-evaluate the kept gaits with the exact spectral evaluator
        (``attrs["recheck_max_error"]``); through the spectral forms a deviation above 1e-9
        of the amplitude means the forms are wrong and raises RuntimeError.
    coupling : Coupling, optional
        Search the coupled controls, one drive a for s1 and u1
        (:class:`~gaitsearch.controls.coupling.Coupling`): in a Basis (``fields="su"``) the
        candidates are drive coefficients in :func:`~gaitsearch.controls.coupling.drive_basis`,
        evaluated through the forms pulled back to them (``path="forms"``,
        :mod:`gaitsearch.weak.coupled_forms`), and the recheck evaluates their (s1, u1)
        controls; in a SegmentBasis, its coupled space.  Rows hold the (s1, u1)
        coefficients (``coeffs``), the drive's (``drive``, Basis only), ``phi`` and ``tau``.

    Returns
    -------
    pandas.DataFrame
        Best first: lam, basis, extension, strategy, path, P2, C2, C2_mech, C2_chem, amplitude,
        theta (section VIII, of the dominant s1 block), theta_weighted, travelling_s,
        travelling_u (energy-weighted travelling fractions, :mod:`gaitsearch.waves`) and coeffs
        (JSON list, canonical phase); one row per distinct gait (module docstring).
        ``attrs`` records the counts ``n_evaluations`` (control evaluations), ``n_candidates``
        (feasible evaluations examined for distinct gaits, the best ``max(10 n_keep, 100)``),
        ``n_distinct`` (distinct gaits among them), ``n_kept`` (rows, ``min(n_keep,
        n_distinct)``) and ``n_polish_products`` (products with the forms spent by the polish
        of the ascent's candidates, not counted in ``n_evaluations``); the acceptance rate, whether the feasible map was used, seed, sampler,
        cost, amplitude bound, basis and the direct recheck of the kept gaits.
    """
    lam = check_lam(lam)
    strategy = DEFAULT_STRATEGY if strategy is None else strategy
    if not isinstance(basis, (Basis, SegmentBasis)):
        raise TypeError("basis must be a gaitsearch.Basis or SegmentBasis, got "
                        f"{type(basis).__name__}")
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy must be one of {STRATEGIES} or None, got {strategy!r}")
    if path not in PATHS:
        raise ValueError(f"path must be one of {PATHS}, got {path!r}")
    if sampler not in SAMPLERS:
        raise ValueError(f"sampler must be one of {SAMPLERS}, got {sampler!r}")
    n_samples, seed, n_keep = (checks.count("n_samples", n_samples),
                               checks.seed(seed), checks.integer("n_keep", n_keep, 1))
    if not (isinstance(distinct_rtol, (int, float)) and distinct_rtol >= 0):
        raise ValueError(f"distinct_rtol must be a number >= 0, got {distinct_rtol!r}")
    cost, amplitude = (checks.positive_number("cost", cost),
                       checks.positive_number("amplitude", amplitude))
    coupling = check_coupling(coupling)
    if isinstance(basis, SegmentBasis):
        return _segment_search(basis.coupled(coupling), lam, n_samples, seed, strategy,
                               cost=cost, amplitude=amplitude, sampler=sampler, path=path,
                               n_keep=n_keep, distinct_rtol=distinct_rtol, recheck=recheck,
                               progress=progress)
    if coupling is None:
        space, forms = basis, quadratic_forms(basis, lam, solver=solver)
    else:
        if path != "forms":
            raise ValueError(f"a coupled search evaluates drives through the pulled-back forms "
                             f"(path='forms'), got path={path!r}")
        space, forms = drive_basis(basis), coupled_forms(basis, lam, coupling, solver=solver)
    fmap = FeasibleMap(forms.C, forms.A, cost, amplitude)   # raises Infeasible
    n_probe, draw, chunk = memory_plan(space, path, n_samples, executor)
    evaluate = _Evaluator(space, lam, path, forms, fd_options, executor, chunk)
    rng = np.random.default_rng(np.random.SeedSequence(seed))

    # acceptance of blind rescaling, on the first draw of the sampler
    probe = sample_coefficients(space, n_probe, rng, sampler, smoothness, density)
    on_sphere = fmap.rescale(probe)
    acceptance = float(np.mean(fmap.feasible(on_sphere)))
    # blind rescaling is kept where enough samples are feasible; the CEM needs a full set of
    # feasible elites from every population, so it maps below its elite fraction too
    pop, n_elite = cem_sizes(space.size, n_samples)
    threshold = max(MAP_THRESHOLD, n_elite / pop) if strategy == "cem" else MAP_THRESHOLD
    use_map = _use_map(acceptance, threshold, strategy, n_samples)

    def candidates(X):
        return fmap(X) if use_map else fmap.rescale(X)

    bar = _progress(n_samples, progress)
    pool = _Pool(n_keep=max(POOL_FACTOR * n_keep, POOL_MIN), cost=cost, amplitude=amplitude)
    if strategy == "blind":
        blind(n_samples, evaluate, candidates, pool, probe, bar,
              lambda m: sample_coefficients(space, m, rng, sampler, smoothness, density),
              chunk=draw)
    elif strategy == "cem":
        cem(space, rng, n_samples, evaluate, candidates, pool, probe, bar)
    else:
        ascent(forms, cost, amplitude, n_samples, evaluate, candidates, pool, probe, bar)
    bar.close()

    table, n_distinct = pool.table(space, lam, strategy, path, n_keep, distinct_rtol,
                                   forms if strategy == "ascent" else None,
                                   coupling=coupling, control_basis=basis)
    context = dict(acceptance_rate=acceptance, feasible_map=use_map, seed=seed, sampler=sampler,
                   cost=cost, amplitude_bound=amplitude, basis=basis.to_dict())
    if coupling is not None:
        context["coupling"] = coupling.to_dict()
    _record_counts(table, pool, n_distinct, evaluate, n_samples, strategy, context)
    if recheck and len(table):
        err = _recheck(basis, lam, table, path, solver, fd_options)
        table.attrs["recheck_max_error"] = err
        if solver == "spectral" and path in ("forms", "spectral") and not err <= 1e-9:
            raise RuntimeError(f"the kept gaits disagree with the exact evaluator by {err:.3g} "
                               "x amplitude: the quadratic forms are inconsistent")
    return table


def _record_counts(table, pool, n_distinct, evaluate, n_samples, strategy, context):
    """``table.attrs``: the counts (module docstring) and the search's ``context``; checks that
    the strategy used its budget."""
    table.attrs.update(dict(n_candidates=pool.size, n_distinct=n_distinct, n_kept=len(table),
                            n_polish_products=getattr(pool, "n_polish_products", 0),
                            n_evaluations=evaluate.count, **context))
    checks.budget_used(evaluate.count, n_samples, strategy)


def _recheck(basis, lam, table, path, solver, fd_options):
    """Largest |exact - reported| over the kept gaits, divided by the amplitude: the exact
    spectral evaluator re-evaluates every kept gait, whatever path reported it (for the FD
    paths this is the FD error, to be compared with the FD tolerance)."""
    X = np.array([json.loads(c) for c in table["coeffs"]])
    direct = _spectral_chunk(basis, lam, X)
    err = 0.0
    for name in ("P2", "C2_mech", "C2_chem", "amplitude"):
        err = max(err, float(np.max(np.abs(direct[name] - table[name].to_numpy())
                                    / table["amplitude"].to_numpy())))
    return err


def _segment_search(basis, lam, n_samples, seed, strategy, *, cost, amplitude, sampler, path,
                    n_keep, distinct_rtol, recheck, progress):
    """:func:`random_search` in a SegmentBasis (arguments checked by the caller).  Candidates are isotropic Gaussians in its
    whitened coordinates (uniform directions in the amplitude norm of eq. (28)), put on the cost
    sphere (or mapped onto the feasible set) and evaluated through the forms; strategies
    "blind" and "ascent" as for a Basis.  Distinct gaits, rows and the recheck (each kept
    control's own fields, :meth:`SegmentControl.values`): :mod:`gaitsearch.search.segment_gaits`.
    The table has the columns of a Basis search, ``coeffs`` holding spline coefficients."""
    if strategy not in ("blind", "ascent"):
        raise ValueError(f"strategy must be 'blind', 'ascent' or None for a SegmentBasis, got "
                         f"{strategy!r} (the cross-entropy method aligns Fourier mode pairs)")
    if path != "forms":
        raise ValueError(f"a SegmentBasis is searched through its forms (path='forms'), got "
                         f"path={path!r}: the spectral and FD evaluators take Fourier controls")
    if sampler != "gaussian":
        raise ValueError(f"a SegmentBasis is sampled by sampler='gaussian' (isotropic in the "
                         f"amplitude norm), got {sampler!r}: 'smooth' and 'sparse' weight "
                         "Fourier modes")
    forms = basis.forms(lam)
    fmap = FeasibleMap(forms.C, forms.A, cost, amplitude)   # raises Infeasible
    n = forms.size
    chunk = memory.rows_per_chunk(f"the search's evaluations in {basis.describe()}", 4 * 8.0,
                                  4 * 8.0 * n * n + memory.SLACK, FORMS_CHUNK)  # as memory_plan
    evaluate = _Evaluator(basis, lam, "forms", forms, None, None, chunk)
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    draw = lambda m: rng.standard_normal((m, forms.size))  # noqa: E731
    probe = draw(min(n_samples, 4096))
    acceptance = float(np.mean(fmap.feasible(fmap.rescale(probe))))
    use_map = _use_map(acceptance, MAP_THRESHOLD, strategy, n_samples)
    candidates = fmap if use_map else fmap.rescale
    bar = _progress(n_samples, progress)
    pool = _Pool(n_keep=max(POOL_FACTOR * n_keep, POOL_MIN), cost=cost, amplitude=amplitude)
    if strategy == "blind":
        blind(n_samples, evaluate, candidates, pool, probe, bar, draw, chunk=CHUNK * 4)
    else:
        ascent(forms, cost, amplitude, n_samples, evaluate, candidates, pool, probe, bar)
    bar.close()
    table, n_distinct = segment_gaits.table(basis, lam, strategy, pool.X, pool.vals, n_keep,
                                            distinct_rtol, wave_measures)
    _record_counts(table, pool, n_distinct, evaluate, n_samples, strategy,
                   dict(acceptance_rate=acceptance, feasible_map=use_map, seed=seed,
                        sampler=sampler, cost=cost, amplitude_bound=amplitude,
                        basis=basis.to_dict()))
    if recheck and len(table):
        err, tol = segment_gaits.recheck(basis, lam, table)
        table.attrs["recheck_max_error"] = err
        if not err <= tol:
            raise RuntimeError(f"the kept gaits disagree with their own fields by {err:.3g} x "
                               "amplitude: the segment forms are inconsistent")
    return table


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _progress(total, enabled):
    if not enabled:
        return _NoBar()
    return tqdm(total=total, unit="eval", desc="random_search", disable=None)  # off if no tty


__all__ = ["random_search", "save_gaits", "gaits", "wave_measures", "Infeasible", "STRATEGIES"]
