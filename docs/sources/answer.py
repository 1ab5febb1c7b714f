"""The answer to the paper's open question, in a few sentences (the Results front page)."""
from __future__ import annotations

from _lib import load

PAGE = "results/index.md"


def values(data):
    """The numbers of the continuum, frequency, full-model and coupling pages that the answer
    quotes."""
    return {key: load(name).values(data)
            for key, name in (("cont", "continuum"), ("freq", "frequency"), ("full", "full_model"),
                              ("fmo", "full_model_optimum"), ("coup", "coupling"))}
