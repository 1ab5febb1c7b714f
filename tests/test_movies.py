"""Movies of the crawler: the frames hold the physics they claim, the files hold the frames.

The frame data are checked against closed forms and against the independent route (the full
model's spectral elements against the spectral or spline first-order fields); the movies by
reading the written files back (frame count, size); the ``animate`` command by its output and
its one-line errors.
"""
from __future__ import annotations

import json
import math
import shutil
import subprocess

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402

import gaitsearch as gs  # noqa: E402
from gaitsearch import cli, plots  # noqa: E402
from gaitsearch.plots import movies  # noqa: E402

OMEGA = 4 * math.pi**2


def gif_frames(path):
    with Image.open(path) as im:
        return im.n_frames, im.size


# --------------------------------------------------------------------------------------------
# frame data
# --------------------------------------------------------------------------------------------
def test_position_integrates_a_periodic_velocity_exactly():
    T = 0.3
    w = 2 * math.pi / T
    n = np.arange(16)
    V = 0.7 + 0.4 * np.cos(w * n * T / 16) - 0.25 * np.sin(3 * w * n * T / 16)
    t = np.linspace(0.0, 2.5 * T, 11)
    exact = 0.7 * t + 0.4 * np.sin(w * t) / w + 0.25 * (np.cos(3 * w * t) - 1) / (3 * w)
    assert np.allclose(plots.position(V, T, t), exact, atol=1e-14)


def test_first_order_density_of_the_travelling_wave_is_its_closed_form():
    # lambda = 0, s1 = a sin(omega t - 2 pi y): eq. (21) reads d_t w1 - d_yy w1 = d_t s1, so in
    # complex form s1 = Im(a e^{i(omega t - q y)}), w1 = Im(a i omega/(i omega + q^2) e^{...})
    # and the log-density q1 = w1 - s1 = Im(-a q^2/(i omega + q^2) e^{i(omega t - q y)}).
    tw = gs.limits.travelling_wave()
    eps = 0.3
    fr = plots.gait_frames(tw, 0.0, eps, model="first-order", periods=1, frames_per_period=8)
    a, q = math.sqrt(2) / (2 * math.pi), 2 * math.pi
    phase = np.exp(1j * (OMEGA * fr.t[:, None] - q * fr.y[None, :]))
    q1 = np.imag(-a * q**2 / (1j * OMEGA + q**2) * phase)
    assert np.allclose(fr.rho, 1 + eps * q1, atol=1e-12)
    assert np.allclose(fr.s, eps * a * np.imag(phase), atol=1e-12)
    assert fr.P2 == pytest.approx(1 / (4 * math.pi), rel=1e-12)
    assert fr.travelling == pytest.approx(1.0)


@pytest.mark.parametrize("lam", [0.0, 30.0])
def test_full_model_frames_approach_the_first_order_fields(lam):
    ctrl = gs.optimize(gs.Basis(L=1), lam).control
    eps = 0.02
    full = plots.gait_frames(ctrl, lam, eps, periods=2, frames_per_period=10)
    weak = plots.gait_frames(ctrl, lam, eps, model="first-order", periods=2,
                             frames_per_period=10)
    assert full.rho.shape == weak.rho.shape == (20, full.y.size)
    assert np.allclose(full.y, weak.y)
    # the second-order remainder: |rho_full - rho_weak| = O(eps^2) against eps |q1| = O(eps)
    dev = np.abs(weak.rho - 1).max()
    assert np.abs(full.rho - weak.rho).max() < 0.05 * dev
    assert np.abs(full.V - weak.V).max() < 0.05 * np.abs(weak.V).max()
    assert full.P2 == pytest.approx(weak.P2, rel=2e-2)
    assert np.array_equal(full.rho[:10], full.rho[10:])           # periodic state, repeated
    assert full.X[0] == 0.0 and full.X[-1] == pytest.approx(
        full.mean_V * full.t[-1] + (full.X[9] - full.mean_V * full.t[9]), rel=1e-9)


