"""Hypothesis settings profiles, registered in one place.

``dev`` (default): quick local runs. ``ci``: derandomised, bounded, prints the
blob to reproduce a failure. ``campaign``: long runs (``HYPOTHESIS_PROFILE=campaign``).
"""

import atexit
import os
import shutil
import tempfile

from hypothesis import HealthCheck, settings

# The tests never read or fill the user's abstraction cache (~/.cache/tltcheck/abstractions, or their own
# TLTCHECK_CACHE_DIR): an entry built by work-in-progress code must not reach them, and a hit from their
# cache must not hide a change to the abstraction from the tests. Every run gets a fresh directory, removed
# at the end; TLTCHECK_TEST_CACHE_DIR names a directory of the tests' own to keep between runs instead
# (the cache key covers the code, so a kept entry is never one of other code). Subprocesses inherit it.
if os.environ.get("TLTCHECK_TEST_CACHE_DIR"):
    os.environ["TLTCHECK_CACHE_DIR"] = os.environ["TLTCHECK_TEST_CACHE_DIR"]
else:
    _cache = tempfile.mkdtemp(prefix="tltcheck-test-cache-")
    os.environ["TLTCHECK_CACHE_DIR"] = _cache
    atexit.register(shutil.rmtree, _cache, ignore_errors=True)

settings.register_profile("dev", max_examples=60, deadline=None)
settings.register_profile(
    "ci",
    max_examples=80,
    deadline=None,
    derandomize=True,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.register_profile("campaign", max_examples=5000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))


def examples(n: int) -> int:
    """``max_examples`` for a test that asks for ``n``: an explicit
    ``@settings(max_examples=n)`` would override the profile, so tests ask
    through this function, which keeps ``n`` under ``dev``/``ci`` and lets the
    ``campaign`` profile search at least as hard as its own budget."""
    if os.environ.get("HYPOTHESIS_PROFILE") == "campaign":
        return max(n, settings.get_profile("campaign").max_examples)
    return n
