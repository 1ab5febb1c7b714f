"""The plotting helpers draw what they say on a user's own control or gait."""
from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

import gaitsearch as gs  # noqa: E402
from gaitsearch import plots  # noqa: E402


def test_space_time_map_has_a_colorbar_and_the_field_values():
    tw = gs.limits.travelling_wave()
    ax = plots.space_time(tw, field="s", Nt=16, Ny=16)
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("$t/T$", "$y$")
    assert len(ax.figure.axes) == 2 and ax.figure.axes[1].get_ylabel() == "$s_1$"
    mesh = ax.collections[0]
    a = np.sqrt(2) / (2 * np.pi)          # s1 = a sin(omega t - 2 pi y): its extremes are +-a
    assert np.isclose(np.abs(mesh.get_array()).max(), a, rtol=1e-2)
    assert mesh.get_clim() == pytest.approx((-np.abs(mesh.get_array()).max(),
                                             np.abs(mesh.get_array()).max()))


def test_snapshot_and_wave_measures_of_a_gait():
    gait = gs.optimize(gs.Basis(), 0.0)
    ax = plots.snapshot(gait, t=0.25)
    assert [line.get_label() for line in ax.get_lines()][:2] == ["$s_1$", "$u_1$"]
    ax = plots.wave_measures(gs.limits.travelling_wave())
    heights = [p.get_height() for p in ax.patches]
    assert heights == pytest.approx([1.0, 1.0])    # a pure travelling wave: both measures 1
    ax = plots.wave_measures(gs.limits.standing_wave())
    assert [p.get_height() for p in ax.patches] == pytest.approx([0.0, 0.0, 0.0, 0.0], abs=1e-12)


def test_overview_and_bad_input():
    fig = plots.overview(gs.limits.standing_wave(), title="standing wave")
    assert len(fig.axes) == 5                         # two maps, two colorbars, the bars
    with pytest.raises(TypeError, match="Control or Gait"):
        plots.space_time("not a control")
    with pytest.raises(ValueError, match="field must be"):
        plots.space_time(gs.limits.travelling_wave(), field="w")


def test_to_frame_of_results():
    tw = gs.limits.travelling_wave()
    frame = gs.evaluate(tw, 1.0).to_frame()
    assert isinstance(frame, pd.DataFrame) and frame["P2"].iloc[0] == gs.evaluate(tw, 1.0).P2
    gait = gs.optimize(gs.Basis(), 10.0)
    row = gait.to_frame().iloc[0]
    assert row["P2"] == gait.P2 and row["lam"] == 10.0
    assert np.array_equal(np.array(json.loads(row["coeffs"])), gait.control.coeffs)


def test_compile_note_once_and_only_for_uncached_kernels(caplog, tmp_path):
    from types import SimpleNamespace

    from gaitsearch import kernel_cache

    def kernel(index_path, signatures=()):
        cache = SimpleNamespace(_cache_file=SimpleNamespace(_index_path=str(index_path)))
        return SimpleNamespace(signatures=list(signatures), _cache=cache)

    (tmp_path / "cached.nbi").write_text("")
    with caplog.at_level("WARNING", logger="gaitsearch"):
        kernel_cache.note_first_compile("test-cached", kernel(tmp_path / "cached.nbi"))
        kernel_cache.note_first_compile("test-loaded", kernel(tmp_path / "none.nbi", ["(f8,)"]))
        assert caplog.messages == []
        kernel_cache.note_first_compile("test-new", kernel(tmp_path / "none.nbi"))
        kernel_cache.note_first_compile("test-new", kernel(tmp_path / "none.nbi"))
    assert caplog.messages == ["note: compiling the test-new kernels (first use, several "
                               "seconds; cached for later runs)"]
