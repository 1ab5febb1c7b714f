"""Threads of the libraries gaitsearch calls: one BLAS thread inside its dense linear algebra
(:func:`single_threaded_blas`), one Numba thread in a sweep's workers (:func:`cap_numba_threads`).

The matrices here are small (a few hundred rows at most) and many: a multithreaded BLAS spends
more time waking its threads than computing on them, by up to an order of magnitude for the
certified optimum of a 256-coefficient basis on two cores.  Parallelism comes from running
controls or tasks side by side instead (processes, a sweep's workers).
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
    library (milliseconds; the cached one sets a limit in tens of microseconds).  gaitsearch
    has loaded numpy's and scipy's BLAS by the time any decorated function runs."""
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
