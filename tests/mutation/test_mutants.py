"""The mutant list is well formed and every mutant still applies to the current code.

When this fails after a change to a file a mutant targets, update that
mutant's ``find``/``replace`` in ``tests/mutation/mutants.toml`` so that it
still plants the same bug (docs/testing.md).
"""

from collections import Counter

import pytest

from mutation.run import AREAS, MutantError, Mutant, check_applies, load_mutants


def test_every_mutant_applies_exactly_once():
    mutants = load_mutants()
    assert check_applies(mutants) == []


def test_the_list_covers_every_area_the_harness_promises():
    mutants = load_mutants()
    assert len(mutants) >= 25
    areas = Counter(m.area for m in mutants)
    for area in ("operators", "tree", "controller", "monitor", "game", "checker", "abstraction", "dynamics", "properties"):
        assert areas[area] >= 1, area
    assert set(areas) <= set(AREAS)


def test_a_mutant_that_no_longer_applies_is_reported():
    m = Mutant("x", "tree", "f.py", "a = 1", "a = 2", "k", "w")
    assert m.apply("b\na = 1\n") == "b\na = 2\n"
    with pytest.raises(MutantError, match="occurs 0 times"):
        m.apply("nothing here")
    with pytest.raises(MutantError, match="occurs 2 times"):
        m.apply("a = 1\na = 1\n")
