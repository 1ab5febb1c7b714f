"""The README's sentence on how long the two set-up commands take (its "setup" block), read
from data/bench_setup.csv (``benchmarks/bench_setup.py``): their CPU time, the commands' own
work (the wall time, which on a shared machine also measures the other work there, is on the
Performance page)."""
from __future__ import annotations

PAGE = "README.md"
BLOCK = "setup"


def minutes(seconds: float) -> str:
    """``about N minutes`` to the nearest half minute (``about a minute`` for one)."""
    m = max(round(float(seconds) / 30.0) / 2.0, 0.5)
    if m == 1:
        return "about a minute"
    return f"about {m:g} minutes" if m != 0.5 else "about half a minute"


def values(data):
    d = data("bench_setup").set_index("what")
    first = d.loc["main job, first run (kernels compiled)"]
    again = d.loc["main job, second run (kernels cached)"]
    suite = d.loc["test suite"]
    return dict(first_cpu=round(first.cpu_seconds), again_cpu=round(again.cpu_seconds),
                suite_cpu=minutes(suite.cpu_seconds),
                cores=data.meta("bench_setup")["params"]["cpu_count"])
