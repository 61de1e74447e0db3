"""Test-suite settings shared by every package's tests."""

import os

from hypothesis import settings

# Property tests are derandomized so that CI and every developer see the same examples (a
# failure is reproducible, never a flake); HYPOTHESIS_PROFILE=explore searches anew each run.
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
