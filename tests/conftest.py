"""Suite-wide settings.

Hypothesis is derandomised: every run draws the same examples (seeded from each test's name),
so the suite's outcome does not depend on the run.  ``HYPOTHESIS_PROFILE=explore`` draws fresh
examples for local bug hunting."""
import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", derandomize=False, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
