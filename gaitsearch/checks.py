"""Input checks shared by every public function: one message style, no silent NaN.

A value of the wrong type raises :class:`WrongType`, which is both a ``TypeError`` and a
``ValueError`` (callers may catch either); a value of the right type but out of range raises
``ValueError``.  Each message names the parameter and the value.
"""
from __future__ import annotations

import math
import numbers

import numpy as np


class WrongType(TypeError, ValueError):
    """A parameter of the wrong type (a string for a number, a float for an integer...)."""


def real_number(name, value) -> float:
    """``value`` as a float; WrongType for booleans and non-numbers."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise WrongType(f"{name} must be a real number, got {value!r}")
    return float(value)


def positive_number(name, value, upper=None) -> float:
    """A finite float > 0 (and < ``upper`` if given)."""
    v = real_number(name, value)
    if not math.isfinite(v) or v <= 0 or (upper is not None and v >= upper):
        bound = f" and < {upper}" if upper is not None else ""
        raise ValueError(f"{name} must be a finite number > 0{bound}, got {value!r}")
    return v


def nonnegative_lam(lam) -> float:
    """lambda of eq. const_06: a finite float >= 0."""
    v = real_number("lam", lam)
    if not math.isfinite(v) or v < 0:
        raise ValueError(f"lam must be finite and >= 0, got {lam!r}")
    return v


def integer(name, value, minimum) -> int:
    """An integer >= ``minimum`` (numpy integers accepted, booleans and floats refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise WrongType(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)
