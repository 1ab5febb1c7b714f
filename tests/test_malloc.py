"""gaitsearch.linalg.malloc: the continuum optimum's temporaries reused, not faulted in again.

Each case runs in a fresh interpreter (the thresholds are set once per process).  The page
faults are counted by getrusage: with glibc's default thresholds every continuum optimum at
lambda = 1e6 maps its blocks afresh (about 2400 minor faults a call after warm-up), with the
thresholds of keep_freed_memory it reuses them (none measured)."""
import json
import os
import subprocess
import sys
from pathlib import Path

from gaitsearch.linalg import malloc

ROOT = Path(__file__).resolve().parents[1]

FAULTS = """
import json, resource
import gaitsearch as gs
from gaitsearch.linalg import malloc
for _ in range(2):
    gs.continuum_optimum(1e6, progress=False)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(3):
    gs.continuum_optimum(1e6, progress=False)
after = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
print(json.dumps(dict(set=malloc.keep_freed_memory(), faults=(after - before) / 3)))
"""


def _run(code, **env):
    environ = {k: v for k, v in os.environ.items()
               if not k.startswith("MALLOC_") and k != "GLIBC_TUNABLES"}
    environ.update(env, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=environ, timeout=300, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_thresholds_are_set_once_on_glibc_and_left_to_the_environment():
    code = ("import json; from gaitsearch.linalg import malloc; "
            "print(json.dumps([malloc.keep_freed_memory(), malloc.keep_freed_memory(), "
            "malloc._glibc()]))")
    first, second, glibc = _run(code)
    assert first == second == glibc
    assert _run(code, MALLOC_TRIM_THRESHOLD_="131072")[:2] == [False, False]
    assert _run(code, GLIBC_TUNABLES="glibc.malloc.mmap_threshold=131072")[:2] == [False, False]


def test_continuum_optima_reuse_their_temporaries():
    tuned = _run(FAULTS)
    untuned = _run(FAULTS, MALLOC_MMAP_THRESHOLD_="131072", MALLOC_TRIM_THRESHOLD_="262144")
    assert untuned["set"] is False and untuned["faults"] > 1000
    assert tuned["set"] is malloc._glibc()
    if tuned["set"]:
        assert tuned["faults"] < 100, tuned
