"""The checker's whole acceptance space: negated automata with 2, 3 and 4
acceptance sets (generalised Büchi), against Spot's own emptiness and an
enumeration of lassos, with multi-mark cycles extracted and replayed.

Written against the checker's public API (:func:`check_closed_loop`,
:class:`CheckResult`, witnesses); the references are those of
``test_checker.py`` (an independent closed loop, Spot's ``product`` +
``is_empty``, an LTL evaluator on lasso words that does not use Spot).
"""

import itertools

import numpy as np
import pytest
import spot
from hypothesis import given, settings, strategies as st

from conftest import examples
from test_checker import TableController, assert_witness_sound, controllers, spot_certified, violating_lasso_exists
from tltcheck import strategies as tst
from tltcheck.exact.checker import check_closed_loop
from tltcheck.system import CTS

AP4 = ("a", "b", "c", "d")


def acceptance_sets(f) -> int:
    """Acceptance sets of Spot's generalised Büchi automaton for ``!f``."""
    return spot.translate(spot.formula.Not(spot.formula(str(f))), "GeneralizedBuchi", "small", "high").num_sets()


HAND = {
    2: ["F G a | F G b", "!(G F a & G F b)", "F G a | F G !b", "(F G a | F G b) & F c"],
    3: ["F G a | F G b | F G c", "!(G F a & G F b & G F c)", "F G (a & b) | F G !a | F G c"],
    4: ["F G a | F G b | F G c | F G d", "!(G F a & G F !b & G F c & G F d)"],
}


# Spot writes into the priorities string it is given: hand it a copy each time
PRIORITIES = "F=3,G=3,U=1,X=1,xor=0,equiv=0,R=0,W=0,M=0"


def _random_by_sets(seed: int, wanted: int, count: int) -> list[str]:
    """Random formulas (Spot's randltl, F/G-heavy; for 4 sets, disjunctions of two)
    whose negation has ``wanted`` acceptance sets."""
    out = []
    gen = spot.randltl(list(AP4), seed=seed, tree_size=(4, 14), ltl_priorities=PRIORITIES.encode().decode())
    if wanted >= 4:
        # three or more sets are rare in randltl's output: disjunctions of two of its formulas
        gen = (spot.formula.Or([f, g]) for f, g in zip(gen, gen))
    for f in itertools.islice(gen, 3000):
        if acceptance_sets(f) == wanted and str(f) not in out:
            out.append(str(f))
            if len(out) == count:
                break
    return out


#: What ``_random_by_sets(17 + k, k, ...)`` finds with Spot 2.13, pinned so that the
#: fast tier does not spend 15 s translating thousands of formulas; the slow
#: test below draws afresh and checks the new ones.
RANDOM = {
    2: ["GF(a & Fd) -> c", "GFG(a -> FGa)", "X!GFG(Fd U b)", "GF(Gc | GXb)"],
    3: ["FG(Gb U !(b & Fd))", "F(Gd | GFG(d -> Gc))", "FG((Fd -> Ga) U d)", "F(GF(!a & GFb) -> XGd)"],
    4: ["GFG(F(Ga | GXd) U Xb) | G!XG(d | Fa)", "GFG(FXd -> a) | GFG((a & c) -> FGd)"],
}
ALL = [(k, f) for k in (2, 3, 4) for f in HAND[k] + RANDOM[k]]


@pytest.mark.parametrize("k,formula", ALL)
def test_the_formulas_have_the_acceptance_sets_they_claim(k, formula):
    assert acceptance_sets(formula) == k
    s = CTS.from_edges(1, 1, [0], [0], [0], {a: [] for a in AP4}, AP4)
    # the checker works on the same automaton (its record names the acceptance)
    res = check_closed_loop(s, formula, TableController(1, {(0, 0): {0}}, {(0, 0, 0, 0): 0}))
    acc = res.stats.get("automaton_acceptance")
    if acc is not None:
        assert spot.acc_code(acc).used_sets().count() == k


@pytest.mark.slow
@pytest.mark.parametrize("k", [2, 3, 4])
def test_freshly_drawn_formulas_of_each_acceptance_count(k):
    """Draw random formulas with k sets afresh (other seeds) and check each
    against Spot's emptiness on a few random closed loops."""
    fresh = _random_by_sets(101 + k, k, 3 if k < 4 else 2)
    assert fresh, k
    rng = np.random.default_rng(k)
    for text in fresh:
        f = spot.formula(text)
        for _ in range(5):
            n = int(rng.integers(1, 5))
            src = [x for x in range(n) for _ in range(2)]
            dst = rng.integers(0, n, len(src)).tolist()
            s = CTS.from_edges(n, 1, src, [0] * len(src), dst,
                               {a: np.flatnonzero(rng.random(n) < 0.5).tolist() for a in AP4}, AP4)
            res = check_closed_loop(s, f, Offer0())
            for x0 in range(n):
                assert bool(res.certified[x0]) == spot_certified(s, Offer0(), x0, f), (text, x0)


