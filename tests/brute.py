"""Obviously-correct reference definitions used by the tests.

Everything here is written straight from the definitions, with Python loops
over states, inputs and successors, and no sharing with the library's
algorithms (apart from reading the system's transitions through ``post``).
"""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import strategies as st

from tltcheck.harness.reference import holds  # noqa: F401  (the one naive state-formula evaluator)
from tltcheck.system import CTS


def post_sets(s: CTS) -> list[list[set[int]]]:
    return [[set(s.post(x, u).tolist()) for u in range(s.n_inputs)] for x in range(s.n_states)]


def pre(s: CTS, Y) -> np.ndarray:
    P = post_sets(s)
    return np.array([any(P[x][u] and P[x][u] <= Y_set(Y) for u in range(s.n_inputs)) for x in range(s.n_states)], bool)


def Y_set(Y) -> set[int]:
    return set(np.flatnonzero(Y).tolist())


def reach_layers(s: CTS, om1, om2) -> list[int]:
    """k(x) by Definition 6, read as 'within k steps': win_k(x) = x ∈ Ω2, or
    x ∈ Ω1 and some admissible u has every successor in win_{k-1}. -1 if never."""
    P = post_sets(s)
    n = s.n_states
    layer = [-1] * n
    win_prev = {x for x in range(n) if om2[x]}
    for x in win_prev:
        layer[x] = 0
    for k in range(1, n + 1):
        win = set(win_prev)
        for x in range(n):
            if x not in win_prev and om1[x] and any(P[x][u] and P[x][u] <= win_prev for u in range(s.n_inputs)):
                win.add(x)
                layer[x] = k
        win_prev = win
    return layer


def rci(s: CTS, om) -> np.ndarray:
    """Largest RCIS in Ω by Definition 7: the union of all RCISs, found by
    checking every subset on tiny systems and by the greatest fixpoint otherwise."""
    P = post_sets(s)
    n = s.n_states
    if n <= 8:
        best: set[int] = set()
        cand = [x for x in range(n) if om[x]]
        for r in range(len(cand) + 1):
            for sub in itertools.combinations(cand, r):
                S = set(sub)
                if all(any(P[x][u] and P[x][u] <= S for u in range(s.n_inputs)) for x in S):
                    best |= S
        return np.array([x in best for x in range(n)], bool)
    Z = {x for x in range(n) if om[x]}
    while True:
        Z2 = {x for x in Z if any(P[x][u] and P[x][u] <= Z for u in range(s.n_inputs))}
        if Z2 == Z:
            return np.array([x in Z for x in range(n)], bool)
        Z = Z2


def live_by_policies(s: CTS) -> np.ndarray:
    """States from which some memoryless policy makes every trajectory infinite,
    by enumerating every memoryless policy (enough: the live set is a safety
    objective, where memoryless policies suffice)."""
    P = post_sets(s)
    n, m = s.n_states, s.n_inputs
    result = np.zeros(n, bool)
    choices = [[u for u in range(m) if P[x][u]] or [None] for x in range(n)]
    for pol in itertools.product(*choices):
        # states that can reach a blocked state under pol are not safe
        blocked = {x for x in range(n) if pol[x] is None}
        bad = set(blocked)
        changed = True
        while changed:
            changed = False
            for x in range(n):
                if x not in bad and P[x][pol[x]] & bad:
                    bad.add(x)
                    changed = True
        for x in range(n):
            if x not in bad:
                result[x] = True
    return result


@st.composite
def systems(draw, max_states: int = 6, max_inputs: int = 3, ap=("a", "b"), min_states: int = 1):
    """Random small CTS with nondeterminism and deadlocks (states first, then edges)."""
    n = draw(st.integers(min_states, max_states))
    m = draw(st.integers(1, max_inputs))
    src, inp, dst = [], [], []
    for x in range(n):
        for u in range(m):
            succ = draw(st.sets(st.integers(0, n - 1), max_size=min(n, 3)))
            for y in sorted(succ):
                src.append(x); inp.append(u); dst.append(y)
    labels = {a: sorted(draw(st.sets(st.integers(0, n - 1), max_size=n))) for a in ap}
    return CTS.from_edges(n, m, src, inp, dst, labels, list(ap))


def masks(n: int):
    return st.lists(st.booleans(), min_size=n, max_size=n).map(lambda v: np.array(v, bool))


def zielonka(vertices, owner, succ, prio) -> set:
    """Vertices won by player 1 in a max-parity game with priorities on vertices
    (player 1 wins a play whose largest priority seen infinitely often is odd),
    by Zielonka's recursive algorithm, straight from its definition. Every
    vertex must have a successor (encode dead ends with a sink)."""

    def attractor(target, p, V):
        A = set(target)
        changed = True
        while changed:
            changed = False
            for v in V - A:
                ss = [w for w in succ[v] if w in V]
                if (owner[v] == p and any(w in A for w in ss)) or (owner[v] != p and all(w in A for w in ss)):
                    A.add(v)
                    changed = True
        return A

    def solve(V):
        if not V:
            return set(), set()
        d = max(prio[v] for v in V)
        p = d % 2
        A = attractor({v for v in V if prio[v] == d}, p, V)
        W = solve(V - A)
        if not W[1 - p]:
            won = [set(), set()]
            won[p] = set(V)
            return won[0], won[1]
        B = attractor(W[1 - p], 1 - p, V)
        W = list(solve(V - B))
        W[1 - p] |= B
        return W[0], W[1]

    return solve(set(vertices))[1]
