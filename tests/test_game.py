"""The automaton baseline against independent, obvious definitions.

The winning sets are compared with textbook fixpoints over the controllable
predecessor ``CPre(Z) = {x : ∃u ∈ U(x), ∅ ≠ Post(x, u) ⊆ Z}``, written here
with Python sets; the strategy is checked by exploring its closed loop by
brute force against an automaton the test evaluates itself.
"""

from __future__ import annotations

import json

import networkx as nx
import numpy as np
import pytest
import spot
from hypothesis import given, note, strategies as st

from tltcheck.errors import FormulaError, InvalidArgument, UnknownPropositionError
from tltcheck.exact.export import automaton_hoa, game_pgsolver, pgsolver_start_vertices
from tltcheck.exact.game import solve_game
from tltcheck.system import CTS

from brute import holds, zielonka


# ------------------------------------------------------------- strategies
@st.composite
def systems(draw, max_states: int = 7, max_inputs: int = 3, ap: tuple[str, ...] = ("p", "q")) -> CTS:
    """Random CTS: the number of states and inputs first, then for each pair
    a successor set (empty pairs give non-admissible inputs and deadlocks)."""
    n = draw(st.integers(0, max_states))
    m = draw(st.integers(1, max_inputs))
    src, inp, dst = [], [], []
    if n:
        for x in range(n):
            if draw(st.integers(0, 5)) == 0:
                continue  # a deadlock: no admissible input
            for u in range(m):
                # input 0 is admissible at every other state; the others may not be
                if u and not draw(st.booleans()):
                    continue
                for y in draw(st.sets(st.integers(0, n - 1), min_size=1, max_size=min(3, n))):
                    src.append(x), inp.append(u), dst.append(y)
    labels = {a: [x for x, b in enumerate(draw(st.lists(st.booleans(), min_size=n, max_size=n))) if b] for a in ap}
    return CTS.from_edges(n, m, src, inp, dst, labels, ap=ap)


# ------------------------------------------------------ brute-force fixpoints
def post(s: CTS, x: int, u: int) -> set[int]:
    return set(s.post(x, u).tolist())


def cpre(s: CTS, Z: set[int]) -> set[int]:
    return {x for x in range(s.n_states) for u in range(s.n_inputs) if post(s, x, u) and post(s, x, u) <= Z}


def lfp(f):
    Z: set[int] = set()
    while True:
        Z2 = f(Z)
        if Z2 == Z:
            return Z
        Z = Z2


def gfp(f, top: set[int]):
    Z = set(top)
    while True:
        Z2 = f(Z)
        if Z2 == Z:
            return Z
        Z = Z2


def lab(s: CTS, a: str) -> set[int]:
    return set(np.flatnonzero(s.label_set(a)).tolist())


def expected_winning(s: CTS, name: str) -> set[int]:
    """W by the obvious fixpoint for each formula shape (p, q atoms).

    ``Live = νZ. CPre(Z)``; a target reached at a state outside Live does not
    count, since the play must go on forever (deadlocks lose).
    """
    allx = set(range(s.n_states))
    P, Qs = lab(s, "p"), lab(s, "q")
    live = gfp(lambda Z: cpre(s, Z), allx)
    if name == "p U q":
        return lfp(lambda Z: (Qs & live) | (P & cpre(s, Z)))
    if name == "F p":
        return lfp(lambda Z: (P & live) | cpre(s, Z))
    if name == "G p":
        return gfp(lambda Z: P & cpre(s, Z), allx)
    if name == "X p":
        return cpre(s, P & live)
    if name == "F G p":
        # co-Büchi: μY. νZ. CPre(Y) ∪ (p ∩ CPre(Z))
        return lfp(lambda Y: gfp(lambda Z: cpre(s, Y) | (P & cpre(s, Z)), allx))
    if name == "G F p":
        # Büchi: νZ. μY. (p ∩ CPre(Z)) ∪ CPre(Y)
        return gfp(lambda Z: lfp(lambda Y: (P & cpre(s, Z)) | cpre(s, Y)), allx)
    if name == "p W q":
        return gfp(lambda Z: (Qs & live) | (P & cpre(s, Z)), allx)
    if name == "true":
        return live
    if name == "false":
        return set()
    raise KeyError(name)


SHAPES = ["p U q", "F p", "G p", "X p", "F G p", "G F p", "p W q", "true", "false"]


@given(systems(), st.sampled_from(SHAPES))
def test_winning_set_equals_brute_force_fixpoint(s, name):
    r = solve_game(s, name)
    note(json.dumps(s.to_dict()))
    assert set(np.flatnonzero(r.winning).tolist()) == expected_winning(s, name)
    assert r.winning.dtype == bool and r.winning.shape == (s.n_states,)


