"""The explorer page in a real browser: headless Chromium (tests/headless.py), offline.

The page is written by ``gaitsearch explore`` with one gait of the user's, opened from a
file:// URL at two fragments, driven through its own document (the slider moved by setting its
value and sending an ``input`` event, the fragment edited, the play button clicked), and every
request it makes is recorded: none may leave the file.  A screenshot is saved (into
``$GAITSEARCH_SCREENSHOTS`` when set, else pytest's temporary folder;
``benchmarks/bench_explorer.py`` makes the one the docs show).

Without Chromium every test here fails, saying how to install it (``.ci/run`` installs it when
missing): a page nobody opened is not tested.  One browser serves every test of the module.
"""
from __future__ import annotations

import math
import os
import re
import time
from pathlib import Path

import numpy as np
import pytest

from gaitsearch import explore
from gaitsearch.cli import main
from headless import INSTALL_HINT, Browser, find_chromium

READOUT = re.compile(r"^\u03bb = (\S+), P2\* = (\S+) \(error estimate \S+\)$")


@pytest.fixture(scope="module")
def table():
    return explore.packaged_table()


@pytest.fixture(scope="module")
def page_url(tmp_path_factory):
    folder = tmp_path_factory.mktemp("explorer-page")
    gait = folder / "my_gait.json"
    assert main(["optimize", "--lam", "1000", "--L", "3", "--out", str(gait)]) == 0
    path = folder / "explorer.html"
    assert main(["explore", str(gait), "--out", str(path)]) == 0
    return path.resolve().as_uri()


@pytest.fixture(scope="module")
def browser():
    if find_chromium() is None:
        pytest.fail(INSTALL_HINT)
    with Browser(timeout=180) as b:
        yield b


@pytest.fixture(scope="module")
def page(browser, page_url):
    p = browser.new_page(1400, 1000)
    p.goto(page_url + "#lam=1e4", timeout=300)
    p.wait_for("document.body.getAttribute('data-ready') === 'true'", timeout=120)
    return p


def readout(page):
    return page.evaluate("document.getElementById('readout').textContent")


def nearest_row(table, lam):
    """The tabulated lambda nearest to lam on the slider's scale (log10, 0 at -3)."""
    x = np.where(table.rows.lam > 0, np.log10(np.maximum(table.rows.lam, 1e-300)), -3.0)
    want = math.log10(lam) if lam > 0 else -3.0
    return table.rows.iloc[int(np.argmin(np.abs(x - want)))]


def check_readout(page, row):
    text = readout(page)
    m = READOUT.match(text)
    assert m, text
    assert float(m.group(1)) == pytest.approx(row.lam, rel=1e-4)
    assert float(m.group(2)) == float(f"{row.P2:.5g}"), (text, row.P2)
    digits = m.group(2).lstrip("0.").replace(".", "")
    assert len(digits) == 5, text                       # 5 significant digits


def settle(page, seconds=0.3):
    time.sleep(seconds)
    page.evaluate("1")


def test_the_readout_is_the_tables_at_the_opening_fragment(page, table):
    check_readout(page, nearest_row(table, 1e4))
    assert page.evaluate("location.hash") == "#lam=1e4"        # a shared link stays as it is
    assert page.evaluate("document.getElementById('status').textContent") == ""


def test_a_second_fragment_opens_its_lambda(browser, page_url, table):
    p = browser.new_page(1200, 900)
    try:
        p.goto(page_url + "#lam=13.6", timeout=300)                # near the dip
        p.wait_for("document.body.getAttribute('data-ready') === 'true'", timeout=120)
        row = nearest_row(table, 13.6)
        assert row.lam != 13.6
        check_readout(p, row)
        outside = [u for u in p.requests if not u.startswith(("data:", page_url))]
        assert outside == [] and p.console_errors == []
    finally:
        p.close()


def test_moving_the_slider_changes_the_readout_and_the_fragment(page, table):
    before = readout(page)
    page.evaluate("(() => { const s = document.getElementById('lam-slider'); s.value = '8';"
                  " s.dispatchEvent(new Event('input', {bubbles: true})); })()")
    settle(page)
    assert readout(page) != before
    check_readout(page, nearest_row(table, 1e8))
    assert page.evaluate("location.hash") == "#lam=1e8"
    page.evaluate("(() => { const s = document.getElementById('lam-slider'); s.value = '-3';"
                  " s.dispatchEvent(new Event('input', {bubbles: true})); })()")
    settle(page)
    check_readout(page, table.rows.iloc[0])
    assert page.evaluate("location.hash") == "#lam=0"


