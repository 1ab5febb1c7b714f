"""Memory estimates and the memory budget: large work is refused at once, not killed later.

Each entry point that allocates in proportion to the basis calls :func:`require` with its
estimate before allocating (one line: :func:`gaitsearch.weak.forms.quadratic_forms`, hence
``optimize`` and ``random_search``; the tolerance-driven finite differences; the synthesis
matrix of a :class:`~gaitsearch.controls.basis.Basis`).  Work over the budget raises
:class:`MemoryBudgetError` naming the estimate and the budget, in well under a second.

The budget is ``GAITSEARCH_MEMORY_BUDGET`` (bytes, or with a suffix K, M, G, T: ``16G``; or a
fraction of the machine's memory: ``0.8``), by default half of the machine's physical memory.

The estimates are peak resident memory measured on this code (``ru_maxrss`` minus the
interpreter's, basis ``Basis(L=l)`` with n = 8 l coefficients):

* quadratic forms (``forms_bytes``), with the certified optimum or search that follows them:
  the spectral forms keep P as one dense block per harmonic and C_mech, C_chem, A in (k, l)
  blocks of at most 8 x 8 (:mod:`gaitsearch.weak.blockdiag`): ``8 n**2 / K`` bytes plus
  O(n).  The large-n QCQP (:mod:`gaitsearch.optimization.qcqp_blocks`) adds the certificate's
  Cholesky factor of one harmonic in packed storage, half a block, and O(n) vectors.  The
  estimate is ``8 n**2 / K`` plus half of ``8 (n / K)**2`` plus ``8192 n`` plus 64 MB: 3.05 GB
  at n = 16,000 (L = 2000), where ``optimize`` peaked at 2.97 GB and a 10-sample
  ``random_search`` at 1.99 GB beside the interpreter's 0.17 GB (benchmarks/bench_forms.py).  The FD forms are four dense n x n matrices:
  16 times ``8 n**2`` plus 64 MB, as before.
* tolerance-driven finite differences (``fd_bytes``): the (n, Ny) mode tables dominate,
  4.9 to 5.6 times ``8 n Ny`` at the finest grid (293 MB at n = 800, Ny = 8192; 1.03 GB at
  n = 1600, Ny = 16384); the estimate uses 6 times ``8 n Ny`` at the finest grid the grid
  budget allows, plus 64 MB.
* the synthesis matrix (``synthesis_bytes``): ``2 K (2L+1) n`` complex numbers.
"""
from __future__ import annotations

import os
import re

BUDGET_ENV = "GAITSEARCH_MEMORY_BUDGET"
DEFAULT_FRACTION = 0.5
_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


class MemoryBudgetError(MemoryError):
    """Work whose memory estimate exceeds the budget (the message names both)."""


def machine_memory() -> int:
    """Physical memory of this machine in bytes (8 GiB if it cannot be read)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8 * 2**30


def budget() -> int:
    """The memory budget in bytes (module docstring); ValueError for a malformed variable."""
    text = os.environ.get(BUDGET_ENV, "").strip()
    if not text:
        return int(DEFAULT_FRACTION * machine_memory())
    m = re.fullmatch(r"(\d+(?:\.\d*)?|\.\d+)\s*([KMGT]?)i?B?", text, flags=re.IGNORECASE)
    if not m:
        raise ValueError(f"{BUDGET_ENV} must be a number of bytes (e.g. 16G, 500M) or a "
                         f"fraction of the machine's memory (e.g. 0.8), got {text!r}")
    value, unit = float(m.group(1)), m.group(2).upper()
    if not unit and value <= 1:
        return int(value * machine_memory())
    return int(value * _UNITS[unit])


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
        source = (f"{BUDGET_ENV}={os.environ[BUDGET_ENV]}" if os.environ.get(BUDGET_ENV)
                  else f"half of this machine's {human(machine_memory())}")
        raise MemoryBudgetError(
            f"{what} would need about {human(nbytes)}, over the memory budget of "
            f"{human(limit)} ({source}; set {BUDGET_ENV}, e.g. 32G, to change it): {hint}")


def forms_bytes(n: int, K: int = 1, solver: str = "spectral") -> float:
    """Peak memory of the quadratic forms of an n-coefficient basis with K harmonics and of the
    certified optimum or search that follows them (module docstring)."""
    if solver != "spectral":                     # FD: four dense n x n matrices and products
        return 16.0 * 8 * n * n + 64 * 2**20
    block = 8.0 * (n / K) ** 2                   # one harmonic's dense block of P
    return K * block + 0.5 * block + 8192.0 * n + 64 * 2**20


def fd_bytes(n: int, Ny: int) -> float:
    """Peak memory of finite differences of an n-coefficient basis on Ny points in y."""
    return 6.0 * 8 * n * Ny + 64 * 2**20


def synthesis_bytes(n: int, K: int, L: int) -> float:
    """Size of the complex synthesis matrix (2, K, 2L+1, n)."""
    return 16.0 * 2 * K * (2 * L + 1) * n
