"""The public strategies: bounds are honoured, knobs do what they say,
shrinking goes to small objects, and the numpy-driven path is deterministic."""

import json

import numpy as np
import pytest
import spot
from hypothesis import find, given, settings
from hypothesis import strategies as st

from tltcheck import strategies as tst
from tltcheck.errors import InvalidArgument
from tltcheck.logic import atoms, formula_size
from tltcheck.harness.properties import exact_fragment

TEMPORAL = {spot.op_X, spot.op_F, spot.op_G, spot.op_U, spot.op_W, spot.op_R, spot.op_M}


def kinds(f):
    out = {f.kind()}
    for c in f:
        out |= kinds(c)
    return out


@given(st.data())
def test_systems_respect_their_bounds(data):
    lo = data.draw(st.integers(1, 5))
    hi = data.draw(st.integers(lo, 7))
    k = data.draw(st.integers(1, 3))
    s = data.draw(tst.systems(min_states=lo, max_states=hi, max_inputs=3, max_successors=k, ap=("p", "q")))
    assert lo <= s.n_states <= hi
    assert 1 <= s.n_inputs <= 3
    assert s.ap == ("p", "q")
    sizes = np.diff(s.indptr)
    assert sizes.max(initial=0) <= k
    assert s.initial.tolist() == list(range(s.n_states))


@given(tst.systems(max_states=6, deadlock_rate=0.0))
def test_no_deadlock_when_the_rate_is_zero(s):
    assert len(s.deadlocks()) == 0


@given(tst.systems(max_states=6, deadlock_rate=1.0))
def test_every_state_blocks_when_the_rate_is_one(s):
    assert len(s.deadlocks()) == s.n_states


@given(tst.systems(max_states=6, nondeterminism=0.0, label_density=0.0))
def test_deterministic_and_unlabelled_when_asked(s):
    assert np.diff(s.indptr).max(initial=0) <= 1
    assert not s.labels.any()