def test_editing_the_fragment_moves_the_view(page, table):
    page.evaluate("location.hash = '#lam=3e11'")
    page.wait_for("document.getElementById('readout').textContent.startsWith('\u03bb = 3.1623e11')",
                  timeout=60)
    check_readout(page, nearest_row(table, 3e11))
    assert float(page.evaluate("document.getElementById('lam-slider').value")) == \
        pytest.approx(math.log10(nearest_row(table, 3e11).lam))


@pytest.mark.parametrize("fragment", ["#lam=abc", "#lam=-1", "#lam=2e12", "#lam=", "#x=5",
                                      "#lam=1e4x"])
def test_a_bad_fragment_selects_nothing_and_says_so(page, fragment):
    page.evaluate(f"location.hash = {fragment!r}")
    page.wait_for("document.getElementById('readout').textContent === 'no \u03bb selected'",
                  timeout=60)
    status = page.evaluate("document.getElementById('status').textContent")
    assert "nothing is selected" in status and "[0, 1e12]" in status
    assert page.evaluate("document.getElementById('details').textContent").endswith(
        "No \u03bb is selected.")
    page.evaluate("location.hash = '#lam=1'")                  # and it recovers
    page.wait_for("document.getElementById('readout').textContent.startsWith('\u03bb = 1,')",
                  timeout=60)


def test_play_moves_the_crawler_and_pause_stops_it(page):
    page.evaluate("location.hash = '#lam=100'")
    page.wait_for("document.getElementById('readout').textContent.startsWith('\u03bb = 100,')",
                  timeout=60)
    clock = "document.getElementById('clock').textContent"
    ranges = ("(() => { const l = document.getElementById('fig-crawler').layout;"
              " return [l.yaxis2.range, l.yaxis3.range]; })()")
    start, fixed = page.evaluate(clock), page.evaluate(ranges)
    page.evaluate("document.getElementById('play').click()")
    assert page.evaluate("document.getElementById('play').textContent") == "Pause"
    page.wait_for(f"{clock} !== {start!r}", timeout=60)
    assert page.evaluate(ranges) == fixed          # the axes hold the whole movie, not a frame
    page.evaluate("document.getElementById('play').click()")
    assert page.evaluate("document.getElementById('play').textContent") == "Play"
    stopped = page.evaluate(clock)
    settle(page, 0.5)
    assert page.evaluate(clock) == stopped


def test_the_users_gait_is_listed_and_shown(page):
    assert "my_gait.json" in page.evaluate("document.getElementById('gaits').textContent")
    page.evaluate("document.querySelector('#gaits input[value=\"0\"]').click()")
    settle(page)
    assert page.evaluate("document.getElementById('maps-title').textContent") == \
        "Space-time maps of your gait my_gait.json at \u03bb = 1000"
    page.evaluate("document.querySelector('#gaits input[value=\"optimum\"]').click()")
    settle(page)
    assert "the optimum" in page.evaluate("document.getElementById('maps-title').textContent")


def test_the_page_made_no_request_and_a_screenshot_is_saved(page, page_url, tmp_path):
    outside = [u for u in page.requests if not u.startswith(("data:", page_url))]
    assert outside == [], outside
    assert page.console_errors == []
    page.evaluate("location.hash = '#lam=1e4'")
    page.wait_for("document.getElementById('readout').textContent.startsWith('\u03bb = 1e4,')",
                  timeout=60)
    folder = Path(os.environ.get("GAITSEARCH_SCREENSHOTS") or tmp_path)
    folder.mkdir(parents=True, exist_ok=True)
    shot = page.screenshot(folder / "explorer.png")
    head = shot.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    assert width == 1400 and height > 1000
    print(f"screenshot: {shot}")


def test_the_request_recorder_sees_a_request(browser, tmp_path):
    """The recorder and the isolation work: a page that asks for a script elsewhere is seen
    asking, and its request fails."""
    html = tmp_path / "asks.html"
    html.write_text('<html><body><script src="http://example.invalid/x.js"></script>'
                    '<img src="https://192.0.2.1/a.png"></body></html>')
    p = browser.new_page(400, 300)
    p.goto(html.as_uri(), timeout=120)
    settle(p, 0.5)
    outside = [u for u in p.requests if not u.startswith(("data:", html.as_uri()))]
    assert sorted(outside) == ["http://example.invalid/x.js", "https://192.0.2.1/a.png"]
    assert len(p.failed) == 2
