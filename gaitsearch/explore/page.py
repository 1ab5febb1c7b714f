"""The explorer page: one self-contained HTML file of the optimal gaits over lambda.

The drawing is done by Plotly (``pip install 'gaitsearch[explore]'``): its JavaScript bundle
is written into the page, with the figures' specifications (built here with
``plotly.graph_objects``), the table and a short script of the page's own
(``assets/explorer.js``), so the file opens from disk with no network request.  Plotly rather
than Bokeh: Plotly draws into plain elements of the page's own document and is redrawn by the
page's script (``Plotly.react``), so the page keeps its controls (the slider, the play button)
and its readout as plain elements, which a script or a test reaches with
``document.getElementById`` (Bokeh's widgets render inside shadow roots, and its callbacks are
JavaScript strings inside Python).

What the page shows, for the lambda picked with the slider (log scale, 0 at its left end) or
the fragment ``#lam=VALUE`` (the tabulated lambda nearest to VALUE on the slider's scale):

* P2*(lambda) of the table (:mod:`gaitsearch.explore.table`) with its error bars and their
  relative size, the 8-coefficient ansatz optimum, the asymptote ``c lambda**(1/4)``, a marker
  at the chosen lambda and the user's gaits;
* space-time maps of s1, u1 and the first-order log-density ``q1 = w1 - s1`` (eq. (21):
  ``rho / rho_tilde = 1 + eps q1 + O(eps**2)``) over one period, one row per cell of the graded
  grid of :func:`gaitsearch.plots.gait_frames` (so the edge layer of width lambda**-1/2 has
  rows at every lambda);
* the crawler over a few periods (play/pause): the body at its position X(t) coloured by its
  density at amplitude eps, the density profile, and X(t);
* the readouts: P2* and its error estimate, the ansatz, the mechanical and chemical shares of
  the amplitude, theta and the travelling fraction of s1, the width of the edge layer.

The maps and the crawler are the first-order fields of the optimal control
(``gait_frames(..., model="first-order")``), sampled at ``FRAMES`` times of the period and sent
as the complex amplitudes of their harmonics (exact for the K harmonics of the control); the
page sums them at the times it shows.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitsearch.explore.table import ExplorerTable

__all__ = ["GaitEntry", "page_html", "write_page", "missing_plotly_message", "ZERO_AT",
           "FRAMES"]

ASSETS = Path(__file__).resolve().parent / "assets"

#: slider and plot coordinate of lambda = 0 (log10 lambda for lambda > 0)
ZERO_AT = -3.0

#: samples of the period from which the harmonics of the fields are taken (>= 4 K + 1)
FRAMES = 16

#: the lambda shown when the page is opened without a fragment
DEFAULT_LAMBDA = 100.0

INSTALL = "pip install 'gaitsearch[explore]'"


def missing_plotly_message():
    """What to say when Plotly is not installed."""
    return (f"the explorer page is drawn with Plotly, which is not installed: {INSTALL} "
            "(or pip install plotly)")


def _plotly():
    try:
        import plotly
        import plotly.graph_objects as go
        import plotly.io as pio
        from plotly.offline import get_plotlyjs
    except ImportError:
        raise ModuleNotFoundError(missing_plotly_message()) from None
    return plotly, go, pio, get_plotlyjs


@dataclass(frozen=True)
class GaitEntry:
    """A user's gait on the page: its file name, control, lambda, its values there
    (:meth:`gaitsearch.weak.evaluation.Evaluation.as_dict`) and the continuum optimum at that
    lambda (``optimum``: a :class:`gaitsearch.optimization.continuum.ContinuumGait`)."""

    name: str
    control: object
    lam: float
    values: dict
    optimum: object


# --- fields ---------------------------------------------------------------------------------

def _harmonics(samples, K):
    """Complex amplitudes C_k (k = 1..K) with ``samples[n] = mean + Re sum_k C_k e^{i k 2 pi n/N}``
    (axis 0: the N samples of a period), and the mean."""
    N = samples.shape[0]
    c = np.fft.rfft(samples, axis=0)
    return c[0].real / N, 2 * c[1:K + 1] / N


def _quantised(c, digits=5):
    """Real and imaginary parts of ``c`` as integers in units of ``scale / 10**digits``."""
    scale = float(np.max(np.abs(np.r_[c.real.ravel(), c.imag.ravel()]), initial=0.0))
    unit = scale / 10 ** digits if scale > 0 else 1.0
    return {"scale": unit, "re": np.rint(c.real / unit).astype(int).tolist(),
            "im": np.rint(c.imag / unit).astype(int).tolist()}


def _ticks(y):
    """Tick rows and labels of the graded grid: the edges, the middle, and the distances
    10**-2, 10**-4, ... from each edge that the grid resolves."""
    n = y.size
    d = 0.5 - np.abs(y)
    marks = [(-0.5, "\u2212\u00bd"), (0.0, "0"), (0.5, "\u00bd")]
    for k in range(2, 13, 2):
        if 10.0 ** -k < d.min():
            break
        marks += [(-0.5 + 10.0 ** -k, f"\u2212\u00bd+10<sup>\u2212{k}</sup>"),
                  (0.5 - 10.0 ** -k, f"\u00bd\u221210<sup>\u2212{k}</sup>")]
    rows, text = [], []
    for value, label in sorted(marks):
        i = int(np.argmin(np.abs(y - value)))
        if all(abs(i - j) >= 0.04 * n for j in rows):
            rows.append(i)
            text.append(label)
    return {"vals": rows, "text": text}


def field_data(ctrl, lam):
    """The page's fields of one control at ``lam``: cells, ticks, harmonics of s1, u1, q1 and V
    (module docstring)."""
    from gaitsearch.plots import gait_frames

    K = ctrl.K if hasattr(ctrl, "K") else ctrl.basis.K
    frames = max(FRAMES, 4 * K + 1)
    fr = gait_frames(ctrl, lam, 1.0, model="first-order", periods=1, frames_per_period=frames)
    out = {"y": [float(f"{v:.8g}") for v in fr.y], "ticks": _ticks(fr.y), "K": K,
           "period": fr.period}
    for name, samples in (("s", fr.s), ("u", fr.u), ("q", fr.rho - 1.0)):
        out[name] = _quantised(_harmonics(samples, K)[1])
    mean, V = _harmonics(fr.V[:, None], K)
    out["V"] = {"mean": float(mean[0]), "re": V[:, 0].real.tolist(), "im": V[:, 0].imag.tolist()}
    return out


# --- figures --------------------------------------------------------------------------------

def _slider_x(lams):
    lams = np.asarray(lams, dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(lams > 0, np.log10(np.where(lams > 0, lams, 1.0)), ZERO_AT)


def _lambda_axis():
    vals = [ZERO_AT] + list(range(-2, 13, 2))
    text = ["0"] + [f"10<sup>{k}</sup>" if k not in (0, 1) else ("1" if k == 0 else "10")
                    for k in range(-2, 13, 2)]
    return dict(tickvals=vals, ticktext=text, range=[ZERO_AT - 0.4, 12.4], zeroline=False,
                title=dict(text="\u03bb (turnover / friction time scales; 0 at the left end)"))


def _p2_figure(go, table: ExplorerTable, gaits):
    from plotly.subplots import make_subplots

    rows = table.rows
    x = _slider_x(rows.lam)
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, row_heights=[0.78, 0.22],
                        vertical_spacing=0.04)
    fig.add_trace(go.Scatter(x=x, y=rows.P2, mode="lines+markers", name="continuum optimum P2*",
                             marker=dict(size=5), line=dict(width=2, color="#1f77b4"),
                             error_y=dict(type="data", array=rows.P2_error, visible=True,
                                          thickness=1.2, width=3),
                             customdata=rows.lam,
                             hovertemplate="\u03bb = %{customdata:.4g}<br>P2* = %{y:.6g}"
                                           "<extra></extra>"), row=1, col=1)
    fig.add_trace(go.Scatter(x=x, y=rows.P2_ansatz, mode="lines", name="8-coefficient ansatz",
                             line=dict(dash="dash", width=1.6, color="#ff7f0e"),
                             customdata=rows.lam,
                             hovertemplate="\u03bb = %{customdata:.4g}<br>ansatz %{y:.6g}"
                                           "<extra></extra>"), row=1, col=1)
    big = rows.lam >= 1.0
    c = table.asymptote_c
    fig.add_trace(go.Scatter(x=x[big], y=c * rows.lam[big] ** 0.25, mode="lines",
                             name=f"asymptote {c:.4f} \u03bb<sup>1/4</sup>",
                             line=dict(dash="dot", width=1.6, color="#555"),
                             hoverinfo="skip"), row=1, col=1)
    if gaits:
        fig.add_trace(go.Scatter(
            x=_slider_x([g.lam for g in gaits]), y=[_scaled(g)["P2"] for g in gaits],
            mode="markers", name="your gaits (at C2 = 1/2)", text=[g.name for g in gaits],
            marker=dict(symbol="star", size=13, color="#2ca02c", line=dict(width=1, color="#000")),
            hovertemplate="%{text}<br>P2 = %{y:.6g} at C2 = 1/2<extra></extra>"), row=1, col=1)
    fig.add_trace(go.Scatter(x=[], y=[], mode="markers", name="chosen \u03bb",
                             marker=dict(size=16, color="rgba(0,0,0,0)",
                                         line=dict(width=2.5, color="#d62728")),
                             hoverinfo="skip"), row=1, col=1)
    fig.add_trace(go.Scatter(x=x, y=rows.P2_error / rows.P2, mode="lines+markers",
                             marker=dict(size=3), line=dict(width=1, color="#1f77b4"),
                             showlegend=False, customdata=rows.lam,
                             hovertemplate="\u03bb = %{customdata:.4g}<br>error estimate / P2* "
                                           "= %{y:.2g}<extra></extra>"), row=2, col=1)
    fig.update_yaxes(type="log", title_text="P2 (mean velocity at C2 = 1/2)", row=1, col=1,
                     dtick=1, exponentformat="power")
    fig.update_yaxes(type="log", title_text="error / P2*", row=2, col=1, dtick=4,
                     exponentformat="power")
    fig.update_xaxes(**_lambda_axis(), row=2, col=1)
    fig.update_xaxes(tickvals=_lambda_axis()["tickvals"], showticklabels=False, row=1, col=1)
    fig.update_layout(height=470, margin=dict(l=70, r=20, t=30, b=55),
                      legend=dict(x=0.01, y=0.98, bgcolor="rgba(255,255,255,0.8)"),
                      title=dict(text="The continuum optimum P2*(\u03bb) over every admissible "
                                      "control", font=dict(size=15)))
    return fig


def _map_figure(go, name, title):
    fig = go.Figure(go.Heatmap(z=[[0.0]], colorscale="RdBu", reversescale=True, zmid=0,
                               colorbar=dict(thickness=12, len=0.9),
                               hovertemplate="t/T = %{x:.3f}<br>cell %{y}<br>" + name +
                                             " = %{z:.4g}<extra></extra>"))
    fig.update_layout(height=330, margin=dict(l=95, r=10, t=40, b=45),
                      title=dict(text=title, font=dict(size=13)),
                      xaxis=dict(title=dict(text="t / T"), range=[0, 1]),
                      yaxis=dict(title=dict(text="y (one row per cell of the graded grid)",
                                            standoff=2)))
    return fig


def _crawler_figure(go):
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=3, cols=1, row_heights=[0.22, 0.39, 0.39], vertical_spacing=0.13,
                        subplot_titles=("the body at its position X(t), coloured by \u03c1/\u03c1\u0303",
                                        "density \u03c1/\u03c1\u0303 = 1 + \u03b5 q1 along the "
                                        "body (graded grid)",
                                        "position X(t) of the centre (body lengths)"))
    fig.add_trace(go.Heatmap(x=[0.0], y=[0.0, 1.0], z=[[1.0]], colorscale="Viridis",
                             showscale=True, colorbar=dict(thickness=10, len=0.22, y=0.9,
                                                           title=dict(text="\u03c1/\u03c1\u0303")),
                             hoverinfo="skip"), row=1, col=1)
    fig.add_trace(go.Scatter(x=[0.0], y=[1.0], mode="lines", line=dict(color="#1f77b4"),
                             showlegend=False, hoverinfo="skip"), row=2, col=1)
    fig.add_trace(go.Scatter(x=[0.0], y=[0.0], mode="lines", line=dict(color="#555"),
                             showlegend=False, hoverinfo="skip"), row=3, col=1)
    fig.add_trace(go.Scatter(x=[0.0], y=[0.0], mode="markers", showlegend=False,
                             marker=dict(size=9, color="#d62728"), hoverinfo="skip"),
                  row=3, col=1)
    fig.update_xaxes(range=[-0.7, 0.7], title_text="lab coordinate x", title_standoff=2,
                     row=1, col=1)
    fig.update_yaxes(visible=False, row=1, col=1)
    fig.update_xaxes(title_text="y (cells of the graded grid)", title_standoff=2, row=2, col=1)
    fig.update_yaxes(title_text="\u03c1/\u03c1\u0303", row=2, col=1)
    fig.update_xaxes(title_text="t / T", title_standoff=2, row=3, col=1)
    fig.update_layout(height=560, margin=dict(l=60, r=20, t=40, b=40))
    for ann in fig.layout.annotations:
        ann.font = dict(size=12)
    return fig


# --- the page -------------------------------------------------------------------------------

def _scaled(g: GaitEntry):
    """A gait's P2 and amplitude at C2 = 1/2 (both quadratic in the control)."""
    f = 0.5 / g.values["C2"]
    return {"P2": g.values["P2"] * f, "amplitude": g.values["amplitude"] * f}


