"""Input checks shared by every public function: one message style, no silent NaN.

A value of the wrong type raises :class:`WrongType`, which is both a ``TypeError`` and a
``ValueError`` (callers may catch either); a value of the right type but out of range raises
``ValueError``.  Each message names the parameter and the value.
"""
from __future__ import annotations

import math
import numbers
import warnings

import numpy as np

from gaitsearch.diagnostics import SearchStoppedEarly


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
    """lambda of eq. (16): a finite float >= 0."""
    v = real_number("lam", lam)
    if not math.isfinite(v) or v < 0:
        raise ValueError(f"lam must be finite and >= 0, got {lam!r}")
    return v


def integer(name, value, minimum, maximum=None, why="") -> int:
    """An integer >= ``minimum`` (and <= ``maximum``, ``why`` saying what is beyond it; numpy
    integers accepted, booleans and floats refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise WrongType(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be <= {maximum}{' (' + why + ')' if why else ''}, "
                         f"got {value}")
    return int(value)


#: largest coefficient magnitude accepted in a control.  P2, C2 and the amplitude are quadratic
#: in the coefficients (eqs. (23), (27)), with form entries that grow like lam and (2 pi L)^4;
#: below 1e100 the squares (1e200) leave about 1e108 of headroom before double precision
#: overflows, so any real basis and lambda stay finite.  Larger values gave P2 = NaN silently.
COEFF_LIMIT = 1e100
#: largest actuation amplitude eps of the full model: r = exp(w - s) is formed from eps s1, and
#: beyond this exp overflows double precision for controls of amplitude ~1 (eps = 1e200 gave an
#: OverflowError naming nothing).  The paper's breakdown study stays below eps = 10.
EPS_LIMIT = 1e3


def count(name, value, minimum=1) -> int:
    """An integer count >= ``minimum``; a float with an integral value (``1e8``) is accepted,
    NaN, infinities, fractions and booleans are not."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise WrongType(f"{name} must be an integer >= {minimum}, got {value!r}")
    if not (math.isfinite(value) and value == int(value)):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    return int(value)


def seed(value) -> int:
    """A random seed: an integer >= 0 (the entropy of a numpy SeedSequence)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise WrongType(f"seed must be an integer >= 0, got {value!r}")
    if value < 0:
        raise ValueError(f"seed must be an integer >= 0, got {value}")
    return int(value)


def coefficients(name, values) -> None:
    """Refuse coefficients that are not real numbers, not finite, or above
    :data:`COEFF_LIMIT` in magnitude (the message names the positions)."""
    try:
        x = np.asarray(values)
    except (TypeError, ValueError) as e:
        raise WrongType(f"{name} must be an array of real numbers: {e}") from None
    if np.iscomplexobj(x):
        bad = np.flatnonzero(np.imag(x).ravel() != 0)
        if bad.size:
            raise WrongType(f"{name} must be real, got complex values at positions "
                            f"{bad.tolist()[:10]}")
        x = np.real(x)
    if x.dtype == object or x.dtype.kind not in "biuf":
        raise WrongType(f"{name} must be an array of real numbers, got dtype {x.dtype}")
    x = x.astype(float, copy=False).ravel()
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise ValueError(f"{name} contain NaN or infinite values at positions "
                         f"{bad.tolist()[:10]}")
    bad = np.flatnonzero(np.abs(x) > COEFF_LIMIT)
    if bad.size:
        raise ValueError(f"{name} must have magnitude <= {COEFF_LIMIT:g} (the "
                         f"quadratic outputs would overflow), got {float(x[bad[0]])!r} at "
                         f"positions {bad.tolist()[:10]}")


def finite_outputs(ev, ctrl, lam):
    """``ev`` (an :class:`~gaitsearch.weak.evaluation.Evaluation`) if P2, C2_mech, C2_chem and
    the amplitude are finite; else ValueError naming the inputs that overflowed."""
    values = {k: getattr(ev, k) for k in ("P2", "C2_mech", "C2_chem", "amplitude")}
    bad = {k: v for k, v in values.items() if not np.isfinite(v)}
    if bad:
        which = ", ".join(f"{k} = {v}" for k, v in bad.items())
        raise ValueError(f"the evaluation overflowed ({which}) for coeffs of max |c| = "
                         f"{np.max(np.abs(ctrl.coeffs)):.3g} at lam = {lam!r}: scale the control "
                         "down (the outputs are quadratic in it)")
    return ev


def actuation_amplitude(eps) -> float:
    """eps of the full model (eq. (12)): a finite number in (0, :data:`EPS_LIMIT`)."""
    return positive_number("eps (the actuation amplitude)", eps, upper=EPS_LIMIT)


def budget_used(n_evaluations, n_samples, strategy) -> None:
    """Warn (:class:`~gaitsearch.diagnostics.SearchStoppedEarly`, a RuntimeWarning, with the
    numbers) when a search stopped before spending its budget of ``n_samples`` evaluations,
    e.g. the default strategy once every start stalled."""
    if n_evaluations < n_samples:
        warnings.warn(f"random_search stopped early: {n_evaluations} of n_samples = {n_samples} "
                      f"evaluations (strategy {strategy!r} ended when every start had stalled; "
                      "see table.attrs['n_evaluations'])", SearchStoppedEarly, stacklevel=4)
