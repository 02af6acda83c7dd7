"""Every registered property can fail: one planted case per property (a wrong
controller, a wrong system or a wrong result) on which it reports VIOLATED.

A property added to the registry without a planted case here fails
:func:`test_every_property_has_a_planted_case`.
"""

import numpy as np
import pytest
import spot

from test_exactness import (LEAF_INTO_DEADLOCK, SAME_COUNT, WORST_CASE, BestCaseCosts, LayeredWithoutProgress,
                            LeafOffersEveryAdmissible, planted)
from test_properties import OVERCLAIM, PlantedContext
from tltcheck.harness.properties import PROPERTIES, VIOLATED, CaseContext, run_property
from tltcheck.harness.strategies import Case
from tltcheck.system import CTS
from tltcheck.tlt.controller import TreeController
from tltcheck.tlt.rules import rule_set
from tltcheck.tlt.tree import Tree, TreeBuilder

TWO = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1]})
SELF_LOOP = CTS.from_edges(2, 2, [0, 0, 1], [0, 1, 0], [0, 1, 1], {"a": [1]})


def root_subset_winning(monkeypatch):
    ctx = PlantedContext(TWO, "F a", winning=np.zeros(2, dtype=bool))  # a game that loses everything
    return run_property("root_subset_winning", ctx), {"state": 0}


def certified_subset_root_winning(monkeypatch):
    # a checker that certifies the tree's over-claim: certified ⊆ root, but state 1 is lost (W)
    ctx = CaseContext(OVERCLAIM, "!(X!a M a)")
    ctx = PlantedContext(OVERCLAIM, "!(X!a M a)", certified=ctx.root.copy())
    return run_property("certified_subset_root_winning", ctx, "set", "any"), {"outside_root": [], "outside_winning": [1]}


def root_equals_winning_exact(monkeypatch):
    ctx = PlantedContext(TWO, "F a", winning=np.array([True, False]))
    return run_property("root_equals_winning_exact", ctx), {"root_only": [1]}


class TreesOfTheInvertedLabels(TreeController):
    """Uses, for every task, the tree of another labelling (a wrong memo table)."""

    def tree_of(self, task):
        b = TreeBuilder(self.system.with_labels(~self.system.labels, self.system.ap))
        return Tree(b, b.node(task))


def progression_matches_rebuild(monkeypatch):
    ctx = planted(Case(TWO, spot.formula("G a")), "set", "any", TreesOfTheInvertedLabels)
    return run_property("progression_matches_rebuild", ctx, "set", "any"), {"node": "Ga", "rebuilt": [1], "used": []}


def witnesses_replay(monkeypatch):
    class TamperedCheck(CaseContext):
        def check(self, until, selection):
            res = super().check(until, selection)
            w = res.witnesses[0]
            assert w.kind == "stuck" and w.initial == 0
            w.prefix[-1]["state"] = 1  # the stuck step moved to a state where something is offered
            return res

    return run_property("witnesses_replay", TamperedCheck(TWO, "G a"), "set", "any"), {"state": 0}


def universal_mc_existential(monkeypatch):
    import tltcheck.exact.modelcheck as mc

    monkeypatch.setattr(mc, "existential_set", lambda s, f: np.zeros(s.n_states, dtype=bool))
    r = run_property("universal_mc_existential", CaseContext(TWO, "F a"))
    return r, {"exact_not_existential": [0, 1]}


def control_sets_match_reference(monkeypatch):
    ctx = planted(LEAF_INTO_DEADLOCK, "set", "any", LeafOffersEveryAdmissible)
    return run_property("control_sets_match_reference", ctx, "set", "any"), {"control_set": [0, 1],
                                                                             "reference_control_set": [0]}


def time_optimal_cost_matches_reference(monkeypatch):
    ctx = planted(WORST_CASE, "layered", "time-optimal", BestCaseCosts)
    return run_property("time_optimal_cost_matches_reference", ctx, "layered", "time-optimal"), {
        "state": 0, "costs": [0, 1], "reference_costs": [2, 1]}


def certified_equals_root_on_exact_fragment(monkeypatch):
    ctx = planted(Case(SELF_LOOP, spot.formula("F a")), "layered", "first", LayeredWithoutProgress)
    return run_property("certified_equals_root_on_exact_fragment", ctx, "layered", "first"), {
        "root_not_certified": [0]}


def relabel_matches_fresh_builder(monkeypatch):
    original = TreeBuilder.relabel

    def same_count_counts_as_unchanged(self, system):
        # the review's planted bug: a proposition whose labels moved but kept their count is "unchanged"
        if all(int(a.sum()) == int(b.sum()) for a, b in zip(self.system.labels.T, system.labels.T)):
            out = original(self, self.system)
            out.system = system
            return out
        return original(self, system)

    monkeypatch.setattr(TreeBuilder, "relabel", same_count_counts_as_unchanged)
    return run_property("relabel_matches_fresh_builder", CaseContext(SAME_COUNT.system, SAME_COUNT.formula)), {
        "relabelling": lambda how: how.endswith("counts kept")}


def certified_equals_root(monkeypatch):
    # the sound rules' closed loop certifies less than they claim (a checker that loses state 0)
    ctx = PlantedContext(TWO, "F a", certified=np.array([False, True]))
    ctx.rules = rule_set("sound")
    return run_property("certified_equals_root", ctx, "layered", "any"), {"root_not_certified": [0]}


class BulkLeafOffersEveryAdmissible(TreeController):
    """Right per configuration; its bulk path offers every admissible input at a leaf."""

    def _cset_all(self, n):
        if n.kind == "leaf":
            return self.system.admissible & n.set[:, None]
        return super()._cset_all(n)


def bulk_matches_per_configuration(monkeypatch):
    ctx = planted(LEAF_INTO_DEADLOCK, "set", "any", BulkLeafOffersEveryAdmissible)
    return run_property("bulk_matches_per_configuration", ctx, "set", "any"), {}


PLANTED = {f.__name__: f for f in (bulk_matches_per_configuration, 
    root_subset_winning, certified_subset_root_winning, root_equals_winning_exact, progression_matches_rebuild,
    witnesses_replay, universal_mc_existential, control_sets_match_reference, time_optimal_cost_matches_reference,
    certified_equals_root_on_exact_fragment, relabel_matches_fresh_builder, certified_equals_root)}


def test_every_property_has_a_planted_case():
    assert set(PLANTED) == set(PROPERTIES)


@pytest.mark.parametrize("name", sorted(PLANTED))
def test_the_planted_case_is_violated(name, monkeypatch):
    result, expected = PLANTED[name](monkeypatch)
    assert result.property == name
    assert result.status == VIOLATED, result.to_dict()
    for k, v in expected.items():
        assert (v(result.witness[k]) if callable(v) else result.witness[k] == v), (k, result.witness)
