"""The relation stored per class (relation.BoxFactors) against the per-pair fill on random
grids and models, and the predecessors generated from it against the stored index.

The reference is the same fill pass with the boxes kept per pair (``factored=False``),
whose kernels tests/test_relation.py checks against lists enumerated cell by cell: every
derived array of the factored relation must be that of the per-pair one, byte for byte,
and the fixpoints that generate predecessors must give the sets and layers of the
fixpoints that read the stored index."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from conftest import examples

from tltcheck.abstraction import relation as relmod
from tltcheck.abstraction.dynamics import Model
from tltcheck.abstraction.grid import Grid, InputSet
from tltcheck.abstraction.relation import GridRelation
from tltcheck.abstraction.transitions import build_boxes
from tltcheck.system import CTS
from tltcheck.tlt import operators


class ShiftModel(Model):
    """``x_k+ = x_k + B_k·x_var + c_k·u`` along an invariant dimension ``k`` (no other
    invariant coordinate enters), ``x_k+ = a_k·x_k + B_k·x_var + c_k·u`` along a variant one
    (only variant coordinates enter), plus the disturbance: translation invariant along the
    invariant dimensions; the image of a box by interval arithmetic (exact for a linear map)."""

    name = "test_shift"
    input_dim = 1

    def __init__(self, dim, invariant, a, B, c):
        self.state_dim = dim
        self.invariant_dims = tuple(invariant)
        self.A = np.zeros((dim, dim))
        var = [k for k in range(dim) if k not in invariant]
        for k in range(dim):
            if k in invariant:
                self.A[k, k] = 1.0
            for j in var:
                self.A[k, j] = B[k][j]
            if k in var:
                self.A[k, k] = a[k]
        self.c = np.asarray(c, dtype=float)

    def image_box(self, lo, hi, u, w_lo, w_hi):
        cen, rad = 0.5 * (lo + hi), 0.5 * (hi - lo)
        mid = cen @ self.A.T + u[:, :1] * self.c
        r = rad @ np.abs(self.A).T
        return mid - r + w_lo, mid + r + w_hi


@st.composite
def configs(draw, every_invariant: bool = False):
    d = draw(st.integers(1, 3))
    invariant = list(range(d)) if every_invariant else sorted(draw(st.sets(st.integers(0, d - 1), min_size=1)))
    eta = [draw(st.sampled_from([0.25, 0.5, 1.0])) for _ in range(d)]
    counts = [draw(st.integers(1, 5)) for _ in range(d)]
    lo = [draw(st.sampled_from([-1.0, 0.0, 0.5])) for _ in range(d)]
    grid = Grid.from_bounds(lo, [lo[k] + counts[k] * eta[k] for k in range(d)], eta)
    coef = st.sampled_from([-0.5, 0.0, 0.25, 1.0])
    a = [draw(st.sampled_from([0.5, 1.0, -1.0])) for _ in range(d)]
    B = [[draw(coef) for _ in range(d)] for _ in range(d)]
    c = [draw(st.sampled_from([-1.0, 0.0, 0.5, 1.5])) for _ in range(d)]
    model = ShiftModel(d, invariant, a, B, c)
    inputs = InputSet(np.array(draw(st.lists(st.sampled_from([-1.0, -0.5, 0.0, 0.5, 1.0]), min_size=1, max_size=3,
                                             unique=True)))[:, None])
    w = draw(st.sampled_from([0.0, 0.05, 0.3]))
    return model, grid, inputs, ([-w] * d, [w] * d)


def pair_of(model, grid, inputs, dist):
    fac, info_f = build_boxes(model, grid, inputs, dist, chunk_pairs=7)
    per, info_p = build_boxes(model, grid, inputs, dist, chunk_pairs=7, factored=False)
    assert fac.factors is not None and per.factors is None
    assert info_f == info_p
    return fac, per


def as_lists(rindptr, rpair):
    return [rpair[rindptr[y]:rindptr[y + 1]].tolist() for y in range(len(rindptr) - 1)]


@pytest.fixture
def small_chunks(monkeypatch):
    monkeypatch.setattr(relmod, "CHUNK_PAIRS", 3)
    monkeypatch.setattr(GridRelation, "BLOCK_ALIGN", 2)


FIXTURE_OK = [HealthCheck.function_scoped_fixture]


@settings(max_examples=examples(150), deadline=None, suppress_health_check=FIXTURE_OK)
@given(cfg=configs(), data=st.data())
def test_the_factored_relation_is_the_per_pair_fill(cfg, data, small_chunks):
    fac, per = pair_of(*cfg)
    # the boxes themselves, pair for pair, and what is counted from them
    assert fac.first.tobytes() == per.first.tobytes() and fac.sizes.tobytes() == per.sizes.tobytes()
    assert fac.leaves.tobytes() == per.leaves.tobytes()
    assert fac.post_len.tolist() == per.post_len.tolist()
    assert fac.n_transitions == per.n_transitions and fac.n_leaving == per.n_leaving
    assert fac.leaving_pairs.tolist() == per.leaving_pairs.tolist()
    P = per.n_cells * per.n_inputs
    pairs = np.array(data.draw(st.lists(st.integers(0, per.n_pairs - 1), max_size=12)), dtype=np.int64)
    assert [a.tolist() for a in fac.successors(pairs)] == [a.tolist() for a in per.successors(pairs)]
    for p in pairs:
        assert fac.post(p).tolist() == per.post(p).tolist()
    x = data.draw(st.integers(0, per.n_states - 1))
    assert [a.tolist() for a in fac.state_successors(x)] == [a.tolist() for a in per.state_successors(x)]
    a, b = sorted(data.draw(st.tuples(st.integers(0, P), st.integers(0, P))))
    assert all(u.tobytes() == v.tobytes() for u, v in zip(fac.factors.boxes_range(a, b), per._rows(a, b)))
    mask = np.array(data.draw(st.lists(st.booleans(), min_size=per.n_states, max_size=per.n_states)))
    assert fac.hits_per_pair(mask).tolist() == per.hits_per_pair(mask).tolist()
    assert [u.tolist() for u in fac.box_reach] == [u.tolist() for u in per.box_reach]
    # the derived lists, built from the factored rows
    assert [u.tobytes() for u in fac.forward()] == [u.tobytes() for u in per.forward()]
    assert [u.tobytes() for u in fac.push_reverse()] == [u.tobytes() for u in per.push_reverse()]
    assert [u.tobytes() for u in fac.reverse()] == [u.tobytes() for u in per.reverse()]


@settings(max_examples=examples(150), deadline=None)
@given(cfg=st.booleans().flatmap(lambda every: configs(every_invariant=every)), data=st.data())
def test_pairs_hitting_from_the_factors_is_the_per_pair_answer(cfg, data):
    """The removal worklist's pairs into a region (issue 26) on the factored relation: with
    every dimension invariant each dimension's clip is computed on its table and broadcast
    (BoxFactors.clipped_subgrid), otherwise from the pairs' boxes; either way the pairs the
    per-pair relation gives (tests/test_relation.py checks those against the lists), for
    regions that fill their bounding box and regions that do not."""
    fac, per = pair_of(*cfg)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(GridRelation, "HITTING_FRACTION", 1.0)
        n = per.n_states
        for _ in range(3):
            if data.draw(st.booleans()):  # a box of cells (the fill shortcut)
                lo = [data.draw(st.integers(0, s - 1)) for s in per.shape]
                hi = [data.draw(st.integers(lo[k], per.shape[k] - 1)) for k in range(per.dim)]
                grids = np.meshgrid(*[np.arange(lo[k], hi[k] + 1) for k in range(per.dim)], indexing="ij")
                states = sum(g.ravel() * int(per.strides[k]) for k, g in enumerate(grids)).astype(np.int64)
            else:
                states = np.array(data.draw(st.lists(st.integers(0, n - 1), max_size=8)), dtype=np.int64)
            got, want = fac.pairs_hitting(states), per.pairs_hitting(states)
            assert got is not None and got.tolist() == want.tolist()
    assert (fac.factors.clipped_subgrid(np.zeros(fac.dim, np.int64), np.array(fac.shape) - 1, np.zeros(fac.dim, np.int64),
                                        np.array(fac.shape) - 1) is None) == bool(fac.factors.variant)
    assert not fac.materialised


@settings(max_examples=examples(150), deadline=None, suppress_health_check=FIXTURE_OK)
@given(cfg=configs(), data=st.data(), einsum=st.booleans())
def test_generated_predecessors_are_the_stored_lists(cfg, data, einsum, small_chunks):
    fac, per = pair_of(*cfg)
    for with_leaving in (False, True):
        lists = as_lists(*per._reverse_csr(with_leaving))
        if not einsum:  # the in-degrees by the difference array over the boxes
            fac.factors.indegree = lambda wl, max_classes=0, f=fac.factors.indegree: f(wl, max_classes)
        assert fac.indegree(with_leaving).tolist() == [len(ys) for ys in lists]
        states = np.array(data.draw(st.lists(st.integers(0, per.n_states - 1), max_size=8)), dtype=np.int64)
        got = fac.predecessors_of(states, with_leaving)
        assert got.dtype == np.int64
        assert sorted(got.tolist()) == sorted(p for y in states for p in lists[y])
        for y in range(per.n_states):
            assert sorted(fac.predecessors_of(np.array([y]), with_leaving).tolist()) == lists[y]
    assert not fac._reverse  # nothing was stored on the factored side


@settings(max_examples=examples(150), deadline=None)
@given(cfg=configs(), data=st.data(), pull=st.sampled_from([0, 10**9]), block=st.sampled_from([1, 1 << 20]))
def test_fixpoints_generating_predecessors_are_those_reading_the_index(cfg, data, pull, block):
    fac, per = pair_of(*cfg)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(operators._Frontiers, "PULL_FRACTION", pull)  # 0: always push; 10**9: always pull
        mp.setattr(operators._Frontiers, "PUSH_BLOCK", block)
        mp.setattr(GridRelation, "GENERATE_MIN_TRANSITIONS", 0)
        mp.setattr(GridRelation, "GENERATE_BUDGET", float("inf"))
        gen, ref = CTS.from_relation(fac), CTS.from_relation(per)
        assert operators._Frontiers(gen, np.ones(gen.n_states, bool)).generated
        assert not operators._Frontiers(ref, np.ones(ref.n_states, bool)).generated
        n = per.n_states
        a, b, c = (np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n))) for _ in range(3))
        b_out = b.copy()
        b_out[per.outside] = True  # the full lists: a pair that may leave can join
        for target in (b, b_out):
            r1, r2 = operators.reach(gen, a, target), operators.reach(ref, a, target)
            assert r1.mask.tolist() == r2.mask.tolist() and r1.layer.tolist() == r2.layer.tolist()
        assert operators.rci(gen, c).tolist() == operators.rci(ref, c).tolist()
        assert operators.live(gen).tolist() == operators.live(ref).tolist()
        assert not fac._reverse and not fac.materialised  # generated: no index, no forward lists


@settings(max_examples=examples(100), deadline=None)
@given(cfg=configs(), data=st.data())
def test_the_systems_predecessors_are_the_reverse_lists_in_order(cfg, data):
    """CTS.predecessors (what the exact side reads): generated, each state's list in the
    index's order, state after state as asked; the same whether generated or read."""
    fac, per = pair_of(*cfg)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(GridRelation, "GENERATE_MIN_TRANSITIONS", 0)
        mp.setattr(GridRelation, "GENERATE_BUDGET", float("inf"))
        gen, ref = CTS.from_relation(fac), CTS.from_relation(per)
        assert gen.generates_predecessors()
        assert gen.in_degree.tolist() == ref.in_degree.tolist()
        states = np.array(data.draw(st.lists(st.integers(0, per.n_states - 1), max_size=10)), dtype=np.int64)
        got = gen.predecessors(states)
        assert got.dtype == np.int64 and got.tolist() == ref.predecessors(states).tolist()
        rptr, rpair = per.reverse()
        assert got.tolist() == [p for y in states for p in rpair[rptr[y]:rptr[y + 1]].tolist()]
        assert not fac._reverse


