"""The product game as an explicit arena, for Spot's solver (``--solver spot``).

This is the arena of docs/semantics.md §3 with every edge stored: controller
vertices ``(x, q)`` (``q`` the automaton state *after* reading ``L(x)``),
disturbance vertices ``(x, q, u)``, edges ``(x, q) → (x, q, u)`` with colour
0 and ``(x, q, u) → (x', δ(q, L(x')))`` with that transition's colour. It
reaches Spot as HOA text written with fixed-width records by numpy (no
Python loop over edges), which Spot parses faster than ``new_edge`` calls
from Python can build it (see ``docs/game.md``).

Its memory grows with ``|transitions| · |Q|``; the default solver
(:mod:`tltcheck.exact.product` + :mod:`tltcheck.exact.parity`) stores no
edges at all. Both are kept so that each checks the other.

Colour 0 on the controller's edges never decides a play: every cycle of the
arena also crosses a disturbance edge, whose colour is ≥ 0, and the
condition reads the *largest* colour seen infinitely often. A deadlock ``x``
gives controller vertices without successors, which Spot's solver counts as
lost by their owner — the controller — as docs/semantics.md §1 requires.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import spot  # spot before buddy: spottl ships buddy inside the spot package
import buddy

from ..system import CTS
from .automaton import ParityAutomaton, translate

__all__ = ["GameArena", "build_game", "arena_hoa", "arena_bytes_estimate"]


# ----------------------------------------------------------------- product
@dataclass(frozen=True, eq=False)
class GameArena:
    """The product game as arrays (edges sorted by source vertex).

    Controller vertices come first (``0 .. n_controller-1``), then the
    disturbance vertices. Before pruning, vertex ``x * Q + q`` is ``(x, q)``
    and vertex ``n * Q + a * Q + q`` is ``(x, q, u)`` for the ``a``-th
    admissible pair ``(x, u)``; pruning keeps that order and renumbers.

    Attributes
    ----------
    n_controller, n_vertices, n_colours : int
    out_ptr : ndarray of int64, shape (n_vertices + 1,)
        CSR offsets of each vertex's edges in ``dst`` / ``colour``.
    dst, colour : ndarray of int64
    vertex_x, vertex_q, vertex_u : ndarray of int64
        What each vertex is: ``(x, q)`` with ``u = -1``, or ``(x, q, u)``.
    controller_id : ndarray of int64, shape (n_states * Q,)
        The vertex of ``(x, q)`` at index ``x * Q + q``, -1 if pruned.
    """

    n_controller: int
    n_vertices: int
    out_ptr: np.ndarray
    dst: np.ndarray
    colour: np.ndarray
    vertex_x: np.ndarray
    vertex_q: np.ndarray
    vertex_u: np.ndarray
    controller_id: np.ndarray
    n_colours: int

    @property
    def n_edges(self) -> int:
        return int(len(self.dst))

    def owner(self) -> np.ndarray:
        """Boolean per vertex: True for the controller (Spot's player ``True``)."""
        out = np.zeros(self.n_vertices, dtype=bool)
        out[: self.n_controller] = True
        return out

    def edge_source(self) -> np.ndarray:
        """The source vertex of every edge."""
        return np.repeat(np.arange(self.n_vertices, dtype=np.int64), np.diff(self.out_ptr))


def _ranges(starts: np.ndarray, lens: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For rows with ``lens`` entries starting at ``starts``: the row of every
    entry and its absolute position ``starts[row] + offset``."""
    total = int(lens.sum())
    row = np.repeat(np.arange(len(lens), dtype=np.int64), lens)
    first = np.zeros(len(lens), dtype=np.int64)
    if len(lens):
        np.cumsum(lens[:-1], out=first[1:])
    pos = np.arange(total, dtype=np.int64) - first[row] + starts[row]
    return row, pos


def build_game(system: CTS, pa: ParityAutomaton, reachable_only: bool = False) -> GameArena:
    """The product game of docs/semantics.md §3 as arrays, without any Python loop over edges.

    With ``reachable_only``, only the vertices reachable from the start
    vertices ``(x0, δ(q0, L(x0)))`` of all states are kept: W and the
    strategy from W only ever visit those.

    Examples
    --------
    >>> from tltcheck.system import CTS
    >>> s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1]})
    >>> pa = translate(s, spot.formula("F a"))
    >>> g = build_game(s, pa)
    >>> g.n_controller, g.n_vertices, g.n_edges
    (4, 8, 8)
    >>> g = build_game(s, pa, reachable_only=True)
    >>> g.n_controller, g.n_vertices, g.n_edges
    (2, 4, 4)
    """
    n, m, Q = system.n_states, system.n_inputs, pa.n_states
    nC = n * Q
    pairs = np.flatnonzero(system.pair_nonempty).astype(np.int64)
    A = len(pairs)
    # controller vertices: (x, q) -> (x, q, u) for the admissible pairs of x
    n_adm = system.admissible.sum(axis=1).astype(np.int64) if n else np.zeros(0, np.int64)
    first_pair = np.zeros(n, dtype=np.int64)
    if n:
        np.cumsum(n_adm[:-1], out=first_pair[1:])
    cdeg = np.repeat(n_adm, Q)
    cv, cpos = _ranges(np.repeat(first_pair, Q), cdeg)  # cpos = admissible-pair index a
    c_dst = nC + cpos * Q + cv % Q
    # disturbance vertices: (a, q) -> (x', δ(q, L(x'))) for x' in Post(pair a)
    plen = (system.indptr[pairs + 1] - system.indptr[pairs]) if A else np.zeros(0, np.int64)
    dv, dpos = _ranges(np.repeat(system.indptr[pairs], Q) if A else np.zeros(0, np.int64), np.repeat(plen, Q))
    xp = system.succ[dpos].astype(np.int64)
    q = dv % Q
    lx = pa.letter_of_state[xp]
    d_dst = xp * Q + pa.delta[q, lx]
    d_col = pa.colour[q, lx]
    deg = np.concatenate([cdeg, np.repeat(plen, Q)])
    dst = np.concatenate([c_dst, d_dst])
    colour = np.concatenate([np.zeros(len(c_dst), np.int64), d_col])
    mm = max(m, 1)
    qs = np.arange(Q, dtype=np.int64)
    vertex_x = np.concatenate([np.repeat(np.arange(n, dtype=np.int64), Q), np.repeat(pairs // mm, Q)])
    vertex_q = np.concatenate([np.tile(qs, n), np.tile(qs, A)])
    vertex_u = np.concatenate([np.full(nC, -1, np.int64), np.repeat(pairs % mm, Q)])
    V = nC + A * Q
    keep = None
    if reachable_only and V:
        starts = np.arange(n, dtype=np.int64) * Q + pa.delta[pa.initial, pa.letter_of_state]
        keep = _reachable(V, deg, dst, starts)
    if keep is not None:
        new_id = np.cumsum(keep) - 1
        edge_keep = np.repeat(keep, deg)
        deg, dst, colour = deg[keep], new_id[dst[edge_keep]], colour[edge_keep]
        vertex_x, vertex_q, vertex_u = vertex_x[keep], vertex_q[keep], vertex_u[keep]
        controller_id = np.where(keep[:nC], new_id[:nC], -1)
        nC, V = int(keep[:nC].sum()), int(keep.sum())
    else:
        controller_id = np.arange(nC, dtype=np.int64)
    out_ptr = np.zeros(V + 1, dtype=np.int64)
    np.cumsum(deg, out=out_ptr[1:])
    return GameArena(nC, V, out_ptr, dst, colour, vertex_x, vertex_q, vertex_u, controller_id, max(pa.n_colours, 1))


def _reachable(V: int, deg: np.ndarray, dst: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Boolean mask of the vertices reachable from ``starts``.

    One breadth-first search in scipy's C code from an extra source vertex
    with an edge to every start (a numpy frontier loop was ten times slower
    on random graphs of 10^6 vertices).
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import breadth_first_order

    indptr = np.zeros(V + 2, dtype=np.int64)
    np.cumsum(deg, out=indptr[1 : V + 1])
    indptr[V + 1] = indptr[V] + len(starts)
    indices = np.concatenate([dst, starts]).astype(np.int64)
    graph = csr_matrix((np.ones(len(indices), dtype=np.int8), indices, indptr), shape=(V + 1, V + 1))
    order = breadth_first_order(graph, V, directed=True, return_predecessors=False)
    seen = np.zeros(V + 1, dtype=bool)
    seen[order] = True
    return seen[:V]


def _digits(values: np.ndarray, width: int) -> np.ndarray:
    """ASCII digits of ``values`` right-aligned in ``width`` columns, blank-padded
    (HOA numbers may not have leading zeros, but blanks are free).

    >>> _digits(np.array([0, 7, 105]), 4).tobytes()
    b'   0   7 105'
    """
    # one integer division per column, in 32 bits where the values fit (several times faster)
    v = values.astype(np.int32 if width < 10 else np.int64)
    out = np.empty((len(v), width), dtype=np.uint8)
    for k in range(width - 1, -1, -1):
        q = v // 10
        out[:, k] = (v - q * 10).astype(np.uint8) + ord("0")
        if k < width - 1:
            out[v == 0, k] = ord(" ")  # nothing left: a leading position
        v = q
    return out


def arena_hoa(game: GameArena, acceptance: str) -> str:
    """The arena as HOA text with the ``spot-state-player:`` header.

    HOA is whitespace-insensitive, so every state header and edge is a
    fixed-width record of blank-padded numbers; numpy writes them all at
    once. Edges appear in ``game.dst`` order, so Spot numbers them 1, 2, …
    in that order.

    Examples
    --------
    >>> from tltcheck.system import CTS
    >>> s = CTS.from_edges(1, 1, [0], [0], [0], {"a": [0]})
    >>> g = build_game(s, translate(s, spot.formula("G a")), reachable_only=True)
    >>> print(" ".join(arena_hoa(g, "Inf(1) | Fin(0)").split()))  # doctest: +ELLIPSIS
    HOA: v1 States: 2 Start: 0 AP: 0 acc-name: parity max odd 2 ... --BODY-- State: 0 [t] 1 {0} State: 1 [t] 0 {1} --END--
    """
    V, E = game.n_vertices, game.n_edges
    wi = len(str(max(V - 1, 0)))
    wc = len(str(max(game.n_colours - 1, 0)))
    R = wi + wc + 8  # "[t] " + id + " {" + c + "}" + "\n"
    # vertex v's header is at row v + out_ptr[v]; its k-th edge (global index) at row k + v + 1
    header_row = np.arange(V, dtype=np.int64) + game.out_ptr[:-1]
    edge_row = np.arange(E, dtype=np.int64) + np.repeat(np.arange(1, V + 1, dtype=np.int64), np.diff(game.out_ptr))
    buf = np.empty((V + E, R), dtype=np.uint8)
    h = np.full((V, R), ord(" "), dtype=np.uint8)
    h[:, -1] = ord("\n")
    h[:, :7] = np.frombuffer(b"State: ", dtype=np.uint8)
    h[:, 7 : 7 + wi] = _digits(np.arange(V), wi)
    buf[header_row] = h
    del h
    e = np.full((E, R), ord(" "), dtype=np.uint8)
    e[:, -1] = ord("\n")
    e[:, :4] = np.frombuffer(b"[t] ", dtype=np.uint8)
    e[:, 4 : 4 + wi] = _digits(game.dst, wi)
    e[:, 5 + wi] = ord("{")
    e[:, 6 + wi : 6 + wi + wc] = _digits(game.colour, wc)
    e[:, 6 + wi + wc] = ord("}")
    buf[edge_row] = e
    del e
    players = "1 " * game.n_controller + "0 " * (V - game.n_controller)
    head = (
        f"HOA: v1\nStates: {V}\nStart: 0\nAP: 0\n"
        f"acc-name: parity max odd {game.n_colours}\nAcceptance: {game.n_colours} {acceptance}\n"
        f"properties: trans-labels explicit-labels trans-acc\n"
        f"spot-state-player: {players}\n--BODY--\n"
    )
    return head + buf.tobytes().decode("ascii") + "--END--\n"


def _arena_by_new_edge(game: GameArena, acceptance: str) -> Any:
    """The same arena built edge by edge from Python (kept to measure against HOA)."""
    arena = spot.make_twa_graph(spot.make_bdd_dict())
    arena.set_acceptance(game.n_colours, spot.acc_code(acceptance))
    arena.new_states(game.n_vertices)
    src = game.edge_source().tolist()
    for s, d, c in zip(src, game.dst.tolist(), game.colour.tolist()):
        arena.new_edge(s, d, buddy.bddtrue, [c])
    spot.set_state_players(arena, game.owner().tolist())
    return arena


def arena_bytes_estimate(system: CTS, pa: ParityAutomaton) -> int:
    """Bytes the explicit arena and Spot's copy of it take, before pruning.

    Per edge: three int64 arrays here, about 24 bytes of HOA text and about
    40 bytes inside Spot's ``twa_graph`` (measured on random arenas: 10^6
    vertices and 4·10^6 edges peaked near 0.35 GB above the baseline).
    """
    Q = pa.n_states
    edges = (int(system.pair_nonempty.sum()) + system.n_transitions) * Q
    vertices = (system.n_states + int(system.pair_nonempty.sum())) * Q
    return int(edges * (24 + 24 + 40) + vertices * 64)
