"""Hypothesis settings profiles, registered in one place.

``dev`` (default): quick local runs. ``ci``: derandomised, bounded, prints the
blob to reproduce a failure. ``campaign``: long runs (``HYPOTHESIS_PROFILE=campaign``).
"""

import os

from hypothesis import HealthCheck, settings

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