# ------------------------------------------------- closed loop, by brute force
class ReferenceAutomaton:
    """Spot's parity automaton evaluated edge by edge on label sets (no tables)."""

    def __init__(self, formula: str):
        self.aut = spot.translate(formula, "parity max odd", "deterministic", "colored", "complete")
        d = self.aut.get_dict()
        self.edges = [(e.src, spot.bdd_to_formula(e.cond, d), e.dst, list(e.acc.sets())[0]) for e in self.aut.edges()]

    def step(self, q: int, letter: frozenset[str]) -> tuple[int, int]:
        hits = [(d, c) for (s, g, d, c) in self.edges if s == q and holds(g, letter)]
        assert len(hits) == 1
        return hits[0]


def closed_loop_wins(s: CTS, formula: str, controller, x0: int) -> bool:
    """Every path of the closed loop from ``x0`` is infinite and accepted.

    Configurations are ``(x, memory, q)`` with ``q`` the reference automaton's
    state; a cycle is accepted when the largest colour on it is odd, so the
    loop loses iff for some even ``c`` the edges of colour ≤ c have a cycle
    through an edge of colour c.
    """
    ref = ReferenceAutomaton(formula)
    q0 = ref.aut.get_init_state_number()
    start = (x0, controller.initial_memory(x0), ref.step(q0, s.label_of(x0))[0])
    g = nx.DiGraph()
    g.add_node(start)
    todo, seen = [start], {start}
    while todo:
        c = todo.pop()
        x, mem, q = c
        offered = controller.control(x, mem)
        if len(offered) == 0:
            return False
        for u in offered.tolist():
            if not post(s, x, u):
                return False
            for y in post(s, x, u):
                qn, col = ref.step(q, s.label_of(y))
                nxt = (y, controller.update(mem, x, u, y), qn)
                if g.has_edge(c, nxt):
                    assert g[c][nxt]["colour"] == col
                g.add_edge(c, nxt, colour=col)
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
    colours = {d["colour"] for _, _, d in g.edges(data=True)}
    for even in (c for c in colours if c % 2 == 0):
        sub = nx.DiGraph([(a, b) for a, b, d in g.edges(data=True) if d["colour"] <= even])
        for comp in nx.strongly_connected_components(sub):
            if any(sub.has_edge(a, b) and g[a][b]["colour"] == even for a in comp for b in comp):
                return False
    return True


@given(systems(max_states=6), st.sampled_from(SHAPES + ["G F p & G F q", "F G p | G F q", "p U X q", "G(p -> F q)"]))
def test_strategy_wins_from_every_winning_state(s, formula):
    r = solve_game(s, formula)
    c = r.strategy()
    for x0 in np.flatnonzero(r.winning).tolist():
        assert closed_loop_wins(s, formula, c, x0), (formula, x0)


@given(systems(max_states=6), st.integers(0, 2**31 - 1))
def test_strategy_and_winning_set_on_random_ltl(s, seed):
    """On Spot's random formulas: the strategy wins on W, and every state the
    strategy does not win is also lost for the memoryless brute-force bound
    (W is never smaller than what the strategy certifies)."""
    f = str(next(iter(spot.randltl(["p", "q"], 1, seed=seed, tree_size=8))))
    r = solve_game(s, f)
    c = r.strategy()
    for x0 in range(s.n_states):
        wins = closed_loop_wins(s, f, c, x0)
        assert wins == bool(r.winning[x0]), (f, x0)


def zielonka_winning(s: CTS, formula: str) -> list[bool]:
    """W by Zielonka's algorithm on a product built here, with Python loops,
    from the reference automaton: controller vertices ``(x, q, c)`` carry the
    colour ``c`` of the automaton transition entering them, a deadlock moves
    to a sink the disturbance owns (priority 0: the controller loses)."""
    ref = ReferenceAutomaton(formula)
    q0 = ref.aut.get_init_state_number()
    owner, succ, prio, todo = {}, {}, {}, []

    def vertex(v, who, p):
        if v not in owner:
            owner[v], prio[v] = who, p
            todo.append(v)
        return v

    starts = [vertex(("C", x, ref.step(q0, s.label_of(x))[0]), 1, 0) for x in range(s.n_states)]
    while todo:
        v = todo.pop()
        if v[0] == "C":
            x, q = v[1], v[2]
            succ[v] = [vertex(("D", x, q, u), 0, 0) for u in range(s.n_inputs) if post(s, x, u)]
            succ[v] = succ[v] or [vertex(("sink",), 0, 0)]
        elif v[0] == "D":
            x, q, u = v[1:]
            succ[v] = []
            for y in sorted(post(s, x, u)):
                qn, c = ref.step(q, s.label_of(y))
                succ[v].append(vertex(("C", y, qn) if c == 0 else ("C", y, qn, c), 1, c))
        else:
            succ[v] = [v]
    won = zielonka(list(owner), owner, succ, prio)
    return [v in won for v in starts]


