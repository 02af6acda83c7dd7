"""Parity games on arrays: attractors frontier by frontier, and Zielonka's algorithm.

An *arena* here is bipartite: controller vertices ``0 .. nc-1`` (the
player who must satisfy the condition, Spot's player ``True``) and
disturbance vertices ``0 .. nd-1``; every edge goes from one side to the
other. Priorities sit on the controller vertices (a disturbance vertex is
always followed by a controller vertex, so priorities there would add
nothing); the condition is ``parity max odd``: the controller wins a play
when the largest priority seen infinitely often is odd. A vertex without
successors is lost by its owner (a finite play).

The algorithms never look at an edge list: an arena is any object with

``nc``, ``nd``, ``priority`` (int array over controller vertices)
    the sizes and the priorities;
``d_count_in(Gc)`` / ``c_count_in(Gd)``
    for every disturbance (controller) vertex, how many of its successors
    lie in the controller (disturbance) vertex mask;
``d_preds(c)`` / ``c_preds(d)``
    iterables of chunks: the disturbance predecessors of the controller
    vertices ``c`` (one entry per edge), resp. pairs ``(c', d')`` of a
    controller predecessor and the disturbance vertex it leads to;
``c_some_succ_in(c, Gd)``
    one successor of each controller vertex of ``c`` inside ``Gd``.

:class:`ExplicitArena` implements it on CSR arrays (for random arenas and
for checking a strategy); :class:`tltcheck.exact.product.ProductArena` on
the implicit product of a system and a parity automaton.

Examples
--------
A controller vertex with priority 1 and a self-loop through one disturbance
vertex is won; one with priority 2 is lost:

>>> a = ExplicitArena.from_edges(2, 2, [0, 1], [0, 1], [0, 1], [0, 1], [1, 2])
>>> win, choice = solve_parity(a)
>>> win.controller.tolist(), choice.tolist()
([True, False], [0, -1])
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np

__all__ = ["ExplicitArena", "Winning", "attractor", "solve_parity", "strategy_is_winning", "expand_ranges"]

CTRL, DIST = 1, 0  # the player who wins odd priorities (parity max odd), and the other

#: Most entries one expansion chunk holds (bounds the temporaries of a frontier step).
CHUNK = 1 << 22


def expand_ranges(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For rows ``[lo[i], hi[i])``: the row of every entry and its position.

    >>> r, p = expand_ranges(np.array([3, 0]), np.array([5, 1])); r.tolist(), p.tolist()
    ([0, 0, 1], [3, 4, 0])
    """
    lens = (hi - lo).astype(np.int64)
    return np.repeat(np.arange(len(lens), dtype=np.int64), lens), expand_positions(lo, lens)


def expand_positions(lo: np.ndarray, lens: np.ndarray) -> np.ndarray:
    """The positions ``lo[i], …, lo[i] + lens[i] - 1`` of every row, concatenated
    (one ``repeat`` and one ``arange``: the hot step of every frontier).

    >>> expand_positions(np.array([3, 0]), np.array([2, 1])).tolist()
    [3, 4, 0]
    """
    total = int(lens.sum())
    if not total:
        return np.zeros(0, dtype=np.int64)
    first = np.cumsum(lens) - lens  # where each row starts in the output
    return np.arange(total, dtype=np.int64) + np.repeat(lo.astype(np.int64) - first, lens)


def chunks_by_weight(items: np.ndarray, weight: np.ndarray, limit: int = CHUNK) -> Iterator[np.ndarray]:
    """Split ``items`` into consecutive runs whose total ``weight`` stays near ``limit``."""
    if not len(items):
        return
    cum = np.cumsum(weight, dtype=np.int64)
    if cum[-1] <= limit:
        yield items
        return
    cuts = np.searchsorted(cum, np.arange(limit, int(cum[-1]), limit, dtype=np.int64), side="right")
    bounds = np.unique(np.concatenate([[0], cuts, [len(items)]]))
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        yield items[lo:hi]


