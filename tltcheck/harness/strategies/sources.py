"""Sources of choices: one generator code path for Hypothesis and for seeded campaigns.

A generator (``draw_*``) is written against a :class:`_Source`: either a
:class:`RandomSource` (a seeded numpy generator: campaigns, benchmarks) or
a :class:`_HypothesisSource` (Hypothesis's ``draw``, which then shrinks the
choices). :func:`_from_draw` turns a generator into its Hypothesis strategy.
The argument checks shared by the generators live here too.
"""

from __future__ import annotations

from typing import Any, Callable, Protocol, Sequence

import numpy as np
from hypothesis import strategies as st

from ...errors import InvalidArgument

__all__ = ["RandomSource"]


# ------------------------------------------------------------------ sources
class _Source(Protocol):
    def integer(self, lo: int, hi: int) -> int: ...

    def chance(self, p: float) -> bool: ...

    def pick(self, weights: Sequence[float]) -> int: ...


def _units(weights: Sequence[float]) -> list[int]:
    # weights as integer units, so both sources choose with the same odds and
    # a zero weight can never be chosen
    units = [int(round(w * 1000)) if w > 0 else 0 for w in weights]
    if sum(units) == 0:
        raise InvalidArgument("at least one weight must be positive")
    return units


def _select(units: list[int], r: int) -> int:
    for i, w in enumerate(units):
        if r < w:
            return i
        r -= w
    raise AssertionError("unreachable: r is below the sum of the units")


class RandomSource:
    """Choices from a seeded numpy generator (campaigns, benchmarks).

    Parameters
    ----------
    rng : numpy.random.Generator

    Examples
    --------
    >>> a = RandomSource.for_case(1, 5); b = RandomSource.for_case(1, 5)
    >>> [a.integer(0, 9) for _ in range(4)] == [b.integer(0, 9) for _ in range(4)]
    True
    """

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    @classmethod
    def for_case(cls, seed: int, index: int, stream: int = 0) -> "RandomSource":
        """The source of case ``index`` of a campaign with ``seed``.

        Seeded through :class:`numpy.random.SeedSequence` with the entropy
        ``(seed, index, stream)``, so cases are independent of each other
        and of the order in which they are run.
        """
        return cls(np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), int(index), int(stream)]))))

    def integer(self, lo: int, hi: int) -> int:
        return int(self.rng.integers(lo, hi + 1))

    def chance(self, p: float) -> bool:
        return bool(p > 0 and self.rng.random() < p)

    def pick(self, weights: Sequence[float]) -> int:
        units = _units(weights)
        return _select(units, int(self.rng.integers(0, sum(units))))


class _HypothesisSource:
    """Choices drawn through Hypothesis, arranged to shrink to the first/least option."""

    def __init__(self, draw: Callable[[st.SearchStrategy], Any]):
        self.draw = draw

    def integer(self, lo: int, hi: int) -> int:
        return lo if hi <= lo else self.draw(st.integers(lo, hi))

    def chance(self, p: float) -> bool:
        if p <= 0:
            return False
        if p >= 1:
            return True
        # 0 (where Hypothesis shrinks to) means "no"
        return self.draw(st.integers(0, 9999)) >= 10000 - int(round(p * 10000))

    def pick(self, weights: Sequence[float]) -> int:
        units = _units(weights)
        return _select(units, self.draw(st.integers(0, sum(units) - 1)))



def _check_range(name_lo: str, lo: int, name_hi: str, hi: int, least: int) -> None:
    if int(lo) != lo or int(hi) != hi:
        raise InvalidArgument(f"{name_lo} and {name_hi} must be integers")
    if lo < least:
        raise InvalidArgument(f"{name_lo} must be at least {least}, got {lo}")
    if hi < lo:
        raise InvalidArgument(f"{name_hi}={hi} is below {name_lo}={lo}")


def _check_rate(name: str, p: float) -> None:
    if not (0.0 <= float(p) <= 1.0):
        raise InvalidArgument(f"{name} must lie in [0, 1], got {p}")



def _check_ap(ap: Sequence[str]) -> tuple[str, ...]:
    ap = tuple(ap)
    if not ap or not all(isinstance(a, str) and a for a in ap):
        raise InvalidArgument(f"ap must be a non-empty sequence of names, got {ap!r}")
    return ap


def _from_draw(draw_fn: Callable[..., Any], **knobs: Any) -> st.SearchStrategy:
    """The Hypothesis strategy of a ``draw_*`` generator: one generator serves
    both Hypothesis (which then shrinks it) and the seeded campaign source."""

    @st.composite
    def _strategy(draw):
        return draw_fn(_HypothesisSource(draw), **knobs)

    return _strategy()
