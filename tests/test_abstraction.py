"""Soundness and exactness of the finite abstraction (docs/semantics.md §7), scenarios, persistence, closed loop."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from conftest import examples

from tltcheck.tlt import operators
from tltcheck.abstraction import (Abstraction, Grid, InputSet, Region, build_transitions, cached_transitions, scots_points,
                                  polarize)
from tltcheck.abstraction import store
from tltcheck.abstraction.dynamics import GrowthBoundModel, get_model, model_names, register_model
from tltcheck.errors import InvalidArgument, ScenarioError
from tltcheck.protocol import MaskController
from tltcheck.abstraction.scenario import load_scenario, load_scenario_data
from tltcheck.abstraction.simulation import simulate

CORPUS = Path(__file__).resolve().parent.parent / "corpus" / "scenarios"
PI = float(np.pi)

# One small configuration per model: (model, grid, inputs, disturbance box)
CONFIGS = {
    "single_integrator": (get_model("single_integrator", dim=2, tau=1.0),
                          Grid.from_bounds([0, -2], [6, 2], [0.5, 0.5]),
                          InputSet.from_grid([-1, -0.5], [1, 0.5], [0.5, 0.25]),
                          ([-0.1, -0.1], [0.1, 0.1])),
    "double_integrator": (get_model("double_integrator", axes=1, tau=0.5),
                          Grid.from_bounds([-3, -2], [3, 2], [0.25, 0.25]),
                          InputSet.from_grid([-1], [1], [0.5]),
                          ([-0.05, -0.05], [0.05, 0.05])),
    "unicycle": (get_model("unicycle", delta=0.05, steps=10),
                 Grid.from_bounds([-2, -2, -PI], [2, 2, PI], [0.5, 0.5, PI / 8]),
                 InputSet.from_grid([-0.5, -PI / 5], [0.5, PI / 5], [0.5, PI / 10]),
                 ([-0.1] * 3, [0.1] * 3)),
    "scots_vehicle": (get_model("scots_vehicle", tau=0.3, substeps=10),
                      Grid.from_bounds([0, 0, -1.5], [3, 3, 1.5], [0.3, 0.3, 0.3], align="scots"),
                      InputSet.from_grid([-1, -1], [1, 1], [0.5, 0.5], align="scots"),
                      ([-0.01] * 3, [0.01] * 3)),
    "boost_converter": (get_model("boost_converter", tau=0.5, substeps=5),
                        Grid.from_bounds([1.15, 5.45], [1.55, 5.85], [0.01, 0.01], align="scots"),
                        InputSet.from_grid([1], [2], [1], align="scots"),
                        ([-0.001, -0.001], [0.001, 0.001])),
}
_BUILT: dict[str, Abstraction] = {}


def built(name: str) -> Abstraction:
    if name not in _BUILT:
        model, grid, inputs, dist = CONFIGS[name]
        _BUILT[name] = Abstraction.build(model, grid, inputs, dist, measurement_error="scots")
    return _BUILT[name]


def test_every_model_has_a_soundness_config():
    assert sorted(CONFIGS) == model_names()


# ------------------------------------------------------------------ soundness
@pytest.mark.parametrize("name", sorted(CONFIGS))
@settings(max_examples=examples(150), deadline=None)
@given(data=st.data())
def test_concrete_successor_is_in_post(name, data):
    """For a random cell, input, point of the cell and disturbance, the true
    successor lies in a cell of Post(cell, u), or it left the working space
    and Post(cell, u) holds the outside state."""
    ab = built(name)
    cell = data.draw(st.integers(0, ab.n_cells - 1), label="cell")
    u = data.draw(st.integers(0, len(ab.inputs) - 1), label="input")
    lo, hi = ab.grid.cell_box(cell)
    # corners and faces are the worst cases: draw them often
    frac = np.array([data.draw(st.one_of(st.sampled_from([0.0, 1.0]), st.floats(0, 1)), label=f"x{k}")
                     for k in range(ab.grid.dim)])
    x = lo[0] + frac * (hi[0] - lo[0])
    w_lo, w_hi = (np.asarray(v, float) for v in ab.disturbance)
    wf = np.array([data.draw(st.one_of(st.sampled_from([0.0, 1.0]), st.floats(0, 1)), label=f"w{k}")
                   for k in range(ab.grid.dim)])
    w = w_lo + wf * (w_hi - w_lo)
    x_next = ab.model.step(x[None], ab.inputs.points[u][None], w[None])[0]
    post = ab.post(cell, u)
    target = int(ab.quantize(x_next[None])[0])
    if target == ab.outside:
        assert post[-1] == ab.outside
    else:
        assert target in set(post.tolist())
        # a point on a face may belong to either neighbour: both must be listed
        for k in range(ab.grid.dim):
            f = ab.grid.faces[k]
            j = np.searchsorted(f, x_next[k])
            if j < len(f) and f[j] == x_next[k] and 0 < j < len(f) - 1:
                nb = ab.grid.multi_index(target)[0]
                nb[k] = j - 1 if nb[k] == j else j
                assert int(nb @ ab.grid.strides) in set(post.tolist())


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_sampled_images_stay_in_post(name):
    """Vectorised sampling over every pair of a few cells (dense check)."""
    ab = built(name)
    rng = np.random.default_rng(7)
    m = len(ab.inputs)
    cells = rng.choice(ab.n_cells, size=min(60, ab.n_cells), replace=False)
    lo, hi = ab.grid.cell_box(np.repeat(cells, m))
    us = np.tile(np.arange(m), len(cells))
    w_lo, w_hi = (np.asarray(v, float) for v in ab.disturbance)
    for _ in range(20):
        x = lo + rng.random(lo.shape) * (hi - lo)
        w = w_lo + rng.random(lo.shape) * (w_hi - w_lo)
        nxt = ab.quantize(ab.model.step(x, ab.inputs.points[us], w))
        for c, u, y in zip(np.repeat(cells, m), us, nxt):
            assert y in set(ab.post(c, u).tolist())


def test_outside_state_has_no_successors_and_no_labels():
    ab = built("single_integrator")
    s = ab.system
    assert s.n_states == ab.n_cells + 1
    assert not s.admissible[ab.outside].any()
    assert s.deadlocks().tolist() == [ab.outside]


# ------------------------------------------------------------------ exactness
def _brute_single_integrator(grid, inputs, w_lo, w_hi):
    """Post by enumeration: every closed cell meeting the exact image box."""
    lo_all, hi_all = grid.cell_box(np.arange(grid.n_cells))
    out = {}
    for c in range(grid.n_cells):
        for u in range(len(inputs)):
            a = lo_all[c] + inputs.points[u] + w_lo
            b = hi_all[c] + inputs.points[u] + w_hi
            meets = np.all((lo_all <= b) & (hi_all >= a), axis=1)
            succ = np.flatnonzero(meets).tolist()
            if np.any(a < grid.lower) or np.any(b > grid.upper):
                succ.append(grid.n_cells)
            out[c, u] = succ
    return out


@settings(max_examples=examples(25), deadline=None)
@given(nx=st.integers(1, 6), ny=st.integers(1, 5), eta=st.sampled_from([0.25, 0.5, 1.0]),
       wx=st.sampled_from([0.0, 0.125, 0.25, 0.5]), ux=st.lists(st.sampled_from([-1.0, -0.5, -0.25, 0.0, 0.75, 1.5]),
                                                               min_size=1, max_size=3, unique=True))
def test_single_integrator_is_exact(nx, ny, eta, wx, ux):
    """Without inflation the abstraction is exactly the cells the box image
    meets (dyadic numbers: no rounding anywhere)."""
    grid = Grid.from_bounds([-1.0, 0.0], [-1.0 + nx * eta, ny * eta], [eta, eta])
    inputs = InputSet(np.array([[v, -v / 2] for v in ux]))
    w_lo, w_hi = np.array([-wx, -wx / 2]), np.array([wx, 0.0])
    indptr, succ, _ = build_transitions(get_model("single_integrator", dim=2), grid, inputs, (w_lo, w_hi), 0.0,
                                        chunk_pairs=7, chunk_transitions=11)
    want = _brute_single_integrator(grid, inputs, w_lo, w_hi)
    m = len(inputs)
    for (c, u), s in want.items():
        p = c * m + u
        assert succ[indptr[p]:indptr[p + 1]].tolist() == s


def test_csr_is_valid_and_chunking_does_not_matter():
    model, grid, inputs, dist = CONFIGS["unicycle"]
    a = build_transitions(model, grid, inputs, dist)
    b = build_transitions(model, grid, inputs, dist, chunk_pairs=97, chunk_transitions=1000)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    # from_csr with check=True validates sortedness, uniqueness and ranges
    from tltcheck.system import CTS

    CTS.from_csr(grid.n_cells + 1, len(inputs), a[0], a[1], check=True)


@pytest.mark.parametrize("name", ["unicycle", "scots_vehicle", "boost_converter"])
def test_boxes_and_index_are_the_same_for_every_number_of_threads(name, monkeypatch):
    """The fill pass and the predecessor index on 1, 2 and 3 threads (small chunks and
    index blocks, so that every thread has several): the same arrays, byte for byte."""
    from tltcheck.abstraction import relation as relmod
    from tltcheck.abstraction.parallel import set_threads
    from tltcheck.abstraction.transitions import build_boxes

    model, grid, inputs, dist = CONFIGS[name]
    monkeypatch.setattr(relmod, "CHUNK_PAIRS", 61)
    monkeypatch.setattr(relmod.GridRelation, "BLOCK_ALIGN", 61)
    got = []
    try:
        for n in (1, 2, 3):
            set_threads(n)
            rel, info = build_boxes(model, grid, inputs, dist, chunk_pairs=97)
            src = np.arange(rel.n_states) % 3 != 0
            got.append((rel.first.tobytes(), rel.sizes.tobytes(), rel.leaves.tobytes(), info,
                        [a.tobytes() for a in rel.push_reverse()], [a.tobytes() for a in rel.reverse()],
                        [a.tobytes() for a in rel._reverse_csr(False, sources=src)]))
    finally:
        set_threads(None)
    assert got[0] == got[1] == got[2]
    assert len(got[0][4][1]) > 0


@pytest.mark.parametrize("name", ["unicycle", "scots_vehicle"])
def test_no_symmetry_evaluates_every_pair_to_the_same_boxes(name):
    from tltcheck.abstraction.transitions import build_boxes

    model, grid, inputs, dist = CONFIGS[name]
    assert model.invariant_dims
    sym, info_s = build_boxes(model, grid, inputs, dist)
    per_pair, info_p = build_boxes(model, grid, inputs, dist, symmetry=False)
    assert info_p["model_evaluations"] == grid.n_cells * len(inputs) > info_s["model_evaluations"]
    assert np.array_equal(sym.first, per_pair.first) and np.array_equal(sym.sizes, per_pair.sizes)
    assert np.array_equal(sym.leaves, per_pair.leaves)


def test_no_symmetry_needs_no_cache(capsys):
    from tltcheck.cli import main

    assert main(["solve-scenario", "lane_change", "--no-symmetry"]) == 2
    assert "--no-cache" in capsys.readouterr().err


def test_representative_table_matches_direct_images():
    """The translation-invariance shortcut gives the same boxes as bounding every cell."""
    from tltcheck.abstraction.transitions import _Imager

    model, grid, inputs, dist = CONFIGS["scots_vehicle"]
    z = grid.eta / 1e10
    fast = _Imager(model, grid, inputs, np.asarray(dist[0]), np.asarray(dist[1]), z)
    slow = _Imager(model, grid, inputs, np.asarray(dist[0]), np.asarray(dist[1]), z, table_limit=0)
    pairs = np.arange(grid.n_cells * len(inputs))
    (a1, b1), (a2, b2) = fast.images(pairs), slow.images(pairs)
    assert np.allclose(a1, a2, atol=1e-12) and np.allclose(b1, b2, atol=1e-12)
    # per cell of a chunk's span (contiguous pairs, cut mid-cell) or per pair (scattered): the same numbers
    rng = np.random.default_rng(5)
    for part in (pairs[7:1000], rng.choice(pairs, 50, replace=False), pairs[:1], pairs[:0]):
        a3, b3 = fast.images(part)
        assert np.array_equal(a3, a1[part]) and np.array_equal(b3, b1[part])


def test_nonfinite_image_is_an_error():
    @register_model
    class Broken(GrowthBoundModel):
        name = "test_broken"
        state_dim = 1
        input_dim = 1

        def nominal(self, x, u):
            return x / 0.0

        def growth(self, r, u):
            return r

    try:
        with pytest.raises(InvalidArgument, match="not finite"), np.errstate(divide="ignore", invalid="ignore"):
            build_transitions(Broken(), Grid.from_bounds([0], [1], [0.5]), InputSet(np.array([[0.0]])))
    finally:
        from tltcheck.abstraction import dynamics

        dynamics._MODELS.pop("test_broken", None)


# ------------------------------------------------------------------ grids and labels
def test_scots_grid_matches_scots_uniform_grid():
    # SCOTS's own figures: 51 x 51 x 35 = 91,035 cells (theta from -3.4 to 3.4), 49 inputs
    g = Grid.from_bounds([0, 0, -3.5], [10, 10, 3.5], [0.2] * 3, align="scots")
    assert g.shape == (51, 51, 35) and g.n_cells == 91035
    assert np.allclose(g.centers(np.arange(35))[:, 2], np.arange(-17, 18) * 0.2)
    assert len(InputSet.from_grid([-1, -1], [1, 1], [0.3, 0.3], align="scots")) == 49
    # the target [9, 9.5] x [0, 0.5]: centres 9.2, 9.4 and 0.2, 0.4 (SCOTS's exact test)
    t = Region.boxes([[9, 9.5, 0, 0.5]], dims=[0, 1]).inner(g)
    assert t.sum() == 2 * 2 * 35


def test_scots_grid_sign_quirk_dcdc():
    # SCOTS's dcdc grid: the positive lower bounds 1.15 and 5.45 are multiples of eta
    # but the division rounds up, so their points are dropped: 800 x 799 = 639,200
    g = Grid.from_bounds([1.15, 5.45], [1.55, 5.85], [2 / 4e3] * 2, align="scots")
    assert g.shape == (800, 799) and g.n_cells == 639200
    assert np.allclose(g.centers([0])[0], [1.1505, 5.4505])
    assert InputSet.from_grid([1], [2], [1], align="scots").points.ravel().tolist() == [1.0, 2.0]
    assert scots_points(0.0, 0.0, 1.0) == (0, 1) and scots_points(-1.0, -0.5, 0.2) == (-5, 3)
    with pytest.raises(InvalidArgument, match="no multiple"):
        Grid.from_bounds([0.05], [0.15], [0.2], align="scots")


def test_tile_grid_rejects_non_integer_counts():
    with pytest.raises(InvalidArgument, match="not a positive integer"):
        Grid.from_bounds([0], [1], [0.3])


def test_outer_counts_touching_with_tolerance_inner_is_strict():
    g = Grid.from_bounds([0, 0], [1.25, 1], [0.25, 0.25], align="tile")
    r = Region.boxes([[0.5, 0.75, 0.0, 1.0]])
    # cells [0.25,0.5] and [0.75,1] touch the region: outer, not inner
    outer = r.outer(g).reshape(g.shape)[:, 0].tolist()
    inner = r.inner(g).reshape(g.shape)[:, 0].tolist()
    assert outer == [False, True, True, True, False]
    assert inner == [False, False, True, False, False]
    # a region edge a hair beyond a face still counts within the tolerance
    r2 = Region.boxes([[0.75 + 5e-11, 0.875, 0.0, 1.0]])
    assert r2.outer(g).reshape(g.shape)[2, 0]
    assert not r2.outer(g, tol=0.0).reshape(g.shape)[2, 0]


def test_polytope_labels_are_conservative():
    g = Grid.from_bounds([0, 0], [2, 2], [0.5, 0.5])
    tri = Region.polytope([[1, 1, 2.0], [-1, 0, 0.0], [0, -1, 0.0]])  # x + y <= 2, x, y >= 0
    inner, outer = tri.inner(g), tri.outer(g)
    assert np.all(inner <= outer)
    lo, hi = g.cell_box(np.arange(g.n_cells))
    assert np.array_equal(inner, hi.sum(axis=1) <= 2.0)     # exact inner
    assert np.array_equal(outer, lo.sum(axis=1) <= 2.0)     # halfspace-wise outer (exact here)


def test_polarity_reading_uses_inner_positively_and_outer_negatively():
    assert str(polarize("(a0 & !a5) U a6", ["a0", "a5", "a6"])) == "(a0_in & !a5_out) U a6_in"
    assert str(polarize("!(a -> b)", ["a", "b"])) == "a_in & !b_out"


def test_reach_avoid_reads_obstacles_conservatively():
    """A cell merely touching the obstacle is never counted as safe."""
    ab = Abstraction.build(get_model("single_integrator", dim=1), Grid.from_bounds([0], [5], [1]),
                           InputSet(np.array([[1.0]])), measurement_error=0.0,
                           regions={"obs": Region.boxes([[2, 2]]), "goal": Region.boxes([[4, 5]])})
    s = ab.system
    f = polarize("!obs U goal", ["obs", "goal"])
    assert str(f) == "!obs_out U goal_in"
    safe = ~s.label_set("obs_out")
    assert safe[:5].tolist() == [True, False, False, True, True]
    win = operators.reach(s, safe, s.label_set("goal_in")).mask
    # cell [3,4] moves exactly onto [4,5], which touches cell 3 again at the point 4:
    # the closed reading keeps cell 3 as a successor, so only the goal itself wins
    assert ab.post(3, 0).tolist() == [3, 4]
    assert win[:5].tolist() == [False, False, False, False, True]


# ------------------------------------------------------------------ persistence
@pytest.mark.parametrize("factored", [True, False])
def test_save_load_round_trip_and_checksum(tmp_path, factored):
    ab = built("unicycle")
    if not factored:  # the same boxes, kept per pair
        from tltcheck.abstraction.transitions import build_boxes

        model, grid, inputs, dist = CONFIGS["unicycle"]
        rel, _ = build_boxes(model, grid, inputs, dist, factored=False)
        ab = Abstraction(ab.model, ab.grid, ab.inputs, ab.disturbance, ab.measurement_error, rel, {},
                         ab.label_tolerance, ab.name, dict(ab.info))
    assert (ab.relation.factors is not None) == factored
    ab.regions = {"box": Region.boxes([[-1, 1, -1, 1]], dims=[0, 1])}
    path = ab.save(tmp_path / "u.npz")
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["format"] == "tltcheck.abstraction/2" and meta["key"] == ab.key
    assert store._npz_of_cache(path)
    back = Abstraction.load(path, expect_key=ab.key)
    assert (back.relation.factors is not None) == factored
    assert not back.relation.materialised  # the boxes are stored, not the successor lists
    assert np.array_equal(back.indptr, ab.indptr) and np.array_equal(back.succ, ab.succ)
    assert back.system.ap == ab.system.ap
    assert np.array_equal(back.system.labels, ab.system.labels)
    with pytest.raises(ScenarioError, match="differs"):
        Abstraction.load(path, expect_key="0" * 64)
    # corrupt the arrays: the checksum catches it
    with np.load(path) as z:
        arrays = {k: z[k].copy() for k in z.files}
    arrays["sizes" if not factored else "sizes2"].reshape(-1)[0] += 1
    np.savez(path, **arrays)
    with pytest.raises(ScenarioError, match="checksum"):
        Abstraction.load(path)
    # a table of the wrong shape (the checksum not checked): named, not a crash
    if factored:
        arrays["sizes2"] = arrays["sizes2"][:-1]
        np.savez(path, **arrays)
        with pytest.raises(ScenarioError, match="per-class tables"):
            Abstraction.load(path, verify=False)


def test_cache_reuses_and_keys_on_parameters(tmp_path):
    model, grid, inputs, dist = CONFIGS["single_integrator"]
    a, hit = cached_transitions(model, grid, inputs, dist, directory=tmp_path)
    assert not hit
    b, hit = cached_transitions(model, grid, inputs, dist, directory=tmp_path,
                                regions={"r": Region.boxes([[0, 1, 0, 1]])})
    assert hit and np.array_equal(a.succ, b.succ) and b.system.ap == ("r_in", "r_out")
    c, hit = cached_transitions(model, grid, inputs, ([-0.2, -0.1], [0.1, 0.1]), directory=tmp_path)
    assert not hit and c.key != a.key


# ------------------------------------------------------------------ scenarios
def test_corpus_scenarios_load():
    names = sorted(p.stem for p in CORPUS.glob("*.toml"))
    assert {"lane_change", "example1_workspace", "vehicle_maze"} <= set(names)
    for p in CORPUS.glob("*.toml"):
        sc = load_scenario(p)
        assert sc.model().state_dim == sc.grid().dim
        assert sc.formula


def test_vehicle_maze_has_the_issue_numbers():
    sc = load_scenario(CORPUS / "vehicle_maze.toml")
    assert sc.grid().n_cells == 91035 and len(sc.inputs()) == 49
    assert len(sc.regions_spec["obstacle"]["boxes"]) == 15
    assert sc.formula == "!obstacle U target"


def test_example1_has_nine_regions_and_example2_formula():
    sc = load_scenario(CORPUS / "example1_workspace.toml")
    assert sorted(sc.regions_spec) == [f"a{i}" for i in range(9)]
    assert "F G a8" in sc.formula and "(a0 & !a5) U a6" in sc.formula


@pytest.mark.parametrize("data, field", [
    ({"format": "tltcheck.scenario/2"}, "format"),
    ({"format": "tltcheck.scenario/1", "model": {"name": "unicycle"}}, "states"),
    ({"format": "tltcheck.scenario/1", "model": {"name": "unicycle"}, "oops": 1}, "oops"),
    ({"format": "tltcheck.scenario/1", "model": {"name": "single_integrator"},
      "states": {"lower": [0], "upper": [1, 2], "eta": 1}, "inputs": {"points": [[1]]}}, "states.upper"),
    ({"format": "tltcheck.scenario/1", "model": {"name": "single_integrator"},
      "states": {"lower": [0], "upper": [1], "eta": 1}, "inputs": {"points": [[1]]},
      "regions": {"Bad-Name": {"boxes": [[0, 1]]}}}, "regions.Bad-Name"),
    ({"format": "tltcheck.scenario/1", "model": {"name": "single_integrator"},
      "states": {"lower": [0], "upper": [1], "eta": 1}, "inputs": {"points": [[1]]},
      "regions": {"g": {"boxes": [[1, 0]]}}}, "regions.g.boxes[0]"),
    ({"format": "tltcheck.scenario/1", "model": {"name": "single_integrator"},
      "states": {"lower": [0], "upper": [1], "eta": 1}, "inputs": {"points": [[1]]},
      "regions": {"g": {"boxes": [[0, 1]]}}, "specification": {"formula": "F h"}}, "specification.formula"),
])
def test_scenario_errors_name_file_and_field(data, field):
    with pytest.raises(ScenarioError) as exc:
        load_scenario_data(data, "bad.toml")
    assert str(exc.value).startswith("bad.toml: field ")
    assert repr(field) in str(exc.value)


def test_unknown_model_parameter_names_the_field(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('format = "tltcheck.scenario/1"\n[model]\nname = "unicycle"\nparams = { speed = 3 }\n'
                 '[states]\nlower = [0, 0, 0]\nupper = [1, 1, 1]\neta = 0.5\n[inputs]\npoints = [[0, 0]]\n')
    sc = load_scenario(p)
    with pytest.raises(ScenarioError, match="field 'model'.*speed"):
        sc.abstraction(use_cache=False)


def test_bad_toml_is_reported_with_the_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("format = \n")
    with pytest.raises(ScenarioError, match="s.toml: not valid TOML"):
        load_scenario(p)


# ------------------------------------------------------------------ lane change and closed loop
def test_lane_change_reach_and_simulation(tmp_path):
    sc = load_scenario(CORPUS / "lane_change.toml")
    ab, _ = sc.abstraction(directory=tmp_path)
    s = ab.system
    win = operators.reach(s, s.label_set("a1_in"), s.label_set("a2_in"))
    x0 = int(ab.quantize(sc.initial)[0])
    assert win.mask[x0]
    # the memoryless layered reach controller drives the true dynamics into T
    allowed = np.zeros((s.n_states, s.n_inputs), bool)
    for x in np.flatnonzero(win.mask & (win.layer > 0)):
        allowed[x] = operators.inputs_into(s, x, win.within(int(win.layer[x]) - 1))
    goal = s.label_set("a2_in")
    for seed in range(3):
        run = simulate(ab, MaskController(allowed), sc.initial[0], steps=200, seed=seed, until=lambda c: goal[c])
        assert run.stop == "goal" and not run.abstraction_violations
        assert len(run.cells) <= win.layer[x0] + 1


def test_cli_abstract_and_solve(tmp_path, monkeypatch, capsys):
    from tltcheck.cli import main

    monkeypatch.setenv("TLTCHECK_CACHE_DIR", str(tmp_path))
    assert main(["abstract", str(CORPUS / "lane_change.toml")]) == 0
    assert "1500 cells" in capsys.readouterr().out
    assert main(["solve-scenario", str(CORPUS / "lane_change.toml"), "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["winning_cells"] == len(rec["winning"]) > 0 and rec["initial_winning"] == [True]
    assert main(["solve-scenario", str(tmp_path / "missing.toml")]) == 2


# ------------------------------------------------------------------ SCOTS parity
def relation_checksum(ab) -> str:
    """SHA-256 of the relation over the grid cells' pairs: successor counts (int64)
    then the successor lists (int32, the outside state as ``n_cells``)."""
    import hashlib

    n_pairs = ab.n_cells * len(ab.inputs)
    s = ab.system
    h = hashlib.sha256()
    h.update(np.diff(s.indptr[: n_pairs + 1]).astype(np.int64).tobytes())
    h.update(np.asarray(s.succ[: s.indptr[n_pairs]]).astype(np.int32).tobytes())
    return h.hexdigest()


#: The relation computed by the code before SCOTS's grid rule was ported (commit
#: 17d563e), on the lane change and on the vehicle with SCOTS's grid (faces given
#: explicitly there): the new grid rule and storage must give the same successors.
OLD_RELATION = {
    "lane_change": (364780, "0de6d8831d008795a6d1c710ecf87a5f570dc7445338827b9c994716b670dc77"),
    "vehicle_maze": (54057059, "896073c41d0b25d7b9d1ba1c17daab19827a6d5034df356079073e77781ee40d"),
}


def scots_way_transitions(ab, avoid=None) -> int:
    """Transitions as SCOTS counts them: pairs that may leave the grid, and
    (optionally) every pair of an ``avoid`` cell, have none."""
    n, m = ab.n_cells, len(ab.inputs)
    s = ab.system
    deg = np.diff(s.indptr[: n * m + 1])
    last = s.succ[np.maximum(s.indptr[1: n * m + 1] - 1, 0)]
    ok = ~((deg > 0) & (last == n))
    if avoid is not None:
        ok &= ~np.repeat(avoid[:n], m)
    return int(deg[ok].sum())


def test_relation_unchanged_on_the_lane_change(tmp_path):
    ab, _ = load_scenario(CORPUS / "lane_change.toml").abstraction(directory=tmp_path, progress=False)
    assert (ab.n_transitions, relation_checksum(ab)) == OLD_RELATION["lane_change"]


def test_scots_semantics_has_no_live_cut(capsys, tmp_path, monkeypatch):
    from tltcheck.cli import main
    from tltcheck.commands.abstraction import solve
    from tltcheck.system import CTS

    # 0 -> 1, and the target 1 is a deadlock: SCOTS counts both; docs/semantics.md asks for a continuation
    s = CTS.from_edges(3, 1, [0, 2], [0, 0], [1, 2], {"t": [1]})
    import spot

    f = spot.formula("F t")
    assert solve(s, f, "tlt", "scots").tolist() == [True, True, False]
    assert solve(s, f, "tlt").tolist() == [False, False, False]
    monkeypatch.setenv("TLTCHECK_CACHE_DIR", str(tmp_path))
    assert main(["solve-scenario", str(CORPUS / "lane_change.toml"), "--semantics", "scots", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["semantics"] == "scots" and rec["cells"] == 1500
    assert rec["target_cells"] == 25 and rec["winning_cells"] == len(rec["winning"])
    assert main(["solve-scenario", str(CORPUS / "lane_change.toml"), "--engine", "automaton",
                 "--semantics", "scots"]) == 2


@pytest.mark.slow
def test_dcdc_has_scots_figures(tmp_path, monkeypatch, capsys):
    """SCOTS v0.2's dcdc: 639,200 cells, 3,782,927 transitions, 593,089 winning (safety)."""
    from tltcheck.cli import main

    sc = load_scenario(CORPUS / "dcdc.toml")
    ab, _ = sc.abstraction(directory=tmp_path, progress=False)
    assert ab.grid.shape == (800, 799) and len(ab.inputs) == 2
    assert scots_way_transitions(ab) == 3782927
    monkeypatch.setenv("TLTCHECK_CACHE_DIR", str(tmp_path))
    for semantics in ("scots", "tltcheck"):  # safety: the two agree
        assert main(["solve-scenario", "--semantics", semantics, str(CORPUS / "dcdc.toml"), "--json"]) == 0
        rec = json.loads(capsys.readouterr().out)
        assert rec["cells"] == 639200 and rec["winning_cells"] == len(rec["winning"]) == 593089
        assert rec["target_cells"] is None and rec["initial_winning"] == [True]


