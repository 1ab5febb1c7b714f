"""The answer paragraph of README.md (the block between its "answer" markers)."""
from __future__ import annotations

from _lib import load

PAGE = "README.md"
BLOCK = "answer"


def values(data):
    return load("answer").values(data)
