"""Mode tables: a control's coefficients in a file, with the context it was made in.

A mode table lists modes ``(field, k, time, l, space, coef)`` (see :mod:`gaitsearch.controls.basis`):
``coef * time(omega*k*t) * space(2*pi*l*y)`` is added to ``field`` ("s" or "u").

JSON (``gait.json``), as :meth:`Control.save` writes it (one key, and one mode, per line; zero
modes left out)::

    {
     "format": "gaitsearch-modes",
     "version": 1,
     "basis": {"L": 1, "K": 1, "omega": 39.47841760435743, "u_mean": false, "fields": "su"},
     "metadata": {"lam": 100.0, "cost": 0.5, "amplitude": 1.0, "P2": 0.14, "provenance": {}},
     "columns": ["field", "k", "time", "l", "space", "coef"],
     "modes": [
      ["s", 1, "cos", 1, "cos", 0.1],
      ["u", 1, "sin", 1, "sin", -0.2]
     ]
    }

CSV (``gait.csv``): the columns ``field,k,time,l,space,coef``, one mode per row, which plain
``pandas.read_csv`` reads; the other keys (format, version, basis, metadata) go to a sidecar
``gait.meta.json`` beside it.

A hand-written table needs only the modes: a JSON object with ``"modes"`` (every other key
optional), or a CSV file with the six columns and no sidecar.  Without a ``basis``, the control's
basis is the smallest one holding the modes (:meth:`Control.from_modes`) at frequency
``omega`` (JSON key ``"omega"``, default the paper's 4 pi^2).  Unknown keys, a bad value or a bad
row are errors that name the key, the row and the value.
"""
from __future__ import annotations

import csv
import difflib
import json
import math
from pathlib import Path

from gaitsearch.controls.basis import FIELDS, OMEGA_PAPER, TRIG

FORMAT = "gaitsearch-modes"
VERSION = 1      # version of the mode-table file format (FORMAT); a reader refuses others
COLUMNS = ("field", "k", "time", "l", "space", "coef")
KEYS = ("format", "version", "basis", "omega", "metadata", "columns", "modes")


class ModeTableError(ValueError):
    """A mode table that cannot be read; the message names the file, key or row."""


def sidecar(path) -> Path:
    """The ``.meta.json`` beside a CSV mode table."""
    return Path(path).with_suffix(".meta.json")


