"""The adaptive controller: incremental trees against trees built from scratch,
incremental RCI against Definition 7, verification, and the paper's case studies."""

import json

import numpy as np
import pytest
import spot
from hypothesis import HealthCheck, given, settings, strategies as st

from conftest import examples

import brute
from brute import masks, systems
from test_relation import explicit, grid_relations, naive_lists
from test_tree import FORMULAS
from tltcheck.harness.casestudy import load_adaptive, realization, regions_visited, verify
from tltcheck.tlt.adaptive import AdaptiveController
from tltcheck.tlt.tree import IncrementalTreeBuilder, rci_below_invariant
from tltcheck.tlt.controller import TreeController
from tltcheck.tlt.operators import good_pairs, live, rci
from tltcheck.tlt.planner import Event, Exploration, Planner
from tltcheck.tlt.tree import TreeBuilder

AP = ("a", "b", "o1", "o2")


# ------------------------------------------------------- incremental RCI
@given(st.data())
@settings(max_examples=examples(150))
def test_rci_below_live_is_definition_7(data):
    s = data.draw(systems(ap=()))
    om = data.draw(masks(s.n_states))
    z = live(s)
    got = rci_below_invariant(s, z, good_pairs(s, z), om)
    assert got.tolist() == brute.rci(s, om & z).tolist()
    assert got.tolist() == rci(s, om).tolist()  # RCI(Ω) ⊆ Live already


@pytest.fixture(params=[1.0, 0.0], ids=["boxes", "index"])
def hitting_fraction(request, monkeypatch):
    """The removal worklist reads the predecessors from the boxes (every region
    qualifies) or from the push index (none does)."""
    from tltcheck.abstraction.relation import GridRelation

    monkeypatch.setattr(GridRelation, "HITTING_FRACTION", request.param)
    return request.param


