"""The exact closed-loop checker (docs/semantics.md §6) against independent definitions.

A wrong "certified" is the worst bug tltcheck could ship, so the checker is
tested against three references that share none of its code:

- an independent closed loop (dicts, built here) and, on it,
  * an evaluator of LTL on lasso words written here (no Spot semantics) and
    an enumeration of every lasso up to a bound: a start with a violating
    lasso must not be certified;
  * the classical graph characterisations of "every path satisfies φ" for
    ``F p, G p, X p, p U q, G F p, F G p`` (p, q state formulas): equality;
  * Spot's own emptiness check (``product`` + ``is_empty``) on the closed
    loop written as a Spot automaton: equality, for any formula;
- and every witness the checker returns is replayed (:func:`replay_witness`)
  and its word re-evaluated with the evaluator written here.
"""

from __future__ import annotations

import itertools
import json
from collections import deque

import numpy as np
import pytest
import spot
import buddy  # noqa: F401  (after spot)
from hypothesis import given, strategies as st

from tltcheck.exact.checker import (
    WITNESS_FORMAT,
    check_closed_loop,
    describe_controller,
    lasso_word_violates,
    memory_to_json,
)
from tltcheck.harness.replay import replay_witness
from tltcheck.errors import WitnessError
from tltcheck.protocol import MaskController
from tltcheck.system import CTS
from tltcheck.logic import canonical_text

AP = ("a", "b")


# ===================================================================== helpers
class TableController:
    """A finite-memory controller given by tables (memories ``0..k-1``).

    ``offer[(x, m)]`` is the offered list; ``nxt[(m, x, u, y)]`` the next memory.
    """

    def __init__(self, k, offer, nxt):
        self.k, self.offer, self.nxt = k, offer, nxt

    def initial_memory(self, x0):
        return 0

    def control(self, x, m):
        return np.array(sorted(self.offer[(x, m)]), dtype=np.int64)

    def update(self, m, x, u, y):
        return self.nxt[(m, x, u, y)]


def closed_loop_graph(system, ctrl, x0):
    """Independent closed loop from one start: (configs, succ dict, stuck set, start)."""
    start = (x0, ctrl.initial_memory(x0))
    succ, stuck, seen, queue = {}, set(), {start}, deque([start])
    while queue:
        c = queue.popleft()
        x, m = c
        offered = [int(u) for u in ctrl.control(x, m)]
        posts = [set(system.post(x, u).tolist()) if 0 <= u < system.n_inputs else set() for u in offered]
        if not offered or any(not p for p in posts):
            stuck.add(c)
            succ[c] = []
            continue
        succ[c] = [((y, ctrl.update(m, x, u, y)), u) for u, p in zip(offered, posts) for y in sorted(p)]
        for d, _ in succ[c]:
            if d not in seen:
                seen.add(d)
                queue.append(d)
    return seen, succ, stuck, start


def holds_on_lasso(f, letters, loop_start):
    """Truth of ``f`` at position 0 of the word ``letters[:loop_start] · letters[loop_start:]^ω``.

    Written from the semantics of LTL: X moves one position (wrapping to
    ``loop_start``); U, F are least and G, R, W, M greatest fixpoints over the
    finitely many positions, computed by iteration.
    """
    n = len(letters)
    nxt = [i + 1 if i + 1 < n else loop_start for i in range(n)]

    def ev(g):
        k = g.kind()
        if k == spot.op_tt:
            return [True] * n
        if k == spot.op_ff:
            return [False] * n
        if k == spot.op_ap:
            return [str(g) in letters[i] for i in range(n)]
        if k == spot.op_Not:
            return [not v for v in ev(g[0])]
        if k in (spot.op_And, spot.op_Or):
            vals = [ev(c) for c in g]
            agg = all if k == spot.op_And else any
            return [agg(v[i] for v in vals) for i in range(n)]
        if k == spot.op_Implies:
            p, q = ev(g[0]), ev(g[1])
            return [(not p[i]) or q[i] for i in range(n)]
        if k == spot.op_Equiv:
            p, q = ev(g[0]), ev(g[1])
            return [p[i] == q[i] for i in range(n)]
        if k == spot.op_Xor:
            p, q = ev(g[0]), ev(g[1])
            return [p[i] != q[i] for i in range(n)]
        if k in (spot.op_X, spot.formula("X[!]a").kind()):
            p = ev(g[0])
            return [p[nxt[i]] for i in range(n)]
        if k == spot.op_F:
            return ev(spot.formula.U(spot.formula.tt(), g[0]))
        if k == spot.op_G:
            return ev(spot.formula.R(spot.formula.ff(), g[0]))
        p, q = ev(g[0]), ev(g[1])
        if k in (spot.op_U, spot.op_M):
            # least fixpoint of  Z = q | (p & X Z)  (U)  /  Z = (p & q) | (q & X Z)  (M)
            base, stay = (q, p) if k == spot.op_U else ([p[i] and q[i] for i in range(n)], q)
            hold = [False] * n
            for _ in range(n + 1):
                hold = [base[i] or (stay[i] and hold[nxt[i]]) for i in range(n)]
            return hold
        if k in (spot.op_R, spot.op_W):
            # greatest fixpoint of  Z = q & (p | X Z)  (R)  /  Z = q | (p & X Z)  (W)
            hold = [True] * n
            for _ in range(n + 1):
                if k == spot.op_R:
                    hold = [q[i] and (p[i] or hold[nxt[i]]) for i in range(n)]
                else:
                    hold = [q[i] or (p[i] and hold[nxt[i]]) for i in range(n)]
            return hold
        raise AssertionError(f"operator {g.kindstr()}")

    return ev(f)[0]