def _gait_record(g: GaitEntry):
    v, opt = g.values, g.optimum
    s = _scaled(g)
    return {"name": g.name, "lam": g.lam, "P2": v["P2"], "C2": v["C2"],
            "amplitude": v["amplitude"], "P2_scaled": s["P2"], "amplitude_scaled": s["amplitude"],
            "P2_opt": opt.P2, "P2_opt_error": opt.error_estimate,
            "fields": field_data(g.control, g.lam)}


def page_data(table: ExplorerTable, gaits=(), progress=None):
    """The data the page's script reads (a dict of plain lists and numbers)."""
    rows = table.rows
    fields = []
    for row, ctrl in zip(rows.itertuples(), table.controls):
        if progress is not None:
            progress(row.lam)
        fields.append(field_data(ctrl, row.lam))
    columns = ["lam", "P2", "P2_error", "P2_discrete", "p", "C2_mech", "C2_chem",
               "amplitude_mech", "amplitude_chem", "theta_s", "travelling_s", "edge_width",
               "P2_ansatz"]
    meta = table.meta or {}
    return {
        "table": {c: [None if (isinstance(v, float) and math.isnan(v)) else v
                      for v in rows[c].tolist()] for c in columns},
        "x": _slider_x(rows.lam).tolist(), "zero_at": ZERO_AT, "lam_max": 1e12,
        "default_lam": DEFAULT_LAMBDA, "asymptote_c": table.asymptote_c,
        "theta_travelling": 1 - 1 / math.sqrt(2), "fields": fields,
        "gaits": [_gait_record(g) for g in gaits],
        "provenance": {k: meta.get(k) for k in ("script", "code_version", "commit", "written")},
    }


