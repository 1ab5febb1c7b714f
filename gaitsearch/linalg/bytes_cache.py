"""A least-recently-used cache bounded in bytes (for the quadratic forms of a few lambdas).

``functools.lru_cache(maxsize=8)`` bounds the number of entries, not their size: at L = 2000 one
entry of the forms is several GB.  :class:`BytesLRU` evicts the least recently used entries until
the arrays it holds fit its byte budget, and does not keep an entry larger than the budget.
"""
from __future__ import annotations

import os
import threading
from collections import OrderedDict

import numpy as np

BUDGET_ENV = "GAITSEARCH_FORMS_CACHE"
DEFAULT_BUDGET = 256 * 2**20    # bytes held when BUDGET_ENV is unset: a user choice (memory)


def nbytes(value) -> int:
    """Bytes of the numpy arrays in ``value`` (an array, an object with ``nbytes`` such as a
    :class:`~gaitsearch.linalg.blockdiag.BlockDiag`, or a tuple of them; other items: 0)."""
    if isinstance(value, np.ndarray) or hasattr(value, "nbytes"):
        return int(value.nbytes)
    if isinstance(value, (tuple, list)):
        return sum(nbytes(v) for v in value)
    return 0


class BytesLRU:
    """Mapping of recent keys to arrays, holding at most ``budget`` bytes of arrays.

    ``budget`` defaults to ``GAITSEARCH_FORMS_CACHE`` (bytes) or 256 MB."""

    def __init__(self, budget: int | None = None):
        if budget is None:
            budget = int(float(os.environ.get(BUDGET_ENV, DEFAULT_BUDGET)))
        if budget < 0:
            raise ValueError(f"the cache budget must be >= 0 bytes, got {budget}")
        self.budget = int(budget)
        self._items: OrderedDict = OrderedDict()
        self._lock = threading.Lock()

    @property
    def held(self) -> int:
        """Bytes of arrays held now (never more than the budget)."""
        return sum(size for _, size in self._items.values())

    def __len__(self) -> int:
        return len(self._items)

    def get(self, key):
        """The value stored under ``key`` (now the most recent), or None."""
        with self._lock:
            item = self._items.get(key)
            if item is None:
                return None
            self._items.move_to_end(key)
            return item[0]

    def put(self, key, value) -> None:
        """Store ``value``, evicting the least recent entries to stay within the budget; a value
        larger than the whole budget is not stored."""
        size = nbytes(value)
        with self._lock:
            self._items.pop(key, None)
            if size > self.budget:
                return
            while self._items and self.held + size > self.budget:
                self._items.popitem(last=False)
            self._items[key] = (value, size)

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