def violating_lasso_exists(system, ctrl, x0, f, bound):
    """A lasso of the closed loop, at most ``bound`` configurations long, whose word violates f."""
    _, succ, stuck, start = closed_loop_graph(system, ctrl, x0)
    stack = [[start]]
    while stack:
        path = stack.pop()
        last = path[-1]
        for d, _ in succ[last]:
            for j, c in enumerate(path):
                if c == d:
                    letters = [system.label_of(cfg[0]) for cfg in path]
                    if not holds_on_lasso(f, letters, j):
                        return True
            if len(path) < bound:
                stack.append(path + [d])
    return False


def graph_certified(system, ctrl, x0, pattern):
    """Classical characterisations of "every path satisfies φ" on the closed loop.

    ``pattern`` is (op, p, q) with p, q boolean masks over states. With R
    the configurations reachable from the start (a stuck one loses):

    - ``G p``: every configuration of R is in p.
    - ``F p``: no infinite path avoids p: the !p part of R reachable from the
      start without passing p has no cycle (and no stuck configuration).
    - ``X p``: every successor of the start is in p.
    - ``p U q``: the part reachable through p&!q configurations has no cycle
      and never leaves to a !p&!q configuration.
    - ``G F p``: no cycle in R through !p configurations only.
    - ``F G p``: no cycle in R through a !p configuration.
    """
    op, p, q = pattern
    seen, succ, stuck, start = closed_loop_graph(system, ctrl, x0)
    if stuck:
        return False
    P = lambda c: bool(p[c[0]])  # noqa: E731
    Q = lambda c: bool(q[c[0]]) if q is not None else False  # noqa: E731

    def reach(sources, through):
        out, queue = set(sources), deque(sources)
        while queue:
            c = queue.popleft()
            if not through(c):
                continue
            for d, _ in succ[c]:
                if d not in out:
                    out.add(d)
                    queue.append(d)
        return out

    def has_cycle(nodes):
        # a cycle in the subgraph induced by nodes: iterative peeling of nodes without successors
        nodes = set(nodes)
        changed = True
        while changed:
            changed = False
            for c in list(nodes):
                if not any(d in nodes for d, _ in succ[c]):
                    nodes.discard(c)
                    changed = True
        return bool(nodes)

    if op == "G":
        return all(P(c) for c in seen)
    if op == "X":
        return all(P(d) for d, _ in succ[start])
    if op in ("F", "U"):
        inside = (lambda c: not P(c)) if op == "F" else (lambda c: P(c) and not Q(c))
        goal = P if op == "F" else Q
        region = reach([start], lambda c: not goal(c))
        waiting = {c for c in region if not goal(c)}
        if op == "U" and any(not P(c) and not Q(c) for c in waiting):
            return False
        return not has_cycle({c for c in waiting if inside(c)})
    if op == "GF":
        return not has_cycle({c for c in seen if not P(c)})
    if op == "FG":
        # a cycle through some !p configuration: one whose SCC (in seen) holds a !p node on a cycle
        for c in seen:
            if P(c):
                continue
            # c on a cycle iff c reachable from one of its successors
            back = reach([d for d, _ in succ[c]], lambda _: True)
            if c in back:
                return False
        return True
    raise AssertionError(op)


def spot_certified(system, ctrl, x0, f):
    """Spot's emptiness on the closed loop as a Spot automaton × translate(!f)."""
    seen, succ, stuck, start = closed_loop_graph(system, ctrl, x0)
    if stuck:
        return False
    neg = spot.translate(spot.formula.Not(f))
    d = neg.get_dict()
    kr = spot.make_twa_graph(d)
    props = {a: kr.register_ap(a) for a in system.ap}
    ids = {c: kr.new_state() for c in sorted(seen, key=repr)}
    for c, outs in succ.items():
        cond = buddy.bddtrue
        lab = system.label_of(c[0])
        for a, v in props.items():
            cond &= buddy.bdd_ithvar(v) if a in lab else buddy.bdd_nithvar(v)
        for dcfg, _ in outs:
            kr.new_edge(ids[c], ids[dcfg], cond)
    kr.set_init_state(ids[start])
    kr.set_acceptance(0, spot.acc_code("t"))
    return spot.product(kr, neg).is_empty()


def assert_witness_sound(result, x0, f, ctrl):
    """The witness for x0 replays (with the controller) and its word violates f by our evaluator."""
    w = result.witness_for(x0)
    assert w is not None
    rec = result.witness_record(x0)
    rep = replay_witness(json.loads(json.dumps(rec)), controller=ctrl)
    assert rep.ok, rep.problems
    # the system parsed once for all the witnesses of a check: the same verdict, and one entry
    systems: dict = {}
    for _ in range(2):
        again = replay_witness(json.loads(json.dumps(rec)), controller=ctrl, systems=systems)
        assert (again.ok, again.problems) == (rep.ok, rep.problems)
    assert len(systems) == 1
    if w.kind == "lasso":
        letters = [result.system.label_of(s["state"]) for s in w.prefix + w.cycle]
        assert not holds_on_lasso(f, letters, len(w.prefix))
    return w


# ================================================================= strategies
@st.composite
def systems(draw, max_states=4, max_inputs=2):
    """Small random systems: most pairs have one or two successors, at most one has none."""
    n = draw(st.integers(1, max_states))
    m = draw(st.integers(1, max_inputs))
    empty = draw(st.sets(st.integers(0, n * m - 1), max_size=1))
    src, inp, dst = [], [], []
    for x in range(n):
        for u in range(m):
            if x * m + u in empty:
                continue
            for y in draw(st.sets(st.integers(0, n - 1), min_size=1, max_size=2)):
                src.append(x); inp.append(u); dst.append(y)
    labels = {a: sorted(draw(st.sets(st.integers(0, n - 1)))) for a in AP}
    return CTS.from_edges(n, m, src, inp, dst, labels, AP)


