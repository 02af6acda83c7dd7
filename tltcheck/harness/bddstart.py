"""Imported by the runner's fork server first, before Spot (``runner.PRELOAD``): BuDDy's table
starts small (:func:`tltcheck.harness.clean.start_buddy`), so that the collection that brings a
case process back to its clean state after each case is cheap."""

from __future__ import annotations

from .clean import start_buddy

#: Whether this process started BuDDy (False: Spot was loaded first, or its BuDDy was not found).
STARTED = start_buddy()
