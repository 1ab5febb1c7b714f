"""Suite-wide settings.

Hypothesis is derandomised: every run draws the same examples (seeded from each test's name),
so the suite's outcome does not depend on the run.  ``HYPOTHESIS_PROFILE=explore`` draws fresh
examples for local bug hunting.  The experiments' folder is on ``sys.path``, so that tests
import its driver and helpers (``run_all``, ``_local``) as the scripts do."""
import os
import sys
from pathlib import Path

from hypothesis import settings

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", derandomize=False, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
