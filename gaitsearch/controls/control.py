"""Space-time controls s1(y, t), u1(y, t): a coefficient vector in a :class:`Basis`.

Conventions: a mode ``(field, k, time, l, space, coef)`` adds
``coef * time(omega*k*t) * space(2*pi*l*y)`` to ``field``; sampled fields have shape (Nt, Ny) on
``t_n = n*T/Nt``, ``y_j = -1/2 + j/Ny``; both controls are T-periodic with zero time mean.
"""
from __future__ import annotations

import math
from functools import cached_property

import numpy as np

from gaitsearch.checks import coefficients as check_coefficients
from gaitsearch.controls import modetable, symmetry
from gaitsearch.controls.basis import FIELDS, Basis
from gaitsearch.controls.modetable import FORMAT, ModeTableError, mode_row  # noqa: F401


def _check_grid_array(name, a, shape=None):
    a = np.asarray(a, dtype=float)
    if a.ndim != 2:
        raise ValueError(f"{name} must be a 2-D array of shape (Nt, Ny), got shape {a.shape}")
    if shape is not None and a.shape != shape:
        raise ValueError(f"{name} has shape {a.shape}, expected {shape} like the other field")
    if a.shape[0] < 3 or a.shape[1] < 3:
        raise ValueError(f"{name} needs at least 3 samples in t and y, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite samples")
    return a


