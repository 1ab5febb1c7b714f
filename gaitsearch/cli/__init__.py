"""The ``gaitsearch`` command line (also ``python -m gaitsearch``).

Subcommands
-----------
``evaluate CONTROL [--lam L] [--method spectral|fd] [--tol T]``
    Metrics of a control (a JSON or CSV mode table written by :meth:`Control.save`, or a named
    protocol: ``travelling_wave``, ``standing_wave``) as JSON on stdout, at ``--lam`` or else
    the lambda saved in the table (``lam_source`` says which).
``optimize --lam L [basis options] [--cost C] [--amplitude A] --out FILE``
    The certified optimum in a basis (:func:`gaitsearch.optimize`), written as a mode table
    with its lambda, cost, amplitude bound, result and provenance.  ``--segment-p P
    [--segment-mesh D0,...] [--rtol R]`` (basis options) takes the edge-resolving
    :class:`gaitsearch.SegmentBasis` instead and writes a segment gait file (JSON, read by
    ``evaluate``), ``--rtol`` refusing a basis that does not resolve lambda.
``continuum --lam L [--tol T] [--omega W] [--K K] [--cost C] [--amplitude A] --out FILE``
    The continuum optimum (:func:`gaitsearch.continuum_optimum`), written as a segment control
    (:meth:`gaitsearch.SegmentControl.save`, JSON) with its lambda, cost, amplitude bound,
    result (P2, error estimate, ...) and provenance; ``evaluate FILE`` reads it back.
``search --lam L [basis options] --n-samples N [--seed S] [--strategy NAME] [--keep N] --out DIR``
    A random search (:func:`gaitsearch.random_search`): its best distinct gaits (up to the
    symmetries, :func:`gaitsearch.controls.symmetry.distinct_gaits`) as mode tables
    ``DIR/gait_000.json``, ... (:func:`gaitsearch.search.driver.save_gaits`) and its table
    ``DIR/search.csv``.  An output of another request is refused.  With ``--segment-p`` the
    gaits are segment gait files.
``--phi PHI [--tau TAU]`` (optimize, continuum, search)
    Coupled actuation (:class:`gaitsearch.Coupling`): one drive a for both controls,
    ``s1 = cos(phi) a``, ``tau d_t u1 + u1 = sin(phi) a``; the optimum or search is over the
    coupled controls, and the gaits written are their (s1, u1) controls.
``sweep SPEC --out DIR [--workers N | --scheduler ADDRESS] [--quiet] [--dry-run]``
    A resumable sweep over the grid of a TOML spec (:func:`gaitsearch.sweep.sweep`).
``sweep --check DIR [SPEC]``
    Verify a sweep folder (checksums, gait files, manifest) and say what a run would rerun
    (:func:`gaitsearch.sweep.check`); changes nothing.
``animate CONTROL --out FILE [--lam L] [--eps E] [--model full|first-order] [--periods N]``
    A movie of a gait (:func:`gaitsearch.plots.animate`): CONTROL is a mode table, a segment
    control file, a named protocol, or ``continuum`` (the continuum optimum at ``--lam``);
    ``.gif`` (Pillow) or ``.mp4`` (ffmpeg, where installed) by the suffix of FILE.
``animate --lambda-sweep --out FILE [--lams L1,L2,...]``
    A movie of the continuum optimum as lambda grows (:func:`gaitsearch.plots.animate_lambda`).
``explore [GAIT ...] --out FILE.html [--table DIR]``
    One self-contained HTML page of the continuum optimum over lambda in [0, 1e12]
    (:mod:`gaitsearch.explore`; needs ``pip install 'gaitsearch[explore]'``), with the gait
    files given beside the optimum at their lambda; opens offline, ``FILE.html#lam=1e4`` picks
    a lambda.

The parser is :mod:`gaitsearch.cli.parser`, the commands :mod:`gaitsearch.cli.compute`
(evaluate, optimize, continuum, search), :mod:`gaitsearch.cli.sweeps` (sweep) and
:mod:`gaitsearch.cli.movies` (animate), :mod:`gaitsearch.cli.explore` (explore); what they share (errors, exit statuses, saving) is
:mod:`gaitsearch.cli.common`.  The experiments'
driver, ``python experiments/run_all.py``, lives beside the experiment scripts.

``gaitsearch --debug COMMAND ...`` shows the traceback of an error instead of one line.
``--force`` (optimize, continuum, search) replaces an existing output of another request.

Exit status: 0 on success; 1 when tasks failed (the rest ran), or when a computed result had to be saved elsewhere than asked
(the path is said); 1 also when ``sweep --check`` finds tasks to rerun; 2 for bad input (the message names the bad value) and for work over the
memory budget; 3 when a feature is missing from this version (e.g. no optimiser yet); 4 when
the environment refuses a write (full disk, read-only or unwritable folder); 5 when a result is
doubtful (:class:`gaitsearch.diagnostics.DoubtfulResult`: an error estimate large against the
value, a tolerance not met, a value at the round-off floor, a gait file whose coefficients no
longer give the P2 it records), said on stderr as ``gaitsearch COMMAND: doubtful: ...`` and
listed under ``"doubtful"`` in the JSON output, its files written all the same
(``--accept-doubtful`` makes the status 0; in ``sweep`` and ``animate`` a doubtful value of
a task or frame is an ordinary warning, and a sweep's task records it in the ``doubtful``
column of ``results.csv``); 128 + signal number when interrupted (130 for Ctrl-C, 143 for SIGTERM, 141 when the reader of the
output went away).
"""
from __future__ import annotations

