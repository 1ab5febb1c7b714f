"""The explorer's table and page, and the ``explore`` command (the page in a real browser:
tests/test_explore_browser.py)."""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import gaitsearch as gs
from gaitsearch import explore
from gaitsearch.cli import main
from gaitsearch.explore import page as page_module
from gaitsearch.explore import table as table_module

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"


@pytest.fixture(scope="module")
def table():
    t = explore.packaged_table()
    assert t is not None, "the package's table (gaitsearch/explore/tables/) is missing"
    return t


@pytest.fixture(scope="module")
def built(tmp_path_factory, table):
    """A page written by the command, with its embedded data read back."""
    path = tmp_path_factory.mktemp("explore") / "explorer.html"
    assert main(["explore", "--out", str(path)]) == 0
    return path, embedded(path.read_text())


def embedded(html, element="explorer-data"):
    m = re.search(rf'<script type="application/json" id="{element}">(.*?)</script>', html,
                  re.S)
    return json.loads(m.group(1))


# --- the table ------------------------------------------------------------------------------

def test_the_lambdas_cover_zero_to_1e12_and_crowd_the_dip_and_the_crossover():
    lams = explore.explorer_lambdas()
    assert lams.size >= 60 and lams[0] == 0.0 and lams[-1] == 1e12
    assert np.all(np.diff(lams) > 0)
    per_decade = lambda lo, hi: np.sum((lams >= lo) & (lams < hi)) / math.log10(hi / lo)
    assert per_decade(5.0, 500.0) >= 15 > 3 >= per_decade(1e4, 1e12)   # dip ~14, crossover


def test_the_packaged_table_is_the_table_of_data(table):
    """gaitsearch/explore/tables/ ships data/'s files (links), rows at every lambda."""
    for name in table_module.TABLE_FILES.values():
        assert (table_module.PACKAGED / name).read_bytes() == (DATA / name).read_bytes()
    np.testing.assert_array_equal(table.rows.lam, explore.explorer_lambdas())
    assert [c.lam for c in table.controls] == list(table.rows.lam)
    assert json.loads((DATA / "explorer.meta.json").read_text())["script"] == "explorer_table.py"


def test_the_table_holds_known_values(table):
    rows = table.rows
    zero = rows.iloc[0]
    assert abs(zero.P2 - 1 / (4 * math.pi)) < 1e-13           # the travelling wave, exactly
    assert abs(zero.P2_ansatz - 1 / (4 * math.pi)) < 1e-13
    assert abs(zero.theta_s - (1 - 1 / math.sqrt(2))) < 1e-9 and zero.travelling_s > 1 - 1e-9
    # every admissible control includes the ansatz's
    assert np.all(rows.P2 >= rows.P2_ansatz * (1 - 1e-9))
    assert np.all(rows.P2_error <= 1e-4 * rows.P2)              # the default tolerance
    # the asymptote c lambda^(1/4): within 0.1% at 1e12 (its correction falls like lambda^-1/2)
    top = rows.iloc[-1]
    assert abs(top.P2 / (table.asymptote_c * top.lam ** 0.25) - 1) < 1e-3
    # standing wave and an edge layer at fast turnover, the amplitude split as in the table
    assert top.travelling_s < 1e-6 and top.edge_width < 1e-6 < rows.iloc[0].edge_width
    amplitude = rows.amplitude_mech + rows.amplitude_chem
    np.testing.assert_allclose(amplitude, 1.0, atol=1e-7)


def test_a_row_is_what_continuum_optimum_gives_now(table):
    """The table is gs.continuum_optimum at its defaults: a row recomputed agrees."""
    i = int(np.argmin(np.abs(table.rows.lam - 1e4)))
    row, ctrl = explore.optimum_row(float(table.rows.lam[i]))
    saved = table.rows.iloc[i]
    best = gs.continuum_optimum(saved.lam)
    for key in ("P2", "P2_error", "P2_discrete", "C2_mech", "C2_chem", "amplitude_mech",
                "amplitude_chem", "edge_width", "P2_ansatz"):
        assert row[key] == pytest.approx(saved[key], rel=1e-8, abs=1e-15), key
    assert best.P2 == pytest.approx(saved.P2, rel=1e-10)
    # the stored control is the optimum's: its own forms give the certified value
    assert table.controls[i].values()["P2"] == pytest.approx(saved.P2_discrete, rel=1e-10)