@given(systems(max_states=5, max_inputs=2), st.integers(0, 2**31 - 1), st.booleans())
def test_winning_set_equals_zielonka_on_random_ltl(s, seed, reachable_only):
    """Any formula: W is exactly the controller's winning region, by an
    independent product and solver (the random-LTL strategy test above only
    shows that the strategy wins on W, not that W is as large as it can be)."""
    f = str(next(iter(spot.randltl(["p", "q"], 1, seed=seed, tree_size=(2, 15)))))
    note(f)
    assert solve_game(s, f, reachable_only=reachable_only).winning.tolist() == zielonka_winning(s, f), f


# ---------------------------------------------------------------- edge cases
def test_zero_states_and_zero_transitions():
    empty = CTS.from_edges(0, 1, [], [], [], {"p": []})
    r = solve_game(empty, "G p")
    assert r.winning.tolist() == [] and r.to_dict()["winning"] == []
    no_inputs = CTS.from_edges(2, 0, [], [], [], {"p": [0]})
    assert solve_game(no_inputs, "G p").winning.tolist() == [False, False]
    stuck = CTS.from_edges(3, 2, [], [], [], {"p": [0, 1, 2]})
    r = solve_game(stuck, "true")
    assert r.winning.tolist() == [False] * 3  # deadlocks satisfy no formula
    assert r.strategy().control(0, r.strategy().initial_memory(0)).tolist() == []


def test_true_false_and_first_letter():
    # 0 -> 1 -> 1; p only at 0: "p" holds at 0 (first letter is L(x0)), "X p" nowhere
    s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"p": [0]})
    assert solve_game(s, "true").winning.tolist() == [True, True]
    assert solve_game(s, "false").winning.tolist() == [False, False]
    assert solve_game(s, "p").winning.tolist() == [True, False]
    assert solve_game(s, "X p").winning.tolist() == [False, False]


def test_result_record_and_errors():
    s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"p": [1]})
    r = solve_game(s, "F p", reachable_only=True)
    d = r.to_dict()
    json.dumps(d)
    assert d["engine"] == "automaton" and d["winning"] == [0, 1] and d["states"] == 2
    assert set(d["timings"]) >= {"translate", "product", "solve"}
    assert d["solver"] == "ours" and d["sizes"]["vertices"] == 3 + 2
    # reachable: (0, q0), (1, q0), (1, q1) — q1 once p was read — and the pairs (0, q0), (1, q1)
    assert solve_game(s, "F p", solver="spot").to_dict()["sizes"]["vertices"] == solve_game(s, "F p", solver="spot").game.n_vertices
    with pytest.raises(UnknownPropositionError):
        solve_game(s, "F z")
    with pytest.raises(FormulaError):
        solve_game(s, "F (")
    with pytest.raises(InvalidArgument):
        solve_game(s, "F p", builder="nope")


@given(systems(max_states=5))
def test_builders_and_pruning_agree(s):
    """The HOA text and the new_edge arena are the same game; the product cut
    to the vertices reachable from the start vertices has the same W, and the
    full product's strategy wins there too."""
    for f in ("G F p & F G !q", "p U q"):
        a = solve_game(s, f, builder="hoa")
        b = solve_game(s, f, builder="new_edge")
        assert (a.vertex_winning == b.vertex_winning).all()
        full = solve_game(s, f, reachable_only=False, solver="spot")
        assert (full.winning == a.winning).all()
        assert full.game.n_vertices >= a.game.n_vertices
        for x0 in np.flatnonzero(full.winning).tolist():
            assert closed_loop_wins(s, f, full.strategy(), x0)


def test_letters_evaluated_once_per_distinct_label():
    s = CTS.from_edges(50, 1, np.arange(50), np.zeros(50, int), (np.arange(50) + 1) % 50,
                       {"p": range(0, 50, 2), "q": []})
    r = solve_game(s, "G F p")
    assert len(r.automaton.letters) == 2  # "q" is not read, p takes 2 values


# -------------------------------------------------------------------- export
@given(systems(max_states=5), st.sampled_from(["F G p", "p U q", "G F p & G F q", "X p"]), st.booleans())
def test_pgsolver_export_solves_to_the_same_winning_set(s, formula, reachable_only):
    r = solve_game(s, formula, reachable_only=reachable_only, solver="spot")
    text = game_pgsolver(r, s)
    g = spot.automaton(text)
    spot.solve_parity_game(g, True)
    win = np.array(list(spot.get_state_winners(g)), dtype=bool)
    assert (win[pgsolver_start_vertices(r, s)] == r.winning).all()