@pytest.mark.parametrize("index", range(40))
def test_grid_successors_are_near_the_intended_cell(index):
    s = tst.draw_system(tst.RandomSource.for_case(5, index), grid=True, max_states=12, max_inputs=5, deadlock_rate=0.0)
    # the width is the first choice of a grid draw
    width = tst.RandomSource.for_case(5, index).integer(1, 12)
    assert s.n_states % width == 0
    moves = [(1, 0), (-1, 0), (0, 1), (0, -1), (0, 0)]
    for x in range(s.n_states):
        for u in s.admissible_inputs(x).tolist():
            dc, dr = moves[u]
            tc, tr = x % width + dc, x // width + dr
            assert 0 <= tc < width and 0 <= tr < s.n_states // width
            for y in s.post(x, u).tolist():
                # the intended cell, or one disturbance step away from it
                assert abs(y % width - tc) + abs(y // width - tr) <= 1
    # with deadlock rate 0, a cell blocks only when none of the drawn moves stays on the grid
    height = s.n_states // width
    for x in s.deadlocks().tolist():
        for dc, dr in moves[: s.n_inputs]:
            assert not (0 <= x % width + dc < width and 0 <= x // width + dr < height)


def test_systems_shrink_to_a_minimal_example():
    s = find(tst.systems(max_states=6), lambda s: s.n_states >= 3)
    assert s.n_states == 3
    assert s.n_inputs == 1
    assert s.n_transitions == 3  # one successor per live state, the least a live state has
    assert not s.labels.any()


@given(st.integers(1, 12), st.data())
def test_formulas_respect_the_size_bound(max_size, data):
    f = data.draw(tst.formulas(("a", "b"), max_size=max_size))
    assert formula_size(f) <= max_size
    assert set(atoms(f)) <= {"a", "b"}


@given(tst.formulas(("a",), max_size=10, weights={op: 0.0 for op in ("F", "G", "U", "W", "R", "M", "->", "<->", "xor")}))
def test_zero_weight_excludes_an_operator(f):
    assert not (kinds(f) & {spot.op_F, spot.op_G, spot.op_U, spot.op_W, spot.op_R, spot.op_M})


def test_formulas_shrink_towards_atoms():
    f = find(tst.formulas(("a", "b"), max_size=10), lambda f: bool(kinds(f) & TEMPORAL))
    assert formula_size(f) == 2
    f = find(tst.formulas(("a", "b"), max_size=10), lambda f: f.kind() == spot.op_U)
    # an until of two literals: "a U b", or "a U !a" when the shrinker keeps the
    # atom ("a U a" is just "a" to Spot, so it cannot shrink the negation away)
    assert formula_size(f) <= 4 and all(g.is_boolean() and formula_size(g) <= 2 for g in f)


def test_every_operator_is_reachable():
    seen = set()
    for i in range(400):
        seen |= kinds(tst.draw_formula(tst.RandomSource.for_case(0, i), max_size=12, min_size=4))
    for k in (spot.op_Not, spot.op_X, spot.op_F, spot.op_G, spot.op_And, spot.op_Or, spot.op_Implies,
              spot.op_Equiv, spot.op_Xor, spot.op_U, spot.op_W, spot.op_R, spot.op_M):
        assert k in seen, k


@given(tst.exact_formulas(("a", "b")))
def test_exact_formulas_are_in_the_exact_fragment(f):
    assert exact_fragment(f)


@given(tst.state_formulas(("a", "b"), max_size=6))
def test_state_formulas_have_no_temporal_operator(f):
    assert f.is_boolean()


@given(tst.randltl_formulas(("a", "b"), max_size=9))
def test_randltl_formulas_respect_the_bound(f):
    assert formula_size(f) <= 9 and set(atoms(f)) <= {"a", "b"}


def test_randltl_is_a_function_of_the_drawn_seed():
    a = [str(tst.draw_randltl(tst.RandomSource.for_case(3, i))) for i in range(20)]
    b = [str(tst.draw_randltl(tst.RandomSource.for_case(3, i))) for i in range(20)]
    assert a == b and len(set(a)) > 5


@given(tst.lasso_words(("a", "b"), max_prefix=2, max_cycle=2))
def test_lasso_words_agree_with_their_letters(w):
    assert len(w.prefix) <= 2 and 1 <= len(w.cycle) <= 2
    always_a = all("a" in w.letter(i) for i in range(len(w.prefix) + len(w.cycle)))
    assert w.satisfies("G a") == always_a
    assert w.satisfies("a") == ("a" in w.letter(0))
    assert w.satisfies("X b") == ("b" in w.letter(1))


@given(tst.cases(tst.systems(max_states=4, ap=("x", "y")), lambda ap: tst.formulas(ap, max_size=6)))
def test_cases_draw_formulas_over_the_systems_propositions(case):
    assert set(atoms(case.formula)) <= set(case.system.ap)
    back = tst.Case.from_dict(json.loads(json.dumps(case.to_dict())))
    assert back.system.to_dict() == case.system.to_dict() and back.formula == case.formula


def test_random_source_is_deterministic_and_case_indexed():
    def sys_json(seed, i):
        return json.dumps(tst.draw_system(tst.RandomSource.for_case(seed, i)).to_dict())

    assert sys_json(1, 7) == sys_json(1, 7)
    assert len({sys_json(1, i) for i in range(30)}) > 20
    assert sys_json(1, 7) != sys_json(2, 7) or sys_json(1, 8) != sys_json(2, 8)


@pytest.mark.parametrize("kwargs, message", [
    (dict(min_states=0), "min_states must be at least 1"),
    (dict(min_states=3, max_states=2), "max_states=2 is below min_states=3"),
    (dict(deadlock_rate=1.5), "deadlock_rate must lie in"),
    (dict(ap=()), "ap must be a non-empty"),
    (dict(ap=("a", "a")), "distinct"),
    (dict(max_successors=0), "max_successors"),
])
def test_bad_system_knobs_raise_at_once(kwargs, message):
    with pytest.raises(InvalidArgument, match=message):
        tst.systems(**kwargs)


def test_bad_formula_knobs_raise_at_once():
    with pytest.raises(InvalidArgument, match="unknown operator weight"):
        tst.formulas(("a",), weights={"Until": 1})
    with pytest.raises(InvalidArgument, match="non-negative"):
        tst.formulas(("a",), weights={"U": -1})
    with pytest.raises(InvalidArgument, match="max_size"):
        tst.formulas(("a",), max_size=0)
    # with every operator at weight 0 only leaves remain
    f = tst.draw_formula(tst.RandomSource.for_case(0, 0), max_size=9, weights={op: 0 for op in tst.DEFAULT_WEIGHTS})
    assert f.kind() == spot.op_ap
    with pytest.raises(InvalidArgument, match="cycle"):
        tst.lasso_words(("a",), max_cycle=0)


def test_randltl_priorities_survive_repeated_draws():
    """Regression: Spot's randltl tokenises its priorities string in place; the
    same string handed to every case of a campaign was corrupted after the
    first draw and the second failed with "failed to parse LTL priorities"."""
    from tltcheck.harness.strategies import RandomSource, draw_randltl

    p = "".join(["U=3,", "G=1,", "xor=0"])  # a fresh (not interned) string, like one read from TOML
    got = [draw_randltl(RandomSource.for_case(1, i), priorities=p) for i in range(3)]
    assert p == "U=3,G=1,xor=0" and len(got) == 3