def nearest(name, valid) -> str:
    """``" (did you mean 'x'?)"`` for the closest valid name, or ``""``."""
    close = difflib.get_close_matches(str(name), list(valid), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def mode_row(i, row, where="mode row"):
    """One validated mode ``(field, k, time, l, space, coef)`` (k, l ints; coef a finite float).

    Accepts numbers as numbers or text (CSV cells); ValueError naming the row and the value.
    """
    label = f"{where} {i}"
    try:
        field, k, time, l, space, coef = row
    except (TypeError, ValueError):
        raise ValueError(f"{label} must be (field, k, time, l, space, coef), got {row!r}") from None
    if field not in FIELDS:
        raise ValueError(f"{label}: field must be 's' or 'u', got {field!r}")
    if time not in TRIG or space not in TRIG:
        raise ValueError(f"{label}: time and space must be 'cos' or 'sin', got {time!r}, {space!r}")
    k = _whole(label, "k", k, 1, "(zero time mean)")
    l = _whole(label, "l", l, 0, "")
    if l == 0 and space == "sin":
        raise ValueError(f"{label}: l = 0 with space 'sin' is identically zero")
    if isinstance(coef, bool) or isinstance(coef, complex):
        raise ValueError(f"{label}: coef must be a real number, got {coef!r}")
    try:
        value = float(coef)
    except (TypeError, ValueError):
        raise ValueError(f"{label}: coef must be a real number, got {coef!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{label}: coef must be finite, got {coef!r}")
    return field, k, time, l, space, value


def _whole(label, name, value, minimum, why):
    if isinstance(value, str):
        text = value.strip()
        value = int(text) if text.lstrip("-").isdigit() else text
    if isinstance(value, bool) or not isinstance(value, (int, float)) or int(value) != value \
            or value < minimum:
        raise ValueError(f"{label}: {name} must be an integer >= {minimum} {why}".rstrip()
                         + f", got {value!r}")
    return int(value)


def write(path, basis: dict, rows, metadata=None) -> Path:
    """Write a mode table (JSON, or CSV + sidecar by the suffix of ``path``)."""
    path = Path(path)
    head = {"format": FORMAT, "version": VERSION, "basis": basis}
    if metadata is not None:
        head["metadata"] = metadata
    if path.suffix.lower() == ".csv":
        lines = [",".join(COLUMNS)] + [f"{f},{k},{tm},{l},{sp},{c!r}" for f, k, tm, l, sp, c in rows]
        path.write_text("\n".join(lines) + "\n")
        sidecar(path).write_text(_dumps(head, indent=1) + "\n")
        return path
    head["columns"] = list(COLUMNS)
    lines = ["{"] + [f" {json.dumps(k)}: {_dumps(v)}," for k, v in head.items()]
    lines += [' "modes": [', ",\n".join("  " + json.dumps(list(r)) for r in rows), " ]", "}"]
    path.write_text("\n".join(lines) + "\n")
    return path


def _dumps(obj, **kw):
    return json.dumps(obj, default=lambda o: o.item() if hasattr(o, "item") else str(o), **kw)


def read(path) -> dict:
    """Parse a mode table: ``{"basis": dict or None, "omega": float, "rows": [...],
    "metadata": dict}``; :class:`ModeTableError` naming the file and the problem."""
    path = Path(path)
    try:
        if path.suffix.lower() == ".csv":
            head = _read_json(sidecar(path)) if sidecar(path).exists() else {}
            head["modes"] = _read_csv_rows(path)
            rows_where = "CSV row"
        else:
            head = _read_json(path)
            rows_where = "mode row"
        return _check_head(head, rows_where)
    except ModeTableError:
        raise
    except ValueError as e:
        raise ModeTableError(f"{path}: {e}") from None


def _read_json(path):
    try:
        data = json.loads(Path(path).read_text())
    except json.JSONDecodeError as e:
        raise ModeTableError(f"{path}: not valid JSON ({e.msg} at line {e.lineno}, "
                             f"column {e.colno})") from None
    if not isinstance(data, dict):
        raise ModeTableError(f"{path}: a mode table must be a JSON object, got "
                             f"{type(data).__name__}")
    return data


def _read_csv_rows(path):
    with open(path, newline="") as f:
        reader = csv.reader(line for line in f if line.strip() and not line.startswith("#"))
        header = [h.strip() for h in next(reader, [])]
        if header != list(COLUMNS):
            missing = [c for c in COLUMNS if c not in header]
            extra = [c for c in header if c not in COLUMNS]
            raise ValueError(f"the columns must be {','.join(COLUMNS)}; got {','.join(header)!r}"
                             + (f" (missing {missing})" if missing else "")
                             + (f" (unknown {extra}{nearest(extra[0], COLUMNS)})" if extra else ""))
        return [[cell.strip() for cell in row] for row in reader]


def _check_head(head, rows_where):
    unknown = [k for k in head if k not in KEYS]
    if unknown:
        raise ValueError(f"unknown key {unknown[0]!r}{nearest(unknown[0], KEYS)}; "
                         f"a mode table holds {', '.join(KEYS)}")
    if head.get("format", FORMAT) != FORMAT:
        raise ValueError(f"format is {head['format']!r}, expected {FORMAT!r} (or leave it out)")
    if head.get("version", VERSION) != VERSION:
        raise ValueError(f"version {head['version']!r} is not supported (this reads {VERSION})")
    if "columns" in head and list(head["columns"]) != list(COLUMNS):
        raise ValueError(f"columns must be {list(COLUMNS)}, got {head['columns']!r}")
    if "modes" not in head:
        raise ValueError("no 'modes' in the mode table")
    modes = head["modes"]
    if not isinstance(modes, list):
        raise ValueError(f"'modes' must be a list of [field, k, time, l, space, coef] rows, "
                         f"got {type(modes).__name__}")
    rows = [mode_row(i + 1, r, rows_where) for i, r in enumerate(modes)]
    basis = head.get("basis")
    if basis is not None and not isinstance(basis, dict):
        raise ValueError(f"'basis' must be an object with L, K, omega, u_mean, fields; got {basis!r}")
    if basis is not None and "omega" in head:
        raise ValueError("give 'omega' or 'basis', not both (the basis holds omega)")
    omega = head.get("omega", OMEGA_PAPER)
    metadata = head.get("metadata", {})
    if not isinstance(metadata, dict):
        raise ValueError(f"'metadata' must be an object, got {metadata!r}")
    return {"basis": basis, "omega": omega, "rows": rows, "metadata": metadata}