# ------------------------------------------------------------------ the vehicle maze end to end
@pytest.mark.slow
def test_vehicle_maze_end_to_end(tmp_path, monkeypatch, capsys):
    """SCOTS v0.2's vehicle: 91,035 cells, 49 inputs, 35,772,302 transitions counted
    SCOTS's way, winning 48,018 cells plus 140 target cells; the relation is the one
    the code before the grid fix computed on that grid."""
    from tltcheck.cli import main

    sc = load_scenario(CORPUS / "vehicle_maze.toml")
    ab, _ = sc.abstraction(directory=tmp_path, progress=False)
    assert (ab.n_transitions, relation_checksum(ab)) == OLD_RELATION["vehicle_maze"]
    assert scots_way_transitions(ab, ab.system.label_set("obstacle_out")) == 35772302
    del ab
    monkeypatch.setenv("TLTCHECK_CACHE_DIR", str(tmp_path))
    assert main(["solve-scenario", str(CORPUS / "vehicle_maze.toml"), "--semantics", "scots", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["cells"] == 91035 and rec["inputs"] == 49 and rec["semantics"] == "scots"
    assert rec["winning_cells"] == len(rec["winning"]) == 48018 + 140 and rec["target_cells"] == 140
    assert rec["initial_winning"] == [True]
    assert main(["solve-scenario", str(CORPUS / "vehicle_maze.toml"), "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    # docs/semantics.md: the target must allow an infinite continuation (the Live cut): fewer cells
    assert rec["semantics"] == "tltcheck" and rec["initial_winning"] == [True]
    assert 0 < rec["winning_cells"] <= 48158


def test_boost_converter_affine_rk4_is_the_stepwise_rk4_and_near_the_exact_flow():
    from scipy.linalg import expm

    m = get_model("boost_converter")
    rng = np.random.default_rng(3)
    x = np.column_stack([rng.uniform(1.15, 1.55, 200), rng.uniform(5.45, 5.85, 200)])
    u = rng.choice([1.0, 2.0], size=(200, 1))
    assert np.allclose(m.nominal(x, u), m.nominal_stepwise(x, u), rtol=0, atol=1e-13)
    for k, mode in enumerate((1.0, 2.0)):
        A = m._A[k]
        E = expm(A * m.tau)
        exact = x @ E.T + np.linalg.solve(A, (E - np.eye(2)) @ m._b)
        sel = u[:, 0] == mode
        assert np.allclose(m.nominal(x[sel], u[sel]), exact[sel], atol=1e-6)
        # the growth bound dominates the exact flow's |e^{Aτ}|
        r = rng.uniform(0, 1e-3, (5, 2))
        assert np.all(m.growth(r, np.full((5, 1), mode)) >= r @ np.abs(E).T - 1e-15)
    with pytest.raises(InvalidArgument, match="mode"):
        m.nominal(x[:1], np.array([[3.0]]))
