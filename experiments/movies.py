"""Movies of the crawler: optimal gaits in motion, and the optimum as lambda grows.

* ``movie_gait_lam0.gif``: the travelling-wave optimum at lambda = 0 (1/(4 pi)), full model at
  eps = 1: the density wave runs along the body, which creeps forward while it rocks;
* ``movie_gait_lam1e4.gif``: the continuum optimum at lambda = 1e4, full model at eps = 0.5: a
  standing pattern with dense edges, the body advancing in steps, once a period;
* ``movie_lambda.gif``: the continuum optimum from lambda = 0 to 1e12
  (:func:`gaitsearch.plots.animate_lambda`): the travelling wave, the dip, the crossover to
  the standing pattern, and its edge layer of width lambda^-1/2.

Quick: two periods at 12 frames a period, six lambdas (0, 1, 10, 100, 1e4, 1e6).  Full: three
periods at 24 frames, and :data:`gaitsearch.plots.DEFAULT_LAMBDAS` (0 and 29 lambdas from 1e-2
to 1e12).  Also ``movies.csv``: each movie's frames, P2 (``<V>/eps^2`` or P2*) and seconds.

Run: ``python experiments/movies.py`` (``GAITSEARCH_RESOLUTION=full`` for the full movies), or
one movie of any gait with ``python -m gaitsearch animate``.
"""
import time

import matplotlib

matplotlib.use("Agg")
import pandas as pd  # noqa: E402

import gaitsearch as gs  # noqa: E402
from _resolution import resolution  # noqa: E402
from gaitsearch import plots  # noqa: E402
from gaitsearch.provenance import output_dir, stamp  # noqa: E402

OUT = output_dir()


def main():
    full = resolution() == "full"
    periods, fpp = (3, 24) if full else (2, 12)
    lams = plots.DEFAULT_LAMBDAS if full else (0.0, 1.0, 10.0, 100.0, 1e4, 1e6)
    OUT.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, lam, eps in (("movie_gait_lam0.gif", 0.0, 1.0), ("movie_gait_lam1e4.gif", 1e4, 0.5)):
        t0 = time.perf_counter()
        gait = gs.continuum_optimum(lam)
        frames = plots.gait_frames(gait, lam, eps, periods=periods, frames_per_period=fpp)
        plots.animate(None, lam, OUT / name, frames=frames)
        rows.append(dict(movie=name, lam=lam, eps=eps, frames=frames.n_frames, P2=frames.P2,
                         seconds=time.perf_counter() - t0))
        print(f"{name}: {frames.n_frames} frames, <V>/eps^2 = {frames.P2:.5g}, "
              f"{rows[-1]['seconds']:.1f} s", flush=True)
    t0 = time.perf_counter()
    frames = plots.lambda_frames(lams)
    plots.animate_lambda(OUT / "movie_lambda.gif", frames=frames)
    rows.append(dict(movie="movie_lambda.gif", lam=float("nan"), eps=float("nan"),
                     frames=len(frames), P2=float("nan"), seconds=time.perf_counter() - t0))
    print(f"movie_lambda.gif: {len(frames)} lambdas, {rows[-1]['seconds']:.1f} s")
    stamp(pd.DataFrame(rows), OUT / "movies.csv", __file__, {"resolution": resolution()})


if __name__ == "__main__":
    main()
