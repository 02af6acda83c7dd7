"""The grid relation stored as index boxes (tltcheck/abstraction/relation.py) against
obviously-correct definitions: successor lists enumerated cell by cell, the reverse as
a naive transpose, counts from the lists; and the fixpoints on a relation-backed CTS
against the same fixpoints on the explicit CTS of the same lists."""

from __future__ import annotations

from itertools import product

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from conftest import examples

from tltcheck.abstraction import relation as relmod
from tltcheck.abstraction.relation import GridRelation
from tltcheck.system import CTS
from tltcheck.tlt import operators


@st.composite
def grid_relations(draw):
    d = draw(st.integers(1, 3))
    shape = tuple(draw(st.integers(1, 4)) for _ in range(d))
    m = draw(st.integers(1, 3))
    n = int(np.prod(shape))
    first = np.zeros((n * m, d), dtype=np.int64)
    sizes = np.zeros((n * m, d), dtype=np.int64)
    for p in range(n * m):
        for k in range(d):
            f = draw(st.integers(0, shape[k]))  # shape[k]: past the last cell (then the size is 0)
            first[p, k] = f
            sizes[p, k] = draw(st.integers(0, shape[k] - f))
    leaves = np.array(draw(st.lists(st.booleans(), min_size=n * m, max_size=n * m)), dtype=bool)
    return GridRelation(shape, m, first, sizes, leaves)


def naive_lists(rel: GridRelation) -> list[list[int]]:
    """Post of every pair, cell by cell: the C-order index of every cell of the box, then the outside state."""
    out = []
    for p in range(rel.n_pairs):
        if p >= rel.n_cells * rel.n_inputs:
            out.append([])
            continue
        f, sz = rel.first[p].astype(int), rel.sizes[p].astype(int)
        cells = sorted(int(np.ravel_multi_index(idx, rel.shape))
                       for idx in product(*[range(f[k], f[k] + sz[k]) for k in range(rel.dim)]))
        out.append(cells + ([rel.outside] if rel.leaves[p] else []))
    return out