@dataclass
class Winning:
    """The controller's winning region: a mask over each side."""

    controller: np.ndarray
    disturbance: np.ndarray


def _hits(idx: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Distinct values of ``idx`` (all in ``[0, n)``) and how often each occurs:
    by counting when ``idx`` is dense in the range, by sorting when sparse."""
    if len(idx) * 8 >= n:
        k = np.bincount(idx, minlength=n)
        vals = np.flatnonzero(k)
        return vals, k[vals]
    return np.unique(idx, return_counts=True)


def _distinct(idx: np.ndarray, n: int) -> np.ndarray:
    """Distinct values of ``idx`` (all in ``[0, n)``), in no particular order."""
    if len(idx) * 64 >= n:
        seen = np.zeros(n, dtype=bool)
        seen[idx] = True
        return np.flatnonzero(seen)
    return np.unique(idx)


def attractor(arena, Gc: np.ndarray, Gd: np.ndarray, Tc: np.ndarray, Td: np.ndarray, player: int,
              choice: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The attractor of ``player`` to the target ``(Tc, Td)`` inside the subgame ``(Gc, Gd)``.

    Frontier by frontier, backwards: a vertex of ``player`` joins when one
    successor has joined, a vertex of the other player when *all* its
    successors inside the subgame have (a counter per vertex, decremented
    once per edge). With ``choice`` (and ``player`` the controller), every
    controller vertex that joins records the disturbance vertex it moves to.

    The target must lie inside the subgame.
    """
    Ac, Ad = Tc.copy(), Td.copy()
    if not Tc.any() and not Td.any():
        return Ac, Ad  # nothing to attract to (and no counters to set up)
    if player == CTRL:
        cnt_d = arena.d_count_in(Gc)
    else:
        cnt_c = arena.c_count_in(Gd)
    fc, fd = np.flatnonzero(Tc), np.flatnonzero(Td)
    while len(fc) or len(fd):
        new_d: list[np.ndarray] = []
        for pd in arena.d_preds(fc):
            pd = pd[Gd[pd] & ~Ad[pd]]
            if player == CTRL:
                vals, k = _hits(pd, arena.nd)
                cnt_d[vals] -= k
                got = vals[cnt_d[vals] == 0]
            else:
                got = _distinct(pd, arena.nd)
            Ad[got] = True
            new_d.append(got)
        new_c: list[np.ndarray] = []
        for pc, origin in arena.c_preds(fd):
            keep = Gc[pc] & ~Ac[pc]
            pc, origin = pc[keep], origin[keep]
            if player == CTRL:
                if choice is not None:
                    # reversed: of several moves into the attractor, the first one listed is kept
                    choice[pc[::-1]] = origin[::-1]
                got = _distinct(pc, arena.nc)
            else:
                vals, k = _hits(pc, arena.nc)
                cnt_c[vals] -= k
                got = vals[cnt_c[vals] == 0]
            Ac[got] = True
            new_c.append(got)
        fc = np.concatenate(new_c) if new_c else np.zeros(0, np.int64)
        fd = np.concatenate(new_d) if new_d else np.zeros(0, np.int64)
    return Ac, Ad


def _zielonka(arena, Gc: np.ndarray, Gd: np.ndarray, choice: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The controller's winning region of the dead-end-free subgame ``(Gc, Gd)``.

    Zielonka's recursion, with its second recursive call turned into a loop
    (so the depth is the number of distinct priorities). ``choice`` gets a
    winning move at every controller vertex of the returned region.
    """
    won_c = np.zeros_like(Gc)
    won_d = np.zeros_like(Gd)
    Gc, Gd = Gc.copy(), Gd.copy()
    prio = arena.priority
    while Gc.any():
        d = int(prio[Gc].max())
        player = CTRL if d % 2 == 1 else DIST
        if int(prio[Gc].min()) == d:
            # one priority left: every infinite play sees only d, so its player wins everywhere
            if player == CTRL:
                _move_inside(arena, Gc, Gd, choice)
                won_c |= Gc
                won_d |= Gd
            break
        Tc = Gc & (prio == d)
        Ac, Ad = attractor(arena, Gc, Gd, Tc, np.zeros_like(Gd), player, choice if player == CTRL else None)
        if player == CTRL:
            # at the top priority itself: any move that stays in the subgame
            _move_inside(arena, Tc, Gd, choice)
        sub_c, sub_d = Gc & ~Ac, Gd & ~Ad
        wc, wd = _zielonka(arena, sub_c, sub_d, choice)
        if player == CTRL:
            opp_c, opp_d = sub_c & ~wc, sub_d & ~wd
        else:
            opp_c, opp_d = wc, wd
        if not opp_c.any() and not opp_d.any():
            if player == CTRL:
                won_c |= Gc
                won_d |= Gd
            break
        other = DIST if player == CTRL else CTRL
        whole = np.array_equal(opp_c, sub_c) and np.array_equal(opp_d, sub_d)
        if whole and _attractor_is_the_rest(arena, player, Tc, Ad, sub_d):
            # the opponent wins all the rest, and its attractor cannot enter A (see
            # _attractor_is_the_rest): it is the rest itself, computed for free
            Bc, Bd = sub_c, sub_d
        else:
            Bc, Bd = attractor(arena, Gc, Gd, opp_c, opp_d, other, choice if other == CTRL else None)
        if other == CTRL:
            won_c |= Bc
            won_d |= Bd
        if np.array_equal(Bc, sub_c) and np.array_equal(Bd, sub_d):
            # the next round would solve A alone: A is its own attractor there (every
            # vertex joined A through moves inside A) and nothing is left below it,
            # so the player wins A; the top vertices now move inside A
            if player == CTRL:
                _move_inside(arena, Tc, Ad, choice)
                won_c |= Ac
                won_d |= Ad
            break
        Gc &= ~Bc
        Gd &= ~Bd
    if Gd.any() and not Gc.any():
        raise AssertionError("a subgame kept disturbance vertices without successors")
    return won_c, won_d


def _move_inside(arena, Tc: np.ndarray, Gd: np.ndarray, choice: np.ndarray) -> None:
    """At every controller vertex of ``Tc``, choose a move into ``Gd`` (the one
    with the smallest input; -1 where there is none)."""
    top = np.flatnonzero(Tc)
    choice[top] = arena.c_some_succ_in(top, Gd)


def _attractor_is_the_rest(arena, player: int, Tc: np.ndarray, Ad: np.ndarray, sub_d: np.ndarray) -> bool:
    """Is the opponent's attractor to the whole rest ``G \\ A`` the rest itself?

    ``A`` is ``player``'s attractor to the top vertices ``Tc`` (controller
    vertices). Below the top, a vertex of ``player`` in ``A`` has a move
    inside ``A`` and an opponent's vertex in ``A`` has all its moves inside
    ``A``, so neither can be the first to join the opponent's attractor; only
    a top vertex can: for ``player`` the controller, one with no move inside
    ``A``; for ``player`` the disturbance (the opponent is the controller),
    one with a move into the rest.
    """
    top = np.flatnonzero(Tc)
    if player == CTRL:
        return bool(np.all(arena.c_count_in(Ad)[top] > 0))
    return bool(np.all(arena.c_count_in(sub_d)[top] == 0))


def solve_parity(arena, Gc: np.ndarray | None = None, Gd: np.ndarray | None = None) -> tuple[Winning, np.ndarray]:
    """Solve the parity game on the subgame ``(Gc, Gd)`` (default: the whole arena).

    The subgame must be closed under successors (for instance: everything
    reachable from some vertices). Vertices outside it are reported lost.

    Returns
    -------
    (Winning, ndarray of int64)
        The controller's winning region, and for every controller vertex of
        it the disturbance vertex its positional winning strategy moves to
        (-1 elsewhere).
    """
    Gc = np.ones(arena.nc, dtype=bool) if Gc is None else Gc.copy()
    Gd = np.ones(arena.nd, dtype=bool) if Gd is None else Gd.copy()
    choice = np.full(arena.nc, -1, dtype=np.int64)
    won_c = np.zeros(arena.nc, dtype=bool)
    won_d = np.zeros(arena.nd, dtype=bool)
    # finite plays: a vertex without successors is lost by its owner
    dead_c = Gc & (arena.c_count_in(Gd) == 0)
    if dead_c.any():
        Ac, Ad = attractor(arena, Gc, Gd, dead_c, np.zeros_like(Gd), DIST)
        Gc &= ~Ac
        Gd &= ~Ad
    dead_d = Gd & (arena.d_count_in(Gc) == 0)
    if dead_d.any():
        Ac, Ad = attractor(arena, Gc, Gd, np.zeros_like(Gc), dead_d, CTRL, choice)
        won_c |= Ac
        won_d |= Ad
        Gc &= ~Ac
        Gd &= ~Ad
    wc, wd = _zielonka(arena, Gc, Gd, choice)
    won_c |= wc
    won_d |= wd
    choice[~won_c] = -1
    return Winning(won_c, won_d), choice


# ------------------------------------------------------------ explicit arenas
class ExplicitArena:
    """A bipartite parity arena stored as CSR arrays (both directions).

    Parameters
    ----------
    nc, nd : int
    c_ptr, c_dst : CSR of the controller's edges (targets are disturbance vertices)
    d_ptr, d_dst : CSR of the disturbance's edges (targets are controller vertices)
    priority : int array over controller vertices
    """

    def __init__(self, nc: int, nd: int, c_ptr, c_dst, d_ptr, d_dst, priority):
        self.nc, self.nd = int(nc), int(nd)
        self.c_ptr, self.c_dst = np.asarray(c_ptr, np.int64), np.asarray(c_dst, np.int64)
        self.d_ptr, self.d_dst = np.asarray(d_ptr, np.int64), np.asarray(d_dst, np.int64)
        self.priority = np.asarray(priority, np.int64)
        c_src = np.repeat(np.arange(self.nc, dtype=np.int64), np.diff(self.c_ptr))
        d_src = np.repeat(np.arange(self.nd, dtype=np.int64), np.diff(self.d_ptr))
        # reverse CSRs: predecessors of each disturbance (controller) vertex
        o = np.argsort(self.c_dst, kind="stable")
        self.rd_ptr = np.concatenate([[0], np.cumsum(np.bincount(self.c_dst, minlength=self.nd))]).astype(np.int64)
        self.rd_src = c_src[o]
        o = np.argsort(self.d_dst, kind="stable")
        self.rc_ptr = np.concatenate([[0], np.cumsum(np.bincount(self.d_dst, minlength=self.nc))]).astype(np.int64)
        self.rc_src = d_src[o]
        self._c_src, self._d_src = c_src, d_src

    @classmethod
    def from_edges(cls, nc: int, nd: int, c_src, c_dst, d_src, d_dst, priority) -> "ExplicitArena":
        """Build from edge lists (controller → disturbance, disturbance → controller)."""
        def csr(n, s, t):
            s, t = np.asarray(s, np.int64), np.asarray(t, np.int64)
            o = np.argsort(s, kind="stable")
            ptr = np.concatenate([[0], np.cumsum(np.bincount(s, minlength=n))]).astype(np.int64)
            return ptr, t[o]

        cp, cd = csr(nc, c_src, c_dst)
        dp, dd = csr(nd, d_src, d_dst)
        return cls(nc, nd, cp, cd, dp, dd, priority)

    def d_count_in(self, Gc: np.ndarray) -> np.ndarray:
        return np.bincount(self._d_src[Gc[self.d_dst]], minlength=self.nd)

    def c_count_in(self, Gd: np.ndarray) -> np.ndarray:
        return np.bincount(self._c_src[Gd[self.c_dst]], minlength=self.nc)

    def d_preds(self, c: np.ndarray) -> Iterator[np.ndarray]:
        _, pos = expand_ranges(self.rc_ptr[c], self.rc_ptr[c + 1])
        yield self.rc_src[pos]

    def c_preds(self, d: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        row, pos = expand_ranges(self.rd_ptr[d], self.rd_ptr[d + 1])
        yield self.rd_src[pos], d[row]

    def c_some_succ_in(self, c: np.ndarray, Gd: np.ndarray) -> np.ndarray:
        out = np.full(len(c), -1, dtype=np.int64)
        row, pos = expand_ranges(self.c_ptr[c], self.c_ptr[c + 1])
        ok = Gd[self.c_dst[pos]]
        row, pos = row[ok][::-1], pos[ok][::-1]
        out[row] = self.c_dst[pos]  # reversed: the first successor in Gd is written last
        return out


def strategy_is_winning(arena: ExplicitArena, won_c: np.ndarray, choice: np.ndarray) -> bool:
    """Does the positional ``choice`` win for the controller from every vertex of ``won_c``?

    An independent check (no attractor, no recursion): fix the controller's
    moves, keep the vertices reachable from ``won_c``, and ask that the
    disturbance can reach no dead end of the controller and no cycle whose
    largest priority is even — for each even ``e``, no strongly connected
    component of the vertices with priority ≤ ``e`` has an internal edge
    and a vertex of priority ``e``.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    nc, nd = arena.nc, arena.nd
    if not won_c.any():
        return True
    wc = np.flatnonzero(won_c)
    ch = choice[wc]
    if np.any(ch < 0):
        return False
    # the move must be an edge of the arena
    row, pos = expand_ranges(arena.c_ptr[wc], arena.c_ptr[wc + 1])
    has = np.zeros(len(wc), dtype=bool)
    has[row[arena.c_dst[pos] == ch[row]]] = True
    if not has.all():
        return False
    # one graph: controller vertices 0..nc-1 (fixed move), disturbance nc..nc+nd-1 (all moves)
    cs = wc
    cd = nc + ch
    ds = nc + arena._d_src
    dd = arena.d_dst
    src = np.concatenate([cs, ds])
    dst = np.concatenate([cd, dd])
    N = nc + nd
    g = csr_matrix((np.ones(len(src), np.int8), (src, dst)), shape=(N + 1, N + 1)).tolil()
    g[N, wc] = 1
    g = g.tocsr()
    order = breadth_first_order(g, N, directed=True, return_predecessors=False)
    reach = np.zeros(N + 1, dtype=bool)
    reach[order] = True
    reach = reach[:N]
    # a reachable controller vertex must have a fixed move (it is in won_c)
    if np.any(reach[:nc] & ~won_c):
        return False
    prio = np.concatenate([arena.priority, np.zeros(nd, np.int64)])
    for e in np.unique(arena.priority[reach[:nc]]):
        if e % 2:
            continue
        keep = reach & (prio <= e)
        sel = keep[src] & keep[dst]
        h = csr_matrix((np.ones(int(sel.sum()), np.int8), (src[sel], dst[sel])), shape=(N, N))
        _, comp = connected_components(h, directed=True, connection="strong")
        internal = comp[src[sel]] == comp[dst[sel]]
        cyc = np.zeros(N, dtype=bool)
        cyc[src[sel][internal]] = True  # vertices on a cycle inside their component
        comp_has_e = np.zeros(comp.max() + 1, dtype=bool)
        comp_has_e[comp[keep & (prio == e) & cyc]] = True
        if comp_has_e.any():
            return False
    return True
