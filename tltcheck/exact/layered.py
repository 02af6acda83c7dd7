"""The product game solved one automaton component at a time (docs/game.md).

In the product of :mod:`tltcheck.exact.product`, a disturbance move never
changes the automaton state, and a controller move from ``(x, p)`` goes to
the layer ``q = δ(p, L(x))``. So the layers of the automaton's strongly
connected components are ordered: a play can only go down the component
DAG. Solving the components bottom-up, each one with the ones below it
already decided, gives the same winning region as solving the whole game
(the usual decomposition of a game along the SCCs of its arena, here read
off the automaton, which has a handful of states):

1. the *exits* of component ``S`` are its controller vertices whose move
   leaves ``S``: every input leads to a decided disturbance vertex, so an
   exit is won exactly when some admissible input leads to a won one;
2. ``A`` = the controller's attractor, inside ``S``, to the won exits;
3. what is left of ``S`` after ``A``: if all its priorities are even the
   controller loses there (it can only win by reaching ``A``), so ``S`` is
   done; otherwise ``B`` = the disturbance's attractor to the lost exits and
   the dead ends; if all remaining priorities are odd, the controller wins
   the rest of ``S`` (it can stay there, and every play that stays sees odd
   priorities only); otherwise Zielonka's algorithm solves the rest, which
   is a subgame without dead ends.

Why it is cheaper: a reachability or safety specification has a bottom
component that is a sink (``true`` or ``false``), which costs one attractor
(or nothing), and the top component is then one attractor, the same work as
the tree's fixpoint. The counters the attractors start from are the pairs'
successor counts when a layer is whole (no pass over the transitions).

Examples
--------
>>> from tltcheck.system import CTS
>>> from tltcheck.exact.automaton import translate
>>> from tltcheck.exact.product import ProductArena
>>> import spot
>>> s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 2], {"a": [2]})
>>> g = ProductArena(s, translate(s, spot.formula("F a")))
>>> won, choice = solve_by_components(g)
>>> won.controller[g.start_vertices()].tolist()
[True, True, True]
"""

from __future__ import annotations

import numpy as np

from .parity import CHUNK, CTRL, DIST, Winning, _move_inside, _zielonka, attractor
from .product import LayerArena

__all__ = ["automaton_components", "solve_by_components"]


def automaton_components(delta: np.ndarray) -> list[np.ndarray]:
    """The strongly connected components of the automaton graph ``p → δ(p, ℓ)``
    (over the letters the table has), bottom components first.

    A component reaches strictly fewer states than any component above it,
    so sorting by the number of reachable states is a reverse topological
    order.

    >>> [c.tolist() for c in automaton_components(np.array([[1, 2], [1, 1], [2, 0]]))]
    [[1], [0, 2]]
    """
    Q = int(delta.shape[0])
    if Q == 0:
        return []
    reach = np.eye(Q, dtype=bool)
    if delta.shape[1]:
        reach[np.repeat(np.arange(Q), delta.shape[1]), delta.reshape(-1)] = True
    # transitive closure by squaring: ⌈log2 Q⌉ boolean products of a Q×Q matrix
    for _ in range(max(1, int(np.ceil(np.log2(max(Q, 2)))))):
        nxt = (reach.astype(np.int32) @ reach.astype(np.int32)) > 0
        if np.array_equal(nxt, reach):
            break
        reach = nxt
    same = reach & reach.T
    comps, seen = [], np.zeros(Q, dtype=bool)
    for p in range(Q):
        if not seen[p]:
            c = np.flatnonzero(same[p])
            seen[c] = True
            comps.append(c)
    comps.sort(key=lambda c: (int(reach[c[0]].sum()), int(c[0])))
    return comps


