"""The ``animate`` command: a movie of a gait (:func:`gaitsearch.plots.animate`) or of the
continuum optimum across lambda (:func:`gaitsearch.plots.animate_lambda`)."""
from __future__ import annotations

from gaitsearch.checks import nonnegative_lam
from gaitsearch.cli.common import UsageError, _print_json, log
from gaitsearch.cli.compute import load_control_with_metadata
from gaitsearch.optimization.continuum import continuum_optimum
from gaitsearch.weak.segment.control import SegmentControl, is_segment_file

__all__ = ["_cmd_animate"]


def _cmd_animate(args):
    from gaitsearch import plots
    from gaitsearch.full_model import FullModelError

    plots.check_movie_path(args.out)
    if args.lambda_sweep:
        wrong = [f for f, on in (("CONTROL", args.control is not None),
                                 ("--lam", args.lam is not None),
                                 ("--model", args.model != "full"), ("--eps", args.eps != 0.5),
                                 ("--periods", args.periods != 3),
                                 ("--frames-per-period", args.frames_per_period != 24)) if on]
        if wrong:
            raise UsageError(f"{', '.join(wrong)}: options of a one-gait movie, not of "
                             "--lambda-sweep (which takes --lams, --fps, --dpi)")
        lams = args.lams or plots.DEFAULT_LAMBDAS
        path = plots.animate_lambda(args.out, lams, fps=args.fps or 3, dpi=args.dpi,
                                    progress=lambda lam: log.info("continuum optimum at "
                                                                  "lambda = %g", lam))
        _print_json({"out": str(path), "frames": len(lams), "lams": list(lams)})
        return 0
    if args.lams is not None:
        raise UsageError("--lams applies only with --lambda-sweep")
    if args.control is None:
        raise UsageError("name a CONTROL (a file, a named protocol or 'continuum'), or pass "
                         "--lambda-sweep")
    ctrl, lam, source = _animated_control(args)
    log.info("animate: lambda = %g (%s), eps = %g, %s model", lam, source, args.eps, args.model)
    try:
        frames = plots.gait_frames(ctrl, lam, args.eps, model=args.model, periods=args.periods,
                                   frames_per_period=args.frames_per_period)
    except FullModelError as e:
        raise UsageError(f"no periodic state of the full model to show ({e}); try a smaller "
                         "--eps, or --model first-order") from None
    path = plots.animate(None, lam, args.out, frames=frames, fps=args.fps or 12, dpi=args.dpi)
    _print_json({"out": str(path), "frames": frames.n_frames, "lam": lam, "lam_source": source,
                 "eps": args.eps, "model": args.model, "mean_V": frames.mean_V,
                 "mean_V_over_eps2": frames.P2, "travelling_fraction_s": frames.travelling})
    return 0


def _animated_control(args):
    """``(control, lambda, where lambda came from)`` for ``animate``."""
    if args.control == "continuum":
        if args.lam is None:
            raise UsageError("'continuum' needs --lam (the continuum optimum at that lambda)")
        log.info("animate: continuum optimum at lambda = %g", args.lam)
        return continuum_optimum(args.lam).control, args.lam, "--lam"
    if is_segment_file(args.control):
        try:
            ctrl = SegmentControl.load(args.control)
        except (ValueError, KeyError, TypeError, IndexError) as e:
            raise UsageError(f"control {args.control!r} is not a readable segment control: "
                             f"{e}") from None
        if args.lam is None:
            return ctrl, ctrl.lam, f"saved in {args.control}"
        return ctrl, args.lam, "--lam"
    ctrl, meta = load_control_with_metadata(args.control)
    if args.lam is not None:
        return ctrl, args.lam, "--lam"
    if "lam" in meta:
        try:
            return ctrl, nonnegative_lam(meta["lam"]), f"saved in {args.control}"
        except ValueError as e:
            raise UsageError(f"{args.control}: the saved {e}; pass --lam") from None
    return ctrl, 0.0, "default (the mode table records no lambda)"
