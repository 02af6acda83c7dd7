"""The tree's root sets against the rule table of docs/semantics.md §4, evaluated naively."""

import numpy as np
import networkx as nx
import spot
from hypothesis import given, settings, strategies as st

from conftest import examples

from tltcheck.logic import to_tree_form
from tltcheck.system import CTS
from tltcheck.tlt.tree import TreeBuilder, build_tree

import brute
from brute import systems

AP = ("a", "b")


def naive(s: CTS, f: spot.formula, live: np.ndarray) -> np.ndarray:
    """The rule table, written out with the brute-force operators."""
    k = f.kind()
    n = s.n_states
    if f.is_boolean():
        val = np.array([spot.formula(str(f)) == spot.formula.tt() or brute.holds(f, s.label_of(x)) for x in range(n)])
        return val & live
    if k == spot.op_And:
        return np.logical_and.reduce([naive(s, g, live) for g in f])
    if k == spot.op_Or:
        return np.logical_or.reduce([naive(s, g, live) for g in f])
    if k == spot.op_X:
        return brute.pre(s, naive(s, f[0], live))
    if k == spot.op_G:
        return brute.rci(s, naive(s, f[0], live))
    if k == spot.op_F:
        return np.array(brute.reach_layers(s, live, naive(s, f[0], live))) >= 0
    if k == spot.op_U:
        return np.array(brute.reach_layers(s, naive(s, f[0], live), naive(s, f[1], live))) >= 0
    raise AssertionError(str(f))


def formulas(seed=3, n=60):
    gen = spot.randltl(list(AP), seed=seed, tree_size=(3, 16))
    return [next(gen) for _ in range(n)]


FORMULAS = formulas() + [spot.formula(t) for t in ["a W b", "a R b", "a M b", "G F a", "F G b", "X X a"]]


@given(systems(ap=AP), st.sampled_from(FORMULAS))
@settings(max_examples=examples(120))
def test_root_sets_follow_the_rule_table(s, f):
    live = brute.live_by_policies(s) if s.n_states <= 5 and s.n_inputs <= 2 else brute.rci(s, np.ones(s.n_states, bool))
    tree = build_tree(s, f)
    assert tree.root.tolist() == naive(s, to_tree_form(f), live).tolist()
    # every node keeps its own set, equal to the rule table at that node
    for node in tree.subtrees():
        assert node.set.tolist() == naive(s, node.formula, live).tolist()


@given(systems(ap=AP), st.sampled_from(FORMULAS))
@settings(max_examples=examples(30))
def test_uncut_leaves_are_the_paper_rules(s, f):
    tree = build_tree(s, f, cut_to_live=False)
    assert tree.root.tolist() == naive(s, to_tree_form(f), np.ones(s.n_states, bool)).tolist()


def test_memoised_subtrees_are_shared():
    s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 2], {"a": [2], "b": [1]})
    b = TreeBuilder(s)
    t1 = b.tree("F a & G !b")
    n = len(b)
    t2 = b.tree("F a")
    assert len(b) == n and t2.top is next(x for x in t1.subtrees() if x.formula == t2.formula)


def test_definition_9_shape_in_networkx_and_dot():
    s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 2], {"a": [2], "b": [1]})
    t = build_tree(s, "(a U b) | G a")
    g = t.to_networkx()
    assert nx.is_directed_acyclic_graph(g)
    root = ("set", t.top.id)
    assert g.in_degree(root) == 0
    for v, data in g.nodes(data=True):
        succ = list(g.successors(v))
        if data["kind"] == "set":
            assert len(succ) <= 1 and all(g.nodes[w]["kind"] == "op" for w in succ)
        else:
            assert succ and all(g.nodes[w]["kind"] == "set" for w in succ)
    leaves = [v for v in g if g.out_degree(v) == 0]
    assert all(g.nodes[v]["kind"] == "set" for v in leaves)
    dot = t.to_dot()
    assert dot.startswith("digraph TLT {") and dot.count("->") == g.number_of_edges()


def test_deadlocks_are_cut():
    """State 0 only moves to the deadlock 1, labelled a. Without the cut, X a
    would claim 0; with the cut, nothing is claimed, since no run from 0 is infinite."""
    s = CTS.from_edges(2, 1, [0], [0], [1], {"a": [1]})
    assert build_tree(s, "X a", cut_to_live=False).root.tolist() == [True, False]
    assert build_tree(s, "X a").root.tolist() == [False, False]
    assert build_tree(s, "F a").root.tolist() == [False, False]


def test_propositions_that_need_quoting():
    """Names like ``a.in`` or ``<script>`` are quoted in Spot's syntax; every
    stage must use the bare name, not the quoted text."""
    from tltcheck.tlt.controller import TreeController

    name = "<script>alert(1)</script>"
    s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 2], {name: [2], "o.k": [0, 1, 2]})
    f = f'F "{name}" & G "o.k"'
    t = build_tree(s, f)
    assert t.root.tolist() == [True, True, True]
    c = TreeController(s, f)
    m = c.initial_memory(0)
    m = c.update(m, 0, 0, 1)
    m = c.update(m, 1, 0, 2)
    m = c.update(m, 2, 0, 2)
    assert m == spot.formula('G "o.k"')