@settings(max_examples=examples(150), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_rci_below_live_on_the_boxes_is_definition_7(data, hitting_fraction):
    """On a relation-backed system (a grid abstraction's storage) the removal reads the
    pairs hit by the removed states from the boxes (issue 26): Definition 7 on the
    explicit lists, and the shared table of Live's good pairs is left as it was."""
    from tltcheck.system import CTS

    rel = data.draw(grid_relations())
    s = CTS.from_relation(rel, np.zeros((rel.n_states, 0), dtype=bool), ())
    ref = explicit(rel, naive_lists(rel))
    om = data.draw(masks(s.n_states))
    z = live(s)
    good = good_pairs(s, z)
    kept = good.copy()
    got = rci_below_invariant(s, z, good, om)
    assert got.tolist() == brute.rci(ref, om & z).tolist()
    assert good.tolist() == kept.tolist()
    assert not rel.materialised


@settings(max_examples=examples(200), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data(), on_boxes=st.booleans())
def test_reach_after_removal_is_definition_6(data, on_boxes):
    """The least fixpoint after a removal from Ω1 (issue 26: a new obstacle strengthens an
    until's left operand), from the layers already held: the sets and layers of Definition 6
    on the smaller Ω1, on explicit and on relation-backed systems."""
    from tltcheck.system import CTS
    from tltcheck.tlt.operators import reach
    from tltcheck.tlt.tree import reach_after_removal

    if on_boxes:
        rel = data.draw(grid_relations())
        s = CTS.from_relation(rel, np.zeros((rel.n_states, 0), dtype=bool), ())
        ref = explicit(rel, naive_lists(rel))
    else:
        s = ref = data.draw(systems(ap=()))
    om1 = data.draw(masks(s.n_states), label="omega1")
    om2 = data.draw(masks(s.n_states), label="omega2")
    om1b = om1 & data.draw(masks(s.n_states), label="kept of omega1")
    old = reach(s, om1, om2)
    got = reach_after_removal(s, old, om1, om1b, om2)
    assert got.layer.tolist() == brute.reach_layers(ref, om1b, om2)
    assert got.mask.tolist() == (got.layer >= 0).tolist()
    assert old.layer.tolist() == brute.reach_layers(ref, om1, om2)  # the old result is not changed


def test_reach_after_removal_recomputes_from_the_nearest_removed_layer():
    """Removed states at two layers (1 at layer 1, 5 at layer 2): the layers are kept only
    below the nearer one. State 2 (layer 2) reached the target through 1 only, so it must
    leave although its layer is not above the farther removed state's."""
    from tltcheck.system import CTS
    from tltcheck.tlt.operators import reach
    from tltcheck.tlt.tree import reach_after_removal

    # 3 -> 2 -> 1 -> 0 (target), 5 -> 4 -> 0; every state loops on itself under input 1
    s = CTS.from_edges(6, 2, [3, 2, 1, 5, 4, 0, 0, 1, 2, 3, 4, 5], [0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1],
                       [2, 1, 0, 4, 0, 0, 0, 1, 2, 3, 4, 5])
    om1 = np.ones(6, dtype=bool)
    om2 = np.array([True, False, False, False, False, False])
    old = reach(s, om1, om2)
    assert old.layer.tolist() == [0, 1, 2, 3, 1, 2]
    om1b = np.array([True, False, True, True, True, False])
    got = reach_after_removal(s, old, om1, om1b, om2)
    assert got.layer.tolist() == reach(s, om1b, om2).layer.tolist() == [0, -1, -1, -1, 1, -1]


@given(systems(ap=AP[:2]), st.sampled_from(FORMULAS))
@settings(max_examples=examples(80))
def test_incremental_builder_builds_the_plain_trees(s, f):
    a, b = IncrementalTreeBuilder(s).tree(f), TreeBuilder(s).tree(f)
    assert {str(n.formula): n.set.tolist() for n in a.subtrees()} == {str(n.formula): n.set.tolist() for n in b.subtrees()}


UNTILS = ["a U b", "F b", "(a & !b) U b", "!a U b", "F a", "b U a", "(b & !a) U a", "X (a U b)", "G a & F b"]


@given(systems(ap=AP[:2]), st.lists(st.sampled_from(UNTILS), min_size=2, max_size=4))
@settings(max_examples=examples(150))
def test_incremental_builder_after_other_trees(s, fs):
    """Trees built one after the other in one incremental builder (untils then find
    donors among the subtrees already held: only those with the same right set and a
    larger left set qualify) have the sets and layers of a plain builder's."""
    inc = IncrementalTreeBuilder(s)
    for f in fs:
        a, b = inc.tree(f), TreeBuilder(s).tree(f)
        want = {str(n.formula): n for n in b.subtrees()}
        for n in a.subtrees():
            assert n.set.tolist() == want[str(n.formula)].set.tolist(), (f, str(n.formula))
            if n.reach is not None:
                assert n.reach.layer.tolist() == want[str(n.formula)].reach.layer.tolist(), (f, str(n.formula))


def test_incremental_builder_without_the_cut():
    """Regression: with ``cut_to_live=False`` the builder's ``live`` is every
    state, not a controlled invariant, and removal from it kept deadlocks in ``G a``."""
    from tltcheck.system import CTS

    s = CTS.from_edges(2, 1, [0], [0], [1], {"a": [0, 1]})
    assert IncrementalTreeBuilder(s, cut_to_live=False).tree("G a").root.tolist() == [False, False]


# ------------------------------------------------------- differential test
def _fresh_equal(ctl: AdaptiveController, m, rng_states):
    """The adaptive controller's (incrementally derived) tree for m equals a
    tree built from scratch on the known environment's labels."""
    env = ctl._ctl(m)
    sys_k = ctl.system.with_labels(ctl.env_labels(m.known), ctl.system.ap)
    assert np.array_equal(env.system.labels, sys_k.labels)
    fresh = TreeController(sys_k, m.task, until=ctl.until)
    mine, ref = ctl.tree_of(m), fresh.tree_of(m.task)
    got = {n.formula: n for n in mine.subtrees()}
    want = {n.formula: n for n in ref.subtrees()}
    assert set(got) == set(want)
    for f, n in want.items():
        assert got[f].set.tolist() == n.set.tolist(), str(f)
        if n.reach is not None:
            assert got[f].reach.layer.tolist() == n.reach.layer.tolist(), str(f)
    for x in range(sys_k.n_states):
        assert ctl.control_set(x, m).tolist() == fresh.control_set(x, m.task).tolist()


events_st = st.lists(st.tuples(st.sampled_from(["add", "remove", "replace"]), st.integers(0, 4),
                               st.sampled_from(["F a", "G b", "a U b", "X a", "F o1"])), max_size=3)


@given(st.data())
@settings(max_examples=examples(80))
def test_incremental_update_equals_rebuild_after_every_planner_step(data):
    s = data.draw(systems(ap=AP), label="system")
    f = data.draw(st.sampled_from(FORMULAS), label="formula")
    sensed = {r: data.draw(masks(s.n_states), label=f"sensed {r}") for r in ("o1", "o2")}
    evs = data.draw(events_st, label="events")
    events = []
    for i, (kind, k, g) in enumerate(evs):
        kw = {"add": {"add": g}, "remove": {"remove": g}, "replace": {"replace": g, "by": "F b"}}[kind]
        events.append(Event(f"e{i}", at_step=k, **kw))
    until = data.draw(st.sampled_from(["set", "layered"]))
    strengthen = data.draw(st.booleans())
    ctl = AdaptiveController(s, f, Planner(Exploration(sensed, strengthen=strengthen), events), until=until)
    _walk_and_compare(ctl, data, data.draw(st.integers(0, s.n_states - 1), label="x0"), 6, s.n_states)


def _walk_and_compare(ctl: AdaptiveController, data, x: int, steps: int, inside: int) -> None:
    """From ``x``, up to ``steps`` planner steps to drawn successors below ``inside``,
    the tree compared with a rebuild after each."""
    s = ctl.system
    m = ctl.initial_memory(x)
    _fresh_equal(ctl, m, None)
    for _ in range(steps):
        succ = [int(y) for u in range(s.n_inputs) for y in s.post(x, u) if y < inside]
        if not succ:
            break
        y = data.draw(st.sampled_from(succ))
        m = ctl.update(m, x, 0, y)
        _fresh_equal(ctl, m, None)
        x = y


@st.composite
def grid_scenes(draw):
    """A small grid abstraction of a 2-d single integrator (random grid, inputs and
    disturbance) with a target region and two obstacles at random boxes, each sensed
    within a random range."""
    from tltcheck.abstraction.dynamics import get_model
    from tltcheck.abstraction.transitions import Abstraction, Grid, InputSet, Region

    w, h = draw(st.integers(2, 7)), draw(st.integers(1, 5))
    ux, uy = draw(st.sampled_from([0.5, 1.0, 2.0])), draw(st.sampled_from([0.5, 1.0]))
    dist = draw(st.sampled_from([0.0, 0.1, 0.3]))

    def box():
        x0, y0 = draw(st.integers(0, w - 1)), draw(st.integers(0, h - 1))
        return [x0, x0 + draw(st.integers(1, w - x0)), y0, y0 + draw(st.integers(1, h - y0))]

    regions = {"a": Region.boxes([box()]), "b": Region.boxes([[0, w, 0, h]]),
               "o1": Region.boxes([box()]), "o2": Region.boxes([box()])}
    ab = Abstraction.build(get_model("single_integrator", dim=2, tau=1.0), Grid.from_bounds([0, 0], [w, h], [1, 1]),
                           InputSet.from_grid([-ux, -uy], [ux, uy], [ux, uy]), ([-dist] * 2, [dist] * 2),
                           regions=regions, progress=False)
    return ab, {r: draw(st.sampled_from([0.0, 1.0, 2.5])) for r in ("o1", "o2")}


@given(st.data())
@settings(max_examples=examples(60), deadline=None)
def test_incremental_update_on_random_grids_with_random_obstacles(data):
    """Issue 26: the updates after sensing an obstacle read the grid abstraction's boxes
    (the removal worklist of G !o from the cells around the obstacle); the tree after every
    planner step equals the tree rebuilt from scratch on the same labels, with the
    paper's conjunct and with strengthened untils, on random grids and obstacles."""
    from tltcheck.abstraction.relation import GridRelation
    from tltcheck.abstraction.transitions import polarize, region_props
    from tltcheck.tlt.planner import sensing_masks

    ab, ranges = data.draw(grid_scenes(), label="scene")
    f = data.draw(st.sampled_from(["F a", "b U a", "G F a", "F a & G b", "X (b U a)", "G b", "F G a"]), label="formula")
    sensed = {r: sensing_masks(ab, {r: ab.regions[r]}, ranges[r])[r] for r in ("o1", "o2")}
    strengthen = data.draw(st.booleans(), label="strengthen")
    until = data.draw(st.sampled_from(["set", "layered"]), label="until")
    frac = data.draw(st.sampled_from([1.0, 0.0]), label="hitting fraction")
    # the fixpoints generate the predecessor lists from the factors (a large relation's
    # path), or read the push index the controller builds first
    generate = data.draw(st.booleans(), label="generate")
    old = GridRelation.HITTING_FRACTION, GridRelation.GENERATE_MIN_TRANSITIONS
    GridRelation.HITTING_FRACTION = frac  # the boxes, or the predecessor lists
    GridRelation.GENERATE_MIN_TRANSITIONS = 0 if generate else 1 << 62
    try:
        names = list(ab.regions)
        expl = Exploration(sensed, {r: region_props(r) for r in ("o1", "o2")},
                           {r: polarize(f"G !{r}", names) for r in ("o1", "o2")}, strengthen=strengthen)
        ctl = AdaptiveController(ab.system, polarize(f, names), Planner(expl), until=until)
        _walk_and_compare(ctl, data, data.draw(st.integers(0, ab.n_cells - 1), label="x0"), 8, ab.n_cells)
        rel = ab.system.relation
        assert bool(rel._reverse) != generate  # generated throughout, or the index built with the controller
    finally:
        GridRelation.HITTING_FRACTION, GridRelation.GENERATE_MIN_TRANSITIONS = old


def test_unknown_regions_read_false_until_sensed():
    from tltcheck.system import CTS

    s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 2], {"a": [2], "o": [1]})
    ctl = AdaptiveController(s, "F a", Planner(Exploration({"o": np.array([False, False, True])})))
    m = ctl.initial_memory(0)
    assert "o" not in m.known and not ctl._ctl(m).system.label_set("o").any()
    m = ctl.update(ctl.update(m, 0, 0, 1), 1, 0, 2)
    assert "o" in m.known and ctl._ctl(m).system.label_set("o").tolist() == [False, True, False]


