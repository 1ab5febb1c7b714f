"""Memory estimates and the memory budget: large work is refused at once, not killed later.

Each entry point that allocates in proportion to the basis calls :func:`require` with its
estimate before allocating (one line: :func:`gaitsearch.weak.forms.quadratic_forms`, hence
``optimize`` and ``random_search``; the tolerance-driven finite differences; the synthesis
matrix of a :class:`~gaitsearch.controls.basis.Basis`; the segment forms, hence
``continuum_optimum`` and a :class:`~gaitsearch.SegmentBasis`; the full model's grid; the
coefficient table of a :class:`~gaitsearch.controls.basis.Basis`; a sweep's tasks).  Work over the budget raises
:class:`MemoryBudgetError` naming the estimate and the budget, in well under a second.

The budget is set by :func:`set_budget` (or, for a block of code, :func:`budget_limit`), else by
``GAITSEARCH_MEMORY_BUDGET`` (bytes, or with a suffix K, M, G, T: ``16G``; or a fraction of the
machine's memory: ``0.8``), by default half of the machine's physical memory.  It bounds what one
operation allocates on top of what the process already holds (the interpreter, imported
libraries, the caller's arrays).

Chunking.  The same budget sizes every chunk of batched work (:func:`rows_per_chunk`): the
search's evaluation chunks and blind draws (:func:`gaitsearch.search.driver.memory_plan`),
the batched spectral evaluation (:func:`gaitsearch.weak.spectral.solver.evaluate_rows`), the
finite-difference batches (:func:`gaitsearch.weak.fd.batch.evaluate_batch`) and the finite-difference
quadratic forms (:func:`gaitsearch.weak.fd.grid.gram_functionals`, blocks of basis vectors).  Each states its fixed memory (what the
whole operation holds: forms, mode tables) and its memory per row; the chunk is the largest
number of rows whose total stays within the budget, capped by the size that is fastest when
memory is plentiful, so the default budget changes nothing for ordinary work.  Results do not
depend on the chunk size beyond round-off (tested).  Work whose fixed part plus one row is over
the budget is refused at once, like any other estimate.

The estimates are peak resident memory measured on this code (``ru_maxrss`` minus the
interpreter's, basis ``Basis(L=l)`` with n = 8 l coefficients):

* quadratic forms (``forms_bytes``), with the certified optimum or search that follows them:
  the spectral forms keep P as one dense block per harmonic and C_mech, C_chem, A in (k, l)
  blocks of at most 8 x 8 (:mod:`gaitsearch.linalg.blockdiag`): ``8 n**2 / K`` bytes plus
  O(n).  The large-n QCQP (:mod:`gaitsearch.optimization.qcqp_blocks`) adds the certificate's
  Cholesky factor of one harmonic in packed storage, half a block, and O(n) vectors.  The
  estimate is ``8 n**2 / K`` plus half of ``8 (n / K)**2`` plus ``8192 n`` plus ``SLACK`` (8 MB): 2.99 GiB
  at n = 16,000 (L = 2000), where the resident peak of ``optimize`` grew by 2.93 GiB and that
  of a 10-sample ``random_search`` by 2.41 GiB (benchmarks/bench_scaling.py).  The FD forms are four dense n x n matrices:
  16 times ``8 n**2`` plus ``SLACK``.
* tolerance-driven finite differences (``fd_bytes``): the (n, Ny) mode tables dominate,
  4.9 to 5.6 times ``8 n Ny`` at the finest grid (293 MB at n = 800, Ny = 8192; 1.03 GB at
  n = 1600, Ny = 16384); the estimate uses 6 times ``8 n Ny`` at the finest grid the grid
  budget allows, plus ``SLACK``.
* the synthesis matrix (``synthesis_bytes``): ``2 K (2L+1) n`` complex numbers.
* the coefficient table of a :class:`~gaitsearch.controls.basis.Basis` (``table_bytes``: its
  labelled rows, position map and index arrays, Python objects): measured 309 bytes per
  coefficient at n = 1.6e6; the estimate is 400 bytes each.
* a sweep (``sweep_bytes``, checked when its spec is read, before its tasks are listed): the
  tasks' parameters, the manifest, the payloads, the records and the table; measured 7.4 KB
  per task over a whole run of 5000 evaluate tasks; the estimate is 10 KB a task.
* the segment forms (``segment_bytes``, :func:`gaitsearch.weak.segment.forms.segment_spaces`,
  hence the continuum optimum at each degree, and ``optimize`` or ``random_search`` on a
  :class:`~gaitsearch.SegmentBasis`): their four dense real N x N matrices (N at most twice
  K times the spline coefficients of the mesh and degree) and the certified QCQP on them;
  measured 10 to 13 times ``8 N**2`` plus about 50 MB at N = 1264 .. 2528 (lam = 100, p = 6
  and 12, K = 4 .. 16); the estimate is 16 times ``8 N**2`` plus 64 MB.
* the full model's periodic state (``full_model_bytes``, Nt time points, E elements of degree
  p, N = E p nodes): GMRES's 121 vectors of the Nt (N + 1) unknowns, the Jacobian's element
  blocks (Nt E (p + 1)^2) and the large-amplitude preconditioner's factors (about as many,
  and its N x N period map twice), in doubles.
* per row of a chunk: :func:`gaitsearch.weak.spectral.solver.row_bytes` (17 complex (K, Ny) arrays
  measured), :func:`gaitsearch.weak.fd.batch.row_bytes` and the search's own
  (:mod:`gaitsearch.search.driver`).

The first call of a compiled kernel (Numba) also spends about 100 MB once while it compiles;
that is not counted (the note of :mod:`gaitsearch.kernel_cache` says when it happens).
"""
from __future__ import annotations

