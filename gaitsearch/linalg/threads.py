"""One BLAS thread inside gaitsearch's dense linear algebra.

The matrices here are small (a few hundred rows at most) and many: on a two-core machine a
multithreaded BLAS spends more time waking threads than computing (measured: a 3x3 triangular
solve 600 us with two OpenBLAS threads under load, 13 us with one; the certified optimum of a
256-coefficient basis 0.48 s against 0.06 s).  Parallelism comes from running controls or tasks
side by side instead (processes, a sweep's workers).
"""
from __future__ import annotations

import contextlib
import functools
import sys
import threading

from threadpoolctl import ThreadpoolController

_state = threading.local()


@functools.lru_cache(maxsize=None)
def _blas():
    """The process's ThreadpoolController, made on first use: a fresh one scans every loaded
    library (measured 3.4 ms under load; its cached limit 34 us).  gaitsearch has loaded
    numpy's and scipy's BLAS by the time any decorated function runs."""
    return ThreadpoolController()


def single_threaded_blas(fn):
    """Decorator: run ``fn`` with the BLAS thread pools limited to one thread.

    Entering the limit costs tens of microseconds (the library scan once per process,
    :func:`_blas`), so nested calls (a search calling the small-QCQP solver thousands of
    times) enter it once."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        if getattr(_state, "depth", 0):
            return fn(*args, **kwargs)
        _state.depth = 1
        try:
            with _blas().limit(limits=1, user_api="blas"):
                return fn(*args, **kwargs)
        finally:
            _state.depth = 0

    return wrapper


def cap_numba_threads():
    """One Numba thread for the calling thread (``set_num_threads`` is per thread)."""
    if "numba" in sys.modules:
        with contextlib.suppress(Exception):
            sys.modules["numba"].set_num_threads(1)