def _script_json(obj, pio):
    """JSON for a ``<script type="application/json">`` element (no ``</`` inside)."""
    return pio.json.to_json_plotly(obj).replace("</", "<\\/")


def page_html(table: ExplorerTable, gaits=(), progress=None) -> str:
    """The explorer page (module docstring) as one HTML document."""
    plotly, go, pio, get_plotlyjs = _plotly()
    from gaitsearch._version import __version__

    figures = {"p2": _p2_figure(go, table, gaits).to_plotly_json(),
               "s": _map_figure(go, "s1", "active stress s1(y, t)").to_plotly_json(),
               "u": _map_figure(go, "u1", "chemical potential u1(y, t)").to_plotly_json(),
               "q": _map_figure(go, "q1", "log-density q1 = w1 \u2212 s1").to_plotly_json(),
               "crawler": _crawler_figure(go).to_plotly_json()}
    data = page_data(table, gaits, progress)
    template = (ASSETS / "explorer.html").read_text()
    parts = {
        "@VERSION@": __version__, "@PLOTLY_VERSION@": plotly.__version__,
        "@N_LAMBDAS@": str(len(table.rows)),
        "@CSS@": (ASSETS / "explorer.css").read_text(),
        "@PLOTLYJS@": get_plotlyjs().replace("</script", "<\\/script"),
        "@FIGURES@": _script_json(figures, pio), "@DATA@": _script_json(data, pio),
        "@APP@": (ASSETS / "explorer.js").read_text(),
    }
    # one pass: what is put in is not searched again
    return re.sub(r"@[A-Z_]+@", lambda m: parts[m.group(0)], template)


def write_page(path, table: ExplorerTable, gaits=(), progress=None) -> Path:
    """Write :func:`page_html` to ``path`` (atomically); returns the path."""
    from gaitsearch.sweep import atomic_write_text

    path = Path(path)
    atomic_write_text(path, page_html(table, gaits, progress))
    return path
