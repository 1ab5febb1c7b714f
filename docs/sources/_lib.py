"""What the page sources share: the committed tables of data/, number formats, markdown tables.

A page source is a pair in this folder: ``NAME.md``, the page's text as a Jinja2 template, and
``NAME.py``, which defines ``PAGE`` (the output path under docs/) and ``values(data)`` (the
numbers, tables and figure names the template uses, computed from ``data``: a :class:`Data`).
``python docs/generate.py`` renders every source; nothing on a generated page is typed by hand.
"""
from __future__ import annotations

import json
import math
import re
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "data"


class Data:
    """The tables of ``data/`` (read once each), and which of them a page read."""

    def __init__(self, folder: Path = DATA):
        self.folder = Path(folder)
        self.read: set[str] = set()

    def __call__(self, name: str) -> pd.DataFrame:
        """``data/NAME.csv`` as a DataFrame (``name`` without the suffix)."""
        self.read.add(f"{name}.csv")
        return _csv(self.folder / f"{name}.csv")

    def meta(self, name: str) -> dict:
        """The provenance record ``data/NAME.meta.json`` beside a table."""
        return json.loads((self.folder / f"{name}.meta.json").read_text())

    def value(self, name: str, quantity: str) -> float:
        """One row of a two-column ``quantity,value`` summary table."""
        table = self(name)
        return float(table.set_index("quantity").loc[quantity, "value"])

    def figure(self, name: str) -> str:
        """The file name of ``data/NAME.png`` (which must exist), for an image link."""
        path = self.folder / f"{name}.png"
        if not path.is_file():
            raise FileNotFoundError(f"the page wants {path}, which is not there")
        self.read.add(path.name)
        return path.name


def load(name: str):
    """The page source module ``docs/sources/NAME.py``."""
    import importlib.util
    import sys

    key = f"docs_source_{name}"
    spec = importlib.util.spec_from_file_location(key, Path(__file__).parent / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[key] = mod
    spec.loader.exec_module(mod)
    return mod


@lru_cache(maxsize=None)
def _csv(path: Path) -> pd.DataFrame:
    return pd.read_csv(path)


def sig(x, n: int = 3) -> str:
    """``x`` to ``n`` significant digits, in plain notation between 1e-3 and 1e5, else as
    ``1.2e-05``-style scientific notation (without the padding zero of the exponent)."""
    x = float(x)
    if x == 0 or not math.isfinite(x):
        return "0" if x == 0 else str(x)
    if 1e-3 <= abs(x) < 1e5:
        digits = max(n - 1 - int(math.floor(math.log10(abs(x)))), 0)
        text = f"{round(x, digits):.{digits}f}"
        return text
    mant, exp = f"{x:.{n - 1}e}".split("e")
    return f"{mant}e{int(exp)}"


def sci(x, n: int = 2) -> str:
    """``x`` in scientific notation with ``n`` significant digits: ``1.4e-11`` (0 as ``0``)."""
    if float(x) == 0 or not math.isfinite(float(x)):
        return "0" if float(x) == 0 else str(float(x))
    if 0.01 <= abs(float(x)) < 1000:
        return sig(x, n)
    mant, exp = f"{float(x):.{n - 1}e}".split("e")
    return f"{mant}e{int(exp)}"


def pct(x, n: int = 3) -> str:
    """A fraction as a percentage to ``n`` significant digits: ``0.1324 -> 13.2%``."""
    return f"{sig(100 * float(x), n)}%"


def lam(x) -> str:
    """A value of lambda as the tables print it: 0, 0.01, 13.6, 1.27e4, 1e12."""
    x = float(x)
    if x == 0:
        return "0"
    if 1e-2 <= x < 1e3:
        return f"{x:.3g}"
    mant, exp = f"{x:.2e}".split("e")
    mant = mant.rstrip("0").rstrip(".")
    return f"{mant}e{int(exp)}"


def table(header, rows) -> str:
    """A markdown table from a header and rows of already formatted cells."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def nearest(df: pd.DataFrame, column: str, value: float) -> pd.Series:
    """The row whose ``column`` is closest to ``value`` (on a log scale for positive values)."""
    col = df[column].to_numpy(float)
    if value > 0 and (col > 0).all():
        i = int(np.argmin(np.abs(np.log(col / value))))
    else:
        i = int(np.argmin(np.abs(col - value)))
    return df.iloc[i]


def loglog_slope(x, y) -> float:
    """Least-squares slope of log|y| against log x."""
    return float(np.polyfit(np.log(np.asarray(x, float)), np.log(np.abs(np.asarray(y, float))),
                            1)[0])


def tex(text) -> str:
    """A formatted number for use inside math: ``1.2e-5 -> 1.2\\times10^{-5}``, ``1e12 -> 10^{12}``."""
    m = re.fullmatch(r"([-+]?[0-9.]+)e([-+]?[0-9]+)", str(text))
    if not m:
        return str(text)
    mant, exp = m.groups()
    power = f"10^{{{int(exp)}}}"
    return power if mant in ("1", "1.0") else f"{mant}\\times{power}"


def texlist(text) -> str:
    """A comma-separated list of formatted numbers for use inside math, each through :func:`tex`."""
    return ", ".join(tex(part.strip()) for part in str(text).split(","))


FILTERS = {"sig": sig, "sci": sci, "pct": pct, "lam": lam, "tex": tex, "texlist": texlist}
