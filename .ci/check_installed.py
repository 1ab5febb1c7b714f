"""The installed package stands alone: run by ``.ci/run`` with the Python of a fresh virtual
environment into which the wheel (``python -m build``) was installed, from a folder outside the
source tree.

Checks that ``gaitsearch`` is imported from that environment, not from the checkout; that the
public API answers (a few small calls); that every command of the ``gaitsearch`` script works
(evaluate, optimize, continuum, search, sweep, sweep --check, animate, explore); and that every
Python example
of the documentation runs, each page in a fresh folder (as tests/test_docs.py runs them from
the source tree).

Usage: ``VENV/bin/python check_installed.py REPO`` (REPO: the checkout, read only for the
documentation's pages).  Exits non-zero on the first failure.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
SPEC = """
[sweep]
name = "installed"
seed = 1

[params]
L = 1
K = 1

[[grid]]
kind = "evaluate"
control = ["travelling_wave", "random"]
lam = [0.0, 10.0]

[[grid]]
kind = "optimize"
lam = [1.0]
"""


def check(condition, what):
    if not condition:
        raise SystemExit(f"check_installed: FAILED: {what}")
    print(f"check_installed: ok: {what}", flush=True)


def run(*argv):
    """The installed ``gaitsearch`` script; its stdout (the command must succeed)."""
    script = Path(sys.executable).with_name("gaitsearch")
    proc = subprocess.run([str(script), *map(str, argv)], capture_output=True, text=True)
    check(proc.returncode == 0, f"gaitsearch {' '.join(map(str, argv))} (exit "
          f"{proc.returncode}: {proc.stderr.strip()[-500:]})")
    return proc.stdout


def api():
    import gaitsearch as gs

    tw = gs.limits.travelling_wave()
    ev = gs.evaluate(tw, 0.0)
    check(abs(ev.P2 - gs.limits.P2_slow_turnover) < 1e-12, "gs.evaluate (spectral)")
    check(abs(gs.evaluate(tw, 1.0, method="fd", tol=1e-6).P2 - gs.evaluate(tw, 1.0).P2) < 1e-5,
          "gs.evaluate (finite differences)")
    gait = gs.optimize(gs.Basis(), 1.0)
    check(gait.P2 > 0 and gait.upper_bound - gait.P2 < 1e-9, "gs.optimize")
    table = gs.random_search(gs.Basis(), 1.0, n_samples=300, seed=0)
    check(table["P2"].iloc[0] <= gait.upper_bound + 1e-9, "gs.random_search")
    cont = gs.continuum_optimum(1.0, tol=1e-3)
    check(cont.P2 >= gait.P2 - 1e-6, "gs.continuum_optimum")
    from gaitsearch import provenance
    check(provenance.source_tree() is None and provenance.code_version() == gs.__version__,
          "provenance: an installed package records its version, no commit")
    ctrl = gs.Control.from_modes(tw.to_modes(), tw.omega)
    check(abs(gs.evaluate(ctrl, 0.0).P2 - ev.P2) < 1e-12, "gs.Control.from_modes")


def cli(work):
    version = run("--version")
    check(version.startswith("gaitsearch "), "gaitsearch --version")
    out = json.loads(run("evaluate", "travelling_wave", "--lam", "1"))
    check(out["P2"] > 0, "gaitsearch evaluate")
    run("optimize", "--lam", "1", "--out", work / "gait.json")
    back = json.loads(run("evaluate", work / "gait.json"))
    check(back["lam_source"].startswith("saved"), "gaitsearch optimize, evaluate of its gait")
    run("continuum", "--lam", "1", "--tol", "1e-3", "--out", work / "continuum.json")
    run("search", "--lam", "1", "--n-samples", "300", "--keep", "2", "--out", work / "found",
        "--quiet")
    check(len(list((work / "found").glob("gait_*.json"))) >= 1, "gaitsearch search")
    (work / "spec.toml").write_text(SPEC)
    run("sweep", work / "spec.toml", "--out", work / "sweep", "--quiet")
    run("sweep", "--check", work / "sweep", work / "spec.toml")
    check((work / "sweep" / "results.csv").exists(), "gaitsearch sweep, sweep --check")
    run("animate", "travelling_wave", "--model", "first-order", "--periods", "1",
        "--frames-per-period", "4", "--dpi", "30", "--out", work / "tw.gif")
    check((work / "tw.gif").stat().st_size > 0, "gaitsearch animate")
    # the explorer reads the table shipped in the wheel (computing it would take a minute)
    from gaitsearch import explore

    check(explore.packaged_table() is not None and
          "site-packages" in str(explore.table.PACKAGED), "the explorer's table in the wheel")
    page = json.loads(run("explore", work / "gait.json", "--out", work / "explorer.html"))
    check(page["lambdas"] >= 60 and len(page["gaits"]) == 1 and
          (work / "explorer.html").stat().st_size == page["bytes"], "gaitsearch explore")


def docs(repo):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pages = sorted(p for p in (repo / "docs").rglob("*.md") if BLOCK.search(p.read_text()))
    check(len(pages) > 0, "documentation pages with examples found")
    here = Path.cwd()
    for page in pages:
        folder = Path(tempfile.mkdtemp(prefix="docs-"))
        os.chdir(folder)
        namespace = {"__name__": "__docs__"}
        try:
            for i, block in enumerate(BLOCK.findall(page.read_text())):
                exec(compile(block, f"{page.name}[block {i}]", "exec"), namespace)
        finally:
            plt.close("all")
            os.chdir(here)
            shutil.rmtree(folder, ignore_errors=True)
        check(True, f"examples of {page.relative_to(repo)}")


def main():
    repo = Path(sys.argv[1]).resolve()
    import gaitsearch

    where = Path(gaitsearch.__file__).resolve()
    check(repo not in where.parents and Path(sys.prefix).resolve() in where.parents,
          f"gaitsearch imported from the environment ({where})")
    check(repo not in Path.cwd().resolve().parents and Path.cwd().resolve() != repo,
          "run outside the source tree")
    api()
    with tempfile.TemporaryDirectory(prefix="installed-") as tmp:
        cli(Path(tmp))
    docs(repo)
    print("check_installed: the installed package works on its own", flush=True)


if __name__ == "__main__":
    main()