def _exits(arena, S_mask: np.ndarray, won_d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Controller vertices of component ``S`` whose move leaves it, as masks
    over the product's controller vertices: the won ones (some admissible input
    leads to a won disturbance vertex), the lost ones, and for the won ones the
    disturbance vertex that input leads to (-1 elsewhere)."""
    n, m, Q = arena.n, arena.m, arena.Q
    won_ex = np.zeros(arena.nc, dtype=bool)
    lost_ex = np.zeros(arena.nc, dtype=bool)
    move = np.full(arena.nc, -1, dtype=np.int64)
    Wd = won_d.reshape(n, m, Q)
    step = max(CHUNK // max(m, 1), 1)
    for p in np.flatnonzero(S_mask):
        q_after = arena.after[:, p]
        xs = np.flatnonzero(~S_mask[q_after])
        for lo in range(0, len(xs), step):
            x = xs[lo : lo + step]
            q = q_after[x]
            block = Wd[x[:, None], np.arange(m)[None, :], q[:, None]]
            has = block.any(axis=1)
            u = block.argmax(axis=1) if m else np.zeros(len(x), dtype=np.int64)
            v = x * Q + p
            won_ex[v[has]] = True
            lost_ex[v[~has]] = True
            move[v[has]] = ((x * m + u) * Q + q)[has]
    return won_ex, lost_ex, move


def _solve_component(arena, Gc: np.ndarray, Gd: np.ndarray, won_ex: np.ndarray, lost_ex: np.ndarray,
                     dead: np.ndarray, choice: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Steps 2–3 of the module notes on one component, the subgame ``(Gc, Gd)``
    of ``arena``, whose exits are decided (``won_ex``, ``lost_ex``) and whose
    dead ends are ``dead``. Returns the controller's winning region there;
    ``choice`` gets a move at each of its controller vertices that is not an exit."""
    nd = len(Gd)
    Ac, Ad = attractor(arena, Gc, Gd, won_ex, np.zeros(nd, dtype=bool), CTRL, choice)
    rest = Gc & ~Ac & ~won_ex & ~lost_ex & ~dead
    if not rest.any() or not np.any(arena.priority[rest] % 2 == 1):
        return Ac, Ad  # only even priorities left: the controller wins only through A
    Rc, Rd = Gc & ~Ac, Gd & ~Ad
    Bc, Bd = attractor(arena, Rc, Rd, (lost_ex | dead) & Rc, np.zeros(nd, dtype=bool), DIST)
    Rc &= ~Bc
    Rd &= ~Bd
    if not Rc.any():
        return Ac, Ad
    if np.all(arena.priority[Rc] % 2 == 1):
        # the rest is a trap for the disturbance without dead ends: staying there wins
        _move_inside(arena, Rc, Rd, choice)
        return Ac | Rc, Ad | Rd
    wc, wd = _zielonka(arena, Rc, Rd, choice)
    return Ac | wc, Ad | wd


def solve_by_components(arena) -> tuple[Winning, np.ndarray]:
    """Solve a :class:`~tltcheck.exact.product.ProductArena` on every vertex,
    automaton component by automaton component (see the module notes).

    Returns the same as :func:`tltcheck.exact.parity.solve_parity` on the
    whole arena: the controller's winning region and, at every controller
    vertex of it, the disturbance vertex its positional strategy moves to.
    The region is exact on every controller vertex and on every disturbance
    vertex some move leads to; a disturbance vertex no move leads to (a pair
    of a state whose move leaves the automaton state it carries) may be
    reported lost without being solved.
    A component of one automaton state is solved on its layer alone
    (:class:`~tltcheck.exact.product.LayerArena`: the system's own indices).
    """
    n, Q, P = arena.n, arena.Q, arena.system.n_pairs
    won_c = np.zeros(arena.nc, dtype=bool)
    won_d = np.zeros(arena.nd, dtype=bool)
    choice = np.full(arena.nc, -1, dtype=np.int64)
    nonempty = arena.system.pair_nonempty
    dead_x = arena.n_adm == 0
    for comp in automaton_components(arena.pa.delta):
        S = np.zeros(Q, dtype=bool)
        S[comp] = True
        won_ex, lost_ex, move = _exits(arena, S, won_d)
        if len(comp) == 1:
            q = int(comp[0])
            layer = LayerArena(arena, q)
            local = np.full(n, -1, dtype=np.int64)
            # an exit's pairs are not moves of this layer: only the states whose move
            # stays here lead to them, so they are left out of the subgame ...
            Gd = nonempty & np.repeat(layer.internal, arena.m)
            wc, wd = _solve_component(layer, np.ones(n, dtype=bool), Gd,
                                      won_ex.reshape(n, Q)[:, q].copy(), lost_ex.reshape(n, Q)[:, q].copy(),
                                      dead_x, local)
            # ... and decided afterwards where a component above can move to them:
            # won when every successor is won
            above = np.zeros(n, dtype=bool)
            for p in range(Q):
                if p != q:
                    above |= arena.after[:, p] == q
            ask = np.flatnonzero(np.repeat(above & ~layer.internal, arena.m) & nonempty)
            if len(ask):
                wd[ask] = layer.all_succ_in(ask, wc)
            won_c.reshape(n, Q)[:, q] = wc
            won_d.reshape(P, Q)[:, q] = wd
            has = local >= 0
            choice.reshape(n, Q)[has, q] = local[has] * Q + q
        else:
            Gc = np.broadcast_to(S, (n, Q)).reshape(-1)
            Gd = (nonempty[:, None] & S[None, :]).reshape(-1)
            wc, wd = _solve_component(arena, Gc, Gd, won_ex, lost_ex, np.repeat(dead_x, Q) & Gc, choice)
            won_c |= wc
            won_d |= wd
        exits_won = np.flatnonzero(won_ex)
        choice[exits_won] = move[exits_won]
    choice[~won_c] = -1
    return Winning(won_c, won_d), choice
