"""Movies of the crawler: one gait in motion (:func:`animate`) and the optimum across lambda
(:func:`animate_lambda`).

The frames come from :mod:`gaitsearch.plots.frames`; this module only draws them and writes the
file: GIF through Pillow (a dependency of matplotlib, so always there) or MP4 through
ffmpeg where it is installed, chosen by the file's suffix.

A frame of :func:`animate` shows, at one time: (a) the body in the laboratory frame at its
position ``X(t)``, coloured by its density, over ground marks (its start drawn as an outline);
(b) the density map ``rho(y, t)`` over all the periods shown, with the present time marked: a
travelling wave draws oblique stripes, a standing wave vertical bands; (c) the profiles of the
density and of the actuation ``s`` and ``u`` along the body; (d) the position ``X(t)`` with the
mean drift ``<V> t``; (e) the phase ``t/T`` within the period as a clock hand.

A frame of :func:`animate_lambda` shows the continuum optimum at one lambda: (a) P2*(lambda)
with the 8-coefficient ansatz optimum, (b) the travelling fractions of s1 and u1 (1: a wave
travelling towards +y, 0: standing), (c, d) maps of s1 and u1 over one period on points graded
towards the edges, (e) the first harmonic of f1 and u1 against the distance to the front edge,
with the layer width ``lambda**-1/2`` marked.

Examples
--------
>>> import gaitsearch as gs
>>> from gaitsearch import plots
>>> path = plots.animate(gs.limits.travelling_wave(), 0.0, "tw.gif", eps=0.5,   # doctest: +SKIP
...                      periods=2, frames_per_period=12)
"""
from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation
from matplotlib.colors import TwoSlopeNorm

from gaitsearch.checks import positive_number
from gaitsearch.plots.fields import STYLE, style, tex_number
from gaitsearch.plots.frames import GaitFrames, gait_frames, lambda_frames

__all__ = ["animate", "animate_lambda", "draw_gait", "draw_lambda", "MovieFormatError",
           "check_movie_path", "DEFAULT_LAMBDAS"]

SUFFIXES = (".gif", ".mp4")
#: lambdas of the default lambda movie: 0, then 1e-2 to 1e12, four a decade near the dip
DEFAULT_LAMBDAS = tuple([0.0] + [float(x) for x in np.logspace(-2, 12, 29)])


class MovieFormatError(ValueError):
    """The movie's file name asks for a format that cannot be written here."""


