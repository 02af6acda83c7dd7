"""The exactness properties (docs/testing.md): the controller, its costs and the
incremental relabelling against naive references, and certified = root = W
where that is a theorem; each property also reports a planted bug.

Inclusions (``certified ⊆ root ∩ W``) cannot see a controller that offers too
much or a checker that is too strict: both only shrink ``certified``. These
properties can. The ``@example`` pins are the shrunk failures the properties
found on the planted bugs of tests/mutation (each kills its mutant whatever
Hypothesis draws).
"""

import numpy as np
import pytest
import spot
from hypothesis import example, given, settings

from conftest import examples
from tltcheck import strategies as tst
from tltcheck.harness.properties import (HOLDS, SKIPPED, VIOLATED, CaseContext, exact_combination,
                                         run_property)
from tltcheck.harness.reference import INF, NaiveTree
from tltcheck.harness.strategies import Case
from tltcheck.system import CTS
from tltcheck.tlt.controller import TreeController
from tltcheck.tlt.tree import TreeBuilder

UNTILS = ("set", "layered")
SELECTIONS = ("any", "time-optimal", "first", "lexicographic")

small_cases = tst.cases(tst.systems(max_states=5, max_inputs=3, max_successors=2, deadlock_rate=0.15),
                        lambda ap: tst.formulas(ap, max_size=8))
combination_cases = tst.cases(tst.systems(max_states=5, max_inputs=3, max_successors=3, deadlock_rate=0.1),
                              lambda ap: tst.exact_combinations(ap))


def case(n, m, src, inp, dst, labels, formula):
    s = CTS.from_edges(n, m, src, inp, dst, labels, ("a", "b"))
    return Case(s, spot.formula(formula))


# a leaf may only offer inputs that keep the run alive: input 1 of state 0 leads to the deadlock 1
LEAF_INTO_DEADLOCK = case(2, 2, [0, 0], [0, 1], [0, 1], {"a": [0], "b": []}, "a")
# C_{G X b} needs C_{X b}: at 0, input 0 stays in RCI(Pre(b)) = {0, 2} but not in b
G_X_B = case(3, 2, [0, 0, 2], [0, 1, 0], [0, 2, 2], {"a": [], "b": [2]}, "G X b")
# worst-case layers: at 0, input 0 may reach a now or go the long way (cost 2), input 1 costs 1
WORST_CASE = case(4, 2, [0, 0, 0, 1, 2, 3], [0, 0, 1, 0, 0, 0], [3, 1, 2, 2, 3, 3], {"a": [3], "b": []}, "F a")
# a temporal left operand: at 0, C_{X a} = {1} and progress towards b needs input 0, so C = ∅
# (the rules' known over-claim); dropping C_p from C_{p U q} would offer input 0
UNTIL_TEMPORAL_LEFT = case(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [1, 2, 1, 2], {"a": [2], "b": [1]}, "(X a) U b")
# b moves from state 0 to state 1 under a permutation that keeps its count
SAME_COUNT = case(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1], "b": [0]}, "b U a")


# ============================================================= the properties hold
@pytest.mark.parametrize("until", UNTILS)
@pytest.mark.parametrize("selection", SELECTIONS)
@settings(max_examples=examples(30))
@given(c=small_cases)
@example(c=LEAF_INTO_DEADLOCK)
@example(c=G_X_B)
@example(c=WORST_CASE)
@example(c=UNTIL_TEMPORAL_LEFT)
def test_control_sets_match_the_naive_rules(c, until, selection):
    r = run_property("control_sets_match_reference", CaseContext(c.system, c.formula), until, selection)
    assert r.status == HOLDS, r.to_dict()


@pytest.mark.parametrize("until", UNTILS)
@settings(max_examples=examples(40))
@given(c=small_cases)
@example(c=WORST_CASE)
def test_time_optimal_costs_match_the_naive_worst_case(c, until):
    r = run_property("time_optimal_cost_matches_reference", CaseContext(c.system, c.formula), until, "time-optimal")
    assert r.status == HOLDS, r.to_dict()


@settings(max_examples=examples(40))
@given(c=small_cases)
@example(c=SAME_COUNT)
def test_relabelled_builders_match_fresh_builders(c):
    r = run_property("relabel_matches_fresh_builder", CaseContext(c.system, c.formula))
    assert r.status == HOLDS, r.to_dict()