@pytest.mark.parametrize("formula", ["F target_in", "G obstacle_out", "obstacle_out U target_in", "G F target_in"])
def test_the_exact_game_generating_predecessors_is_the_one_reading_them(formula, monkeypatch):
    """The exact side's reverse steps on a factored relation: the same winning set and strategy."""
    from tltcheck.abstraction import Abstraction, Region
    from tltcheck.abstraction.dynamics import get_model
    from tltcheck.exact.game import solve_game

    model = get_model("single_integrator", dim=2, tau=1.0)
    grid = Grid.from_bounds([0, 0], [4, 3], [0.5, 0.5])
    inputs = InputSet.from_grid([-0.5, -0.5], [0.5, 0.5], [0.5, 0.5])
    regions = {"target": Region.boxes([[3, 4, 2, 3]]), "obstacle": Region.boxes([[1.5, 2.5, 0, 2]])}
    monkeypatch.setattr(GridRelation, "GENERATE_BUDGET", float("inf"))
    out = []
    for factored, threshold in ((True, 0), (False, 1 << 62)):
        monkeypatch.setattr(GridRelation, "GENERATE_MIN_TRANSITIONS", threshold)
        ab = Abstraction.build(model, grid, inputs, ([-0.1, -0.1], [0.1, 0.1]), regions=regions)
        if not factored:
            rel, _ = build_boxes(model, grid, inputs, ([-0.1, -0.1], [0.1, 0.1]), factored=False)
            ab = Abstraction(ab.model, ab.grid, ab.inputs, ab.disturbance, ab.measurement_error, rel, ab.regions,
                             ab.label_tolerance, ab.name, dict(ab.info))
        system = ab.system
        assert system.generates_predecessors() == factored
        game = solve_game(system, formula)
        out.append((game.winning.tolist(), game.sizes, None if game.choice is None else np.asarray(game.choice).tolist()))
        assert (not ab.relation._reverse) == factored  # generated: no index stored
    assert out[0] == out[1]
    assert any(out[0][0]) or formula.startswith("G F")  # G F: nothing wins here (the target is a corner)