class Control:
    """A control ``(s1, u1)`` given by its coefficients in ``basis`` (basis order).

    Parameters
    ----------
    basis : Basis
    coeffs : array_like, shape (basis.size,)

    Examples
    --------
    >>> import numpy as np, gaitsearch as gs
    >>> a = np.sqrt(2) / (2 * np.pi)        # s1 = a sin(omega t - 2 pi y)
    >>> tw = gs.Control.from_modes([("s", 1, "sin", 1, "cos", a), ("s", 1, "cos", 1, "sin", -a)],
    ...                            omega=4 * np.pi**2)
    """

    def __init__(self, basis: Basis, coeffs):
        if not isinstance(basis, Basis):
            raise TypeError(f"basis must be a gaitsearch.Basis, got {type(basis).__name__}")
        check_coefficients("coeffs", coeffs)
        x = np.array(coeffs, dtype=float)
        if x.shape != (basis.size,):
            raise ValueError(f"coeffs must have shape ({basis.size},) for {basis.describe()}, "
                             f"got {x.shape}")
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            raise ValueError(f"coeffs contain NaN or infinite values at positions {bad.tolist()}")
        x.setflags(write=False)
        self.basis = basis
        self.coeffs = x

    # --- construction -------------------------------------------------------------------
    @classmethod
    def from_modes(cls, rows, omega):
        """Control from rows ``(field, k, time, l, space, coef)``; repeated modes add up.

        The basis is the smallest one holding the rows (L = max l, K = max k, fields present;
        u_mean if a uniform chemical mode appears).  A uniform ``s`` mode (l = 0) changes no
        output (only d_y s and w1 - s1 enter the model) and is dropped.
        """
        parsed = [r for r in (mode_row(i, row) for i, row in enumerate(rows))
                  if not (r[0] == "s" and r[3] == 0)]
        if not parsed:
            raise ValueError("no (non-uniform-s) modes given: the control would be empty")
        fields = "".join(f for f in FIELDS if any(r[0] == f for r in parsed))
        u_mean = any(r[0] == "u" and r[3] == 0 for r in parsed)
        L = max(r[3] for r in parsed)
        basis = Basis(L=max(L, 1), K=max(r[1] for r in parsed), omega=omega, u_mean=u_mean,
                      fields=fields)
        x = np.zeros(basis.size)
        for field, k, time, l, space, coef in parsed:
            x[basis.index(field, k, time, l, space)] += coef
        return cls(basis, x)

    @classmethod
    def from_fields(cls, s=None, u=None, T=1.0):
        """The trigonometric interpolant of sampled fields of shape (Nt, Ny).

        Samples are on ``t_n = n*T/Nt``, ``y_j = -1/2 + j/Ny``.  The basis holds every mode the
        grid resolves (K = Nt//2, L = Ny//2; Nyquist modes as cosines).  A field with a nonzero
        time mean is refused (controls have zero time mean, eq. (17)).  A uniform
        time-periodic u switches on ``u_mean`` (an extension, labelled as such); the spatial
        mean of s changes nothing and is dropped.
        """
        if s is None and u is None:
            raise ValueError("give at least one of s and u")
        T = float(T)
        if not (math.isfinite(T) and T > 0):
            raise ValueError(f"T must be a positive finite period, got {T!r}")
        s = None if s is None else _check_grid_array("s", s)
        u = None if u is None else _check_grid_array("u", u, None if s is None else s.shape)
        Nt, Ny = (s if s is not None else u).shape
        fields = ("s" if s is not None else "") + ("u" if u is not None else "")
        spectra = {}
        for name, a in (("s", s), ("u", u)):
            if a is None:
                continue
            X = np.fft.fft2(a) / a.size
            scale = max(np.abs(a).max(), np.finfo(float).tiny)
            if np.abs(X[0]).max() > 1e-12 * scale:
                raise ValueError(f"{name} has a nonzero time mean (controls must have zero time "
                                 "mean, eq. (17)): subtract field.mean(axis=0) first")
            spectra[name] = _dft_to_amplitudes(X)
        u_mean = "u" in spectra and bool(
            np.abs(spectra["u"][:, Ny // 2]).max() > 1e-13 * max(np.abs(u).max(), 1e-300))
        basis = Basis(L=max(Ny // 2, 1), K=Nt // 2, omega=2 * math.pi / T, u_mean=u_mean,
                      fields=fields)
        x = np.zeros(basis.size)
        f, k, tm, l, sp = basis.index_arrays
        for i in range(basis.size):
            A = spectra[FIELDS[f[i]]][k[i] - 1]
            c = Ny // 2  # position of l = 0
            if l[i] == 0:
                x[i] = A[c].real if tm[i] == 0 else -A[c].imag
                continue
            Ap, Am = A[c + l[i]], A[c - l[i]]
            x[i] = [[(Ap + Am).real, (Am - Ap).imag], [-(Ap + Am).imag, (Am - Ap).real]][tm[i]][sp[i]]
        return cls(basis, x)

    @classmethod
    def from_function(cls, s_fn=None, u_fn=None, omega=None, Nt=64, Ny=64):
        """Sample ``s_fn(t, y)`` and ``u_fn(t, y)`` (numpy-vectorised) on an (Nt, Ny) grid of one
        period ``2*pi/omega`` and return the trigonometric interpolant (see :meth:`from_fields`)."""
        if omega is None:
            raise ValueError("omega is required")
        omega = float(omega)
        if not (math.isfinite(omega) and omega > 0):
            raise ValueError(f"omega must be positive and finite, got {omega!r}")
        T = 2 * math.pi / omega
        t, y = grid(Nt, Ny, T)
        tt, yy = np.meshgrid(t, y, indexing="ij")
        s = None if s_fn is None else np.broadcast_to(s_fn(tt, yy), tt.shape)
        u = None if u_fn is None else np.broadcast_to(u_fn(tt, yy), tt.shape)
        return cls.from_fields(s, u, T)

    # --- views ----------------------------------------------------------------------------
    @property
    def omega(self) -> float:
        return self.basis.omega

    @property
    def period(self) -> float:
        return self.basis.period

    @cached_property
    def spectrum(self):
        """Complex amplitudes, shape (2, K, 2L+1): see :attr:`Basis.synthesis`."""
        b = self.basis
        A = (b.synthesis_sparse @ self.coeffs).reshape(2, b.K, 2 * b.L + 1)
        A.setflags(write=False)
        return A

    def fields(self, t, y):
        """Values ``(s1, u1)`` on the tensor grid of 1-D arrays t and y, shape (len(t), len(y))."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        y = np.atleast_1d(np.asarray(y, dtype=float))
        L, K = self.basis.L, self.basis.K
        et = np.exp(1j * self.omega * np.outer(t, np.arange(1, K + 1)))          # (nt, K)
        ey = np.exp(2j * np.pi * np.outer(np.arange(-L, L + 1), y))            # (2L+1, ny)
        return tuple(np.real(et @ self.spectrum[f] @ ey) for f in range(2))

    def sample(self, Nt, Ny):
        """``(s1, u1)`` on the standard grid ``t_n = n*T/Nt``, ``y_j = -1/2 + j/Ny``."""
        return self.fields(*grid(Nt, Ny, self.period))

    def to_modes(self):
        """Rows ``(field, k, time, l, space, coef)`` of the nonzero coefficients."""
        return [(*row, float(c)) for row, c in zip(self.basis._table, self.coeffs) if c != 0.0]

    # --- transformations ------------------------------------------------------------------
    def scaled(self, a):
        return Control(self.basis, a * self.coeffs)

    def time_shifted(self, tau):
        """The control ``(s1, u1)(y, t + tau)``: same cost and performance (time invariance,
        :mod:`gaitsearch.controls.symmetry`)."""
        return Control(self.basis, symmetry.time_shift(self.basis, self.coeffs, tau))

    def reflected(self):
        """The mirror control ``(s1, u1)(-y, t)``: it moves the other way (P2 -> -P2)."""
        return Control(self.basis, symmetry.reflect(self.basis, self.coeffs))

    def in_basis(self, basis: Basis):
        """The same control written in a larger ``basis`` (ValueError if it does not fit)."""
        if not math.isclose(basis.omega, self.omega, rel_tol=1e-14):
            raise ValueError(f"omega differs: {basis.omega} vs {self.omega}")
        where = []          # positions first: a basis over the memory budget is refused at once
        for row, c in zip(self.basis._table, self.coeffs):
            try:
                where.append((basis.index(*row), c))
            except KeyError:
                if c != 0.0:
                    raise ValueError(f"mode {row} is not in {basis.describe()}") from None
        x = np.zeros(basis.size)
        for i, c in where:
            x[i] = c
        return Control(basis, x)

    def __eq__(self, other):
        return (isinstance(other, Control) and other.basis == self.basis
                and np.array_equal(other.coeffs, self.coeffs))

    __hash__ = None

    def __repr__(self):
        return f"Control({self.basis.describe()}, {np.count_nonzero(self.coeffs)} nonzero coefficients)"

    # --- files ----------------------------------------------------------------------------
    def save(self, path, metadata=None):
        """Write a mode table (:mod:`gaitsearch.controls.modetable`): JSON, or by a ``.csv``
        suffix a CSV that ``pandas.read_csv`` reads plus a ``.meta.json`` sidecar; the nonzero
        modes only, round-tripping exactly.

        ``metadata``: a JSON-able dict stored with the table (e.g. lambda, cost, amplitude and
        provenance of a gait); read it back with :meth:`load_with_metadata`.
        """
        if metadata is not None and not isinstance(metadata, dict):
            raise TypeError(f"metadata must be a dict, got {type(metadata).__name__}")
        rows = [[*row, float(c)] for row, c in zip(self.basis._table, self.coeffs) if c != 0.0]
        return modetable.write(path, self.basis.to_dict(), rows, metadata)

    @classmethod
    def load(cls, path):
        """Read a mode table (written by :meth:`save`, or hand-written: see
        :mod:`gaitsearch.controls.modetable`); :class:`ModeTableError` names what is wrong."""
        return cls.load_with_metadata(path)[0]

    @classmethod
    def load_with_metadata(cls, path):
        """``(control, metadata)`` from a mode table (metadata ``{}`` if it holds none)."""
        table = modetable.read(path)
        if table["basis"] is None:
            try:
                return cls.from_modes(table["rows"], table["omega"]), table["metadata"]
            except ValueError as e:
                raise ModeTableError(f"{path}: {e}") from None
        try:
            basis = Basis.from_dict(table["basis"])
        except (ValueError, TypeError) as e:
            raise ModeTableError(f"{path}: basis: {e}") from None
        x = np.zeros(basis.size)
        for i, (f, k, tm, l, sp, c) in enumerate(table["rows"]):
            try:
                x[basis.index(f, k, tm, l, sp)] += c
            except KeyError:
                raise ModeTableError(f"{path}: mode row {i + 1} {(f, k, tm, l, sp)} is not in "
                                     f"the table's basis {basis.describe()}") from None
        return cls(basis, x), table["metadata"]


def grid(Nt, Ny, T):
    """The standard sample points ``t_n = n*T/Nt``, ``y_j = -1/2 + j/Ny``."""
    for name, n in (("Nt", Nt), ("Ny", Ny)):
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f"{name} must be a positive integer, got {n!r}")
    return np.arange(Nt) * (T / Nt), -0.5 + np.arange(Ny) / Ny


def _dft_to_amplitudes(X):
    """From a 2-D DFT ``X = fft2(a)/a.size`` of samples on the standard grid to the complex
    amplitudes ``A[k-1, l + Ny//2]`` (k = 1..Nt//2, l = -Ny//2..Ny//2) of the trigonometric
    interpolant ``a = Re sum_k e^{i k omega t} sum_l A e^{2 pi i l y}``.

    The grid starts at y = -1/2, so the DFT coefficient of mode l carries a factor (-1)**l.
    Positive time frequencies are doubled (their negative partners are the conjugates), except
    the time Nyquist frequency of an even Nt; a space Nyquist mode is split evenly between +l and
    -l, which makes it a pure cosine, as is the time Nyquist row.
    """
    Nt, Ny = X.shape
    ls = np.rint(np.fft.fftfreq(Ny) * Ny).astype(int)
    X = X * np.where(ls % 2 == 0, 1.0, -1.0)[None, :]
    Kmax, Lmax = Nt // 2, Ny // 2
    A = np.zeros((Kmax, 2 * Lmax + 1), dtype=complex)
    for k in range(1, Kmax + 1):
        factor = 1.0 if (Nt % 2 == 0 and k == Nt // 2) else 2.0
        for j, l in enumerate(ls):
            if Ny % 2 == 0 and abs(l) == Lmax:
                A[k - 1, Lmax + Lmax] += factor * X[k, j] / 2
                A[k - 1, Lmax - Lmax] += factor * X[k, j] / 2
            else:
                A[k - 1, Lmax + l] += factor * X[k, j]
    return A