@st.composite
def controllers(draw, system, max_memory=2):
    """A random finite-memory controller offering non-empty sets of admissible
    inputs, except at (at most) one faulty configuration, where it offers
    nothing or an input without successor."""
    n, m = system.n_states, system.n_inputs
    k = draw(st.integers(1, max_memory))
    offer = {}
    for x in range(n):
        adm = system.admissible_inputs(x).tolist()
        for mm in range(k):
            offer[(x, mm)] = draw(st.sets(st.sampled_from(adm), min_size=1)) if adm else set()
    faulty = draw(st.sets(st.sampled_from(sorted(offer)), max_size=1))
    for key in faulty:
        offer[key] = draw(st.sets(st.integers(0, m - 1), max_size=m))
    nxt = {(mm, x, u, y): draw(st.integers(0, k - 1)) for mm in range(k) for x in range(n)
           for u in range(m) for y in range(n)}
    return TableController(k, offer, nxt)


_rng_formulas = [str(f) for f in itertools.islice(
    spot.randltl(list(AP), seed=7, tree_size=(3, 9), ltl_priorities="xor=0,equiv=0"), 40)]
FORMULAS = ["F a", "G a", "X a", "a U b", "G F a", "F G a", "a W b", "a R b", "F a & F b", "F a | G b",
            "G(a -> X b)", "true", "false", "G F a & G F b", "X X !a", "!a M b"] + _rng_formulas

PATTERNS = {
    "F a": ("F", "a", None), "G a": ("G", "a", None), "X a": ("X", "a", None),
    "a U b": ("U", "a", "b"), "G F a": ("GF", "a", None), "F G a": ("FG", "a", None),
    "F !a": ("F", "!a", None), "G(a | b)": ("G", "a|b", None), "!a U (a & b)": ("U", "!a", "a&b"),
    "G F(a & !b)": ("GF", "a&!b", None), "F G(a | !b)": ("FG", "a|!b", None),
}


def _mask(system, expr):
    a, b = system.labels[:, 0], system.labels[:, 1]
    return {"a": a, "b": b, "!a": ~a, "a|b": a | b, "a&b": a & b, "a&!b": a & ~b, "a|!b": a | ~b}[expr]


# ====================================================== against brute force
@given(st.data())
def test_checker_equals_graph_characterisations(data):
    """Equality, both ways, with the textbook fixpoints for the pattern formulas."""
    system = data.draw(systems())
    ctrl = data.draw(controllers(system))
    text = data.draw(st.sampled_from(sorted(PATTERNS)))
    op, p, q = PATTERNS[text]
    pattern = (op, _mask(system, p), _mask(system, q) if q else None)
    res = check_closed_loop(system, text, ctrl)
    for x0 in range(system.n_states):
        expect = graph_certified(system, ctrl, x0, pattern)
        assert bool(res.certified[x0]) == expect, (text, x0)
        if not expect:
            assert_witness_sound(res, x0, res.formula, ctrl)


@given(st.data())
def test_checker_equals_spot_emptiness_and_bounded_lassos(data):
    """Any formula: equality with Spot's own emptiness; no certified start
    has a violating lasso of up to 5 configurations; every witness is sound."""
    system = data.draw(systems(max_states=3))
    ctrl = data.draw(controllers(system))
    f = spot.formula(data.draw(st.sampled_from(FORMULAS)))
    res = check_closed_loop(system, f, ctrl)
    for x0 in range(system.n_states):
        assert bool(res.certified[x0]) == spot_certified(system, ctrl, x0, f), (str(f), x0)
        if res.certified[x0]:
            assert not violating_lasso_exists(system, ctrl, x0, f, bound=5), (str(f), x0)
        else:
            assert_witness_sound(res, x0, f, ctrl)


def test_lasso_evaluator_agrees_with_spot_on_words():
    """The evaluator the brute force relies on agrees with Spot on every lasso
    word of length ≤ 3 over {a, b}, for every test formula."""
    letters = [frozenset(s) for s in ([], ["a"], ["b"], ["a", "b"])]
    for text in FORMULAS:
        f = spot.formula(text)
        for n in range(1, 4):
            for word in itertools.product(letters, repeat=n):
                for j in range(n):
                    ours = holds_on_lasso(f, list(word), j)
                    assert ours == (not lasso_word_violates(f, list(word[:j]), list(word[j:]), AP)), (text, word, j)


# ============================================================ planted bugs
def grid(width=4, height=3, obstacles=((1, 1),), goal=(3, 1), name="grid"):
    """A deterministic grid world: inputs 0..4 = stay, east, west, north, south
    (moves off the grid are not admissible); labels ``o`` (obstacle), ``g`` (goal).

    The cells are numbered row by row: ``x = row * width + col``.
    """
    moves = [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)]
    src, inp, dst = [], [], []
    for r in range(height):
        for c in range(width):
            for u, (dc, dr) in enumerate(moves):
                cc, rr = c + dc, r + dr
                if 0 <= cc < width and 0 <= rr < height:
                    src.append(r * width + c); inp.append(u); dst.append(rr * width + cc)
    cell = lambda rc: rc[1] * width + rc[0]  # noqa: E731  (col, row) -> state
    return CTS.from_edges(width * height, 5, src, inp, dst,
                          {"o": [cell(o) for o in obstacles], "g": [cell(goal)]}, ("o", "g"), name=name)