def test_a_proposition_of_two_regions_is_read_once_both_are_known():
    """Regression: environments were keyed by the known propositions, and a
    proposition of two regions is "known" after the first one while its labels
    stay hidden until the second: the environment reached after the second
    kept the hidden (false) labels."""
    from tltcheck.system import CTS

    s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 2], {"a": [2], "o": [1, 2]})
    ex = Exploration({"r1": np.array([True, False, False]), "r2": np.array([False, True, False])},
                     props={"r1": ("o",), "r2": ("o",)})
    ctl = AdaptiveController(s, "F a", Planner(ex))
    m = ctl.initial_memory(0)
    assert not ctl._ctl(m).system.label_set("o").any()
    m = ctl.update(m, 0, 0, 1)
    assert ctl._ctl(m).system.label_set("o").tolist() == [False, True, True]
    _fresh_equal(ctl, m, None)


# ------------------------------------------------------- nothing lazy online
def _derived(ctl: AdaptiveController, m) -> dict:
    """Every structure built on first use that a control query could build: the derived
    arrays of the true and the environment's system, the relation's indices (forward and
    reverse), the environment's subtrees and its whole-array results. (Not counted: the
    relation's one-entry cache of the last state's successors, and the query caches.)"""
    env = ctl._ctl(m)
    rel = ctl.system.relation
    return {"system": sorted(ctl.system.__dict__), "env system": sorted(env.system.__dict__),
            "forward": rel.materialised, "reverse": sorted(rel._reverse), "nodes": len(env.builder.nodes),
            "built": dict(env.builder.stats), "bulk": sorted(map(str, env.builder.__dict__.get("_bulk_arrays", {})))}