def test_segment_control_frames_and_the_edge_layer():
    lam = 1e3
    g = gs.continuum_optimum(lam)
    eps = 0.02
    full = plots.gait_frames(g, lam, eps, periods=1, frames_per_period=8)
    weak = plots.gait_frames(g, lam, eps, model="first-order", periods=1, frames_per_period=8)
    assert np.abs(full.rho - weak.rho).max() < 0.05 * np.abs(weak.rho - 1).max()
    assert full.P2 == pytest.approx(g.P2, rel=2e-2) and weak.P2 == pytest.approx(g.P2_discrete, rel=1e-9)
    # the cells are graded into the layer of width lam^-1/2 at the edges
    assert np.diff(full.faces)[0] < 0.05 * lam**-0.5
    assert abs(full.travelling) < 0.05                           # a standing pattern


def test_lambda_frames_resolve_the_edge_layer():
    (f0, f1) = plots.lambda_frames([0.0, 1e8], Nt=8, Ny=41, Nd=20)
    assert f0.P2 == pytest.approx(1 / (4 * math.pi), rel=1e-12)
    assert f0.travelling_s == pytest.approx(1.0)
    assert f1.s.shape == (8, 41) and f1.y[0] == -0.5 and f1.y[-1] == 0.5
    gaps = 0.5 - f1.y[f1.y > 0]
    assert gaps[gaps > 0].min() < 0.1 * 1e8**-0.5               # points inside the layer
    assert f1.d.min() < 1e-2 * 1e8**-0.5
    # |F1| falls from its edge value to a small fraction across a few layer widths
    inside, outside = f1.f_edge[f1.d < 0.1e-4], f1.f_edge[f1.d > 30e-4]
    assert outside.max() < 0.2 * inside.min()
    assert abs(f1.travelling_s) < 0.05


def test_numbers_in_math_text():
    assert [plots.tex_number(x) for x in (0.0, 13.6, 316.0, 3162.3, 1e4, 2e5, 9.996e6, 1e-3)] == [
        "0", "13.6", "316", r"3.16 \times 10^{3}", "10^{4}", r"2 \times 10^{5}", "10^{7}",
        "10^{-3}"]


def test_bad_frame_requests():
    tw = gs.limits.travelling_wave()
    with pytest.raises(ValueError, match="model must be"):
        plots.gait_frames(tw, 0.0, model="second")
    with pytest.raises(ValueError, match="eps"):
        plots.gait_frames(tw, 0.0, eps=0.0)
    with pytest.raises(TypeError, match="Control"):
        plots.gait_frames("tw", 0.0)
    with pytest.raises(ValueError, match="apply only"):
        plots.gait_frames(tw, 0.0, model="first-order", tol=1e-6)


# --------------------------------------------------------------------------------------------
# movie files
# --------------------------------------------------------------------------------------------
def test_animate_writes_a_gif_with_every_frame(tmp_path):
    path = plots.animate(gs.limits.travelling_wave(), 0.0, tmp_path / "tw.gif", eps=0.5,
                         periods=2, frames_per_period=6, dpi=40)
    assert gif_frames(path) == (12, (320, 224))           # 8 x 5.6 inches at 40 dpi
    with Image.open(path) as im:
        im.seek(0)
        first = np.asarray(im.convert("RGB")).copy()
        im.seek(3)
        later = np.asarray(im.convert("RGB"))
    assert np.abs(first.astype(int) - later).sum() > 0      # the frames differ: it moves
    assert not list(tmp_path.glob(".movie-*"))             # no temporary file left


def test_animate_lambda_writes_one_frame_per_lambda(tmp_path):
    frames = plots.lambda_frames([0.0, 100.0, 1e6], Nt=8, Ny=33, Nd=16)
    path = plots.animate_lambda(tmp_path / "lam.gif", frames=frames, dpi=30)
    assert gif_frames(path) == (3, (270, 168))


def test_mp4_is_written_by_ffmpeg(tmp_path):
    """ffmpeg is a requirement of the test suite (.ci/run installs it): without it this fails."""
    assert shutil.which("ffmpeg") and shutil.which("ffprobe"), \
        "ffmpeg and ffprobe are needed to test the MP4 movies (apt-get install ffmpeg)"
    tw = gs.limits.travelling_wave()
    path = plots.animate(tw, 0.0, tmp_path / "tw.mp4", periods=1, frames_per_period=5, dpi=40)
    probe = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams",
                            "v:0", "-show_entries", "stream=nb_read_frames,width,height",
                            "-of", "csv=p=0", str(path)], capture_output=True, text=True)
    assert probe.stdout.strip() == "320,224,5"