class BfsToGoal:
    """Memoryless: the moves on a shortest path to the goal, then stay.

    With ``avoid`` the obstacles are avoided (a correct controller for
    ``!o U g``); without it they are ignored (the planted bug).
    """

    def __init__(self, system, avoid):
        g = system.label_set("g")
        blocked = system.label_set("o") if avoid else np.zeros(system.n_states, bool)
        dist = np.full(system.n_states, np.inf)
        dist[g] = 0
        changed = True
        while changed:
            changed = False
            for x in range(system.n_states):
                if blocked[x] or g[x]:
                    continue
                for u in system.admissible_inputs(x):
                    d = 1 + max(dist[y] for y in system.post(x, u))
                    if d < dist[x]:
                        dist[x], changed = d, True
        self.offer = {}
        for x in range(system.n_states):
            if g[x]:
                self.offer[x] = [0]
            else:
                self.offer[x] = [int(u) for u in system.admissible_inputs(x)
                                 if np.isfinite(dist[x]) and 1 + max(dist[y] for y in system.post(x, u)) == dist[x]]
        self.dist = dist

    def initial_memory(self, x0):
        return None

    def control(self, x, m):
        return np.array(self.offer[x], dtype=np.int64)

    def update(self, m, x, u, y):
        return None


def test_correct_grid_controller_is_certified():
    system = grid()
    ctrl = BfsToGoal(system, avoid=True)
    res = check_closed_loop(system, "!o U g", ctrl)
    expected = [x for x in range(system.n_states) if not system.labels[x, 0]]
    assert res.certified_states == expected
    assert [w.kind for w in res.witnesses] == ["stuck"]  # the obstacle cell itself offers nothing


def test_planted_bug_ignores_obstacle(tmp_path):
    """Shortest paths that run through the obstacle: the cells west of it
    (in its row) go straight through and must get a lasso witness."""
    system = grid()
    ctrl = BfsToGoal(system, avoid=False)
    f = "!o U g"
    res = check_closed_loop(system, f, ctrl)
    west_of_obstacle = 4  # cell (0, 1): its only shortest path east crosses (1, 1)
    assert not res.certified[west_of_obstacle]
    w = assert_witness_sound(res, west_of_obstacle, res.formula, ctrl)
    assert w.kind == "lasso" and 5 in w.prefix_states and w.cycle_states == [7]
    # the file alone (a user controller: replay cannot rebuild it) still shows the violation
    paths = res.write_witnesses(tmp_path)
    rep = replay_witness(paths[west_of_obstacle])
    assert rep.ok and not rep.controller_checked
    # and a controller that behaves differently from the recorded one is caught on replay
    honest = BfsToGoal(system, avoid=True)
    rep = replay_witness(paths[west_of_obstacle], controller=honest)
    assert not rep.ok and any("not offered" in p for p in rep.problems)


class NoProgress:
    """Safe but lazy: offers only 'stay', so it never moves towards the goal;
    its memory counts steps up to 2."""

    def initial_memory(self, x0):
        return 0

    def control(self, x, m):
        return np.array([0])

    def update(self, m, x, u, y):
        return min(m + 1, 2)  # memory that saturates: the lasso must close on (state, memory)


def test_planted_bug_never_progresses():
    system = grid()
    ctrl = NoProgress()
    f = "G !o & F g"
    res = check_closed_loop(system, f, ctrl)
    goal = 7
    assert res.certified_states == [goal]
    for x0 in range(system.n_states):
        if x0 == goal:
            continue
        w = assert_witness_sound(res, x0, res.formula, ctrl)
        assert w.kind == "lasso" and w.prefix_states == [x0, x0]
        # the loop stays put; the memory saturates, so the cycle is the configuration (x0, 2)
        assert w.cycle_states == [x0] and w.cycle[0]["memory"] == 2


def test_planted_bug_empty_offer(tmp_path):
    """A correct controller except at one cell, where it offers nothing."""
    system = grid()
    good = BfsToGoal(system, avoid=True)
    hole = 6  # cell (2, 1), next to the goal: every start in its row passes it

    class Holey(BfsToGoal):
        def __init__(self):
            self.offer = dict(good.offer)
            self.offer[hole] = []

    ctrl = Holey()
    res = check_closed_loop(system, "!o U g", ctrl)
    assert not res.certified[hole]
    w = assert_witness_sound(res, hole, res.formula, ctrl)
    assert w.kind == "stuck" and w.prefix[-1] == {"state": hole, "input": None, "memory": None, "label": []}
    assert w.reason == "no input offered"
    # a start with a shortest path through the hole is caught, with the path to it:
    # from (2, 0) the controller may move north into the hole
    w = assert_witness_sound(res, 2, res.formula, ctrl)
    assert w.kind == "stuck" and w.prefix_states == [2, hole] and w.prefix[0]["input"] == 3
    pattern = ("U", ~system.label_set("o"), system.label_set("g"))
    assert res.certified.tolist() == [graph_certified(system, ctrl, x, pattern) for x in range(system.n_states)]
    # without the controller, an empty offer cannot be confirmed: replay says so, exit 1
    paths = res.write_witnesses(tmp_path)
    rep = replay_witness(paths[hole])
    assert rep.replays and rep.violates is None and not rep.ok