four_systems = tst.systems(max_states=4, max_inputs=2, max_successors=2, deadlock_rate=0.0, label_density=0.5, ap=AP4)


@settings(max_examples=examples(60))
@given(st.data())
def test_generalised_buchi_checker_equals_spot_and_lassos(data):
    """Any start: certified iff Spot's emptiness says so; a certified start has no
    violating lasso of up to 5 configurations; every other start's witness
    replays and its word violates the formula (a cycle through every mark)."""
    system = data.draw(four_systems)
    ctrl = data.draw(controllers(system))
    k, text = data.draw(st.sampled_from(ALL))
    f = spot.formula(text)
    res = check_closed_loop(system, f, ctrl)
    for x0 in range(system.n_states):
        assert bool(res.certified[x0]) == spot_certified(system, ctrl, x0, f), (text, x0)
        if res.certified[x0]:
            assert not violating_lasso_exists(system, ctrl, x0, f, bound=5), (text, x0)
        else:
            assert_witness_sound(res, x0, f, ctrl)


def _cycle(labels: list[set], ap=AP4) -> CTS:
    """One input, the cycle 0 → 1 → … → n-1 → 0, labels per state."""
    n = len(labels)
    return CTS.from_edges(n, 1, list(range(n)), [0] * n, [(x + 1) % n for x in range(n)],
                          {a: [x for x in range(n) if a in labels[x]] for a in ap}, ap)


class Offer0:
    def initial_memory(self, x0):
        return 0

    def control(self, x, m):
        return np.array([0], dtype=np.int64)

    def update(self, m, x, u, y):
        return 0


@pytest.mark.parametrize("k", [2, 3, 4])
def test_one_mark_short_is_not_accepting(k):
    """``F G a | F G b | …`` over k propositions on a cycle where every
    proposition but the last holds infinitely often as false: the negation
    needs *every* ``G F !p``; the last proposition always holds, so the cycle
    lacks one mark and the formula holds (an any-mark checker rejects it)."""
    ap = AP4[:k]
    f = " | ".join(f"F G {p}" for p in ap)
    # state i falsifies proposition i (i < k-1); the last proposition is always true
    labels = [set(ap) - {ap[i]} for i in range(k - 1)]
    s = _cycle(labels, AP4)
    res = check_closed_loop(s, f, Offer0())
    assert res.certified.all(), (f, res.to_dict())
    for x0 in range(s.n_states):
        assert spot_certified(s, Offer0(), x0, spot.formula(f))


@pytest.mark.parametrize("k", [2, 3, 4])
def test_a_cycle_through_every_mark_is_a_violation_and_replays(k):
    """The same cycle with the last proposition also falsified once: every mark
    is on the cycle, the formula fails from every state, and each witness's
    cycle passes through every proposition's ``!p`` (one state per mark)."""
    ap = AP4[:k]
    f = spot.formula(" | ".join(f"F G {p}" for p in ap))
    labels = [set(ap) - {ap[i]} for i in range(k)]
    s = _cycle(labels, AP4)
    res = check_closed_loop(s, f, Offer0())
    assert not res.certified.any()
    for x0 in range(s.n_states):
        w = assert_witness_sound(res, x0, f, Offer0())
        assert w.kind == "lasso"
        seen = set().union(*(set(ap) - set(step["label"]) for step in w.cycle))
        assert seen == set(ap), (x0, w.to_dict())


@settings(max_examples=examples(30))
@given(st.data())
def test_multi_mark_witness_cycles_carry_every_mark(data):
    """For the k-mark formulas ``F G p1 | … | F G pk``, a lasso witness's cycle
    visits a ``!p`` state for every ``p``."""
    system = data.draw(four_systems)
    ctrl = data.draw(controllers(system))
    k = data.draw(st.sampled_from([2, 3, 4]))
    ap = AP4[:k]
    f = spot.formula(" | ".join(f"F G {p}" for p in ap))
    res = check_closed_loop(system, f, ctrl)
    for w in res.witnesses:
        if w.kind != "lasso":
            continue
        falsified = set().union(*(set(ap) - set(step["label"]) for step in w.cycle))
        assert falsified == set(ap), w.to_dict()
        assert_witness_sound(res, w.initial, f, ctrl)
