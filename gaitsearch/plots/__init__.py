"""Figures and movies of controls and gaits.

* :mod:`~gaitsearch.plots.fields`: space-time maps, snapshots and wave measures of a control,
  and the one style of the package's figures (:func:`style`: math text for symbols, a colorbar
  on every map, time in periods ``t/T`` across, the body coordinate ``y`` up);
* :mod:`~gaitsearch.plots.frames`: what a movie's frame shows (density at points graded
  towards the edges, actuation, velocity, position; the continuum optimum at one lambda),
  computed apart from the drawing;
* :mod:`~gaitsearch.plots.movies`: :func:`animate` (one gait in motion) and
  :func:`animate_lambda` (the optimum as lambda grows), as GIF or MP4;
* :mod:`~gaitsearch.plots.headline`: P2*(lambda) against the ansatz and the asymptotic laws.

Examples
--------
>>> import gaitsearch as gs
>>> from gaitsearch import plots
>>> fig = plots.overview(gs.limits.travelling_wave(), title="the travelling wave")
>>> len(fig.axes)                    # the map of s1, its colorbar, the wave measures
3
"""
from gaitsearch.plots.fields import (FIELD_LABELS, STYLE, overview, panel_labels, snapshot,
                                     space_time, style, tex_number, wave_measures)
from gaitsearch.plots.frames import (GaitFrames, LambdaFrame, gait_frames, lambda_frames,
                                     position)
from gaitsearch.plots.headline import HEADLINE_TABLES, headline, headline_tables
from gaitsearch.plots.movies import (DEFAULT_LAMBDAS, MovieFormatError, animate,
                                     animate_lambda, check_movie_path)

__all__ = ["FIELD_LABELS", "STYLE", "style", "tex_number", "panel_labels", "space_time",
           "snapshot", "wave_measures", "overview", "GaitFrames", "LambdaFrame", "gait_frames",
           "lambda_frames", "position", "animate", "animate_lambda", "MovieFormatError",
           "check_movie_path", "DEFAULT_LAMBDAS", "headline", "headline_tables",
           "HEADLINE_TABLES"]
