"""Freed temporaries kept for reuse instead of being returned to the system (glibc malloc).

glibc's malloc serves a block above its mmap threshold (128 kB at first, raised to the size of
the largest such block freed so far) by a fresh mapping, and returns the top of its heap to
the system once more than twice that threshold is free there.  The forms, Newton matrices and
factorisations of one continuum optimum are blocks of 0.1 to 2.5 MB that live for a level and
are freed, so without a higher threshold every call maps its temporaries afresh and the
kernel zeroes each page on first touch: thousands of minor page faults a call from lambda ~
1e3 up (milliseconds of system time a call), none at 1e2.

:func:`keep_freed_memory` sets the mmap threshold to :data:`MMAP_THRESHOLD` and the trim
threshold to :data:`TRIM_THRESHOLD` (at most that much freed memory stays in the heap for the
next blocks; the peak resident memory is unchanged: 246 MB either way over the optima at 1e3
and 1e12), once per process.  It does nothing off glibc, and nothing when the environment sets
either threshold itself (``MALLOC_MMAP_THRESHOLD_``, ``MALLOC_TRIM_THRESHOLD_`` or a ``malloc``
entry of ``GLIBC_TUNABLES``): the user's settings win.  The continuum optimum and the discrete
optima of the segment spaces call it (:mod:`gaitsearch.optimization.continuum`).
"""
from __future__ import annotations

import ctypes
import os

__all__ = ["keep_freed_memory", "MMAP_THRESHOLD", "TRIM_THRESHOLD"]

MMAP_THRESHOLD = 4 * 2**20
"""Blocks below this come from the heap (glibc ``M_MMAP_THRESHOLD``)."""

TRIM_THRESHOLD = 32 * 2**20
"""Free memory at the top of the heap beyond this is returned to the system
(``M_TRIM_THRESHOLD``)."""

_M_TRIM_THRESHOLD = -1            # glibc's <malloc.h>
_M_MMAP_THRESHOLD = -3            # glibc's <malloc.h>
_ENVIRONMENT = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_")
_state = {"done": False, "set": False}


def keep_freed_memory() -> bool:
    """Set glibc malloc's mmap and trim thresholds (module docstring) the first time it is
    called in a process; True when they are set (by this call or an earlier one)."""
    if _state["done"]:
        return _state["set"]
    _state["done"] = True
    if not _glibc() or any(name in os.environ for name in _ENVIRONMENT) \
            or "malloc." in os.environ.get("GLIBC_TUNABLES", ""):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    _state["set"] = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(
        mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
    return _state["set"]


def _glibc() -> bool:
    try:
        return os.confstr("CS_GNU_LIBC_VERSION").startswith("glibc")
    except (AttributeError, ValueError, OSError):
        return False
