"""Randomized search of richer control spaces: samplers, the constraint set, the strategies and
the driver :func:`random_search`."""
from gaitsearch.search.driver import DEFAULT_STRATEGY, STRATEGIES, gaits, random_search, save_gaits, wave_measures

__all__ = ["DEFAULT_STRATEGY", "STRATEGIES", "gaits", "random_search", "save_gaits", "wave_measures"]

from gaitsearch._lazy import submodules as _submodules  # noqa: E402

__getattr__ = _submodules(__name__)