def test_past_its_budget_a_relation_builds_the_index_and_reads_it(monkeypatch):
    """Fixpoints that read the lists again and again: once the entries generated exceed
    the budget, the next fixpoint builds the index and reads it; the sets stay the same."""
    model = ShiftModel(2, [0], [1.0, 0.5], [[0.0, 0.25], [0.0, 0.0]], [0.5, 0.0])
    grid = Grid.from_bounds([0, 0], [3, 2], [0.25, 0.25])
    inputs = InputSet(np.array([[-1.0], [0.0], [1.0]]))
    fac, per = pair_of(model, grid, inputs, ([-0.05] * 2, [0.05] * 2))
    monkeypatch.setattr(GridRelation, "GENERATE_MIN_TRANSITIONS", 0)
    monkeypatch.setattr(GridRelation, "GENERATE_BUDGET", 0.5)
    monkeypatch.setattr(operators._Frontiers, "PULL_FRACTION", 0)  # always push: every list is read
    gen, ref = CTS.from_relation(fac), CTS.from_relation(per)
    omega = np.ones(gen.n_states, bool)
    omega[gen.n_states // 3] = False
    results = []
    while fac.generates_predecessors():
        results.append((operators.rci(gen, omega).tolist(), operators.rci(ref, omega).tolist()))
        assert len(results) < 50 and not fac._reverse
    assert results and fac.generated_entries > 0.5 * fac.n_transitions
    results.append((operators.rci(gen, omega).tolist(), operators.rci(ref, omega).tolist()))
    assert fac._reverse  # the last one built the index
    assert all(a == b for a, b in results)


@pytest.mark.parametrize("pull", [0, 10**9])
def test_generated_reach_into_the_outside_state_lists_the_leaving_pairs_under_their_cells(pull, monkeypatch):
    """The outside state in the target: a pair that may leave joins once its cells are in,
    which the push lists (a leaving pair under the outside state only) cannot see; the
    generated lists must then be the full ones. Two cells of [0, 2], u = +1.2: cell 0's
    image [1.2, 2.2] meets cell 1 and leaves, cell 1's image only leaves."""
    model = ShiftModel(1, [0], [1.0], [[0.0]], [1.2])
    fac, per = pair_of(model, Grid.from_bounds([0.0], [2.0], [1.0]), InputSet(np.array([[1.0]])), ([0.0], [0.0]))
    assert fac.post(0).tolist() == [1, 2] and fac.post(1).tolist() == [2]
    monkeypatch.setattr(GridRelation, "GENERATE_MIN_TRANSITIONS", 0)
    monkeypatch.setattr(GridRelation, "GENERATE_BUDGET", float("inf"))
    monkeypatch.setattr(operators._Frontiers, "PULL_FRACTION", pull)  # 0: always push; 10**9: always pull
    gen, ref = CTS.from_relation(fac), CTS.from_relation(per)
    everything = np.ones(3, bool)
    target = np.array([False, True, True])
    for s in (gen, ref):
        r = operators.reach(s, everything, target)
        assert r.mask.tolist() == [True, True, True] and r.layer.tolist() == [1, 0, 0]
    assert not fac._reverse
