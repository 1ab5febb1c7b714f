"""The Cholesky factorisation of a matrix in LAPACK's rectangular full packed storage (``dpftrf``),
called so that a signal stops the caller at once.

SciPy's wrapper (``scipy.linalg.lapack.dpftrf``) holds the interpreter for the whole
factorisation: O(m**3 / 3) operations, minutes at m = 24,000 on one core, during which no signal
handler can run.  Here the same LAPACK routine (SciPy's, through ``scipy.linalg.cython_lapack``) is
called through :mod:`ctypes`, which releases the interpreter, in the helper thread of
:func:`gaitsearch.interrupts.offload`: the main thread handles a signal within 50 ms.  Where
that route is not available, SciPy's wrapper is used.
"""
from __future__ import annotations

import ctypes

import numpy as np
import scipy.linalg.lapack as lapack

from gaitsearch import interrupts

__all__ = ["dpftrf"]


def _routine():
    """``dpftrf`` of SciPy's LAPACK as a ctypes function, or None."""
    try:
        from scipy.linalg import cython_lapack
        capsule = cython_lapack.__pyx_capi__["dpftrf"]
        get_name = ctypes.pythonapi.PyCapsule_GetName
        get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
        get_pointer = ctypes.pythonapi.PyCapsule_GetPointer
        get_pointer.restype, get_pointer.argtypes = ctypes.c_void_p, [ctypes.py_object,
                                                                       ctypes.c_char_p]
        address = get_pointer(capsule, get_name(capsule))
    except (ImportError, KeyError, AttributeError, ValueError):
        return None
    c_int_p = ctypes.POINTER(ctypes.c_int)
    kind = ctypes.CFUNCTYPE(None, ctypes.c_char_p, ctypes.c_char_p, c_int_p, ctypes.c_void_p,
                            c_int_p)
    return kind(address)


_DPFTRF = _routine()


def dpftrf(m: int, packed: np.ndarray) -> int:
    """Factorise in place the order-``m`` matrix held in ``packed`` (C-contiguous float64 of
    ``m (m + 1) / 2`` entries, TRANSR='N', UPLO='U'); returns LAPACK's ``info`` (0: positive
    definite)."""
    if _DPFTRF is None or not (packed.flags.c_contiguous and packed.dtype == np.float64):
        return int(lapack.dpftrf(m, packed.reshape(-1), transr="N", uplo="U",
                                 overwrite_a=1)[1])
    n, info = ctypes.c_int(m), ctypes.c_int(0)

    def factorise():        # holds ``packed``: an abandoned factorisation writes into live memory
        _DPFTRF(b"N", b"U", ctypes.byref(n), packed.ctypes.data, ctypes.byref(info))

    interrupts.offload(factorise)
    return int(info.value)