@pytest.mark.parametrize("until,selection", [("layered", "any"), ("layered", "time-optimal"), ("layered", "first"),
                                             ("set", "time-optimal")])
@settings(max_examples=examples(40))
@given(c=combination_cases)
@example(c=WORST_CASE)
def test_certified_equals_root_equals_winning_on_exact_combinations(c, until, selection):
    assert exact_combination(c.formula)
    r = run_property("certified_equals_root_on_exact_fragment", CaseContext(c.system, c.formula), until, selection)
    assert r.status == HOLDS, r.to_dict()


# ============================================== where certified = root = W stops
def test_the_set_variant_without_time_optimal_can_loop_forever():
    """The counterexample that bounds the theorem (docs/testing.md): under the
    set variant, F a at state 0 offers the self-loop, which stays in R forever;
    ``any`` and ``first`` keep it, ``time-optimal`` drops it (worst layer 1 > 0)."""
    s = CTS.from_edges(2, 2, [0, 0, 1], [0, 1, 0], [0, 1, 1], {"a": [1]})
    ctx = CaseContext(s, "F a")
    assert ctx.root.tolist() == ctx.winning.tolist() == [True, True]
    for selection in ("any", "first"):
        assert ctx.certified("set", selection).tolist() == [False, True]
        assert run_property("certified_equals_root_on_exact_fragment", ctx, "set", selection).status == SKIPPED
    for until, selection in (("set", "time-optimal"), ("layered", "any"), ("layered", "first")):
        assert ctx.certified(until, selection).tolist() == [True, True]


@pytest.mark.parametrize("formula", ["F a & F b", "F a | G b", "G a & G b", "X a & X b", "F a | F b"])
def test_two_temporal_subformulas_are_outside_the_theorem(formula):
    assert not exact_combination(formula)


def test_two_temporal_subformulas_can_break_root_equals_winning():
    """F a | F b: from 0 the disturbance goes to a or to b; each disjunct's own
    reach set misses 0, the game wins it (the rules are conservative here)."""
    s = CTS.from_edges(3, 1, [0, 0, 1, 2], [0, 0, 0, 0], [1, 2, 1, 2], {"a": [1], "b": [2]})
    ctx = CaseContext(s, "F a | F b")
    assert ctx.root.tolist() == [False, True, True] and ctx.winning.tolist() == [True, True, True]


# ================================================== the naive reference itself
def test_temporal_left_operand_offers_nothing():
    ref = NaiveTree(UNTIL_TEMPORAL_LEFT.system)
    assert ref.control_set("X a", 0, "set") == {1} and ref.control_set("(X a) U b", 0, "layered") == set()
    c = TreeController(UNTIL_TEMPORAL_LEFT.system, "(X a) U b", until="layered")
    assert c.control_set(0, c.initial_memory(0)).tolist() == [False, False]


def test_reference_on_a_hand_computed_case():
    ref = NaiveTree(WORST_CASE.system)
    assert sorted(ref.layers("F a").items()) == [(0, 2), (1, 2), (2, 1), (3, 0)]
    assert ref.costs("F a", 0) == [2, 1]
    assert ref.selected("F a", 0, "set", "time-optimal") == {1}
    assert ref.control_set("F a", 0, "layered") == {1}
    assert ref.costs("G a", 0) == [0, 0] and ref.costs("F b", 0) == [0, 0]  # outside the root: no cost
    leaf = NaiveTree(LEAF_INTO_DEADLOCK.system)
    assert leaf.live == {0} and leaf.control_set("a", 0, "set") == {0}


# ======================================================== planted: each reports
class LeafOffersEveryAdmissible(TreeController):
    def _cset(self, n, x):
        if n.kind == "leaf" and n.set[x]:
            return self.system.admissible[x].copy()
        return super()._cset(n, x)


class BestCaseCosts(TreeController):
    def input_costs(self, n, x):
        if n.kind == "until" and n.set[x] and not n.children[1].set[x]:
            s, m = self.system, self.system.n_inputs
            out = np.full(m, INF, dtype=np.int64)
            for u in range(m):
                lay = [int(n.reach.layer[y]) for y in s.post(x, u)]
                lay = [v if v >= 0 else INF for v in lay]
                if lay:
                    out[u] = min(lay)
            return out
        return super().input_costs(n, x)


