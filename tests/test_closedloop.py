"""The bulk closed loop equals the per-configuration one.

For every controller tltcheck ships with the bulk interface (the tree
controller in every variant, selection and rule, the game strategy of both
solvers, a mask controller), :func:`build_closed_loop_bulk` must build the
same canonical closed loop as :func:`build_closed_loop`, and the checker
must give the same verdicts and witnesses on either.
"""

from __future__ import annotations

import json

import numpy as np
import spot
from hypothesis import given, note, settings, strategies as st

from tltcheck.exact.checker import build_closed_loop, build_closed_loop_bulk, check_closed_loop
from tltcheck.exact.game import solve_game
from tltcheck.protocol import MaskController, is_bulk
from tltcheck.tlt.controller import SELECTIONS, TreeController

import brute
from conftest import examples
from test_game import systems
from test_relation import explicit, grid_relations, naive_lists
from test_tree import FORMULAS
from tltcheck.system import CTS
from tltcheck.tlt.adaptive import AdaptiveController
from tltcheck.tlt.planner import Event, Exploration, Planner

SHAPES = ["p U q", "F p", "G p", "X p", "F G p", "G F p", "p W q", "G !p & F q", "G(p -> F q)", "F G p & G F q",
          "(p U q) | G p", "X(p U X q)"]


def _formula(data) -> str:
    if data.draw(st.booleans()):
        return data.draw(st.sampled_from(SHAPES))
    seed = data.draw(st.integers(0, 2**31 - 1))
    return str(next(iter(spot.randltl(["p", "q"], 1, seed=seed, tree_size=(2, 12)))))


def _same_check(s, f, bulk_ctl, plain_ctl):
    a = check_closed_loop(s, f, bulk_ctl, closed_loop="bulk").to_dict()
    b = check_closed_loop(s, f, plain_ctl, closed_loop="per-configuration").to_dict()
    assert a["stats"].pop("closed_loop_build") == "bulk" and b["stats"].pop("closed_loop_build") == "per-configuration"
    for r in (a, b):
        r["stats"] = {k: v for k, v in r["stats"].items() if not k.startswith("time_")}
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


@given(systems(max_states=6), st.data())
@settings(max_examples=examples(200), deadline=None)
def test_tree_controller_bulk_equals_per_configuration(s, data):
    f = _formula(data)
    until = data.draw(st.sampled_from(["set", "layered"]))
    selection = data.draw(st.sampled_from(SELECTIONS))
    rules = data.draw(st.sampled_from([(), ("commit-fg",)]))
    note((f, until, selection, rules))
    mk = lambda: TreeController(s, f, until=until, selection=selection, monitor_rules=rules)  # noqa: E731
    bulk, plain = mk(), mk()
    assert is_bulk(bulk)
    starts = np.arange(s.n_states)
    a, b = build_closed_loop_bulk(s, bulk, starts), build_closed_loop(s, plain, starts)
    # the offered mask is control() at every state, for every memory the loop meets
    for m in b.memories:
        mask = bulk.offered_mask(m)
        for x in range(s.n_states):
            assert np.flatnonzero(mask[x]).tolist() == plain.control(x, m).tolist(), (str(m), x)
    assert a.same_as(b)
    _same_check(s, f, bulk, plain)


@given(systems(max_states=6), st.data())
@settings(max_examples=examples(80), deadline=None)
def test_game_strategy_and_masks_bulk_equal_per_configuration(s, data):
    f = _formula(data)
    solver = data.draw(st.sampled_from(["ours", "spot"]))
    strat = solve_game(s, f, solver=solver).strategy()
    starts = np.arange(s.n_states)
    assert build_closed_loop_bulk(s, strat, starts).same_as(build_closed_loop(s, strat, starts))
    _same_check(s, f, strat, strat)
    allowed = np.array(data.draw(st.lists(st.booleans(), min_size=s.n_states * (s.n_inputs + 1),
                                          max_size=s.n_states * (s.n_inputs + 1))), dtype=bool)
    allowed = allowed.reshape(s.n_states, s.n_inputs + 1)
    mc = MaskController(allowed)  # one column too many: offering an input out of range is stuck
    assert build_closed_loop_bulk(s, mc, starts).same_as(build_closed_loop(s, mc, starts))
    _same_check(s, f, mc, mc)


def test_controllers_without_the_interface_keep_the_per_configuration_path():
    from tltcheck.system import CTS

    class Plain:
        def initial_memory(self, x0):
            return 0

        def control(self, x, m):
            return np.array([0])

        def update(self, m, x, u, x_next):
            return min(m + 1, 2)

    s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 0], {"p": [1]})
    r = check_closed_loop(s, "G F p", Plain())
    assert r.stats["closed_loop_build"] == "per-configuration" and r.certified.tolist() == [True, True]
    assert r.stats["configurations"] == 6  # (x, 0), (x, 1), (x, 2) for both states
    assert check_closed_loop(s, "G F p", MaskController(np.ones((2, 1), bool))).stats["closed_loop_build"] == "bulk"