@pytest.mark.parametrize("generate", [False, True], ids=["index", "generated"])
def test_the_first_control_query_builds_nothing(generate, monkeypatch):
    """Issue 26: the first query of the online loop cost 1.6 s at 3·10^5 cells (it built the
    forward CSR, 934 M transitions at 10^6). After the controller, its initial memory and the
    sensing update, the queries build nothing more: the first costs what the tenth does,
    state-local work only (counted here as structures, not timed). Both with the push index
    built with the controller and with the lists generated from the factors (a large
    relation's path: then no index at all)."""
    from tltcheck.abstraction.relation import GridRelation
    from tltcheck.benchmarks.adaptive import _lane_abstraction, _lane_controller

    monkeypatch.setattr(GridRelation, "GENERATE_MIN_TRANSITIONS", 0 if generate else 1 << 62)
    ab = _lane_abstraction(2.0, 0.5, (1.0, 0.5))
    ctl, masks = _lane_controller(ab)
    x0 = int(ab.quantize(np.array([[0.5, -2.5]]))[0])
    m = ctl.initial_memory(x0)
    cells = np.flatnonzero(ctl.tree_of(m).root[: ab.n_cells])
    sensing = int(np.flatnonzero(masks["a3"] & ~masks["a4"])[0])
    for phase in ("before sensing", "after sensing"):
        before = _derived(ctl, m)
        assert not before["forward"], phase
        for x in cells[:10].tolist():
            ctl.control(int(x), m)
            ctl.control_set(int(x), m)
            assert _derived(ctl, m) == before, phase
        if phase == "before sensing":
            # the sensing step builds the new conjunct's subtrees in the update, not in the next query
            m = ctl.update(m, sensing, 0, sensing)
            assert m.task in ctl._ctl(m).builder._memo
            cells = np.flatnonzero(ctl.tree_of(m).root[: ab.n_cells])
    assert "a3" in m.known
    assert bool(ab.relation._reverse) != generate


