"""The explorer page: its size, what it costs to build, to open and to move, and its screenshots.

Rows of ``data/bench_explorer.csv`` (``quantity``, ``value``, ``unit``):

- ``page_bytes``: the page ``gaitsearch explore --out`` writes from the packaged table (no gait
  of the user's), ``plotly_bytes`` the Plotly bundle inside it, ``data_bytes`` the table and
  the fields (the ``#explorer-data`` element), ``figures_bytes`` the figures' specifications;
- ``page_build_cpu``: CPU seconds of :func:`gaitsearch.explore.write_page` (best of
  ``--repeat``);
- ``table_cpu``: CPU seconds of :func:`gaitsearch.explore.tabulate` at the 65 lambdas (one
  run: every continuum optimum and its readouts), ``table_max_row_cpu`` its slowest row, and
  ``table_max_rel_diff`` the largest relative difference of its P2* from the committed table's
  (the table is deterministic: 0 on the machine that wrote it);
- ``browser_load_wall`` / ``browser_load_cpu``: headless Chromium (tests/headless.py) opening
  the page from a file:// URL until the page's script has drawn everything (wall seconds, and
  CPU seconds of every Chromium process), best of ``--repeat``;
- ``slider_step``: milliseconds (wall) of JavaScript for one move of the slider (the readout,
  the marker, the three maps and the crawler redrawn), the median over every tabulated lambda,
  and ``slider_step_cpu`` the CPU milliseconds of every Chromium process a move, the mean over
  those moves (the wall time grows with the machine's load, the CPU time much less);
- ``requests_outside``: requests the page made to anything but itself (must be 0).

Screenshots of the whole page at lambda = 0, 13.6 (the dip), 1e4 and 1e12 go to ``--shots``
(a temporary folder by default); the one at 1e4 is also ``data/explorer_screenshot.png``, which
the docs show.  Run: ``python benchmarks/bench_explorer.py [--repeat 3] [--shots DIR]``.
"""
import argparse
import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import psutil

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "data"
sys.path.insert(0, str(ROOT / "tests"))

SHOTS = {"0": "lam0", "13.6": "dip", "1e4": "lam1e4", "1e12": "lam1e12"}
READY = "document.body.getAttribute('data-ready') === 'true'"


def chromium_cpu(browser):
    """CPU seconds (user + system) of the browser process and all its children so far."""
    root = psutil.Process(browser._proc.pid)
    total = 0.0
    for p in [root, *root.children(recursive=True)]:
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except psutil.NoSuchProcess:
            pass
    return total


def element_bytes(html, ident):
    m = re.search(rf'<script type="application/json" id="{ident}">(.*?)</script>', html, re.S)
    return len(m.group(1).encode())


def main():
    from gaitsearch import explore
    from gaitsearch.provenance import stamp
    from headless import Browser
    from plotly.offline import get_plotlyjs

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--shots", type=Path, default=None)
    args = ap.parse_args()
    shots = args.shots or Path(tempfile.mkdtemp(prefix="explorer-shots-"))
    shots.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="bench-explorer-"))
    table = explore.packaged_table()
    rows = []

    def add(quantity, value, unit):
        rows.append(dict(quantity=quantity, value=float(value), unit=unit))
        print(f"{quantity:<22} {value:>14.6g} {unit}", flush=True)

    page = work / "explorer.html"
    best = np.inf
    for _ in range(args.repeat):
        t0 = time.process_time()
        explore.write_page(page, table)
        best = min(best, time.process_time() - t0)
    html = page.read_text()
    add("page_bytes", page.stat().st_size, "bytes")
    add("plotly_bytes", len(get_plotlyjs().encode()), "bytes")
    add("data_bytes", element_bytes(html, "explorer-data"), "bytes")
    add("figures_bytes", element_bytes(html, "explorer-figures"), "bytes")
    add("page_build_cpu", best, "s")

    t0 = time.process_time()
    fresh = explore.tabulate(asymptote_c=table.asymptote_c, progress=False)
    add("table_cpu", time.process_time() - t0, "s")
    add("table_max_row_cpu", fresh.rows.cpu_seconds.max(), "s")
    add("table_max_rel_diff",
        np.max(np.abs(fresh.rows.P2.to_numpy() / table.rows.P2.to_numpy() - 1)), "1")

    url = page.resolve().as_uri()
    with Browser(timeout=300) as b:
        walls, cpus, outside = [], [], []
        for _ in range(args.repeat):
            p = b.new_page(1400, 1000)
            c0, w0 = chromium_cpu(b), time.perf_counter()
            p.goto(url + "#lam=1e4", timeout=300)
            p.wait_for(READY, timeout=300, interval=0.02)
            walls.append(time.perf_counter() - w0)
            cpus.append(chromium_cpu(b) - c0)
            outside += [u for u in p.requests if not u.startswith(("data:", url))]
        add("browser_load_wall", min(walls), "s")
        add("browser_load_cpu", min(cpus), "s")
        c0 = chromium_cpu(b)
        steps = p.evaluate(
            "(() => { const s = document.getElementById('lam-slider'), out = [];"
            " for (const x of " + json.dumps(explore.page._slider_x(table.rows.lam).tolist())
            + ") { const t0 = performance.now(); s.value = String(x);"
            " s.dispatchEvent(new Event('input', {bubbles: true}));"
            " out.push(performance.now() - t0); } return out; })()")
        add("slider_step_cpu", 1e3 * (chromium_cpu(b) - c0) / len(steps), "ms")
        add("slider_step", float(np.median(steps)), "ms")
        for fragment, name in SHOTS.items():
            p.evaluate(f"location.hash = '#lam={fragment}'")
            time.sleep(0.5)
            shot = p.screenshot(shots / f"explorer_{name}.png")
            text = p.evaluate("document.getElementById('readout').textContent")
            print(f"screenshot {fragment}: {shot} ({text})")
            if name == "lam1e4":
                (OUT / "explorer_screenshot.png").write_bytes(shot.read_bytes())
        outside += [u for u in p.requests if not u.startswith(("data:", url))]
    add("requests_outside", len(outside), "requests")
    stamp(pd.DataFrame(rows), OUT / "bench_explorer.csv", script=__file__,
          params=dict(repeat=args.repeat, lambdas=len(table.rows),
                      timers="process_time (build, table); perf_counter and psutil CPU of "
                             "every Chromium process (load), best of repeat; performance.now "
                             "(slider, median)",
                      chromium=b.version,
                      python=sys.version.split()[0], cpu_count=os.cpu_count(),
                      load_1min=os.getloadavg()[0]))


if __name__ == "__main__":
    main()