@given(st.data())
@settings(max_examples=examples(60), deadline=None)
def test_adaptive_controller_bulk_equals_per_configuration(data):
    """The adaptive controller: sensing, scripted events (by step and by
    condition), strengthening and every selection; the bulk closed loop is
    the per-configuration one, and so are the verdicts and witnesses."""
    ap = ("a", "b", "o1", "o2")
    s = data.draw(brute.systems(ap=ap), label="system")
    f = data.draw(st.sampled_from(FORMULAS), label="formula")
    sensed = {r: data.draw(brute.masks(s.n_states), label=f"sensed {r}") for r in ("o1", "o2")}
    events = []
    for i, (trigger, k, g) in enumerate(data.draw(st.lists(st.tuples(
            st.sampled_from(["step", "when"]), st.integers(0, 3), st.sampled_from(["F a", "G b", "a U b"])),
            max_size=2), label="events")):
        trig = {"at_step": k} if trigger == "step" else {"when": ["a", "b & !a", "o1"][k % 3]}
        events.append(Event(f"e{i}", add=g, **trig))
    until = data.draw(st.sampled_from(["set", "layered"]))
    selection = data.draw(st.sampled_from(SELECTIONS))
    strengthen = data.draw(st.booleans())
    rules = data.draw(st.sampled_from([(), ("commit-fg",)]))
    mk = lambda: AdaptiveController(s, f, Planner(Exploration(sensed, strengthen=strengthen), events),  # noqa: E731
                                    until=until, selection=selection, monitor_rules=rules)
    bulk, plain = mk(), mk()
    starts = np.arange(s.n_states)
    assert build_closed_loop_bulk(s, bulk, starts).same_as(build_closed_loop(s, plain, starts))
    _same_check(s, f, bulk, plain)


@given(systems(max_states=6), st.data())
@settings(max_examples=examples(80), deadline=None)
def test_bulk_build_in_small_blocks_is_the_same_closed_loop(s, data):
    """The bulk build cuts frontiers into blocks of whole states (and the
    controller reads the transitions in blocks of whole pairs); with blocks of
    a few transitions, so that frontiers are cut, parallel edges merged in
    blocks that mix one-input and several-input states, and the runs of
    configurations permuted, the closed loop is the same."""
    import tltcheck.exact.closedloop as cl
    import tltcheck.tlt.operators as tc  # the controller's successor-layer table reads its blocks there

    f = _formula(data)
    until = data.draw(st.sampled_from(["set", "layered"]))
    selection = data.draw(st.sampled_from(SELECTIONS))
    rules = data.draw(st.sampled_from([(), ("commit-fg",)]))
    block, pull = data.draw(st.sampled_from([1, 2, 3, 7])), data.draw(st.sampled_from([1, 2, 5]))
    note((f, until, selection, rules, block, pull))
    old = cl.BULK_BLOCK, tc.PULL_BLOCK
    cl.BULK_BLOCK, tc.PULL_BLOCK = block, pull
    try:
        bulk = TreeController(s, f, until=until, selection=selection, monitor_rules=rules)
        starts = np.arange(s.n_states)
        a = build_closed_loop_bulk(s, bulk, starts)
    finally:
        cl.BULK_BLOCK, tc.PULL_BLOCK = old
    plain = TreeController(s, f, until=until, selection=selection, monitor_rules=rules)
    assert a.same_as(build_closed_loop(s, plain, starts))


@given(st.lists(st.tuples(st.integers(0, 3), st.integers(0, 5), st.integers(0, 4)), max_size=30))
@settings(max_examples=examples(100), deadline=None)
def test_parallel_edge_merge_packed_and_lexsorted_agree(edges):
    """Merging parallel edges with one packed key (32 or 64 bits) and, for
    sizes whose key would not fit 63 bits, with a lexsort: each gives every
    (source, successor) once, sorted, with its smallest input."""
    from tltcheck.exact.closedloop import _dedupe_sorted

    ls, xp, ue = (np.array([e[i] for e in edges], dtype=np.int64) for i in range(3))
    want = sorted({(a, b): min(c for a2, b2, c in edges if (a2, b2) == (a, b)) for a, b, _ in edges}.items())
    for n in (6, 2**20, 2**31):  # a 32-bit key, a 64-bit key, a lexsort
        got = _dedupe_sorted(ls, xp, ue, max(n, 4), n, 5)
        assert [((int(a), int(b)), int(c)) for a, b, c in zip(*got)] == want


@given(st.data())
@settings(max_examples=examples(60), deadline=None)
def test_bulk_build_on_a_grid_relation_is_that_of_its_lists(data):
    """On a CTS backed by a grid abstraction's boxes, the bulk build and the
    controller's masks read the successors from the boxes (no forward list is
    built); the closed loop is the one of the same system given by lists."""
    rel = data.draw(grid_relations())
    labels = np.array(data.draw(st.lists(st.booleans(), min_size=2 * rel.n_states, max_size=2 * rel.n_states)),
                      dtype=bool).reshape(rel.n_states, 2)
    boxes = CTS.from_relation(rel, labels, ("p", "q"))
    lists = explicit(rel, naive_lists(rel)).with_labels(labels, ("p", "q"))
    f = _formula(data)
    until = data.draw(st.sampled_from(["set", "layered"]))
    selection = data.draw(st.sampled_from(SELECTIONS))
    note((f, until, selection))
    a = build_closed_loop_bulk(boxes, TreeController(boxes, f, until=until, selection=selection), np.arange(rel.n_states))
    assert not rel.materialised
    b = build_closed_loop(lists, TreeController(lists, f, until=until, selection=selection), np.arange(rel.n_states))
    assert a.same_as(b)