def test_automaton_hoa_round_trip():
    s = CTS.from_edges(1, 1, [0], [0], [0], {"p": [0], "q": []})
    r = solve_game(s, "p U q")
    aut = spot.automaton(automaton_hoa(r))
    assert spot.are_equivalent(aut, spot.translate("p U q"))


def test_export_command(tmp_path, capsys):
    from tltcheck.cli import main

    s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"p": [1], "q": []})
    sysfile = tmp_path / "s.json"
    s.save(sysfile)
    code = main(["export", str(sysfile), "--formula", "F p", "--game", str(tmp_path / "g.gm"),
                 "--automaton", str(tmp_path / "a.hoa"), "--arena", str(tmp_path / "arena.hoa"), "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["winning"] == [0, 1]
    assert (tmp_path / "g.gm").read_text().startswith("parity ")
    spot.automaton(str(tmp_path / "a.hoa"))
    arena = spot.automaton(str(tmp_path / "arena.hoa"))
    assert arena.num_states() == out["sizes"]["vertices"]
    assert main(["export", str(sysfile), "--formula", "F zz", "--game", str(tmp_path / "x.gm")]) == 2


def test_spot_strategy_garbage_on_lost_vertices_is_not_read():
    """Regression (found by Hypothesis): on this game Spot's ``get_strategy``
    holds values like 2^32 - 11 at vertices lost by their owner; reading
    ``edge_storage`` there crashed the interpreter. Only the strategy at
    vertices the controller wins is read, and it is checked to leave them.

    1 → 1 (p) under input 0, so 1 wins ``F G p``; 0 → 1 wins too.
    """
    s = CTS.from_dict({"format": "tltcheck.cts/1", "states": 2, "inputs": 3, "ap": ["p", "q"],
                       "labels": {"p": [1], "q": []}, "transitions": [[0, 0, [1]], [1, 0, [1]], [1, 2, [0]]]})
    r = solve_game(s, "F G p", keep_arena=True)
    assert max(spot.get_strategy(r.arena)) > r.game.n_edges  # the garbage is still there in Spot
    assert r.winning.tolist() == [True, True]
    c = r.strategy()
    assert c.control(1, c.initial_memory(1)).tolist() == [0]
    assert closed_loop_wins(s, "F G p", c, 0) and closed_loop_wins(s, "F G p", c, 1)


def test_formula_is_reported_as_given():
    """Spot 2.13's ``translate`` rewrites its argument in place; the result
    must still name the formula that was asked, not Spot's simplification."""
    s = CTS.from_edges(1, 1, [0], [0], [0], {"p": [0], "q": []})
    f = spot.formula("G(p | F p)")
    r = solve_game(s, f)
    assert str(f) == "G(p | Fp)"
    # records carry the process-independent text of the formula asked, not Spot's simplification
    assert spot.formula(r.formula) == spot.formula("G(p | F p)") and r.formula == "G(Fp | p)"
    assert r.to_dict()["formula"] == r.formula


@pytest.mark.parametrize("text", ["GFa M FX(a R Xb)", "F(a & X G !b) M G b", "X(a W b) R F G a"])
def test_parity_automaton_is_coloured_and_equivalent(text):
    """Spot 2.13 can ignore 'colored' (campaign case 620: an uncoloured
    transient edge); the automaton handed to the product must still have
    exactly one colour per edge and accept the formula's language."""
    from tltcheck.exact.automaton import _parity_automaton

    f = spot.formula(text)
    aut = _parity_automaton(f)
    assert all(len(list(e.acc.sets())) == 1 for e in aut.edges())
    assert spot.are_equivalent(aut, spot.translate(spot.formula(text)))


@given(st.integers(1, 70), st.integers(1, 8), st.integers(0, 2**31 - 1))
def test_letters_are_the_distinct_label_rows_in_order(n, k, seed):
    """The automaton's letters are the distinct rows of the projected labels,
    in lexicographic order, and every state's letter is its own row."""
    from tltcheck.exact.automaton import translate

    rng = np.random.default_rng(seed)
    ap = [f"a{i}" for i in range(k)]
    labels = rng.random((n, k)) < rng.random()
    s = CTS.from_edges(n, 1, np.arange(n), np.zeros(n, int), np.arange(n), labels, ap)
    pa = translate(s, spot.formula(" & ".join(f"G F {a}" for a in ap)))
    cols = [ap.index(a) for a in pa.ap]
    rows = sorted({tuple(r) for r in labels[:, cols].tolist()})
    assert pa.letters.tolist() == [list(r) for r in rows]
    assert pa.letters[pa.letter_of_state].tolist() == labels[:, cols].tolist()