def test_offered_input_without_successor_is_stuck():
    system = CTS.from_edges(2, 2, [0, 1], [0, 0], [1, 1], {"a": [1]}, ("a",))
    ctrl = MaskController(np.array([[True, True], [True, False]]))  # offers 1 at 0: Post(0, 1) = ∅
    res = check_closed_loop(system, "F a", ctrl)
    assert res.certified_states == [1]
    w = res.witness_for(0)
    assert w.kind == "stuck" and w.prefix[-1]["input"] == 1 and w.offered == [0, 1]
    assert replay_witness(res.witness_record(0)).ok  # a blocked input is a fact of the system


# ============================================================ replay verdicts
def _lasso_result():
    system = CTS.from_edges(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [0, 1, 2, 2], {"a": [2]}, ("a",))
    ctrl = MaskController(np.array([[True, False], [True, False], [True, False]]))
    return system, ctrl, check_closed_loop(system, "F a", ctrl)


def test_replays_sharing_parsed_systems_keep_each_system_apart():
    """The memo of parsed systems is keyed by the system's content: a witness of another system
    beside it in the same dict is replayed on its own system (here, one where its step is not a
    transition)."""
    system, ctrl, res = _lasso_result()
    rec = res.witness_record(0)
    other = json.loads(json.dumps(rec))
    other["system"] = CTS.from_edges(3, 2, [0, 1, 2], [1, 0, 0], [0, 2, 2], {"a": [2]}, ("a",)).to_dict()
    systems: dict = {}
    assert replay_witness(rec, controller=ctrl, systems=systems).ok
    assert not replay_witness(other, systems=systems).replays
    assert replay_witness(rec, controller=ctrl, systems=systems).ok
    assert len(systems) == 2


def test_tampered_witnesses_do_not_replay():
    system, ctrl, res = _lasso_result()
    rec = res.witness_record(0)
    assert replay_witness(rec, controller=ctrl).ok
    # a step that is not a transition
    bad = json.loads(json.dumps(rec)); bad["cycle"] = [dict(bad["cycle"][0], input=1)]
    rep = replay_witness(bad)
    assert not rep.ok and not rep.replays and rep.violates
    # a word that satisfies the formula: the cycle moved into the goal
    bad = json.loads(json.dumps(rec)); bad["initial"] = 2; bad["cycle"] = [{"state": 2, "input": 0, "memory": None}]
    rep = replay_witness(bad)
    assert rep.replays and rep.violates is False and not rep.ok
    # a wrong memory is caught when the controller is known
    bad = json.loads(json.dumps(rec)); bad["cycle"][0]["memory"] = 5
    assert not replay_witness(bad, controller=ctrl).ok


def test_lasso_must_close_on_memory():
    """A lasso whose states repeat but whose memory does not is not a closed-loop cycle."""
    system = CTS.from_edges(1, 1, [0], [0], [0], {"a": []}, ("a",))

    class Counter:
        def initial_memory(self, x0): return 0
        def control(self, x, m): return np.array([0])
        def update(self, m, x, u, y): return min(m + 1, 3)

    res = check_closed_loop(system, "F a", Counter())
    w = res.witness_for(0)
    assert [s["memory"] for s in w.prefix] == [0, 1, 2] and w.cycle[0]["memory"] == 3
    rec = res.witness_record(0)
    rec["prefix"], rec["cycle"] = [], [dict(rec["prefix"][0])]  # cut the prefix: the cycle no longer closes
    rep = replay_witness(rec, controller=Counter())
    assert not rep.ok and any("does not close" in p for p in rep.problems)


@pytest.mark.parametrize("mutate, message", [
    (lambda r: r.pop("system"), "missing required field 'system'"),
    (lambda r: r.update(format="x"), "format"),
    (lambda r: r.update(kind="loop"), "kind"),
    (lambda r: r.update(cycle=[]), "non-empty 'cycle'"),
    (lambda r: r["cycle"][0].update(state=9), "state index"),
    (lambda r: r.update(formula="F ("), "formula"),
    (lambda r: r.update(formula="F zz"), "unknown atomic proposition"),
    (lambda r: r.update(controller={"kind": "mystery"}), "unknown controller kind"),
])
def test_malformed_witness_raises(mutate, message):
    _, _, res = _lasso_result()
    rec = json.loads(json.dumps(res.witness_record(0)))
    mutate(rec)
    with pytest.raises(WitnessError, match=message):
        replay_witness(rec)


def test_witness_file_is_self_describing():
    system, ctrl, res = _lasso_result()
    rec = res.witness_record(0)
    assert rec["format"] == WITNESS_FORMAT and rec["tool"].startswith("tltcheck")
    assert CTS.from_dict(rec["system"]).n_transitions == system.n_transitions
    assert rec["controller"]["kind"] == "none" and rec["controller"]["class"].endswith("MaskController")
    assert rec["prefix"] == [] and rec["cycle"] == [{"state": 0, "input": 0, "memory": None, "label": []}]


def test_memory_hooks():
    class Hooked:
        def memory_to_json(self, m): return {"q": m}

    assert memory_to_json(3, Hooked()) == {"q": 3}
    assert memory_to_json(frozenset({2, 1})) == [1, 2]
    assert describe_controller(MaskController(np.ones((1, 1), bool)))["kind"] == "none"


def test_stats_and_start_selection():
    system, ctrl, _ = _lasso_result()
    res = check_closed_loop(system, "F a", ctrl, starts=[1])
    assert res.checked.tolist() == [False, True, False] and res.certified_states == [1]
    assert res.stats["configurations"] == 2 and res.stats["automaton_states"] >= 1
    mask = np.array([True, False, False])
    assert check_closed_loop(system, "F a", ctrl, starts=mask).witnesses[0].initial == 0


