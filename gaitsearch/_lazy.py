"""Submodules as attributes of their package, imported on first use.

A package whose ``__init__`` does not import all its submodules sets
``__getattr__ = submodules(__name__)``: then ``package.name`` imports ``package.name`` when it is
a submodule (``gs.weak.evaluation``, ``gs.controls.basis``), as an eager ``__init__`` would have
made it an attribute, and raises AttributeError otherwise.
"""
from __future__ import annotations

import importlib
import importlib.util


def submodules(package: str):
    """The module ``__getattr__`` of ``package`` (see the module docstring)."""
    def __getattr__(name):
        if not name.startswith("__"):
            try:
                found = importlib.util.find_spec(f"{package}.{name}") is not None
            except (ImportError, ValueError):
                found = False
            if found:
                return importlib.import_module(f"{package}.{name}")
        raise AttributeError(f"module {package!r} has no attribute {name!r}")
    return __getattr__
