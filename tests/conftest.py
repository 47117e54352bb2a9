"""Shared test settings."""

import os

from hypothesis import settings

# In CI the property tests are derandomised, so a run is reproducible; locally
# they explore new examples every time.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