class LayeredWithoutProgress(TreeController):
    """Claims ``layered`` but lets the until stay in R (the set variant's T).
    Per configuration only: the checker then builds the closed loop through
    :meth:`control`, which this class overrides."""

    offered_mask = None  # no bulk interface

    def _cset(self, n, x):
        if n.kind == "until" and n.set[x] and not n.children[1].set[x]:
            return self._cset(n.children[0], x) & self._into(x, n.set)
        return super()._cset(n, x)


class SelectsTheWholeSet(TreeController):
    """Claims time-optimal but uses every input of C_ψ(x)."""

    def _selected(self, node, x):
        return self._cset(node, x)


def planted(c, until, selection, cls):
    ctx = CaseContext(c.system, c.formula)
    ctx._cache[("controller", until, selection)] = cls(c.system, ctx.formula_copy(), until=until, selection=selection)
    return ctx


def test_planted_wrong_control_set_is_reported():
    ctx = planted(LEAF_INTO_DEADLOCK, "set", "any", LeafOffersEveryAdmissible)
    r = run_property("control_sets_match_reference", ctx, "set", "any")
    assert r.status == VIOLATED
    assert r.witness["state"] == 0 and r.witness["control_set"] == [0, 1] and r.witness["reference_control_set"] == [0]


def test_planted_wrong_selection_is_reported():
    ctx = planted(WORST_CASE, "set", "time-optimal", SelectsTheWholeSet)
    r = run_property("control_sets_match_reference", ctx, "set", "time-optimal")
    assert r.status == VIOLATED and r.witness["state"] == 0
    assert r.witness["control_set"] == r.witness["reference_control_set"] == [0, 1]
    assert r.witness["offered"] == [0, 1] and r.witness["reference_offered"] == [1]


def test_planted_wrong_costs_are_reported():
    ctx = planted(WORST_CASE, "set", "time-optimal", BestCaseCosts)
    r = run_property("time_optimal_cost_matches_reference", ctx, "set", "time-optimal")
    assert r.status == VIOLATED and r.witness["state"] == 0
    assert r.witness["costs"] == [0, 1] and r.witness["reference_costs"] == [2, 1]


def test_planted_controller_without_progress_breaks_certified_equals_root():
    s = CTS.from_edges(2, 2, [0, 0, 1], [0, 1, 0], [0, 1, 1], {"a": [1]})
    ctx = planted(Case(s, spot.formula("F a")), "layered", "first", LayeredWithoutProgress)
    r = run_property("certified_equals_root_on_exact_fragment", ctx, "layered", "first")
    assert r.status == VIOLATED and r.witness["root_not_certified"] == [0]


def test_planted_wrong_result_breaks_certified_equals_root():
    class WrongWinning(CaseContext):
        @property
        def winning(self):
            return np.zeros(self.system.n_states, dtype=bool)

    s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1]})
    r = run_property("certified_equals_root_on_exact_fragment", WrongWinning(s, "X a"), "layered", "time-optimal")
    assert r.status == VIOLATED and r.witness["root_not_winning"] == [0, 1]


def test_planted_relabel_that_reuses_everything_is_reported(monkeypatch):
    original = TreeBuilder.relabel

    def reuse_all(self, system):
        out = original(self, self.system)  # nothing "changed": every subtree is taken over
        out.system = system
        return out

    monkeypatch.setattr(TreeBuilder, "relabel", reuse_all)
    r = run_property("relabel_matches_fresh_builder", CaseContext(SAME_COUNT.system, SAME_COUNT.formula))
    assert r.status == VIOLATED
    assert r.witness["relabelling"] != "identity" and r.witness["relabelled"] != r.witness["fresh"]


def test_skips_are_explained():
    s = CTS.from_edges(1, 1, [0], [0], [0], {"a": [0]})
    ctx = CaseContext(s, "F G a")
    assert run_property("time_optimal_cost_matches_reference", ctx, "set", "any").status == SKIPPED
    assert run_property("certified_equals_root_on_exact_fragment", ctx, "layered", "any").status == SKIPPED
    assert run_property("certified_equals_root_on_exact_fragment", CaseContext(s, "F a"), "set", "any").status == SKIPPED