def test_edge_width_of_an_even_amplitude_and_of_the_edge_layer(table):
    """The travelling wave's amplitude is spread evenly: a quarter lies within 1/8 of the
    edges, half within 1/4; at fast turnover the width scales as lambda^-1/2."""
    tw = table.controls[0]
    assert explore.edge_width(tw) == pytest.approx(0.125, abs=1e-6)
    assert explore.edge_width(tw, fraction=0.5) == pytest.approx(0.25, abs=1e-6)
    big = table.rows[table.rows.lam >= 1e8]
    scaled = big.edge_width * np.sqrt(big.lam)
    assert np.ptp(scaled) < 1e-2 * scaled.mean()


def test_a_damaged_table_is_named(tmp_path, table):
    explore.write_table(table, tmp_path, "test")
    again = explore.read_table(tmp_path)
    pd.testing.assert_frame_equal(again.rows, table.rows)
    (tmp_path / "explorer_controls.json").write_text("{not json")
    with pytest.raises(ValueError, match="explorer_controls|cannot be read"):
        explore.read_table(tmp_path)


def test_without_the_packaged_table_it_is_computed(tmp_path, monkeypatch, capsys):
    """The fallback of an install without the table: computed, with the asymptote's c from
    the edge-layer problem."""
    from gaitsearch.cli import explore as cli_explore

    monkeypatch.setattr(table_module, "PACKAGED", tmp_path / "none")
    monkeypatch.setattr(table_module, "explorer_lambdas", lambda: np.array([0.0, 100.0]))
    monkeypatch.setattr(explore, "explorer_lambdas", table_module.explorer_lambdas)
    assert explore.packaged_table() is None
    t = cli_explore._table(explore, None)
    assert list(t.rows.lam) == [0.0, 100.0]
    assert t.asymptote_c == pytest.approx(0.2074, abs=1e-4)


# --- the page -------------------------------------------------------------------------------

def test_the_page_is_one_file_with_nothing_to_fetch(built):
    path, data = built
    html = path.read_text()
    size = path.stat().st_size
    assert 1e6 < size < 15e6
    # no element takes anything from elsewhere: no src=, no <link>, no @import, no url(http
    assert not re.search(r"<(script|img|iframe|link|source|video|audio)\b[^>]*\b(src|href)=",
                         html, re.I)
    assert "@import" not in re.sub(r"<script>.*?</script>", "", html, flags=re.S)
    assert html.count("<script") == 4       # Plotly, the figures, the data, the page's script


def test_the_pages_numbers_are_the_table(built, table):
    """What the page's script reads is the table itself, to the last bit."""
    _, data = built
    for column in ("lam", "P2", "P2_error", "P2_discrete", "C2_mech", "C2_chem",
                   "amplitude_mech", "amplitude_chem", "edge_width", "P2_ansatz"):
        assert data["table"][column] == table.rows[column].tolist(), column
    assert data["asymptote_c"] == table.asymptote_c
    assert len(data["fields"]) == len(table.rows)


