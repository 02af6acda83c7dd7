"""The product game of a system and a parity automaton, implicit (docs/semantics.md §9).

The game of docs/semantics.md §3, with the automaton's colour moved onto the
controller's vertices so that Zielonka's algorithm (vertex priorities) runs
on it directly:

* controller vertex ``(x, p)`` — the run is at ``x``, the automaton is in
  ``p`` and has *not yet* read ``L(x)``; its priority is the colour of the
  automaton transition that reads it, ``colour(p, L(x))``;
* disturbance vertex ``(x·m + u, q)`` — the controller picked ``u ∈ U(x)``
  and the automaton moved to ``q = δ(p, L(x))``;
* ``(x, p) → (x·m + u, δ(p, L(x)))`` for ``u ∈ U(x)`` and
  ``(x·m + u, q) → (x', q)`` for ``x' ∈ Post(x, u)``.

A play reads the colours ``colour(q0, L(x0)), colour(q1, L(x1)), …`` — the
colour sequence of the arena of docs/semantics.md §3, so the two games have
the same winner from ``x0``. The start vertex of ``x0`` is ``(x0, q0)``.

Nothing is stored per edge: successors come from the system's CSR
(``indptr``/``succ``), predecessors from its reverse CSR and from the
inverse of the automaton's table ``δ`` per distinct letter. Memory grows
with ``(|X| + |X|·|U|)·|Q|``, not with ``|transitions|·|Q|``.

Examples
--------
>>> from tltcheck.system import CTS
>>> from tltcheck.exact.automaton import translate
>>> import spot
>>> s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1]})
>>> g = ProductArena(s, translate(s, spot.formula("F a")))
>>> g.nc, g.nd, g.priority.tolist() == [int(c) for c in g.pa.colour[:, s.labels[:, 0].astype(int)].T.ravel()]
(4, 4, True)
"""

from __future__ import annotations

from typing import Iterator

import numpy as np

from ..system import CTS
from .automaton import ParityAutomaton
from .parity import CHUNK, chunks_by_weight, expand_positions, expand_ranges

__all__ = ["ProductArena", "LayerArena", "product_bytes_estimate"]


def product_bytes_estimate(system: CTS, pa: ParityAutomaton) -> int:
    """Bytes the implicit product and its solution take at their peak.

    Per controller vertex: priority, successor state, choice and counter
    (8 + 8 + 8 + 4 bytes) and about a dozen boolean masks per priority
    level of Zielonka's recursion; per disturbance vertex a counter and the
    same masks; the system's reverse CSR (if not already built); and the
    bounded temporaries of one frontier chunk.
    """
    Q, levels = pa.n_states, max(pa.n_colours, 1) + 1
    nc = system.n_states * Q
    nd = system.n_pairs * Q
    per_mask = 12 * levels
    reverse = 0 if "reverse" in system.__dict__ else system.n_transitions * 4 + system.n_states * 8
    return int(nc * (28 + per_mask) + nd * (4 + per_mask) + reverse + system.n_transitions * 5 + CHUNK * 40)


