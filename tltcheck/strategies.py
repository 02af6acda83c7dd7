"""Public alias of :mod:`tltcheck.harness.strategies` (``from tltcheck.strategies import systems``)."""

from .harness.strategies import *  # noqa: F401,F403
from .harness.strategies import __all__  # noqa: F401
