"""The package's own warnings: one base category, and what each kind means.

* :class:`GaitsearchWarning`: the base of every warning the package issues; filter it to
  silence them all (``warnings.simplefilter("ignore", gaitsearch.diagnostics.GaitsearchWarning)``)
  or make them errors.
* :class:`SearchStoppedEarly`: a search ended before spending its budget of evaluations.
* :class:`~gaitsearch.kernel_cache.KernelCacheWarning`: the compiled-kernel cache was damaged
  (and repaired) or could not be written.

The command line prints each warning once, as one line ``gaitsearch COMMAND: warning: ...`` on
stderr (no Python source line), and ``--quiet`` silences them.
"""
from __future__ import annotations

__all__ = ["GaitsearchWarning", "SearchStoppedEarly"]


class GaitsearchWarning(UserWarning):
    """Base category of the warnings of gaitsearch."""


class SearchStoppedEarly(GaitsearchWarning, RuntimeWarning):
    """A search stopped before spending its budget (``n_samples`` evaluations)."""
