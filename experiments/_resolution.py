"""The resolution an experiment script runs at, from ``GAITSEARCH_RESOLUTION`` (set by
``python experiments/run_all.py``); a helper of the experiment scripts, not one of them."""
import os

RESOLUTION_ENV = "GAITSEARCH_RESOLUTION"
RESOLUTIONS = ("quick", "full")


def resolution(default: str = "quick") -> str:
    """The resolution an experiment script should run at: ``GAITSEARCH_RESOLUTION``.

    ``"quick"`` (the default of ``run_all.py``: every table and figure within minutes on two
    cores) or ``"full"`` (``run_all.py --full``: the resolution of the published tables).
    ValueError for any other value.

    Examples
    --------
    >>> from _resolution import resolution
    >>> n_samples = 100_000 if resolution() == "full" else 5_000   # doctest: +SKIP
    """
    value = os.environ.get(RESOLUTION_ENV, default).strip().lower()
    if value not in RESOLUTIONS:
        raise ValueError(f"{RESOLUTION_ENV} must be 'quick' or 'full', got {value!r}")
    return value