# ======================================================== the CLI: replay
def _cli(*args):
    """Run ``tltcheck ARGS`` in-process; returns an object like ``subprocess.run``'s."""
    import contextlib
    import io
    import types

    from tltcheck.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return types.SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())


def test_replay_cli_exit_codes(tmp_path):
    system, ctrl, res = _lasso_result()
    good = res.write_witnesses(tmp_path)[0]
    r = _cli("replay", good)
    assert r.returncode == 0, r.stderr
    bad = json.loads(good.read_text()); bad["initial"] = 2; bad["cycle"] = [{"state": 2, "input": 0, "memory": None}]
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    r = _cli("replay", tmp_path / "bad.json", "--json")
    assert r.returncode == 1 and json.loads(r.stdout)["violates"] is False
    (tmp_path / "broken.json").write_text("{not json")
    r = _cli("replay", tmp_path / "broken.json")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "not valid JSON" in r.stderr


# ================================================= with the tree and the game
from tltcheck.tlt.controller import TreeController  # noqa: E402
from tltcheck.exact.game import solve_game  # noqa: E402
from tltcheck.tlt.tree import build_tree  # noqa: E402

TREE_VARIANTS = [(u, s) for u in ("set", "layered") for s in ("any", "time-optimal", "first")]


def _verdicts(system, f, until="set", selection="any"):
    root = np.asarray(build_tree(system, f).root, bool)
    exact = np.asarray(solve_game(system, f).winning, bool)
    ctrl = TreeController(system, f, until=until, selection=selection)
    return root, exact, ctrl, check_closed_loop(system, f, ctrl)


def test_hand_built_G_F_a_root_holds_a_losing_state():
    """``G F a`` on: 0 --u0--> 0, 0 --u1--> 1 (a), 1 --> 2, 2 --> 2.

    Derivation. ``Y_a = {1}``; ``Y_{F a} = R(true, a) = {0, 1}`` (from 0,
    u1 forces 1); ``root = RCI({0, 1}) = {0}`` (0 stays by u0; 1 must go to
    2). Exactly: ``a`` holds only at 1, which leads to the sink 2, so no
    trajectory sees ``a`` twice: ``W = ∅``. The root claims 0, the game loses
    it. The controller at 0 offers ``{u : Post ⊆ RCI} ∩ C_{F a} = {u0}``
    (variant ``set``): it stays at 0 for ever, so the witness is a lasso
    that never sees ``a``; the task memory progresses from ``GFa`` to
    ``Fa & GFa`` after one step, so the cycle starts after a prefix of one.
    With ``layered`` it must also move into ``R_0 = {1}``, so the offer is
    empty: stuck.
    """
    system = CTS.from_edges(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [0, 1, 2, 2], {"a": [1]}, ("a",))
    root, exact, ctrl, res = _verdicts(system, "G F a")
    assert root.tolist() == [True, False, False] and not exact.any() and res.certified_states == []
    w = assert_witness_sound(res, 0, res.formula, ctrl)
    assert w.kind == "lasso" and w.prefix_states == [0] and w.cycle_states == [0]
    assert [w.prefix[0]["memory"], w.cycle[0]["memory"]] == ["GFa", "Fa & GFa"]
    assert replay_witness(res.witness_record(0)).controller_checked  # rebuilt from its description
    _, _, ctrl, res = _verdicts(system, "G F a", until="layered")
    assert res.witness_for(0).kind == "stuck"


def test_hand_built_F_a_and_F_b_root_holds_a_losing_state():
    """``F a & F b`` on: 0 --u0--> 1 (a) --> 3 --> 3, 0 --u1--> 2 (b) --> 4 --> 4.

    Derivation. ``R(true, a) = {0, 1}`` and ``R(true, b) = {0, 2}``, so
    ``root = {0}``. But every trajectory from 0 sees exactly one of ``a``
    and ``b``: ``W = ∅``. At 0, ``C_{F a} = {u0}`` (only u0 stays in
    ``R(true, a)``) and ``C_{F b} = {u1}``: the conjunction offers nothing,
    so the witness is "stuck at 0" with an empty path.
    """
    system = CTS.from_edges(5, 2, [0, 0, 1, 2, 3, 4], [0, 1, 0, 0, 0, 0], [1, 2, 3, 4, 3, 4],
                            {"a": [1], "b": [2]}, ("a", "b"))
    root, exact, ctrl, res = _verdicts(system, "F a & F b")
    assert root.tolist() == [True, False, False, False, False] and not exact.any() and res.certified_states == []
    w = assert_witness_sound(res, 0, res.formula, ctrl)
    assert w.kind == "stuck" and w.prefix_states == [0] and w.reason == "no input offered"


