"""Figures of controls and gaits: space-time maps, snapshots, wave measures, and the style.

Every function takes a :class:`~gaitsearch.controls.control.Control` or anything with a
``control`` attribute (a :class:`~gaitsearch.optimization.certified.Gait`), draws on ``ax`` (a
new figure if None) and returns the axes.  One style for all figures (:func:`style`): math text
for symbols, a colorbar on every map, time on the horizontal axis in periods ``t/T`` and the body
coordinate ``y`` on the vertical axis.

Examples
--------
>>> import gaitsearch as gs
>>> from gaitsearch import plots
>>> ax = plots.space_time(gs.limits.travelling_wave(), field="s")
>>> ax.get_xlabel()
'$t/T$'
"""
from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np

from gaitsearch.controls import waves
from gaitsearch.controls.control import Control

#: math-text names of the fields
FIELD_LABELS = {"s": r"$s_1$", "u": r"$u_1$", "w-s": r"$w_1 - s_1$"}
STYLE = {"axes.labelsize": 10, "axes.titlesize": 10, "legend.fontsize": 8,
         "xtick.labelsize": 8, "ytick.labelsize": 8, "figure.dpi": 110, "image.cmap": "RdBu_r",
         "axes.grid": False, "savefig.bbox": "tight"}


def style() -> None:
    """Apply the common style of gaitsearch figures to matplotlib's rcParams."""
    plt.rcParams.update(STYLE)


def tex_number(x) -> str:
    """``x`` for math text, three significant digits: ``0``, ``13.6``, ``10^{4}``,
    ``2 \\times 10^{5}``."""
    if x == 0:
        return "0"
    e = math.floor(math.log10(abs(x)))
    if -2 <= e <= 2:
        return f"{x:.3g}"
    m = round(x / 10.0**e, 2)
    if m >= 10:
        m, e = m / 10, e + 1
    return rf"10^{{{e}}}" if m == 1 else rf"{m:g} \times 10^{{{e}}}"


def panel_labels(axes, start: str = "a") -> None:
    """Label panels (a), (b), ... in their top-left corners, in order."""
    for i, ax in enumerate(axes):
        ax.text(-0.02, 1.02, f"({chr(ord(start) + i)})", transform=ax.transAxes,
                ha="right", va="bottom", fontweight="bold")


def _control(obj) -> Control:
    ctrl = getattr(obj, "control", obj)
    if not isinstance(ctrl, Control):
        raise TypeError(f"expected a gaitsearch Control or Gait, got {type(obj).__name__}")
    return ctrl


def _axes(ax, size=(4.2, 3.2)):
    if ax is None:
        _, ax = plt.subplots(figsize=size, layout="constrained")
    return ax


def space_time(obj, field: str = "s", ax=None, Nt: int = 128, Ny: int = 128,
               periods: float = 1.0, vmax=None, colorbar: bool = True):
    """Map of ``field`` ("s" or "u") over time (horizontal, in periods ``t/T``) and the body
    coordinate ``y`` (vertical), diverging colours symmetric about 0, with a colorbar."""
    if field not in ("s", "u"):
        raise ValueError(f"field must be 's' or 'u', got {field!r}")
    ctrl = _control(obj)
    ax = _axes(ax)
    t = np.linspace(0.0, periods * ctrl.period, int(Nt * periods) + 1)
    y = np.linspace(-0.5, 0.5, Ny + 1)
    values = ctrl.fields(t, y)[0 if field == "s" else 1]            # shape (len(t), len(y))
    if vmax is None:
        vmax = float(np.abs(values).max()) or 1.0
    image = ax.pcolormesh(t / ctrl.period, y, values.T, cmap=STYLE["image.cmap"], vmin=-vmax,
                          vmax=vmax, shading="gouraud", rasterized=True)
    ax.set_xlabel(r"$t/T$")
    ax.set_ylabel(r"$y$")
    if colorbar:
        ax.figure.colorbar(image, ax=ax, label=FIELD_LABELS[field])
    return ax


def snapshot(obj, t: float = 0.0, ax=None, Ny: int = 257):
    """``s1(y, t)`` and ``u1(y, t)`` against ``y`` at time ``t`` (in units of the period T)."""
    ctrl = _control(obj)
    ax = _axes(ax)
    y = np.linspace(-0.5, 0.5, Ny)
    s, u = ctrl.fields([t * ctrl.period], y)
    for name, values, style_ in (("s", s[0], "-"), ("u", u[0], "--")):
        if name in ctrl.basis.fields:
            ax.plot(y, values, style_, label=FIELD_LABELS[name])
    ax.axhline(0.0, color="0.7", lw=0.6)
    ax.set_xlabel(r"$y$")
    ax.set_title(rf"$t = {t:g}\,T$")
    ax.legend()
    return ax


def wave_measures(obj, ax=None):
    """Bars of the energy-weighted travelling fraction (1: travelling, 0: standing; signed:
    + towards +y) and of theta / (1 - 1/sqrt 2) (1: travelling) of each field present
    (:mod:`gaitsearch.controls.waves`)."""
    ctrl = _control(obj)
    ax = _axes(ax, (4.2, 2.8))
    names, fractions, thetas = [], [], []
    for field in ctrl.basis.fields:
        try:
            fractions.append(waves.travelling_fraction(ctrl, field, signed=True))
            thetas.append(waves.theta_weighted(ctrl, field) / (1 - 1 / np.sqrt(2)))
        except ValueError:                     # a zero field has no wave measure
            continue
        names.append(FIELD_LABELS[field])
    x = np.arange(len(names))
    ax.bar(x - 0.18, fractions, 0.36, label="signed travelling fraction")
    ax.bar(x + 0.18, thetas, 0.36, label=r"$\theta / (1 - 1/\sqrt{2})$")
    ax.set_xticks(x, names)
    ax.set_ylim(-1.05, 1.05)
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.legend(loc="lower left")
    return ax


def overview(obj, title: str | None = None):
    """A figure with the space-time maps of the fields present and the wave measures."""
    ctrl = _control(obj)
    fields = ctrl.basis.fields
    fig, axes = plt.subplots(1, len(fields) + 1, figsize=(4.0 * (len(fields) + 1), 3.2),
                             layout="constrained")
    for ax, field in zip(axes, fields):
        space_time(ctrl, field, ax=ax)
    wave_measures(ctrl, ax=axes[-1])
    if title:
        fig.suptitle(title)
    return fig