import os
import re
from contextlib import contextmanager

BUDGET_ENV = "GAITSEARCH_MEMORY_BUDGET"
DEFAULT_FRACTION = 0.5   # share of the machine's memory budgeted when BUDGET_ENV is unset
_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}
_SETTING = None          # (bytes, text) set by set_budget, or None: the variable or the default


class MemoryBudgetError(MemoryError):
    """Work whose memory estimate exceeds the budget (the message names both)."""


def machine_memory() -> int:
    """Physical memory of this machine in bytes (8 GiB if it cannot be read)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8 * 2**30


def parse(text, name=BUDGET_ENV) -> int:
    """Bytes of a budget written as ``16G``, ``500M``, ``123456`` or a fraction ``0.8`` of the
    machine's memory (a number of bytes is taken as it is); ValueError otherwise."""
    if isinstance(text, bool):
        raise ValueError(f"{name} must be a number of bytes or a fraction, got {text!r}")
    if isinstance(text, (int, float)):
        text = repr(text)
    m = re.fullmatch(r"(\d+(?:\.\d*)?|\.\d+)\s*([KMGT]?)i?B?", str(text).strip(),
                     flags=re.IGNORECASE)
    if not m or float(m.group(1)) <= 0:
        raise ValueError(f"{name} must be a positive number of bytes (e.g. 16G, 500M) or a "
                         f"fraction of the machine's memory (e.g. 0.8), got {text!r}")
    value, unit = float(m.group(1)), m.group(2).upper()
    if not unit and value <= 1:
        return int(value * machine_memory())
    return int(value * _UNITS[unit])


def budget() -> int:
    """The memory budget in bytes (module docstring); ValueError for a malformed variable."""
    if _SETTING is not None:
        return _SETTING[0]
    text = os.environ.get(BUDGET_ENV, "").strip()
    if not text:
        return int(DEFAULT_FRACTION * machine_memory())
    return parse(text)


def set_budget(value) -> None:
    """Set the budget for this process: bytes (``50 * 2**20``), text (``"50M"``, ``"16G"``) or
    a fraction of the machine's memory (``0.8``); None returns to ``GAITSEARCH_MEMORY_BUDGET``
    or the default.  It takes precedence over the variable.

    Examples
    --------
    >>> from gaitsearch import memory
    >>> memory.set_budget("50M"); memory.budget() == 50 * 2**20
    True
    >>> memory.set_budget(None)
    """
    global _SETTING
    _SETTING = None if value is None else (parse(value, "the memory budget"), str(value))