import logging
import os
import sys

from gaitsearch import interrupts
from gaitsearch.cli.common import (ENVIRONMENT_ERRNOS, EXIT_DOUBTFUL, EXIT_ENVIRONMENT,
                                   EXIT_FAILED, EXIT_USAGE, CommandSignals, CommandWarnings,
                                   UsageError)
from gaitsearch.cli.compute import load_control, load_control_with_metadata
from gaitsearch.cli.parser import build_parser
from gaitsearch.memory import MemoryBudgetError
from gaitsearch.sweep import SpecError, StorageError, SweepFolderError

__all__ = ["main", "build_parser", "load_control", "load_control_with_metadata", "UsageError",
           "EXIT_FAILED", "EXIT_USAGE", "EXIT_ENVIRONMENT", "EXIT_DOUBTFUL"]


def main(argv=None) -> int:
    """Entry point of the ``gaitsearch`` command (through :func:`gaitsearch.__main__.run`);
    returns the exit status.

    Errors of input or environment (a bad value, a missing or unwritable file, a closed pipe)
    print one line naming the problem; ``--debug`` shows the traceback instead.  Without
    ``argv`` (the command line's own arguments) the status is announced as the process's
    (:func:`gaitsearch.interrupts.exit_status`: an interrupted LAPACK call does not delay the
    exit).
    """
    status = _command(argv)
    if argv is None:
        interrupts.exit_status(status)
    return status


def _command(argv) -> int:
    """:func:`main`'s work."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.debug else logging.INFO,
                        format="gaitsearch: %(message)s", stream=sys.stderr, force=True)
    prog = f"gaitsearch {args.command}"
    signals = CommandSignals()
    try:
        shown = CommandWarnings(prog, getattr(args, "quiet", False),
                                getattr(args, "accept_doubtful", True))   # sweep, animate
        with signals, interrupts.guarded(), shown:
            status = int(args.run(args) or 0)
            sys.stdout.flush()
        return EXIT_DOUBTFUL if status == 0 and shown.doubts else status
    except BrokenPipeError:
        # the reader went away (`gaitsearch ... | head`): stop quietly, like a shell tool
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + 13
    except KeyboardInterrupt as e:
        signum = int(getattr(e, "signum", None) or 2)
        if not getattr(e, "reported", False):       # a sweep says what it saved
            print(f"{prog}: interrupted", file=sys.stderr)
        return 128 + signum
    except Exception as e:                                      # noqa: BLE001 - see below
        if signals.raised is not None:   # the signal's Interrupted, turned into another error
            print(f"{prog}: interrupted", file=sys.stderr)
            return 128 + signals.raised
        if args.debug:
            raise
        return _report_error(prog, e)
    finally:
        if argv is not None:        # in-process call: give the caller its handlers back
            signals.restore()


def _report_error(prog, e) -> int:
    """One line for ``e`` on stderr and the exit status of its kind (module docstring)."""
    if isinstance(e, StorageError):
        print(f"{prog}: error: {e}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    if isinstance(e, MemoryBudgetError):
        print(f"{prog}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    if isinstance(e, (UsageError, SpecError, SweepFolderError, ValueError, FileNotFoundError,
                      ConnectionError)):
        print(f"{prog}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    if isinstance(e, OSError):
        where = f" ({e.filename})" if e.filename else ""
        print(f"{prog}: error: {e.strerror or e}{where}", file=sys.stderr)
        return EXIT_ENVIRONMENT if e.errno in ENVIRONMENT_ERRNOS else EXIT_FAILED
    print(f"{prog}: internal error: {type(e).__name__}: {e} (rerun with --debug for the "
          "traceback, and please report it)", file=sys.stderr)
    return EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