def test_the_fields_sum_back_to_the_frames(table):
    """The harmonics the page sums reproduce the frames of gait_frames at their times (to the
    page's quantisation, 1e-5 of each field's largest amplitude)."""
    from gaitsearch.plots import gait_frames

    i = int(np.argmin(np.abs(table.rows.lam - 1e4)))
    ctrl, lam = table.controls[i], float(table.rows.lam[i])
    f = page_module.field_data(ctrl, lam)
    fr = gait_frames(ctrl, lam, 1.0, model="first-order", periods=1, frames_per_period=12)
    tau = fr.t / fr.period
    for name, want in (("s", fr.s), ("u", fr.u), ("q", fr.rho - 1.0)):
        h = f[name]
        C = (np.array(h["re"]) + 1j * np.array(h["im"])) * h["scale"]          # (K, Ny)
        k = np.arange(1, C.shape[0] + 1)
        got = np.real(np.exp(2j * np.pi * np.outer(tau, k)) @ C)
        assert np.max(np.abs(got - want)) < 2e-5 * np.max(np.abs(want)), name
    assert f["V"]["mean"] == pytest.approx(fr.mean_V, rel=1e-9)
    assert np.array(f["y"]) == pytest.approx(fr.y, rel=1e-7, abs=1e-12)


def test_the_graded_grid_ticks_reach_into_the_edge_layer(table):
    y = page_module.field_data(table.controls[-1], 1e12)["y"]
    ticks = page_module._ticks(np.array(y))
    assert any("10<sup>\u22128</sup>" in t for t in ticks["text"])   # resolves 1e-8 at 1e12
    assert ticks["vals"] == sorted(ticks["vals"]) and ticks["vals"][0] == 0


# --- the command ----------------------------------------------------------------------------

def test_explore_adds_the_users_gaits(tmp_path, capsys):
    gait = tmp_path / "mine.json"
    assert main(["optimize", "--lam", "100", "--L", "2", "--out", str(gait)]) == 0
    capsys.readouterr()
    out = tmp_path / "page.html"
    assert main(["explore", str(gait), "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    (entry,) = summary["gaits"]
    ctrl = gs.Control.load(gait)
    assert entry["lam"] == 100.0
    assert entry["P2"] == pytest.approx(gs.evaluate(ctrl, 100.0).P2, rel=1e-12)
    assert entry["P2_optimum"] == pytest.approx(gs.continuum_optimum(100.0).P2, rel=1e-12)
    assert entry["P2"] < entry["P2_optimum"]
    (shown,) = embedded(out.read_text())["gaits"]
    assert shown["name"] == "mine.json" and shown["P2_scaled"] == pytest.approx(entry["P2"])


@pytest.mark.parametrize("content, says", [
    (None, "is not a file"),
    ("{not json", "not a readable"),
    ('{"format": "gaitsearch-segment", "dnodes": [0, 0.5]}', "not a readable"),
])
def test_a_gait_file_that_does_not_load_is_one_line_and_exit_2(tmp_path, capsys, content,
                                                                says):
    gait = tmp_path / "gait.json"
    if content is not None:
        gait.write_text(content)
    rc = main(["explore", str(gait), "--out", str(tmp_path / "page.html")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and says in err, err
    assert err.startswith("gaitsearch explore: error:")
    assert not (tmp_path / "page.html").exists()


def test_a_gait_beyond_the_table_is_refused(tmp_path, capsys):
    gait = tmp_path / "gait.json"
    gs.limits.travelling_wave().save(gait, metadata={"lam": 1e13})
    assert main(["explore", str(gait), "--out", str(tmp_path / "p.html")]) == 2
    assert "above 1e+12" in capsys.readouterr().err


def test_bad_output_paths(tmp_path, capsys):
    assert main(["explore", "--out", str(tmp_path / "page.png")]) == 2
    assert main(["explore", "--out", str(tmp_path / "no" / "page.html")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "must end in .html" in err[0] and "does not exist" in err[1]


def test_without_plotly_the_command_says_how_to_install_it(tmp_path):
    code = ("import sys; sys.modules['plotly'] = None\n"
            "from gaitsearch.cli import main\n"
            f"sys.exit(main(['explore', '--out', {str(tmp_path / 'p.html')!r}]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    line = proc.stderr.strip()
    assert len(line.splitlines()) == 1
    assert "pip install 'gaitsearch[explore]'" in line
    assert not (tmp_path / "p.html").exists()