@pytest.mark.parametrize("until", ["set", "layered"])
def test_hand_built_F_a_or_F_b_union_oscillates(until):
    """``F a | F b`` on: 0 <--u0--> 1, 0 --u1--> 2 (a), 1 --u1--> 3 (b), 2, 3 sinks.

    Derivation. Both disjuncts hold everywhere: ``R(true, a) = {2, 0, 1}``
    with layers ``k = 0, 1, 2`` and ``R(true, b) = {3, 1, 0}`` with layers
    ``0, 1, 2``; ``root = W`` = all states. With selection ``any`` the union
    controller offers at 0 ``C_{F a}(0) ∪ C_{F b}(0)``: ``u1`` (into a) and
    ``u0`` (to 1, one layer down for ``F b``; in ``R(true, a)`` for the
    ``set`` variant); symmetrically at 1. Each disjunct makes progress, but
    alternating between them does not: ``0 1 0 1 …`` never sees a or b, so
    0 and 1 are not certified (a lasso with an empty prefix). With
    ``time-optimal`` the controller takes the input of least remaining
    layer (``u1``, layer 0 against 1) and reaches a or b in one step:
    everything is certified.
    """
    system = CTS.from_edges(4, 2, [0, 0, 1, 1, 2, 3], [0, 1, 0, 1, 0, 0], [1, 2, 0, 3, 2, 3],
                            {"a": [2], "b": [3]}, ("a", "b"))
    root, exact, ctrl, res = _verdicts(system, "F a | F b", until, "any")
    assert root.all() and exact.all() and res.certified_states == [2, 3]
    for x0 in (0, 1):
        w = assert_witness_sound(res, x0, res.formula, ctrl)
        assert w.kind == "lasso" and w.prefix == [] and sorted(w.cycle_states) == [0, 1]
    _, _, _, res = _verdicts(system, "F a | F b", until, "time-optimal")
    assert res.certified.all() and res.witnesses == []


@given(st.data())
def test_invariants_tree_and_game(data):
    """``certified ⊆ root``, ``certified ⊆ W`` for every tree variant, and the
    game strategy's closed loop certifies exactly W (two exact methods agree)."""
    system = data.draw(systems(max_states=4))
    f = spot.formula(data.draw(st.sampled_from(FORMULAS)))
    until, selection = data.draw(st.sampled_from(TREE_VARIANTS))
    game = solve_game(system, f)
    W = np.asarray(game.winning, bool)
    strat = check_closed_loop(system, f, game.strategy())
    assert strat.certified.tolist() == W.tolist(), str(f)
    for w in strat.witnesses[:1]:
        # outside W the strategy offers nothing; the file names the game, which replay re-solves
        rec = json.loads(json.dumps(strat.witness_record(w)))
        assert rec["controller"] == {"kind": "game", "options": {"solver": "ours"}}
        rep = replay_witness(rec)
        assert rep.ok and rep.controller_checked, rep.problems
    root = np.asarray(build_tree(system, f).root, bool)
    ctrl = TreeController(system, f, until=until, selection=selection)
    res = check_closed_loop(system, f, ctrl)
    assert not (res.certified & ~root).any(), (str(f), until, selection)
    assert not (res.certified & ~W).any(), (str(f), until, selection)
    for w in res.witnesses[:2]:
        rep = replay_witness(json.loads(json.dumps(res.witness_record(w))))  # rebuilt from the file alone
        assert rep.ok and rep.controller_checked, rep.problems


# ======================================================== the CLI: check
def test_check_cli(tmp_path):
    system = CTS.from_edges(4, 2, [0, 0, 1, 1, 2, 3], [0, 1, 0, 1, 0, 0], [1, 2, 0, 3, 2, 3],
                            {"a": [2], "b": [3]}, ("a", "b"))
    system.save(tmp_path / "sys.json")
    r = _cli("check", tmp_path / "sys.json", "--formula", "F a | F b", "--json", "--out", tmp_path / "w")
    assert r.returncode == 1, r.stderr
    out = json.loads(r.stdout)
    assert (out["root"], out["certified"], out["exact"]) == ([0, 1, 2, 3], [2, 3], [0, 1, 2, 3])
    assert [(v["initial"], v["kind"]) for v in out["violations"]] == [(0, "lasso"), (1, "lasso")]
    assert _cli("replay", out["violations"][0]["witness"]).returncode == 0
    r = _cli("check", tmp_path / "sys.json", "-f", "F a | F b", "--until", "layered")
    assert r.returncode == 1 and "violation from 0: lasso: (0 1)^w" in r.stdout
    r = _cli("check", tmp_path / "sys.json", "-f", "F a | F b", "--selection", "time-optimal")
    assert r.returncode == 0 and "no violation" in r.stdout
    r = _cli("check", tmp_path / "sys.json", "-f", "F c")
    assert r.returncode == 2 and "unknown atomic proposition 'c'" in r.stderr


# ============================================================== slow tier
@pytest.mark.slow
@given(st.data())
def test_checker_equals_spot_emptiness_larger(data):
    """The Spot-emptiness equality on larger systems and memories (campaign tier)."""
    system = data.draw(systems(max_states=7, max_inputs=3))
    ctrl = data.draw(controllers(system, max_memory=3))
    f = spot.formula(data.draw(st.sampled_from(FORMULAS)))
    res = check_closed_loop(system, f, ctrl)
    for x0 in range(system.n_states):
        assert bool(res.certified[x0]) == spot_certified(system, ctrl, x0, f), (str(f), x0)
        if not res.certified[x0]:
            assert_witness_sound(res, x0, f, ctrl)


@pytest.mark.slow
def test_game_strategy_certifies_W_on_a_large_grid():
    """On a 40×40 grid with drift, the game strategy's closed loop is exactly W."""
    from tltcheck.gridworld import grid_world

    rng = np.random.default_rng(3)
    cells = [(c, r) for c in range(40) for r in range(40)]
    obstacles = [cells[i] for i in rng.choice(len(cells), 160, replace=False)]
    system = grid_world(40, 40, {"o": obstacles, "a": [(39, 39)], "b": [(0, 39)]}, drift=True)
    for text in ("!o U a", "G !o & G F a & G F b"):
        game = solve_game(system, text)
        res = check_closed_loop(system, text, game.strategy())
        assert res.certified.tolist() == np.asarray(game.winning, bool).tolist()


