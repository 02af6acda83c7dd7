"""Our parity-game solver against Spot's, on random arenas and random products.

``solve_parity`` (attractors on arrays + Zielonka) must give the same winning
region as ``spot.solve_parity_game`` on every arena, and its positional
strategy must win from every vertex of it — checked by an SCC argument that
shares no code with the solver (:func:`strategy_is_winning`).
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import spot
from hypothesis import given, note, settings, strategies as st

from tltcheck.errors import SizeLimitError
from tltcheck.exact.arena import GameArena, arena_hoa
from tltcheck.exact.game import solve_game
from tltcheck.exact.parity import ExplicitArena, solve_parity, strategy_is_winning
from tltcheck.exact.product import ProductArena
from tltcheck.system import CTS

from conftest import examples
from test_game import systems


@st.composite
def arenas(draw, max_vertices: int = 9, max_priority: int = 5) -> ExplicitArena:
    """Random bipartite arenas; some controller vertices have no successor (dead
    ends). Disturbance vertices always have one: Spot gives a finite play to
    its player False whoever is stuck, our solver to the player who is not
    (the textbook convention); the products never have a stuck disturbance."""
    nc = draw(st.integers(1, max_vertices))
    nd = draw(st.integers(0, max_vertices))
    c_src, c_dst, d_src, d_dst = [], [], [], []
    for c in range(nc):
        if nd:
            for d in draw(st.sets(st.integers(0, nd - 1), max_size=3)):
                c_src.append(c), c_dst.append(d)
    for d in range(nd):
        for c in draw(st.sets(st.integers(0, nc - 1), min_size=1, max_size=3)):
            d_src.append(d), d_dst.append(c)
    prio = draw(st.lists(st.integers(0, max_priority), min_size=nc, max_size=nc))
    return ExplicitArena.from_edges(nc, nd, c_src, c_dst, d_src, d_dst, prio)


def spot_winners(a: ExplicitArena) -> np.ndarray:
    """Spot's winner of every vertex (controller vertices first), the priority of
    a controller vertex on each of its outgoing edges (colour 0 out of a disturbance vertex)."""
    nc, nd = a.nc, a.nd
    deg = np.concatenate([np.diff(a.c_ptr), np.diff(a.d_ptr)])
    out_ptr = np.concatenate([[0], np.cumsum(deg)]).astype(np.int64)
    dst = np.concatenate([nc + a.c_dst, a.d_dst])
    colour = np.concatenate([np.repeat(a.priority, np.diff(a.c_ptr)), np.zeros(len(a.d_dst), np.int64)])
    C = int(max(a.priority.max(), 1)) + 1
    g = GameArena(nc, nc + nd, out_ptr, dst, colour, np.zeros(nc + nd, np.int64), np.zeros(nc + nd, np.int64),
                  np.zeros(nc + nd, np.int64), np.arange(nc), C)
    acc = str(spot.acc_code.parity_max_odd(C))
    if len(dst) == 0:
        return np.zeros(nc + nd, bool) | np.concatenate([np.zeros(nc, bool), np.ones(nd, bool)])
    arena = spot.automaton(arena_hoa(g, acc))
    spot.solve_parity_game(arena, True)
    return np.fromiter(spot.get_state_winners(arena), dtype=bool, count=nc + nd)


@given(arenas())
@settings(max_examples=examples(300), deadline=None)
def test_random_arenas_agree_with_spot(a):
    won, choice = solve_parity(a)
    spot_w = spot_winners(a)
    note(f"nc={a.nc} nd={a.nd} prio={a.priority.tolist()}")
    assert won.controller.tolist() == spot_w[: a.nc].tolist()
    assert won.disturbance.tolist() == spot_w[a.nc :].tolist()
    assert strategy_is_winning(a, won.controller, choice)


@given(systems(max_states=6), st.integers(0, 2**31 - 1))
@settings(max_examples=examples(150), deadline=None)
def test_products_agree_with_spot_on_random_ltl(s, seed):
    """W of our solver equals Spot's on random systems × random formulas, and
    our strategy wins on the explicit copy of the implicit product."""
    f = str(next(iter(spot.randltl(["p", "q"], 1, seed=seed, tree_size=(2, 15)))))
    note(f)
    ours = solve_game(s, f)
    theirs = solve_game(s, f, solver="spot")
    assert ours.winning.tolist() == theirs.winning.tolist(), f
    g = ProductArena(s, ours.automaton)
    Gc, Gd = g.reachable()
    won, move = solve_parity(g, Gc, Gd)
    explicit = g.to_explicit()
    won_e, _ = solve_parity(explicit, Gc, Gd)
    assert won_e.controller.tolist() == won.controller.tolist()  # implicit and explicit arena: one game
    assert strategy_is_winning(explicit, won.controller, move)


def test_the_strategy_check_can_fail():
    """A strategy that moves into a losing cycle is caught (the check is not vacuous)."""
    # c0 (prio 1) -> d0 -> c0 wins; c0 -> d1 -> c1 (prio 2) -> d1 loops on an even priority
    a = ExplicitArena.from_edges(2, 2, [0, 0, 1], [0, 1, 1], [0, 1], [0, 1], [1, 2])
    won, choice = solve_parity(a)
    assert won.controller.tolist() == [True, False] and choice.tolist() == [0, -1]
    assert strategy_is_winning(a, won.controller, choice)
    assert not strategy_is_winning(a, won.controller, np.array([1, -1]))
    assert not strategy_is_winning(a, np.array([True, True]), np.array([0, 1]))


def test_dead_ends_are_lost_by_their_owner():
    # c0 -> d0 (no successor: the disturbance is stuck, the controller wins); c1 has no move
    a = ExplicitArena.from_edges(2, 1, [0], [0], [], [], [0, 1])
    won, choice = solve_parity(a)
    assert won.controller.tolist() == [True, False] and won.disturbance.tolist() == [True]
    assert choice.tolist() == [0, -1]


def test_size_limit_refuses_before_allocating(tmp_path, capsys):
    s = CTS.from_edges(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [1, 2, 1, 2], {"a": [1]})
    with pytest.raises(SizeLimitError, match=r"3 states x 2 inputs .* above the limit of 0\.0 GB"):
        solve_game(s, "F G a", memory_limit_gb=1e-9)
    with pytest.raises(SizeLimitError, match="Spot's explicit arena"):
        solve_game(s, "F G a", solver="spot", memory_limit_gb=1e-9)
    from tltcheck.cli import main

    path = tmp_path / "s.json"
    s.save(path)
    import os

    os.environ["TLTCHECK_MEMORY_LIMIT_GB"] = "1e-9"
    try:
        assert main(["solve", str(path), "--formula", "F G a", "--engine", "automaton"]) == 2
    finally:
        del os.environ["TLTCHECK_MEMORY_LIMIT_GB"]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "above the limit" in err[0], err


def test_the_solver_loads_without_the_method_under_test():
    """Independence (docs/semantics.md §9): importing and running the exact side
    loads no module of tltcheck.tlt."""
    code = ("import sys; from tltcheck.system import CTS; from tltcheck.exact.game import solve_game; "
            "from tltcheck.exact.checker import check_closed_loop; "
            "s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {'a': [1]}); r = solve_game(s, 'F a'); "
            "check_closed_loop(s, 'F a', r.strategy()); "
            "bad = [m for m in sys.modules if m.startswith('tltcheck.tlt')]; print(bad); assert not bad")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_solve_and_check_take_a_scenario(tmp_path, monkeypatch, capsys):
    """``solve`` and ``check`` accept a scenario (name or file) where they take a
    system file; the formula defaults to the specification, read by polarity."""
    import json

    from tltcheck.cli import main

    monkeypatch.setenv("TLTCHECK_CACHE_DIR", str(tmp_path))
    assert main(["solve-scenario", "corpus/scenarios/lane_change.toml", "--engine", "automaton", "--json"]) == 0
    ref = json.loads(capsys.readouterr().out)
    for solver in ("ours", "spot"):
        assert main(["solve", "lane_change", "--engine", "automaton", "--solver", solver, "--json"]) == 0
        rec = json.loads(capsys.readouterr().out)
        assert rec["scenario"] == "lane_change" and rec["solver"] == solver
        assert [c for c in rec["winning"] if c < ref["cells"]] == ref["winning"]
    assert main(["check", "corpus/scenarios/lane_change.toml", "--formula", "G !a3 & F a2",
                 "--until", "layered", "--selection", "time-optimal", "--json"]) in (0, 1)
    rec = json.loads(capsys.readouterr().out)
    assert rec["scenario"] == "lane_change" and rec["formula_as_given"] == "G !a3 & F a2"
    assert "a3_out" in rec["formula"] and "a2_in" in rec["formula"]  # !a3 reads the outer labelling
    assert set(rec["certified"]) <= set(rec["root"]) and set(rec["certified"]) <= set(rec["exact"])
    assert main(["check", "no_such_scenario"]) == 2


@given(systems(max_states=6), st.integers(0, 2**31 - 1))
@settings(max_examples=examples(200), deadline=None)
def test_component_solver_equals_zielonka_on_the_whole_product(s, seed):
    """Solving automaton component by automaton component gives Zielonka's
    winning region on every vertex of the product (both sides), and its
    strategy wins on the explicit copy (checked without the solver's code)."""
    from tltcheck.exact.automaton import translate
    from tltcheck.exact.layered import solve_by_components

    f = spot.formula(str(next(iter(spot.randltl(["p", "q"], 1, seed=seed, tree_size=(3, 20))))))
    note(str(f))
    g = ProductArena(s, translate(s, f))
    Gc = np.ones(g.nc, dtype=bool)
    Gd = np.repeat(s.pair_nonempty, g.Q)
    whole, _ = solve_parity(g, Gc, Gd)
    won, move = solve_by_components(g)
    assert won.controller.tolist() == whole.controller.tolist()
    explicit = g.to_explicit()
    # disturbance vertices no move leads to are not decided (see solve_by_components)
    moved_to = np.zeros(g.nd, dtype=bool)
    moved_to[explicit.c_dst] = True
    assert won.disturbance[moved_to].tolist() == whole.disturbance[moved_to].tolist()
    assert strategy_is_winning(explicit, won.controller, move)


@given(st.integers(1, 7).flatmap(lambda q: st.lists(st.lists(st.integers(0, q - 1), min_size=1, max_size=3),
                                                    min_size=q, max_size=q)))
@settings(max_examples=examples(200), deadline=None)
def test_automaton_components_are_the_sccs_in_reverse_topological_order(rows):
    import networkx as nx

    from tltcheck.exact.layered import automaton_components

    width = max(len(r) for r in rows)
    delta = np.array([r + [r[-1]] * (width - len(r)) for r in rows])
    comps = automaton_components(delta)
    g = nx.DiGraph()
    g.add_nodes_from(range(len(rows)))
    g.add_edges_from((p, int(q)) for p, r in enumerate(rows) for q in r)
    assert sorted(map(sorted, (c.tolist() for c in comps))) == sorted(map(sorted, nx.strongly_connected_components(g)))
    where = {int(p): i for i, c in enumerate(comps) for p in c}
    # every edge goes to the same component or to one listed earlier (bottom first)
    assert all(where[int(q)] <= where[p] for p, r in enumerate(rows) for q in r)


@given(systems(max_states=7), st.integers(0, 2**31 - 1), st.sampled_from([0.25, 4, 10**9]))
@settings(max_examples=examples(150), deadline=None)
def test_layer_counts_match_the_definition(s, seed, push_fraction):
    """A layer's counts, by push and by pull, against counting successor by successor."""
    from tltcheck.exact.automaton import translate
    from tltcheck.exact.product import LayerArena

    rng = np.random.default_rng(seed)
    g = ProductArena(s, translate(s, spot.formula("G F p & F q")))
    layer = LayerArena(g, int(rng.integers(g.Q)))
    layer.PUSH_FRACTION = push_fraction
    Gc = rng.random(s.n_states) < 0.6
    Gd = rng.random(s.n_pairs) < 0.6
    want_d = [sum(bool(Gc[y]) for y in s.post(p // s.n_inputs, p % s.n_inputs)) for p in range(s.n_pairs)]
    assert layer.d_count_in(Gc).tolist() == want_d
    want_c = [sum(bool(Gd[x * s.n_inputs + u]) for u in range(s.n_inputs)) if layer.internal[x] else 0
              for x in range(s.n_states)]
    assert layer.c_count_in(Gd).tolist() == want_c
    pairs = np.flatnonzero(s.pair_nonempty)
    assert layer.all_succ_in(pairs, Gc).tolist() == [all(Gc[y] for y in s.post(p // s.n_inputs, p % s.n_inputs))
                                                    for p in pairs]