def test_mp4_without_ffmpeg_is_refused_before_any_work(tmp_path, monkeypatch):
    monkeypatch.setattr(movies.animation.writers, "is_available", lambda name: False)
    monkeypatch.setattr(movies, "gait_frames", lambda *a, **k: pytest.fail("work was done"))
    with pytest.raises(plots.MovieFormatError, match="needs ffmpeg"):
        plots.animate(gs.limits.travelling_wave(), 0.0, tmp_path / "tw.mp4")
    with pytest.raises(plots.MovieFormatError, match="needs ffmpeg"):
        plots.check_movie_path(tmp_path / "again.mp4")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("name, words", [
    ("movie.png", "written as .gif"), ("movie", "without suffix"),
    ("missing/movie.gif", "does not exist")])
def test_bad_movie_paths_are_refused(tmp_path, name, words):
    with pytest.raises(ValueError, match=words):
        plots.check_movie_path(tmp_path / name)


# --------------------------------------------------------------------------------------------
# the animate command
# --------------------------------------------------------------------------------------------
def test_animate_command_writes_the_movie_and_a_summary(tmp_path, capsys):
    out = tmp_path / "tw.gif"
    assert cli.main(["animate", "travelling_wave", "--out", str(out), "--periods", "1",
                     "--frames-per-period", "5", "--dpi", "40"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert gif_frames(out) == (5, (320, 224))
    assert summary["frames"] == 5 and summary["model"] == "full" and summary["lam"] == 0.0
    assert summary["mean_V_over_eps2"] == pytest.approx(1 / (4 * math.pi), rel=1e-2)


def test_animate_command_reads_a_segment_control_and_its_lambda(tmp_path, capsys):
    g = gs.continuum_optimum(300.0)
    g.control.save(tmp_path / "opt.json")
    out = tmp_path / "opt.gif"
    assert cli.main(["animate", str(tmp_path / "opt.json"), "--out", str(out), "--model",
                     "first-order", "--periods", "1", "--frames-per-period", "4",
                     "--dpi", "30"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["lam"] == 300.0 and summary["lam_source"].startswith("saved in")
    assert summary["mean_V_over_eps2"] == pytest.approx(g.P2_discrete, rel=1e-9)
    assert gif_frames(out)[0] == 4


@pytest.mark.parametrize("argv, words", [
    (["animate", "travelling_wave", "--out", "{tmp}/m.png"], "written as .gif"),
    (["animate", "--out", "{tmp}/m.gif"], "name a CONTROL"),
    (["animate", "continuum", "--out", "{tmp}/m.gif"], "needs --lam"),
    (["animate", "nothing_here", "--out", "{tmp}/m.gif"], "neither a file nor a named"),
    (["animate", "travelling_wave", "--out", "{tmp}/none/m.gif"], "does not exist"),
    (["animate", "travelling_wave", "--lambda-sweep", "--out", "{tmp}/m.gif"],
     "not of --lambda-sweep"),
    (["animate", "travelling_wave", "--lams", "1,2", "--out", "{tmp}/m.gif"],
     "only with --lambda-sweep"),
    (["animate", "travelling_wave", "--eps", "-1", "--out", "{tmp}/m.gif"], "eps must be"),
])
def test_animate_command_errors_are_one_line(argv, words, tmp_path, capsys):
    _fails_in_one_line(argv, words, tmp_path, capsys)


def test_animate_command_without_a_periodic_state_is_one_line(tmp_path, capsys):
    """The full model finds no periodic state at eps = 40 (after its continuation in eps)."""
    _fails_in_one_line(["animate", "travelling_wave", "--eps", "40", "--out", "{tmp}/m.gif"],
                       "no periodic state of the full model", tmp_path, capsys)


def _fails_in_one_line(argv, words, tmp_path, capsys):
    """``animate argv`` exits 2 with ``words`` in a one-line message and writes no movie."""
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    try:
        status = cli.main(argv)
    except SystemExit as e:                     # argparse's own errors (a bad number)
        status = e.code
    err = capsys.readouterr().err
    assert status == 2
    assert words in " ".join(err.split())
    assert "Traceback" not in err and not list(tmp_path.glob("*.gif"))
