"""The ``explore`` command: the explorer page (:mod:`gaitsearch.explore`), with the user's gaits."""
from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

from gaitsearch.cli.common import UsageError, _print_json, log
from gaitsearch.cli.movies import _animated_control

__all__ = ["_cmd_explore"]


def _cmd_explore(args):
    from gaitsearch import explore
    from gaitsearch.explore.page import missing_plotly_message

    try:
        import plotly  # noqa: F401 - only to say how to install it before any work
    except ImportError:
        raise UsageError(missing_plotly_message()) from None
    out = Path(args.out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise UsageError(f"--out {str(out)!r} must end in .html")
    if not out.parent.is_dir():
        raise UsageError(f"--out {str(out)!r}: folder {str(out.parent)!r} does not exist")
    table = _table(explore, args.table)
    gaits = [_gait(explore, path) for path in args.gaits]
    path = explore.write_page(out, table, gaits)
    size = path.stat().st_size
    log.info("explore: wrote %s (%.1f MB, %d lambdas, %d gaits of yours)", path, size / 1e6,
             len(table.rows), len(gaits))
    _print_json({"out": str(path), "bytes": size, "lambdas": len(table.rows),
                 "gaits": [{"file": g.name, "lam": g.lam, "P2": g.values["P2"],
                            "C2": g.values["C2"], "P2_optimum": g.optimum.P2} for g in gaits]})
    return 0


def _table(explore, folder):
    """The table of ``--table DIR``, else the packaged one, else computed (progress bar)."""
    if folder is not None:
        return explore.read_table(folder)
    table = explore.packaged_table()
    if table is not None:
        return table
    from gaitsearch.asymptotics.edge_layer import leading_constant

    log.info("explore: the package's table is missing; computing the continuum optimum at "
             "%d lambdas", len(explore.explorer_lambdas()))
    return explore.tabulate(asymptote_c=leading_constant()["c"])


def _gait(explore, path):
    """A user's gait file as a :class:`gaitsearch.explore.GaitEntry` (UsageError if it does not
    load or has no lambda the page can show)."""
    from gaitsearch.optimization.continuum import LAM_MAX, continuum_optimum
    from gaitsearch.weak.evaluation import evaluate

    if not Path(path).is_file():
        raise UsageError(f"gait {path!r} is not a file")
    ctrl, lam, source = _animated_control(SimpleNamespace(control=str(path), lam=None))
    if lam > LAM_MAX:
        raise UsageError(f"gait {path!r}: lambda = {lam:g} ({source}) is above {LAM_MAX:g}, "
                         "where the page has no optimum to compare with")
    log.info("explore: gait %s at lambda = %g (%s)", path, lam, source)
    values = evaluate(ctrl, lam).as_dict()
    if not (values.get("C2", 0) > 0 and math.isfinite(values["P2"])):
        raise UsageError(f"gait {path!r}: its cost C2 = {values.get('C2')!r} is not positive "
                         "(a zero control?)")
    return explore.GaitEntry(name=Path(path).name, control=ctrl, lam=lam, values=values,
                             optimum=continuum_optimum(lam))