@contextmanager
def budget_limit(value):
    """The budget :func:`set_budget` ``(value)`` inside a ``with`` block, the previous one
    after it."""
    global _SETTING
    previous = _SETTING
    set_budget(value)
    try:
        yield budget()
    finally:
        _SETTING = previous


def _source() -> str:
    if _SETTING is not None:
        return f"set_budget({_SETTING[1]!r})"
    if os.environ.get(BUDGET_ENV):
        return f"{BUDGET_ENV}={os.environ[BUDGET_ENV]}"
    return f"half of this machine's {human(machine_memory())}"


def human(nbytes) -> str:
    """``'1.4 GB'``-style text (powers of 1024)."""
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if abs(nbytes) < 1024 or unit == "TB":
            return f"{nbytes:.3g} {unit}" if unit != "B" else f"{int(nbytes)} B"
        nbytes /= 1024
    return f"{nbytes:.3g} TB"  # pragma: no cover


def require(what: str, nbytes: float, hint: str = "use a smaller basis") -> None:
    """Raise :class:`MemoryBudgetError` if ``nbytes`` exceeds :func:`budget`."""
    limit = budget()
    if nbytes > limit:
        raise MemoryBudgetError(
            f"{what} would need about {human(nbytes)}, over the memory budget of "
            f"{human(limit)} ({_source()}; set {BUDGET_ENV}, e.g. 32G, to change it): {hint}")


def rows_per_chunk(what: str, per_row: float, fixed: float = 0.0, cap: int = 2**31,
                   hint: str = "use a smaller basis") -> int:
    """The number of rows to process at a time: the largest m <= ``cap`` with
    ``fixed + m per_row`` within the budget (at least 1).  Raises :class:`MemoryBudgetError`
    (via :func:`require`) when ``fixed + per_row`` alone is over the budget."""
    require(what, fixed + per_row, hint)
    return int(max(1, min(cap, (budget() - fixed) // max(per_row, 1.0))))


SLACK = 8 * 2**20
"""Added to the estimates below for the small temporaries of any operation."""


def forms_bytes(n: int, K: int = 1, solver: str = "spectral") -> float:
    """Peak memory of the quadratic forms of an n-coefficient basis with K harmonics and of the
    certified optimum or search that follows them (module docstring)."""
    if solver != "spectral":                     # FD: four dense n x n matrices and products
        return 16.0 * 8 * n * n + SLACK
    block = 8.0 * (n / K) ** 2                   # one harmonic's dense block of P
    return K * block + 0.5 * block + 8192.0 * n + SLACK


def fd_bytes(n: int, Ny: int) -> float:
    """Peak memory of finite differences of an n-coefficient basis on Ny points in y."""
    return 6.0 * 8 * n * Ny + SLACK


def segment_bytes(N: int) -> float:
    """Peak memory of the segment forms of real dimension N (all harmonics) and of the
    certified optimum on them (module docstring)."""
    return 16.0 * 8 * N * N + 64 * 2**20


def full_model_bytes(Nt: int, E: int, p: int) -> float:
    """Peak memory of one periodic state of the full model on Nt time points and E elements of
    degree p (module docstring)."""
    N = float(E) * p
    return 8.0 * (121.0 * Nt * (N + 1) + 2.0 * Nt * E * (p + 1) ** 2 + 2.0 * N * N) + SLACK


def table_bytes(n: int) -> float:
    """The coefficient table of an n-coefficient :class:`~gaitsearch.controls.basis.Basis`:
    its rows, position map and index arrays (module docstring)."""
    return 400.0 * n


def sweep_bytes(n_tasks: int) -> float:
    """A sweep of ``n_tasks`` tasks: its spec, manifest, payloads, records and table (module
    docstring)."""
    return 10240.0 * n_tasks + SLACK


def synthesis_bytes(n: int, K: int, L: int) -> float:
    """Size of the complex synthesis matrix (2, K, 2L+1, n)."""
    return 16.0 * 2 * K * (2 * L + 1) * n