# ==================================================== cross-process witnesses
def _reordered_text(f) -> str:
    """Spot syntax of ``f`` with the operands of every ``&`` and ``|`` in reverse
    order: the same formula, printed as another process (whose formulas were
    created in another order) may print it."""
    k = f.kind()
    if k in (spot.op_And, spot.op_Or):
        sep = " & " if k == spot.op_And else " | "
        return sep.join(f"({_reordered_text(g)})" for g in reversed(list(f)))
    if k in (spot.op_tt, spot.op_ff, spot.op_ap):
        return str(f)
    if k == spot.op_Not:
        return f"!({_reordered_text(f[0])})"
    if k in (spot.op_X, spot.op_F, spot.op_G):
        return f"{ {spot.op_X: 'X', spot.op_F: 'F', spot.op_G: 'G'}[k]}({_reordered_text(f[0])})"
    op = {spot.op_U: "U", spot.op_W: "W", spot.op_R: "R", spot.op_M: "M"}[k]
    return f"({_reordered_text(f[0])}) {op} ({_reordered_text(f[1])})"


def test_tree_witness_replays_whatever_order_its_memories_were_printed_in():
    """Regression: Spot prints the operands of ``&``/``|`` in creation order, so
    the memories recorded by one process (``str`` of the task) need not be
    the text this process prints for the same task; 15 of the 52 committed
    witnesses in ``reports/paper-rules/failures`` did not replay in a fresh
    process. Memories are compared as formulas, and written canonically."""
    system = CTS.from_edges(4, 2, [0, 0, 1, 1, 2, 3], [0, 1, 0, 1, 0, 0], [1, 2, 0, 3, 2, 3],
                            {"a": [2], "b": [3]}, ("a", "b"))
    text = "(F a & F b) | X X F b"
    ctrl = TreeController(system, text)
    res = check_closed_loop(system, text, ctrl)
    assert res.witnesses
    for w in res.witnesses:
        rec = json.loads(json.dumps(res.witness_record(w)))
        for s in rec["prefix"] + rec["cycle"]:
            assert s["memory"] == canonical_text(spot.formula(s["memory"]))
            s["memory"] = _reordered_text(spot.formula(s["memory"]))
        rep = replay_witness(rec)
        assert rep.ok and rep.controller_checked, rep.problems
        # a memory that is a different formula is still caught
        rec["prefix" if rec["prefix"] else "cycle"][0]["memory"] = "F a"
        assert not replay_witness(rec).ok


def test_memory_text_does_not_depend_on_creation_order():
    later = spot.formula("F zq9")  # created first, so Spot prints it first
    f = spot.formula.And([spot.formula("F zp9"), later])
    assert str(f) == "Fzq9 & Fzp9"
    assert memory_to_json(f) == "Fzp9 & Fzq9" and memory_to_json((f, 1)) == ["Fzp9 & Fzq9", 1]


def test_lasso_word_check_leaves_its_formula_alone():
    """Regression: the word check translated the caller's formula with
    ``spot.translate``, which (Spot 2.13) rewrites its argument in place: the
    caller's ``G(zr8 | F zr8)`` became ``GFzr8``, under its lru_cache key too."""
    f = spot.formula("G(zr8 | F zr8)")
    assert not lasso_word_violates(f, [], [["zr8"]], ["zr8"])
    assert str(f) == "G(zr8 | Fzr8)"


def test_quoted_proposition_names():
    """Propositions Spot must quote (``"a b"``, ``"X1"``) are read by their bare
    names (``ap_name``), never by their printed form: same verdicts as the
    system with plain names."""
    plain = CTS.from_edges(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [0, 1, 2, 2], {"a": [2], "b": [0]}, ("a", "b"))
    quoted = plain.with_labels(plain.labels, ("a b", "X1"))
    for text in ("F a & G F b", "F(a & X !b) | G b", "b U a"):
        qtext = text.replace("a", '"a b"').replace("b", '"X1"').replace('"a "X1""', '"a b"')
        for ctrl in (MaskController(np.array([[True, True], [True, False], [True, False]])),):
            r1, r2 = check_closed_loop(plain, text, ctrl), check_closed_loop(quoted, qtext, ctrl)
            assert r1.certified.tolist() == r2.certified.tolist()
            for w in r2.witnesses:
                assert replay_witness(json.loads(json.dumps(r2.witness_record(w))), controller=ctrl).ok
        assert solve_game(plain, text).winning.tolist() == solve_game(quoted, qtext).winning.tolist()


@pytest.mark.parametrize("field, value", [("rules", None), ("rules", 3), ("until", 1.5), ("selection", ["any"])])
def test_replay_refuses_malformed_controller_fields(tmp_path, field, value):
    """A witness whose controller description has the wrong types is a
    malformed file (WitnessError naming the file and field), not a crash."""
    s = CTS.from_edges(4, 2, [0, 0, 1, 1, 2, 3], [0, 1, 0, 1, 0, 0], [1, 2, 0, 3, 2, 3],
                       {"a": [2], "b": [3]}, ("a", "b"))
    res = check_closed_loop(s, "F a | F b", TreeController(s, "F a | F b"))
    rec = json.loads(json.dumps(res.witness_record(0)))
    rec["controller"][field] = value
    path = tmp_path / "w.json"
    path.write_text(json.dumps(rec))
    with pytest.raises(WitnessError, match=rf"w\.json: field 'controller\.{field}'"):
        replay_witness(path)
    rec = json.loads(json.dumps(res.witness_record(0)))
    rec["cycle"][0]["label"] = 7
    path.write_text(json.dumps(rec))
    with pytest.raises(WitnessError, match=r"cycle\[0\]: 'label' must be a list"):
        replay_witness(path)
