"""Pre, R (with layers), RCI and Live against the definitions, by brute force."""

import numpy as np
from hypothesis import example, given, strategies as st

from tltcheck.tlt.operators import good_pairs, inputs_into, live, pre, rci, reach
from tltcheck.system import CTS

from brute import live_by_policies, masks, post_sets, pre as pre_bf, rci as rci_bf, reach_layers, systems


@st.composite
def system_and_sets(draw, k=2):
    s = draw(systems())
    return (s, *[draw(masks(s.n_states)) for _ in range(k)])


@given(system_and_sets(1))
def test_pre_matches_definition(case):
    s, Y = case
    assert pre(s, Y).tolist() == pre_bf(s, Y).tolist()


@given(system_and_sets(1))
def test_inputs_into_matches_post(case):
    s, Y = case
    P = post_sets(s)
    ys = set(np.flatnonzero(Y).tolist())
    for x in range(s.n_states):
        want = [bool(P[x][u]) and P[x][u] <= ys for u in range(s.n_inputs)]
        assert inputs_into(s, x, Y).tolist() == want
    assert good_pairs(s, Y).reshape(s.n_states, s.n_inputs).any(1).tolist() == pre_bf(s, Y).tolist()


@given(system_and_sets(2))
def test_reach_and_layers_match_definition_6(case):
    s, om1, om2 = case
    r = reach(s, om1, om2)
    want = reach_layers(s, om1, om2)
    assert r.layer.tolist() == want
    assert r.mask.tolist() == [k >= 0 for k in want]
    for k in range(max(want) + 2):
        assert r.within(k).tolist() == [0 <= w <= k for w in want]


@given(system_and_sets(1))
def test_rci_matches_definition_7(case):
    s, om = case
    assert rci(s, om).tolist() == rci_bf(s, om).tolist()


@given(systems(max_states=5, max_inputs=2))
def test_live_is_where_some_policy_runs_forever(s):
    assert live(s).tolist() == live_by_policies(s).tolist()


def test_layered_reading_of_definition_6():
    """0 has one input with successors 1 and 2; 1 is in Ω2 and blocks (not in Ω1),
    2 is in Ω1 and moves to 3 ∈ Ω2. Every trajectory from 0 satisfies Ω1 U Ω2,
    at step 1 or 2: the layered reading puts 0 in layer 2; the literal
    'exactly k steps for all trajectories' reading would exclude it."""
    s = CTS.from_edges(4, 1, [0, 0, 1, 2, 3], [0] * 5, [1, 2, 1, 3, 3])
    om1 = np.array([True, False, True, False])
    om2 = np.array([False, True, False, True])
    assert reach(s, om1, om2).layer.tolist() == [2, 0, 1, 0]


def test_large_frontier_paths_agree_with_small():
    """The dense (bincount) and sparse (sort) counting paths give the same answer."""
    rng = np.random.default_rng(1)
    n, m, e = 400, 3, 3000
    s = CTS.from_edges(n, m, rng.integers(0, n, e), rng.integers(0, m, e), rng.integers(0, n, e))
    om1 = rng.random(n) < 0.8
    om2 = rng.random(n) < 0.05
    assert reach(s, om1, om2).layer.tolist() == reach_layers(s, om1, om2)
    om = rng.random(n) < 0.9
    assert rci(s, om).tolist() == rci_bf(s, om).tolist()


@given(system_and_sets(2))
def test_pull_step_in_tiny_blocks_matches_definitions(case):
    """The pull step reads the transitions block by block: blocks of a few
    transitions (many block boundaries, pairs longer than a block) give the
    same Pre, R layers, RCI and Live as the definitions."""
    import tltcheck.tlt.operators as ops

    s, om1, om2 = case
    saved = ops.PULL_BLOCK, ops._Frontiers.PULL_FRACTION
    try:
        ops.PULL_BLOCK, ops._Frontiers.PULL_FRACTION = 3, 10**9  # pull every layer
        assert pre(s, om2).tolist() == pre_bf(s, om2).tolist()
        assert reach(s, om1, om2).layer.tolist() == reach_layers(s, om1, om2)
        assert rci(s, om1).tolist() == rci_bf(s, om1).tolist()
        assert live(s).tolist() == rci_bf(s, np.ones(s.n_states, bool)).tolist()
    finally:
        ops.PULL_BLOCK, ops._Frontiers.PULL_FRACTION = saved