class ProductArena:
    """The implicit product game (see the module notes); an arena for :mod:`tltcheck.exact.parity`.

    Controller vertex ``x·Q + p``; disturbance vertex ``(x·m + u)·Q + q``.
    """

    def __init__(self, system: CTS, pa: ParityAutomaton):
        self.system, self.pa = system, pa
        n, m, Q = system.n_states, system.n_inputs, pa.n_states
        self.n, self.m, self.Q = n, m, Q
        self.nc, self.nd = n * Q, n * m * Q
        L = pa.letter_of_state
        self.after = np.ascontiguousarray(pa.delta[:, L].T).astype(np.int64)  # (n, Q): δ(p, L(x))
        self.priority = np.ascontiguousarray(pa.colour[:, L].T).reshape(-1).astype(np.int64)
        nl = len(pa.letters)
        # inverse of δ per letter: the p with δ(p, ℓ) = q are inv_p[inv_ptr[q·nl + ℓ] : …]
        key = (pa.delta * nl + np.arange(nl)[None, :]).reshape(-1)
        order = np.argsort(key, kind="stable")
        self.inv_p = (order // max(nl, 1)).astype(np.int64)
        self.inv_ptr = np.zeros(Q * nl + 1, dtype=np.int64)
        np.cumsum(np.bincount(key, minlength=Q * nl), out=self.inv_ptr[1:])
        self.nl = nl
        self.n_adm = system.admissible.sum(axis=1).astype(np.int64) if n else np.zeros(0, np.int64)
        self.post_len = system.post_len.astype(np.int64)  # no forward CSR needed for the counts

    # ----------------------------------------------------------- counts
    def d_count_in(self, Gc: np.ndarray) -> np.ndarray:
        """Successors of every disturbance vertex inside ``Gc`` (one gather per automaton state)."""
        s, Q = self.system, self.Q
        P = s.n_pairs
        out = np.zeros((P, Q), dtype=np.int32)
        if not s.n_transitions or not P:
            return out.reshape(-1)
        nonempty = np.flatnonzero(self.post_len)
        # reduceat over the non-empty pairs only: consecutive starts then bound exactly each pair's run
        idx = s.indptr[nonempty]
        Gc2 = Gc.reshape(self.n, Q)
        for q in range(Q):
            col = np.ascontiguousarray(Gc2[:, q])
            if not col.any():
                continue
            if col.all():  # every successor counts: the pair's out-degree, no gather
                out[:, q] = self.post_len
                continue
            out[nonempty, q] = np.add.reduceat(col[s.succ], idx, dtype=np.int32)
        return out.reshape(-1)

    def c_count_in(self, Gd: np.ndarray) -> np.ndarray:
        """Successors of every controller vertex inside ``Gd``."""
        n, m, Q = self.n, self.m, self.Q
        Gd3 = Gd.reshape(n, m, Q)
        out = np.zeros((n, Q), dtype=np.int32)
        xs = np.arange(n)[:, None]
        us = np.arange(m)[None, :]
        for p in range(Q):
            out[:, p] = Gd3[xs, us, self.after[:, p][:, None]].sum(axis=1)
        return out.reshape(-1)

    # ------------------------------------------------------ predecessors
    def d_preds(self, c: np.ndarray) -> Iterator[np.ndarray]:
        """Disturbance predecessors ``(pair, q)`` of the controller vertices ``(x', q)``: the
        pairs with ``x'`` among their successors (the system's reverse CSR), same ``q``."""
        if not len(c):
            return
        s = self.system
        deg = s.in_degree
        x = c // self.Q
        weight = deg[x]
        for part in chunks_by_weight(c, weight):
            xp, q = np.divmod(part, self.Q)
            lens = deg[xp]
            out = s.predecessors(xp)
            out *= self.Q
            out += np.repeat(q, lens)
            yield out

    def c_preds(self, d: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Controller predecessors ``(x, p)`` of the disturbance vertices ``(x·m + u, q)``:
        the ``p`` with ``δ(p, L(x)) = q``."""
        if not len(d):
            return
        for part in chunks_by_weight(d, np.full(len(d), self.Q, dtype=np.int64)):
            pair, q = part // self.Q, part % self.Q
            x = pair // self.m
            key = q * self.nl + self.pa.letter_of_state[x]
            row, pos = expand_ranges(self.inv_ptr[key], self.inv_ptr[key + 1])
            yield x[row] * self.Q + self.inv_p[pos], part[row]

    def c_some_succ_in(self, c: np.ndarray, Gd: np.ndarray) -> np.ndarray:
        """For each controller vertex of ``c``: the successor in ``Gd`` with the smallest input, -1 if none."""
        n, m, Q = self.n, self.m, self.Q
        Gd3 = Gd.reshape(n, m, Q)
        out = np.full(len(c), -1, dtype=np.int64)
        step = max(CHUNK // max(m, 1), 1)
        for lo in range(0, len(c), step):
            part = c[lo : lo + step]
            x, p = part // Q, part % Q
            q = self.after[x, p]
            block = Gd3[x[:, None], np.arange(m)[None, :], q[:, None]]
            has = block.any(axis=1)
            u = block.argmax(axis=1)
            out[lo : lo + step] = np.where(has, (x * m + u) * Q + q, -1)
        return out

    # --------------------------------------------------------- the game
    def start_vertices(self) -> np.ndarray:
        """``(x0, q0)`` for every state ``x0``."""
        return np.arange(self.n, dtype=np.int64) * self.Q + self.pa.initial

    def reachable(self) -> tuple[np.ndarray, np.ndarray]:
        """The vertices reachable from every start vertex (a subgame closed under successors)."""
        s, n, m, Q = self.system, self.n, self.m, self.Q
        Rc = np.zeros(self.nc, dtype=bool)
        Rd = np.zeros(self.nd, dtype=bool)
        fc = self.start_vertices()
        Rc[fc] = True
        fd = np.zeros(0, np.int64)
        adm = s.admissible
        while len(fc) or len(fd):
            new_d = []
            for part in chunks_by_weight(fc, np.full(len(fc), max(m, 1), dtype=np.int64)):
                x, p = part // Q, part % Q
                q = self.after[x, p]
                ok = adm[x]  # (len, m)
                rows, us = np.nonzero(ok)
                d = (x[rows] * m + us) * Q + q[rows]
                d = np.unique(d[~Rd[d]])
                Rd[d] = True
                new_d.append(d)
            new_c = []
            if len(fd):
                pair = fd // Q
                for part in chunks_by_weight(fd, self.post_len[pair]):
                    pr, q = part // Q, part % Q
                    row, pos = expand_ranges(s.indptr[pr], s.indptr[pr + 1])
                    c = s.succ[pos].astype(np.int64) * Q + q[row]
                    c = np.unique(c[~Rc[c]])
                    Rc[c] = True
                    new_c.append(c)
            fd = np.concatenate(new_d) if new_d else np.zeros(0, np.int64)
            fc = np.concatenate(new_c) if new_c else np.zeros(0, np.int64)
        return Rc, Rd

    def n_edges(self, Gc: np.ndarray, Gd: np.ndarray) -> int:
        """Edges of the subgame's vertices (counted from the system, never listed)."""
        Gc2, Gd2 = Gc.reshape(self.n, self.Q), Gd.reshape(-1, self.Q)
        nc_edges = sum(int(self.n_adm[Gc2[:, q]].sum()) for q in range(self.Q))
        nd_edges = sum(int(self.post_len[Gd2[:, q]].sum()) for q in range(self.Q))
        return nc_edges + nd_edges

    def input_of(self, d: np.ndarray) -> np.ndarray:
        """The input ``u`` of disturbance vertices ``(x·m + u)·Q + q``."""
        return (d // self.Q) % max(self.m, 1)

    def to_explicit(self):
        """The same game as an :class:`~tltcheck.exact.parity.ExplicitArena` (for tests; small games)."""
        from .parity import ExplicitArena

        s, n, m, Q = self.system, self.n, self.m, self.Q
        xs, ps = np.divmod(np.arange(self.nc, dtype=np.int64), Q)
        rows, us = np.nonzero(s.admissible[xs])
        c_src = rows
        c_dst = (xs[rows] * m + us) * Q + self.after[xs[rows], ps[rows]]
        pairs = np.repeat(np.arange(s.n_pairs, dtype=np.int64), self.post_len)
        d_src = (pairs[:, None] * Q + np.arange(Q)[None, :]).reshape(-1)
        d_dst = (s.succ.astype(np.int64)[:, None] * Q + np.arange(Q)[None, :]).reshape(-1)
        return ExplicitArena.from_edges(self.nc, self.nd, c_src, c_dst, d_src, d_dst, self.priority)


class LayerArena:
    """One automaton state ``q`` of a :class:`ProductArena`, as an arena of its own.

    Controller vertex ``x`` is the product's ``(x, q)``, disturbance vertex
    ``p = x·m + u`` is ``(p, q)``: disturbance moves never change the
    automaton state, so the layer's disturbance edges are the system's own
    (``Post``), with no index arithmetic. A controller vertex whose move
    leaves the layer (``δ(q, L(x)) ≠ q``, an *exit*) has no move here; the
    caller decides it. Used by :func:`tltcheck.exact.layered.solve_by_components`
    for automaton components of one state.
    """

    #: Push the missing states' incoming transitions when they are fewer than
    #: this fraction of all transitions; otherwise one pass over all of them.
    PUSH_FRACTION = 4

    def __init__(self, product: ProductArena, q: int):
        s = product.system
        self.product, self.q = product, int(q)
        self.system, self.m = s, product.m
        self.nc, self.nd = product.n, s.n_pairs
        self.priority = product.priority.reshape(product.n, product.Q)[:, self.q].copy()
        self.internal = product.after[:, self.q] == self.q
        self.post_len = product.post_len

    def d_count_in(self, Gc: np.ndarray) -> np.ndarray:
        """Successors of every pair inside ``Gc``: the out-degree where ``Gc`` is
        everything, else the out-degree minus the successors outside ``Gc`` pushed
        along the reverse CSR when that is cheaper than one pass over all transitions."""
        s = self.system
        out = self.post_len.astype(np.int32)
        missing = np.flatnonzero(~Gc)
        if not len(missing):
            return out
        lens = s.in_degree[missing]
        if int(lens.sum()) * self.PUSH_FRACTION < s.n_transitions:
            for part in chunks_by_weight(missing, lens):
                pairs = s.predecessors(part)
                vals, k = np.unique(pairs, return_counts=True)
                out[vals] -= k.astype(np.int32)
            return out
        nonempty = np.flatnonzero(self.post_len)
        out[:] = 0
        if len(nonempty):
            out[nonempty] = np.add.reduceat(Gc[s.succ], s.indptr[nonempty], dtype=np.int32)
        return out

    def all_succ_in(self, pairs: np.ndarray, Gc: np.ndarray) -> np.ndarray:
        """For each pair of ``pairs`` (non-empty ones): are all its successors in ``Gc``?"""
        s = self.system
        out = np.empty(len(pairs), dtype=bool)
        done = 0
        for part in chunks_by_weight(pairs, self.post_len[pairs]):
            lens = self.post_len[part]
            bad = ~Gc[s.succ[expand_positions(s.indptr[part], lens)]]
            out[done : done + len(part)] = np.add.reduceat(bad, np.cumsum(lens) - lens, dtype=np.int32) == 0
            done += len(part)
        return out

    def c_count_in(self, Gd: np.ndarray) -> np.ndarray:
        """Moves of every controller vertex inside ``Gd`` (none for an exit)."""
        out = Gd.reshape(self.nc, self.m).sum(axis=1, dtype=np.int32)
        out[~self.internal] = 0
        return out

    def d_preds(self, c: np.ndarray) -> Iterator[np.ndarray]:
        """The pairs with a successor among the states ``c`` (the reverse CSR)."""
        if not len(c):
            return
        s = self.system
        for part in chunks_by_weight(c, s.in_degree[c]):
            yield s.predecessors(part)

    def c_preds(self, d: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """The state of each pair of ``d``, where its move stays in the layer."""
        if not len(d):
            return
        x = d // max(self.m, 1)
        keep = self.internal[x]
        yield x[keep], d[keep]

    def c_some_succ_in(self, c: np.ndarray, Gd: np.ndarray) -> np.ndarray:
        """For each state of ``c``: its pair in ``Gd`` with the smallest input, -1 if none."""
        m = self.m
        out = np.full(len(c), -1, dtype=np.int64)
        if not m:
            return out
        block = Gd.reshape(self.nc, m)[c] & self.internal[c][:, None]
        has = block.any(axis=1)
        out[has] = c[has] * m + block[has].argmax(axis=1)
        return out