def check_movie_path(path) -> Path:
    """The movie's path, checked before any work: a .gif (Pillow) or .mp4 (ffmpeg, where
    installed) in an existing, writable folder.  Raises MovieFormatError or ValueError."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise MovieFormatError(f"{str(path)!r}: a movie is written as .gif (Pillow) or .mp4 "
                               f"(ffmpeg), not {suffix or 'a name without suffix'!r}")
    if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise MovieFormatError(f"{str(path)!r}: writing .mp4 needs ffmpeg, which is not "
                               "installed here; write a .gif instead")
    if path.is_dir():
        raise ValueError(f"{str(path)!r} is a folder, not a movie file name")
    parent = path.parent
    if not parent.is_dir():
        raise ValueError(f"{str(path)!r}: folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"{str(path)!r}: folder {str(parent)!r} is not writable")
    return path


def render(fig, update, n_frames, dpi):
    """The frames as RGB arrays (n, height, width, 3): the figure is laid out and drawn once
    without its moving artists, and each frame redraws only the artists ``update(i)`` returns
    (flagged ``animated``) over that background."""
    fig.set_dpi(dpi)
    moving = update(0)
    fig.canvas.draw()                       # lay the figure out once, then keep that layout
    fig.set_layout_engine("none")
    for artist in moving:
        artist.set_animated(True)
    fig.canvas.draw()
    canvas = fig.canvas
    background = canvas.copy_from_bbox(fig.bbox)
    out = []
    for i in range(n_frames):
        canvas.restore_region(background)
        for artist in update(i):
            artist.set_animated(True)
            fig.draw_artist(artist)
        out.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
    return np.array(out)


def _write(fig, update, n_frames, path, fps, dpi):
    """Render the frames and write the movie atomically (a temporary file in the same folder,
    renamed when complete)."""
    try:
        frames = render(fig, update, n_frames, dpi)
    finally:
        plt.close(fig)
    suffix = path.suffix.lower()
    fd, tmp = tempfile.mkstemp(suffix=suffix, prefix=".movie-", dir=path.parent)
    os.close(fd)
    try:
        (_write_gif if suffix == ".gif" else _write_mp4)(frames, tmp, fps)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)           # a movie is an ordinary file, not a secret
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def _write_gif(frames, path, fps):
    """An endlessly looping GIF through Pillow, with one palette for all frames (taken from a
    few frames spread over the movie; one palette lets the GIF store only what changes)."""
    from PIL import Image

    sample = frames[np.linspace(0, len(frames) - 1, min(4, len(frames))).astype(int)]
    palette = Image.fromarray(np.concatenate(list(sample), axis=0)).quantize(
        colors=255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE)
              for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], loop=0,
                   duration=int(round(1000 / fps)))


def _write_mp4(frames, path, fps):
    """H.264 MP4 through ffmpeg (raw RGB frames on its standard input)."""
    import subprocess

    n, h, w, _ = frames.shape
    cmd = [animation.writers["ffmpeg"].bin_path(), "-y", "-loglevel", "error", "-f", "rawvideo",
           "-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-",
           "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p", "-vcodec", "libx264",
           str(path)]
    proc = subprocess.run(cmd, input=frames.tobytes(), capture_output=True)
    if proc.returncode:
        raise OSError(f"ffmpeg failed writing {path}: {proc.stderr.decode(errors='replace')[-300:]}")


# --------------------------------------------------------------------------------------------
# one gait
# --------------------------------------------------------------------------------------------
def animate(ctrl, lam, path, *, eps=0.5, model="full", periods=3, frames_per_period=24,
            fps=12, dpi=80, title=None, frames: GaitFrames = None, **options) -> Path:
    """Write a movie of a gait: the body moving with its density, the density map, the profiles
    of density and actuation, the position and the phase (module docstring).

    Parameters
    ----------
    ctrl : Control, SegmentControl or a gait
        The first-order controls (s1, u1) (ignored when ``frames`` is given).
    lam : float >= 0
        Turnover ratio.
    path : str or Path
        ``.gif`` (Pillow) or ``.mp4`` (ffmpeg; MovieFormatError where it is missing).
    eps : float > 0
        Actuation amplitude (the body is driven by ``eps s1``, ``eps u1``).
    model : "full" or "first-order"
        The full nonlinear model's periodic state or the weak-actuation fields
        (:func:`gaitsearch.plots.frames.gait_frames`).
    periods, frames_per_period : int
        The movie has ``periods * frames_per_period`` frames.
    fps, dpi : int
        Frames per second; resolution (the figure is 8 x 5.6 inches).
    title : str, optional
        Written above the frames (default: the model, lambda and eps).
    frames : GaitFrames, optional
        Frames computed already (then ctrl, lam, eps, model, periods, frames_per_period and
        options are not used).
    **options
        Passed to :func:`gaitsearch.full_model.periodic_state`.

    Returns
    -------
    Path of the movie.
    """
    path = check_movie_path(path)
    fps = positive_number("fps", fps)
    dpi = positive_number("dpi", dpi)
    if frames is None:
        frames = gait_frames(ctrl, lam, eps, model=model, periods=periods,
                             frames_per_period=frames_per_period, **options)
    fig, update = draw_gait(frames, title=title)
    return _write(fig, update, frames.n_frames, path, fps, dpi)


def draw_gait(fr: GaitFrames, title=None):
    """The figure of a gait movie and its ``update(i)`` (draws frame i): module docstring."""
    style()
    fig = plt.figure(figsize=(8.0, 5.6), layout="constrained")
    gs = fig.add_gridspec(3, 3, height_ratios=[0.75, 1.5, 1.15], width_ratios=[1.2, 1.2, 0.6])
    ax_body = fig.add_subplot(gs[0, :])
    ax_map = fig.add_subplot(gs[1, 0:2])
    ax_prof = fig.add_subplot(gs[1, 2])
    ax_pos = fig.add_subplot(gs[2, 0:2])
    ax_clock = fig.add_subplot(gs[2, 2])
    if title is None:
        kind = "full model" if fr.model == "full" else "first order"
        title = (rf"{kind}, $\lambda = {tex_number(fr.lam)}$, $\varepsilon = {fr.eps:g}$:  "
                 rf"$\langle V\rangle/\varepsilon^2 = {fr.P2:.4g}$, travelling fraction of "
                 rf"$s$ {fr.travelling:+.2f}")
    fig.suptitle(title, fontsize=10)
    tT = fr.t / fr.period
    span = max(np.abs(fr.rho - 1).max(), 1e-12)
    norm = TwoSlopeNorm(vcenter=1.0, vmin=1 - span, vmax=1 + span)
    cmap = STYLE["image.cmap"]

    # (a) the body in the laboratory frame
    lo, hi = fr.X.min() - 0.58, fr.X.max() + 0.58
    ax_body.set_xlim(lo, hi)
    ax_body.set_ylim(-0.6, 1.0)
    marks = np.arange(math.floor(lo * 20) / 20, hi + 0.05, 0.05)
    ax_body.vlines(marks, -0.55, -0.35, color="0.55", lw=0.8)
    ax_body.axhline(-0.35, color="0.4", lw=1.0)
    ax_body.add_patch(plt.Rectangle((fr.X[0] - 0.5, -0.3), 1.0, 0.6, fill=False, ls=":",
                                    ec="0.5", lw=0.8))
    body = ax_body.pcolormesh(fr.faces, [-0.3, 0.3], fr.rho[:1], cmap=cmap, norm=norm)

    def place(i):
        from matplotlib.transforms import Affine2D
        body.set_transform(Affine2D().translate(fr.X[i], 0.0) + ax_body.transData)
        body.set_array(fr.rho[i][None, :].ravel())
    place(0)
    front = ax_body.plot([], [], "k-", lw=0.8)[0]
    ax_body.set_yticks([])
    ax_body.set_xlabel(r"position $x$ (body lengths)", labelpad=1)
    stamp = ax_body.text(0.01, 0.93, "", transform=ax_body.transAxes, va="top", fontsize=9)
    fig.colorbar(body, ax=ax_body, label=r"$\rho/\tilde\rho$", pad=0.01, aspect=8)

    # (b) the density map over all periods
    ax_map.pcolormesh(tT, fr.y, fr.rho.T, cmap=cmap, norm=norm, shading="gouraud",
                      rasterized=True)
    ax_map.set_ylim(-0.5, 0.5)
    now = ax_map.axvline(0.0, color="k", lw=1.2)
    ax_map.set(xlabel=r"$t/T$", ylabel=r"body coordinate $y$",
               title=r"density $\rho(y, t)/\tilde\rho$")

    # (c) profiles along the body at the present time
    rho_line, = ax_prof.plot(fr.rho[0] - 1, fr.y, color="C3", label=r"$\rho/\tilde\rho - 1$")
    s_line, = ax_prof.plot(fr.s[0], fr.y, color="C0", label=r"$s$")
    u_line, = ax_prof.plot(fr.u[0], fr.y, color="C2", ls="--", label=r"$u$")
    bound = 1.05 * max(span, np.abs(fr.s).max(), np.abs(fr.u).max(), 1e-12)
    ax_prof.set(xlim=(-bound, bound), ylim=(-0.5, 0.5), title="along the body")
    ax_prof.set_yticklabels([])
    ax_prof.axvline(0.0, color="0.7", lw=0.6)
    ax_prof.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, fontsize=7,
                   frameon=False, handlelength=1.0, columnspacing=0.6, handletextpad=0.3)

    # (d) position and drift
    ax_pos.plot(tT, fr.X, color="C0", label=r"$X(t)$")
    ax_pos.plot(tT, fr.mean_V * fr.t, color="0.4", ls="--",
                label=rf"$\langle V\rangle t$, $\langle V\rangle = {fr.mean_V:.3g}$")
    dot, = ax_pos.plot([fr.t[0]], [fr.X[0]], "o", color="C3")
    ax_pos.set(xlabel=r"$t/T$", ylabel=r"centre $X$", xlim=(tT[0], tT[-1]))
    ax_pos.legend(loc="upper left", fontsize=7)

    # (e) the phase within the period
    theta = np.linspace(0, 2 * np.pi, 100)
    ax_clock.plot(np.sin(theta), np.cos(theta), color="0.3", lw=1.0)
    for q in range(4):
        a = q * np.pi / 2
        ax_clock.plot([0.85 * np.sin(a), np.sin(a)], [0.85 * np.cos(a), np.cos(a)], color="0.3")
    hand, = ax_clock.plot([0, 0], [0, 0.8], color="C3", lw=2.0)
    ax_clock.set(xlim=(-1.25, 1.25), ylim=(-1.7, 1.25), aspect="equal",
                 title=r"phase $t/T$ mod 1")
    ax_clock.axis("off")
    phase_text = ax_clock.text(0, -1.25, "", ha="center", va="top", fontsize=9)

    def update(i):
        place(i)
        front.set_data([fr.X[i] + 0.5] * 2, [-0.3, 0.3])
        stamp.set_text(f"t/T = {tT[i]:.2f},  X = {fr.X[i]:+.4f}")
        now.set_xdata([tT[i]])
        rho_line.set_xdata(fr.rho[i] - 1)
        s_line.set_xdata(fr.s[i])
        u_line.set_xdata(fr.u[i])
        dot.set_data([tT[i]], [fr.X[i]])
        a = 2 * np.pi * fr.phase[i]
        hand.set_data([0, 0.8 * np.sin(a)], [0, 0.8 * np.cos(a)])
        phase_text.set_text(f"{fr.phase[i]:.2f}")
        return [body, front, stamp, now, rho_line, s_line, u_line, dot, hand, phase_text]

    return fig, update


# --------------------------------------------------------------------------------------------
# the optimum across lambda
# --------------------------------------------------------------------------------------------
def animate_lambda(path, lams=DEFAULT_LAMBDAS, *, fps=3, dpi=80, frames=None, ansatz=True,
                   progress=None, **options) -> Path:
    """Write a movie of the continuum optimum as lambda grows: one frame per lambda (module
    docstring).

    Parameters
    ----------
    path : str or Path
        ``.gif`` or ``.mp4``.
    lams : sequence of float >= 0
        The lambdas, in the order shown (default :data:`DEFAULT_LAMBDAS`: 0 and 1e-2 to 1e12).
    fps, dpi : int
        Frames per second (default 3: each lambda held a third of a second); resolution.
    frames : list of LambdaFrame, optional
        Frames computed already (:func:`gaitsearch.plots.frames.lambda_frames`).
    ansatz : bool
        Draw the 8-coefficient ansatz optimum (:func:`gaitsearch.optimize` on ``Basis(L=1)``)
        beside P2*.
    progress : callable, optional
        Called with each lambda before its optimum is computed.
    **options
        Passed to :func:`~gaitsearch.plots.frames.lambda_frames` (Nt, Ny, Nd, tol).
    """
    path = check_movie_path(path)
    fps = positive_number("fps", fps)
    if frames is None:
        frames = lambda_frames(lams, progress=progress, **options)
    if not frames:
        raise ValueError("no lambdas to show")
    fig, update = draw_lambda(frames, ansatz=ansatz)
    return _write(fig, update, len(frames), path, fps, dpi)


def draw_lambda(frames, ansatz=True):
    """The figure of the lambda movie and its ``update(i)`` (draws frame i)."""
    from gaitsearch.controls.basis import Basis
    from gaitsearch.optimization.certified import optimize

    style()
    lam = np.array([f.lam for f in frames])
    P2 = np.array([f.P2 for f in frames])
    fig = plt.figure(figsize=(9.0, 5.6), layout="constrained")
    gs = fig.add_gridspec(2, 3)
    ax_p, ax_w, ax_e = (fig.add_subplot(gs[0, k]) for k in range(3))
    sub = gs[1, 0:2].subgridspec(1, 2)
    ax_s, ax_u = fig.add_subplot(sub[0, 0]), fig.add_subplot(sub[0, 1])
    ax_txt = fig.add_subplot(gs[1, 2])
    ax_txt.axis("off")
    ticks = [0.0, 1.0, 1e4, 1e8, 1e12]
    tick_labels = ["0", "1", r"$10^{4}$", r"$10^{8}$", r"$10^{12}$"]

    def lambda_axis(ax):
        """lambda = 0 and 1e-2 ... 1e12 on one axis: linear below 1e-2, logarithmic above."""
        ax.set_xscale("symlog", linthresh=1e-2, linscale=0.4)
        ax.set_xlim(0.0, max(2.0 * lam.max(), 1e-1))
        ax.set_xticks([x for x in ticks if x <= lam.max() * 2 or x == 0],
                      [lab for x, lab in zip(ticks, tick_labels) if x <= lam.max() * 2 or x == 0])
        ax.minorticks_off()

    ax_p.errorbar(lam, P2, yerr=[f.P2_error for f in frames], fmt="o-", ms=3, color="C0",
                  label=r"continuum $P_2^*$")
    if ansatz:
        ans = [optimize(Basis(L=1), x).P2 for x in lam]
        ax_p.plot(lam, ans, "s--", ms=2.5, color="C1", label="8-coefficient ansatz")
    cur_p, = ax_p.plot([], [], "o", ms=9, mfc="none", mec="C3", mew=2)
    lambda_axis(ax_p)
    ax_p.set_yscale("log")
    ax_p.set(xlabel=r"$\lambda$", ylabel=r"$P_2$", title=r"optimum $P_2^*(\lambda)$")
    ax_p.legend(fontsize=7, loc="upper left")

    ts = np.array([f.travelling_s for f in frames])
    tu = np.array([f.travelling_u for f in frames])
    ax_w.plot(lam, ts, "o-", ms=3, label=r"$s_1$")
    ax_w.plot(lam, tu, "s--", ms=3, label=r"$u_1$")
    cur_w = ax_w.axvline(lam[0], color="C3", lw=1.5)
    lambda_axis(ax_w)
    ax_w.set(ylim=(-0.05, 1.05), xlabel=r"$\lambda$", ylabel="travelling fraction",
             title="travelling (1) or standing (0)")
    ax_w.legend(fontsize=7, loc="lower left")

    d_all = np.concatenate([f.d for f in frames])
    ax_e.set_xscale("log")
    ax_e.set(xlim=(d_all.min(), 0.5), ylim=(0, 1.08), xlabel=r"distance to the edge $1/2 - y$",
             title="near the front edge")
    f_line, = ax_e.plot([], [], color="C0", label=r"$|F_1| / \max |F_1|$")
    u_line, = ax_e.plot([], [], color="C2", ls="--", label=r"$|U_1| / \max |U_1|$")
    layer = ax_e.axvline(1.0, color="0.4", ls=":", lw=1.2, label=r"$\lambda^{-1/2}$")
    ax_e.legend(fontsize=7, loc="upper right")

    for ax, name in ((ax_s, "s_1"), (ax_u, "u_1")):
        ax.set(xlabel=r"$t/T$", title=rf"${name}(y, t)$ over one period")
    ax_s.set_ylabel(r"$y$")
    ax_u.set_yticklabels([])
    info = ax_txt.text(0.0, 0.95, "", va="top", fontsize=9, transform=ax_txt.transAxes)
    cmap = STYLE["image.cmap"]

    def update(i):
        f = frames[i]
        cur_p.set_data([f.lam], [f.P2])
        cur_w.set_xdata([f.lam])
        f_line.set_data(f.d, f.f_edge / max(f.f_edge.max(), 1e-300))
        u_line.set_data(f.d, f.u_edge / max(f.u_edge.max(), 1e-300))
        layer.set_xdata([f.lam**-0.5 if f.lam > 0 else np.nan])
        tT = np.r_[f.t, f.period] / f.period
        meshes = []
        for ax, values in ((ax_s, f.s), (ax_u, f.u)):
            for c in list(ax.collections):
                c.remove()
            vmax = max(np.abs(values).max(), 1e-300)
            wrapped = np.vstack([values, values[:1]])          # the period closes the map
            meshes.append(ax.pcolormesh(tT, f.y, wrapped.T, cmap=cmap, vmin=-vmax, vmax=vmax,
                                        shading="gouraud", animated=True))
            ax.set(xlim=(0, 1), ylim=(-0.5, 0.5))
        info.set_text("\n".join([
            rf"$\lambda = {tex_number(f.lam)}$",
            rf"$P_2^* = {f.P2:.5g} \pm {f.P2_error:.1g}$",
            rf"$C_2$: mechanical {f.C2_mech:.3f}, chemical {f.C2_chem:.3f}",
            rf"travelling fraction: $s_1$ {_fmt(f.travelling_s)}, $u_1$ {_fmt(f.travelling_u)}",
            r"layer width $\lambda^{-1/2}$" + (rf" $= {tex_number(f.lam**-0.5)}$"
                                               if f.lam > 0 else ": none"),
        ]))
        return [cur_p, cur_w, f_line, u_line, layer, *meshes, info]

    return fig, update


def _fmt(x):
    """A signed fraction to two decimals ("none" for NaN, a zero field; no "-0.00")."""
    return "none" if not np.isfinite(x) else f"{x + 0.0:+.2f}".replace("-0.00", "+0.00")

