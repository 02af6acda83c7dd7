"""Progression against Spot: w ⊨ φ iff w[1..] ⊨ prog(φ, w[0])."""

import spot
from hypothesis import example, given, settings, strategies as st

from conftest import examples

from tltcheck.logic import to_tree_form
from tltcheck.tlt.monitor import Monitor, progress

from spotword import satisfies, shift

AP = ("a", "b")
letters = st.frozensets(st.sampled_from(AP))


def random_formulas(seed: int, n: int):
    gen = spot.randltl(list(AP), seed=seed, tree_size=(4, 14))
    return [next(gen) for _ in range(n)]


FORMULAS = random_formulas(7, 40) + [spot.formula(t) for t in
                                     ["F((b | F!a) R Fb)", "G F a", "a U (b & X a)", "F G a", "a W b"]]


@given(st.sampled_from(FORMULAS), st.lists(letters, max_size=3), st.lists(letters, min_size=1, max_size=3),
       st.sampled_from(["bdd", "none", "spot"]))
@settings(max_examples=examples(150))
def test_progression_agrees_with_spot(f, prefix, cycle, simplify):
    g = to_tree_form(f)
    mon = Monitor(simplify)
    first = (prefix or cycle)[0]
    p2, c2 = shift(prefix, cycle)
    assert satisfies(g, prefix, cycle, AP) == satisfies(mon.progress(g, first), p2, c2, AP)
    assert satisfies(g, prefix, cycle, AP) == satisfies(progress(g, first), p2, c2, AP)


@given(st.sampled_from(FORMULAS))
@settings(max_examples=examples(40))
def test_canonical_form_keeps_the_function_and_the_temporal_subformulas(f):
    g = to_tree_form(f)
    mon = Monitor("bdd")
    c = mon.canonical(g)
    assert spot.are_equivalent(c, g)
    assert mon.canonical(c) == c

    def temporal(h, out):
        if not h.is_boolean() and h.kind() not in (spot.op_And, spot.op_Or):
            out.add(h)
        else:
            for k in h:
                temporal(k, out)
        return out

    assert temporal(c, set()) <= temporal(g, set()) | {s for s in temporal(g, set())}


def test_reachable_tasks_stay_finite():
    """docs/semantics.md §5's example: plain constant propagation grows without bound; the BDD form does not."""
    f = to_tree_form(spot.formula("F((q | F!p) R Fq)"))
    for mode, bounded in (("bdd", True), ("none", False)):
        mon = Monitor(mode)
        seen, frontier = {f}, [f]
        for _ in range(12):
            nxt = []
            for t in frontier:
                for letter in (frozenset(), {"p"}, {"q"}, {"p", "q"}):
                    g = mon.progress(t, letter)
                    if g not in seen:
                        seen.add(g)
                        nxt.append(g)
            frontier = nxt
        assert (not frontier) == bounded, (mode, len(seen))


def test_fulfilled_subformulas_drop_out():
    mon = Monitor()
    f = to_tree_form(spot.formula("G !o & (a U b) & F c"))
    g = mon.progress(f, {"b"})
    assert spot.are_equivalent(g, spot.formula("G !o & F c"))
    assert str(mon.progress(f, {"o"})) == "0"


def _in_tree_form(h):
    ops = (spot.op_tt, spot.op_ff, spot.op_ap, spot.op_Not, spot.op_And, spot.op_Or, spot.op_X, spot.op_F,
           spot.op_G, spot.op_U)
    return h.kind() in ops and all(_in_tree_form(k) for k in h)


@given(st.sampled_from(FORMULAS), st.lists(letters, min_size=1, max_size=3),
       st.sampled_from(["bdd", "none", "spot"]))
@example(spot.formula("a W b"), [frozenset({"a"})], "spot")
@settings(max_examples=examples(100))
def test_progressed_tasks_stay_in_tree_form(f, word, simplify):
    """Every task the monitor returns can be built as a tree. Regression:
    ``simplify="spot"`` returned Spot's ``a W b`` for ``(a U b) | G a``."""
    g = to_tree_form(f)
    mon = Monitor(simplify)
    for letter in word:
        g = mon.progress(g, letter)
        assert _in_tree_form(g), (simplify, str(g))


def test_spot_simplifier_tasks_build_trees():
    from tltcheck.exact.checker import check_closed_loop
    from tltcheck.tlt.controller import TreeController
    from tltcheck.system import CTS

    s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [0, 1], "b": [1]}, ["a", "b"])
    ctl = TreeController(s, "a W b", simplify="spot")
    assert check_closed_loop(s, "a W b", ctl).certified_states == [0, 1]


def test_a_proposition_named_like_a_bdd_variable_is_kept():
    """Regression: the BDD variable of a temporal subformula was named
    ``__tltcheck_t<i>``, the one of an atom by the atom's name, so an atom with
    that name was merged with ``F a`` and the conjunct dropped out."""
    for text in ['F a & "__tltcheck_t1"', '(F a | X b) & "__tltcheck_t0"', 'F a & "v1"', 'G b & "v0" & F "v1"']:
        g = to_tree_form(spot.formula(text))
        c = Monitor("bdd").canonical(g)
        assert spot.are_equivalent(c, g), (text, str(c))
