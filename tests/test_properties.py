"""The soundness properties: the invariants docs/semantics.md §6 requires hold on random
cases (ci profile), and each check reports a planted violation with a witness."""

import numpy as np
import pytest
import spot
from hypothesis import example, given

from tltcheck import strategies as tst
from tltcheck.harness.properties import (HOLDS, PROPERTIES, SKIPPED, VIOLATED, CaseContext, exact_fragment,
                                 run_property)
from tltcheck.system import CTS

small_cases = tst.cases(tst.systems(max_states=5, max_inputs=2, max_successors=2, deadlock_rate=0.1),
                        lambda ap: tst.formulas(ap, max_size=8))
exact_cases = tst.cases(tst.systems(max_states=5, max_inputs=2, max_successors=2, deadlock_rate=0.1),
                        lambda ap: tst.exact_formulas(ap))

# the paper's rules over-claim on "!(X!a M a)" (tree form (Xa U !a) | GXa):
# the until's left operand Xa and its progress towards !a need different inputs
# (found and shrunk by a campaign): at state 1, input 1 makes X a true and
# input 0 makes progress to !a; the tree's union counts both at once
OVERCLAIM = CTS.from_edges(4, 2, [0, 1, 1, 2, 3], [0, 0, 1, 0, 0], [1, 2, 3, 0, 0], {"a": [1, 3]})


@pytest.mark.parametrize("until", ["set", "layered"])
@pytest.mark.parametrize("selection", ["any", "time-optimal"])
@given(case=small_cases)
def test_certified_within_root_and_winning(case, until, selection):
    r = run_property("certified_subset_root_winning", CaseContext(case.system, case.formula), until, selection)
    assert r.status == HOLDS, r.to_dict()


@given(case=exact_cases)
def test_root_equals_winning_on_the_exact_fragment(case):
    r = run_property("root_equals_winning_exact", CaseContext(case.system, case.formula))
    assert r.status == HOLDS, r.to_dict()


@pytest.mark.parametrize("until", ["set", "layered"])
@given(case=small_cases)
def test_progressed_trees_equal_rebuilt_trees(case, until):
    r = run_property("progression_matches_rebuild", CaseContext(case.system, case.formula), until, "any")
    assert r.status == HOLDS, r.to_dict()


@given(case=small_cases)
def test_every_witness_replays(case):
    r = run_property("witnesses_replay", CaseContext(case.system, case.formula), "set", "time-optimal")
    assert r.status == HOLDS, r.to_dict()


@given(case=small_cases)
def test_universal_within_model_checking_within_existential(case):
    r = run_property("universal_mc_existential", CaseContext(case.system, case.formula))
    assert r.status == HOLDS, r.to_dict()


def test_root_subset_winning_reports_the_overclaim():
    ctx = CaseContext(OVERCLAIM, "!(X!a M a)")
    r = run_property("root_subset_winning", ctx)
    assert r.status == VIOLATED
    x = r.witness["state"]
    assert x == 1 and ctx.root[x] and not ctx.winning[x]
    # the formula as written is what the tree was built for
    assert str(ctx.formula) == "!(X!a M a)"


class PlantedContext(CaseContext):
    """A context whose exact side is wrong: every check must notice."""

    def __init__(self, system, formula, winning=None, certified=None):
        super().__init__(system, formula)
        self._w, self._c = winning, certified

    @property
    def winning(self):
        return self._w if self._w is not None else super().winning

    def certified(self, until, selection):
        return self._c if self._c is not None else super().certified(until, selection)


def test_planted_violations_are_reported():
    s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1]})
    none = np.zeros(2, dtype=bool)
    every = np.ones(2, dtype=bool)
    r = run_property("root_subset_winning", PlantedContext(s, "F a", winning=none))
    assert r.status == VIOLATED and r.witness["state"] == 0
    r = run_property("root_equals_winning_exact", PlantedContext(s, "F a", winning=np.array([True, False])))
    assert r.status == VIOLATED and r.witness["root_only"] == [1]
    r = run_property("certified_subset_root_winning", PlantedContext(s, "G a", certified=every), "set", "any")
    assert r.status == VIOLATED and r.witness["outside_root"] == [0]


def test_exact_fragment():
    for f in ["a U b", "F (a | !b)", "G a", "X !a", "a & b", "true", "!(a U b) | a"]:
        assert exact_fragment(f) == (f not in ("!(a U b) | a",)), f
    for f in ["F G a", "a W b", "X X a", "(a U b) & G a", "F(a & X b)"]:
        assert not exact_fragment(f), f


def test_non_applicable_and_unknown():
    s = CTS.from_edges(1, 1, [0], [0], [0], {"a": [0]})
    assert run_property("root_equals_winning_exact", CaseContext(s, "F G a")).status == SKIPPED
    with pytest.raises(ValueError, match="unknown property"):
        run_property("no_such_property", CaseContext(s, "a"))
    assert set(PROPERTIES) >= {"root_subset_winning", "certified_subset_root_winning", "root_equals_winning_exact",
                              "progression_matches_rebuild", "witnesses_replay", "universal_mc_existential"}


def test_records_are_json_ready():
    import json

    ctx = CaseContext(OVERCLAIM, "!(X!a M a)")
    for name in PROPERTIES:
        rec = run_property(name, ctx, "layered", "time-optimal").to_dict()
        assert json.loads(json.dumps(rec)) == rec