def explicit(rel: GridRelation, lists: list[list[int]]) -> CTS:
    src = [p // rel.n_inputs for p, ys in enumerate(lists) for _ in ys]
    inp = [p % rel.n_inputs for p, ys in enumerate(lists) for _ in ys]
    dst = [y for ys in lists for y in ys]
    return CTS.from_edges(rel.n_states, rel.n_inputs, src, inp, dst)


def transpose(lists, n_states, keep=lambda p, y: True):
    return [[p for p, ys in enumerate(lists) if y in ys and keep(p, y)] for y in range(n_states)]


def as_lists(rindptr, rpair):
    return [rpair[rindptr[y]:rindptr[y + 1]].tolist() for y in range(len(rindptr) - 1)]


@pytest.fixture
def small_chunks(monkeypatch):
    """Chunks of a few pairs, so that every kernel's chunk loop runs many times
    (the same for every example: resetting it between examples is not needed)."""
    monkeypatch.setattr(relmod, "CHUNK_PAIRS", 3)
    monkeypatch.setattr(GridRelation, "BLOCK_ALIGN", 2)  # index blocks of a few pairs, one a thread


@pytest.fixture
def two_threads():
    from tltcheck.abstraction.parallel import set_threads

    set_threads(2)
    yield
    set_threads(None)


FIXTURE_OK = [HealthCheck.function_scoped_fixture]


@settings(max_examples=examples(150), deadline=None, suppress_health_check=FIXTURE_OK)
@given(rel=grid_relations(), data=st.data())
def test_box_kernels_match_the_lists(rel, data, small_chunks, two_threads):
    lists = naive_lists(rel)
    # counts, single posts and the forward CSR
    assert rel.post_len.tolist() == [len(ys) for ys in lists]
    assert rel.n_transitions == sum(len(ys) for ys in lists)
    assert all(rel.post(p).tolist() == ys for p, ys in enumerate(lists))
    indptr, succ = rel.forward(chunk_transitions=data.draw(st.integers(1, 20)), chunk_pairs=data.draw(st.integers(1, 5)))
    ref = explicit(rel, lists)
    assert indptr.tolist() == ref.indptr.tolist() and succ.tolist() == ref.succ.tolist()
    assert succ.dtype == np.int32
    # the full reverse: a naive transpose, every list increasing
    assert as_lists(*rel._reverse_csr(True, chunk_transitions=data.draw(st.integers(1, 20)))) == \
        transpose(lists, rel.n_states)
    assert as_lists(*rel.reverse()) == as_lists(*ref.reverse)
    # the push index: a pair that may leave only under the outside state
    out = rel.outside
    push = transpose(lists, rel.n_states, lambda p, y: y == out or out not in lists[p])
    assert as_lists(*rel._reverse_csr(False, chunk_transitions=data.draw(st.integers(1, 20)))) == push
    # restricted to the pairs of some source states
    src = np.array(data.draw(st.lists(st.booleans(), min_size=rel.n_states, max_size=rel.n_states)))
    got = rel._reverse_csr(False, chunk_transitions=data.draw(st.integers(1, 20)), sources=src)
    assert as_lists(*got) == [[p for p in ps if src[p // rel.n_inputs]] for ps in push]
    assert as_lists(*rel.push_reverse_of(src)) in (as_lists(*got), push)
    # the pull step's counts
    mask = np.array(data.draw(st.lists(st.booleans(), min_size=rel.n_states, max_size=rel.n_states)))
    assert rel.hits_per_pair(mask).tolist() == [int(sum(mask[y] for y in ys)) for ys in lists]


@settings(max_examples=examples(150), deadline=None)
@given(rel=grid_relations(), data=st.data(), pull=st.sampled_from([0, 10**9]), block=st.sampled_from([1, 1 << 20]),
       restrict=st.sampled_from([0.0, 1.0]), long_rows=st.sampled_from([0, 10**9]))
def test_fixpoints_on_the_boxes_are_those_on_the_lists(rel, data, pull, block, restrict, long_rows):
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(operators._Frontiers, "PULL_FRACTION", pull)  # 0: always push; 10**9: always pull
        mp.setattr(operators._Frontiers, "PUSH_BLOCK", block)
        mp.setattr(GridRelation, "RESTRICT_FRACTION", restrict)
        mp.setattr(operators, "_LONG_ROWS", long_rows)  # 0: gather row by row; 10**9: by index arithmetic
        check_fixpoints(rel, data)


def check_fixpoints(rel, data):
    lists = naive_lists(rel)
    ref = explicit(rel, lists)
    lazy = CTS.from_relation(rel)
    n = rel.n_states
    masks = [np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n))) for _ in range(3)]
    a, b, c = masks
    b_out = b.copy()
    b_out[rel.outside] = True  # the outside state in the target: the pairs that may leave can join
    for target in (b, b_out):
        r1, r2 = operators.reach(lazy, a, target), operators.reach(ref, a, target)
        assert r1.mask.tolist() == r2.mask.tolist() and r1.layer.tolist() == r2.layer.tolist()
    assert operators.rci(lazy, c).tolist() == operators.rci(ref, c).tolist()
    assert operators.live(lazy).tolist() == operators.live(ref).tolist()
    assert operators.pre(lazy, c).tolist() == operators.pre(ref, c).tolist()
    for x in range(n):
        assert operators.inputs_into(lazy, x, c).tolist() == operators.inputs_into(ref, x, c).tolist()
    assert not rel.materialised  # none of them needed the forward lists
    # the CTS's public attributes mean what they meant
    assert lazy.n_transitions == ref.n_transitions and lazy.post_len.tolist() == ref.post_len.tolist()
    assert lazy.pair_nonempty.tolist() == ref.pair_nonempty.tolist()
    assert all(lazy.post(p // rel.n_inputs, p % rel.n_inputs).tolist() == ys for p, ys in enumerate(lists))
    assert lazy.same_transitions(lazy.with_labels(np.zeros((n, 0), bool), []))
    assert lazy.indptr.tolist() == ref.indptr.tolist() and lazy.succ.tolist() == ref.succ.tolist()
    assert rel.materialised and lazy.same_transitions(ref)


@pytest.mark.parametrize("pull", [0, 10**9])
def test_reach_into_the_outside_state_uses_the_full_reverse(pull, monkeypatch):
    """The outside state in the target: a pair that may leave joins once its inside
    successors are in too, which the push index alone (pairs that may leave listed under
    the outside state only) cannot see."""
    monkeypatch.setattr(operators._Frontiers, "PULL_FRACTION", pull)  # 0: always push; 10**9: always pull
    # 2 cells; pair 0 (cell 0): box {1} and may leave; pair 1 (cell 1): box {1}, stays
    rel = GridRelation((2,), 1, first=np.array([[1], [1]]), sizes=np.array([[1], [1]]),
                       leaves=np.array([True, False]))
    s = CTS.from_relation(rel)
    everything = np.ones(3, bool)
    target = np.array([False, True, True])
    assert operators.reach(s, everything, target).mask.tolist() == [True, True, True]
    assert operators.reach(s, everything, np.array([False, False, True])).mask.tolist() == [False, False, True]


@settings(max_examples=examples(100), deadline=None)
@given(lens=st.lists(st.integers(0, 6), min_size=1, max_size=12), data=st.data(), long_rows=st.sampled_from([0, 10**9]))
def test_gather_is_the_concatenation_of_the_rows(lens, data, long_rows):
    indptr = np.concatenate(([0], np.cumsum(lens))).astype(np.int64)
    values = np.arange(int(indptr[-1]), dtype=np.int32) * 7
    rows = np.array(data.draw(st.lists(st.integers(0, len(lens) - 1), max_size=8)), dtype=np.int64)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(operators, "_LONG_ROWS", long_rows)
        got = operators._gather(indptr, values, rows)
    assert got.tolist() == [int(v) for r in rows for v in values[indptr[r]:indptr[r + 1]]]


@settings(max_examples=examples(150), deadline=None)
@given(rel=grid_relations(), data=st.data())
def test_successors_of_given_pairs_are_their_lists(rel, data):
    """The successors of any pairs (repeated, in any order, the outside
    state's too), from the boxes and through a CTS on the relation that has
    not built its forward CSR: each pair's list, concatenated in that order."""
    lists = naive_lists(rel)
    pairs = np.array(data.draw(st.lists(st.integers(0, rel.n_pairs - 1), max_size=12)), dtype=np.int64)
    want_lens = [len(lists[p]) for p in pairs.tolist()]
    want = [y for p in pairs.tolist() for y in lists[p]]
    lens, succ = rel.successors(pairs)
    assert lens.tolist() == want_lens and succ.tolist() == want and succ.dtype == np.int32
    s = CTS.from_relation(rel, np.zeros((rel.n_states, 0), dtype=bool), ())
    lens, succ = s.successors_of(pairs)
    assert not rel.materialised and lens.tolist() == want_lens and succ.tolist() == want
    lens, succ = explicit(rel, lists).successors_of(pairs)
    assert lens.tolist() == want_lens and succ.tolist() == want


@settings(max_examples=examples(150), deadline=None)
@given(rel=grid_relations(), data=st.data())
def test_the_successors_of_one_state_are_its_lists(rel, data):
    """What the online controller reads at one state, from the boxes (issue 26): each
    input's list in input order, the input of every entry, equal to what the explicit
    CTS gives and without building the forward CSR; asked twice in a row (the cached
    answer) and after another state."""
    lists = naive_lists(rel)
    s = CTS.from_relation(rel, np.zeros((rel.n_states, 0), dtype=bool), ())
    ref = explicit(rel, lists)
    m = rel.n_inputs
    for x in data.draw(st.lists(st.integers(0, rel.n_states - 1), min_size=1, max_size=6)):
        want = [y for u in range(m) for y in lists[x * m + u]]
        want_in = [u for u in range(m) for _ in lists[x * m + u]]
        for _ in range(2):
            inputs, succ = s.state_successors(x)
            assert succ.tolist() == want and inputs.tolist() == want_in and succ.dtype == np.int32
        assert [a.tolist() for a in ref.state_successors(x)] == [want_in, want]
    assert not rel.materialised


@settings(max_examples=examples(200), deadline=None, suppress_health_check=FIXTURE_OK)
@given(rel=grid_relations(), data=st.data())
def test_pairs_hitting_a_region_are_its_predecessors(rel, data, monkeypatch_fraction):
    """The pairs with a successor in a set of states (issue 26's removal worklist), from the
    boxes: exactly those whose list meets the set, increasing; the outside state's
    predecessors are the pairs that may leave. Declining (None) only above the fraction."""
    lists = naive_lists(rel)
    states = data.draw(st.lists(st.integers(0, rel.n_states - 1), max_size=6))
    got = rel.pairs_hitting(np.array(states, dtype=np.int64))
    want = [p for p, ys in enumerate(lists) if set(ys) & set(states)]
    if monkeypatch_fraction == 1.0:
        assert got is not None
    if got is not None:
        assert got.tolist() == want
    assert not rel.materialised


@pytest.fixture(params=[1.0, 0.3])
def monkeypatch_fraction(request, monkeypatch):
    monkeypatch.setattr(GridRelation, "HITTING_FRACTION", request.param)
    return request.param
