"""A one-line note before Numba compiles a module's kernels for the first time.

The finite-difference and full-model kernels are compiled on first use (several seconds) and
cached on disk (``NUMBA_CACHE_DIR``, else ``__pycache__``), so later runs load them at once.
:func:`note_first_compile`, called at each entry point, logs one line (logger ``gaitsearch``,
level WARNING so that it shows without any logging set-up) when a kernel it names is neither
loaded in this process nor found in the cache; otherwise it is silent.
"""
from __future__ import annotations

import logging
import os

log = logging.getLogger("gaitsearch")
_checked: set = set()


def _uncached(dispatcher) -> bool:
    """True if ``dispatcher`` (a Numba ``@njit(cache=True)`` function) will compile."""
    if getattr(dispatcher, "signatures", None):
        return False
    try:
        return not os.path.exists(dispatcher._cache._cache_file._index_path)
    except AttributeError:                       # another Numba layout: say nothing
        return False


def note_first_compile(what: str, *kernels) -> None:
    """Log ``compiling the WHAT kernels ...`` once per process if one of ``kernels`` (Numba
    dispatchers; name the top-level ones an entry point calls) is not compiled yet."""
    if what in _checked:
        return
    _checked.add(what)
    if any(_uncached(k) for k in kernels):
        log.warning("note: compiling the %s kernels (first use, several seconds; cached for "
                    "later runs)", what)