# ------------------------------------------------------------ verification
def test_verification_finds_the_livelock_of_the_plain_conjunct():
    """With the paper's φ' = φ ∧ G !o the until's layers ignore the obstacle: the
    time-optimal controller finds waiting as good as the detour and may wait in
    front of the obstacle forever (a lasso); strengthening the until's left
    operand makes the detour strictly better, and the loop is certified."""
    from tltcheck.system import CTS

    # 0 -u0-> 1 (obstacle) -> 3 (target);  0 -u1-> 0 (wait);  0 -u2-> 2 -> 4 -> 3
    s = CTS.from_edges(5, 3, [0, 0, 0, 1, 2, 3, 4], [0, 1, 2, 0, 0, 0, 0], [1, 0, 2, 3, 4, 3, 3],
                       {"t": [3], "o": [1]})
    sens = {"o": np.array([True, False, False, False, False])}
    plain = AdaptiveController(s, "F t", Planner(Exploration(sens)), selection="time-optimal")
    assert plain.control(0, plain.initial_memory(0)).tolist() == [1, 2]
    r = verify(plain, "F t & G !o", [0])
    assert r.certified_states == [] and r.witnesses[0].kind == "lasso" and r.witnesses[0].cycle_states == [0]
    strong = AdaptiveController(s, "F t", Planner(Exploration(sens, strengthen=True)), selection="time-optimal")
    assert strong.control(0, strong.initial_memory(0)).tolist() == [2]
    assert verify(strong, "F t & G !o", [0]).certified_states == [0]


# ------------------------------------------------------------- lane change
@pytest.fixture(scope="module")
def lane():
    spec = load_adaptive("corpus/adaptive/lane_change.toml")
    ab, ctl = spec.build()
    return spec, ab, ctl


def _lane_runs(spec, ab, ctl, n):
    out = []
    for i in range(n):
        rec = realization(ab, ctl, spec.x0, 200, i, spec.run["stop_when"], spec.run["nominal_input"])
        out.append((rec, regions_visited(ab, rec, ["a3", "a4"])))
    return out


def _check_lane(runs):
    for rec, vis in runs:
        assert rec["stop"] == "goal" and rec["reached"], rec["stop"]
        assert not vis["a3"] and not vis["a4"]
        assert not rec["abstraction_violations"]
        sensed = [e for e in rec["events"] if e["kind"] == "sensed"]
        assert [e["region"] for e in sensed] == ["a3", "a4"]
        # sensed within 15 m of the obstacle, as the paper's 15 m range (cell centres: ±0.5 m)
        assert 24.5 <= sensed[0]["state"][0] <= 27.1 and 84.5 <= sensed[1]["state"][0] <= 87.1
        # the lane change starts when O1 is sensed (u_y > 0), the merge back after O2 (u_y < 0)
        dev = rec["deviations"]
        assert dev[0]["input"][1] > 0 and dev[1]["input"][1] < 0


def test_lane_change_few_realizations(lane):
    _check_lane(_lane_runs(*lane, 5))


@pytest.mark.slow
def test_lane_change_100_realizations_and_verified(lane):
    spec, ab, ctl = lane
    _check_lane(_lane_runs(spec, ab, ctl, 100))
    c0 = int(ab.quantize(np.asarray([spec.x0]))[0])
    assert verify(ctl, spec.verify_formula(), [c0]).certified_states == [c0]


# -------------------------------------------------------------- Example 4
@pytest.mark.slow
def test_example4_tasks_in_the_paper_order():
    from tltcheck.abstraction.transitions import polarize
    from tltcheck.logic import parse, to_tree_form

    spec = load_adaptive("corpus/adaptive/example4.toml")
    ab, ctl = spec.build()
    names = list(spec.scenario.regions_spec)
    F = spec.scenario.formulas
    want = [spec.formula, f"{F['phi1']} & {F['phi4']} & {F['phi5']}", f"{F['phi1']} & {F['phi5']}", "G a8"]
    want = [to_tree_form(parse(str(polarize(w, names)), ab.system.ap)) for w in want]
    rec = realization(ab, ctl, spec.x0, 120, 0, nominal_input=spec.run["nominal_input"])
    seq = []
    for t in rec["tasks"]:
        if not seq or seq[-1] != t:
            seq.append(t)
    assert [to_tree_form(parse(t, ab.system.ap)) for t in seq] == want
