"""Exact reachability operators on a finite CTS (paper Definitions 6–7, docs/semantics.md §4).

Sets of states are boolean masks. Every operator is a counter (worklist)
algorithm run frontier by frontier on numpy arrays: each transition is
looked at a bounded number of times, so the cost is linear in the number of
transitions, and there is no Python loop over transitions.

Reading of Definition 6. ``R(Ω1, Ω2, k)`` is taken as "the controller can
force a visit to Ω2 *within* k steps, staying in Ω1 before it" (the layers
of the classical attractor). Read literally, with every trajectory hitting Ω2
at exactly step k, the union over k is strictly smaller than the set of
states satisfying ``Ω1 U Ω2`` under nondeterminism (two successors that
reach Ω2 at different times), and docs/semantics.md §6 requires ``root = W`` for
``p U q``; the layered reading is the one that makes that true, so it is
the one implemented (see ``docs/decisions.md``).

Examples
--------
>>> from tltcheck.system import CTS
>>> s = CTS.from_edges(4, 1, [0, 1, 2, 3], [0, 0, 0, 0], [1, 2, 2, 3])
>>> goal = np.array([False, False, True, False])
>>> r = reach(s, np.ones(4, bool), goal)
>>> r.mask.tolist(), r.layer.tolist()
([True, True, True, False], [2, 1, 0, -1])
>>> rci(s, np.array([True, True, False, True])).tolist()
[False, False, False, True]
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..system import CTS

__all__ = ["ReachResult", "good_pairs", "pre", "inputs_into", "reach", "rci", "live", "max_successor_layer"]


def _as_mask(system: CTS, s: np.ndarray) -> np.ndarray:
    s = np.asarray(s, dtype=bool)
    if s.shape != (system.n_states,):
        raise ValueError(f"a state set must be a boolean mask of length {system.n_states}, got shape {s.shape}")
    return s


def good_pairs(system: CTS, target: np.ndarray) -> np.ndarray:
    """Boolean array over pairs ``(x, u)``: ``∅ ≠ Post(x, u) ⊆ target``."""
    target = _as_mask(system, target)
    # successors outside the target, counted per pair by one cumulative sum
    # (no per-transition pair index is needed, which saves a transition-sized array)
    return system.pair_nonempty & (_hits_per_pair(system, ~target) == 0)


def pre(system: CTS, target: np.ndarray) -> np.ndarray:
    """``Pre(Y) = {x : ∃u ∈ U(x), Post(x, u) ⊆ Y}``."""
    return good_pairs(system, target).reshape(system.n_states, system.n_inputs).any(axis=1)


def inputs_into(system: CTS, x: int, target: np.ndarray) -> np.ndarray:
    """Boolean mask over inputs: ``u ∈ U(x)`` and ``Post(x, u) ⊆ target``."""
    m = system.n_inputs
    inputs, succ = system.state_successors(x)
    ok = system.pair_nonempty[x * m : x * m + m].copy()
    if len(succ):
        bad = ~target[succ]
        if bad.any():
            ok[inputs[bad]] = False
    return ok


@dataclass(frozen=True, eq=False)
class ReachResult:
    """The reachable set ``R(Ω1, Ω2)`` with its layer index.

    Attributes
    ----------
    mask : ndarray of bool
        ``R(Ω1, Ω2)``.
    layer : ndarray of int32
        ``k(x) = min{k : x ∈ R(Ω1, Ω2, k)}``, and -1 outside ``mask``.
    """

    mask: np.ndarray
    layer: np.ndarray

    @property
    def depth(self) -> int:
        """The largest layer index (-1 for an empty set)."""
        return int(self.layer.max()) if len(self.layer) else -1

    def within(self, k: int) -> np.ndarray:
        """``R_k``: states that reach Ω2 within ``k`` steps."""
        return (self.layer >= 0) & (self.layer <= k)


def _gather(indptr: np.ndarray, values: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Concatenate ``values[indptr[r]:indptr[r+1]]`` for every ``r`` in ``rows``."""
    starts = indptr[rows]
    lens = indptr[rows + 1] - starts
    total = int(lens.sum())
    if total == 0:
        return values[:0]
    if total >= _LONG_ROWS * len(rows):
        # long rows (a grid abstraction's predecessor lists: hundreds of pairs a cell):
        # one slice a row copies them straight, twice as fast as the index arithmetic below
        ends = (starts + lens).tolist()
        return np.concatenate([values[a:b] for a, b in zip(starts.tolist(), ends)])
    # position i of the output reads values[starts[row(i)] + offset within row]
    offsets = np.repeat(starts - np.concatenate(([0], np.cumsum(lens)[:-1])), lens)
    return values[offsets + np.arange(total)]


#: Mean row length from which :func:`_gather` slices row by row (a Python step a
#: row costs about what index arithmetic costs for 100 entries).
_LONG_ROWS = 128


#: Transitions read at once by the pull step: its temporaries (a boolean and a
#: running count per transition of the block) stay a few MiB whatever the system.
PULL_BLOCK = 1 << 21


def _hits_per_pair(system: CTS, frontier_mask: np.ndarray) -> np.ndarray:
    """For every pair, how many of its successors lie in ``frontier_mask``:
    one sequential pass over all transitions (the *pull* step), block by block
    of about :data:`PULL_BLOCK` transitions (whole pairs), so that no
    transition-sized temporary is made. A system backed by a relation source
    (a grid abstraction) counts from it, without its forward CSR."""
    if system.relation is not None:
        return system.relation.hits_per_pair(frontier_mask)
    indptr, succ = system.indptr, system.succ
    n_pairs = system.n_pairs
    out = np.empty(n_pairs, dtype=np.int32 if system.n_transitions < 2**31 else np.int64)
    a = 0
    while a < n_pairs:
        # whole pairs up to about PULL_BLOCK transitions (at least one pair)
        b = int(np.searchsorted(indptr, indptr[a] + PULL_BLOCK, side="right")) - 1
        b = min(max(b, a + 1), n_pairs)
        lo, hi = int(indptr[a]), int(indptr[b])
        cs = np.zeros(hi - lo + 1, dtype=np.int32)
        np.cumsum(frontier_mask[succ[lo:hi]], out=cs[1:])
        ends = indptr[a:b + 1] - lo
        out[a:b] = cs[ends[1:]] - cs[ends[:-1]]
        a = b
    return out


def _unique(values: np.ndarray, scratch: np.ndarray) -> np.ndarray:
    """Distinct entries of ``values`` in O(len(values)), using ``scratch``
    (an int array indexed by value whose content does not matter)."""
    if len(values) <= 1:
        return values
    pos = np.arange(len(values), dtype=scratch.dtype)
    scratch[values] = pos
    return values[scratch[values] == pos]


class _Frontiers:
    """Choice between pushing a frontier along its incoming transitions and
    pulling over all transitions.

    Pushing costs the frontier's in-degree but scatters at random; pulling is
    one sequential pass. A layer is pulled only when its in-degree is at
    least ``1/PULL_FRACTION`` of all transitions, which can happen in at most
    that many layers (the frontiers are disjoint), so the total stays linear
    in the number of transitions ("direction-optimising" BFS).
    """

    PULL_FRACTION = 8

    #: Reverse entries gathered at once by a push step: its temporaries (a few
    #: 8-byte arrays of this length) stay bounded whatever the frontier.
    PUSH_BLOCK = 1 << 18

    def __init__(self, system: CTS, sources: np.ndarray, full: bool = False):
        self.system = system
        self.sources, self.full = sources, full
        # a factored grid relation generates the lists from its tables instead of
        # storing them (4 bytes an entry), when it is large (docs/abstraction.md)
        rel = system.relation
        self.generated = (rel is not None and callable(getattr(rel, "generates_predecessors", None))
                          and "push_reverse" not in system.__dict__ and "reverse" not in system.__dict__
                          and rel.generates_predecessors())

    def prepare(self) -> None:
        """Build what the pushes read (the index, or the in-degrees of the generated lists)."""
        if self.generated:
            self.system.relation.indegree(self.full)
        else:
            self._index  # noqa: B018

    @cached_property
    def _index(self) -> tuple[np.ndarray, np.ndarray]:
        # built on first use (a fixpoint that is done at once needs none). The push
        # index may list the pairs into the sink under the sink only (enough unless
        # the sink can join a least fixpoint: full), and may leave out the pairs of
        # states that can never count (outside sources)
        s = self.system
        return s.reverse if self.full else s.push_reverse_of(self.sources)

    @property
    def rindptr(self) -> np.ndarray:
        return self._index[0]

    @property
    def rpair(self) -> np.ndarray:
        return self._index[1]

    @cached_property
    def state_scratch(self) -> np.ndarray:
        s = self.system
        return np.empty(s.n_states, dtype=np.int64 if s.n_transitions >= 2**31 else np.int32)

    def degrees(self, frontier: np.ndarray) -> np.ndarray:
        """The length of each frontier state's predecessor list."""
        if self.generated:
            return self.system.relation.indegree(self.full)[frontier]
        return self.rindptr[frontier + 1] - self.rindptr[frontier]

    def gather(self, part: np.ndarray) -> np.ndarray:
        """The predecessor lists of the states of ``part``, concatenated (the generated
        ones in another order than the index's: the fixpoints count them, in any order)."""
        if self.generated:
            return self.system.relation.predecessors_of(part, self.full)
        return _gather(self.rindptr, self.rpair, part)

    def pull(self, frontier: np.ndarray, deg: np.ndarray | None = None) -> bool:
        indeg = int((self.degrees(frontier) if deg is None else deg).sum())
        return indeg * self.PULL_FRACTION >= self.system.n_transitions

    def blocks(self, frontier: np.ndarray, deg: np.ndarray | None = None):
        """The frontier in consecutive pieces of at most :attr:`PUSH_BLOCK`
        reverse entries each (at least one state a piece); ``deg``: :meth:`degrees`
        if already computed."""
        deg = self.degrees(frontier) if deg is None else deg
        total = int(deg.sum())
        if total <= self.PUSH_BLOCK:
            yield frontier
            return
        ends = np.cumsum(deg)
        a = 0
        while a < len(frontier):
            b = int(np.searchsorted(ends, (ends[a - 1] if a else 0) + self.PUSH_BLOCK, side="right"))
            b = max(b, a + 1)
            yield frontier[a:b]
            a = b


def reach(system: CTS, omega1: np.ndarray, omega2: np.ndarray) -> ReachResult:
    """``R(Ω1, Ω2)``: states from which the controller forces a visit to Ω2,
    staying in Ω1 until then, with the layer of each state (Definition 6).

    Layer 0 is Ω2; layer k+1 are the states of Ω1 outside layers ≤ k that
    have an input all of whose successors lie in layers ≤ k. Each pair keeps
    a counter of its successors not yet in the set.
    """
    omega1 = _as_mask(system, omega1)
    omega2 = _as_mask(system, omega2)
    n, m = system.n_states, system.n_inputs
    sink = system.push_sink
    fr = _Frontiers(system, omega1 & ~omega2, full=sink is not None and bool(omega2[sink]))
    inset = omega2.copy()
    layer = np.full(n, -1, dtype=np.int32)
    frontier = np.flatnonzero(omega2)
    if len(frontier):
        fr.prepare()  # the index first: its build is the peak of memory, without the counters
    post_len = system.post_len
    # a counter per pair of its successors not yet in the set (16 bits when they fit)
    remaining = post_len.astype(np.int16 if not len(post_len) or int(post_len.max()) < 2**15 else np.int32)
    del post_len
    layer[frontier] = 0
    # states outside Ω1 can never join; with those in the set they are "blocked"
    blocked = inset | ~omega1
    k = 0
    while len(frontier):
        k += 1
        cand = _next_layer(system, fr, frontier, remaining, blocked)
        blocked[cand] = True
        inset[cand] = True
        layer[cand] = k
        frontier = cand
    return ReachResult(inset, layer)


def _next_layer(system: CTS, fr: "_Frontiers", frontier: np.ndarray, remaining: np.ndarray,
                blocked: np.ndarray) -> np.ndarray:
    """One step of the least fixpoint: the frontier (the last layer, already in the set)
    takes one missing successor from every pair into it (``remaining``, updated in place);
    returns the states not ``blocked`` with a pair that reached zero, the next layer.
    Pushed along the frontier's predecessor lists, or pulled over all transitions when
    those are long (:class:`_Frontiers`)."""
    n, m = system.n_states, system.n_inputs
    deg = fr.degrees(frontier)
    if fr.pull(frontier, deg):
        fmask = np.zeros(n, dtype=bool)
        fmask[frontier] = True
        hits = _hits_per_pair(system, fmask)
        newly = (hits > 0) & (remaining == hits)
        remaining -= hits
        return np.flatnonzero(newly.reshape(n, m).any(axis=1) & ~blocked)
    found = []
    for part in fr.blocks(frontier, deg):
        pairs = fr.gather(part)
        # np.take and np.compress: three times faster than fancy and boolean indexing here
        pairs = np.compress(~np.take(blocked, pairs // m), pairs)
        # distinct pairs and multiplicities by a sort (no pair-sized scratch array)
        hit, cnt = np.unique(pairs, return_counts=True)
        remaining[hit] -= cnt.astype(remaining.dtype)
        # a pair reaches 0 in exactly one piece: its last successor is in that piece
        found.append(hit[remaining[hit] == 0] // m)
    return _unique(np.concatenate(found), fr.state_scratch)


def _counts(values: np.ndarray, scratch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct entries of ``values`` and their multiplicities, in O(len(values)).

    ``scratch`` is an int array indexed by value; its content does not
    matter. Every element is mapped to the position of one representative
    occurrence (the last writer wins), then those positions are counted.
    """
    k = len(values)
    if k == 0:
        return values, np.zeros(0, dtype=np.int32)
    pos = np.arange(k, dtype=scratch.dtype)
    scratch[values] = pos
    c = np.bincount(scratch[values], minlength=k)
    rep = np.flatnonzero(c)
    return values[rep], c[rep].astype(np.int32)


def rci(system: CTS, omega: np.ndarray) -> np.ndarray:
    """``RCI(Ω)``: the largest robust controlled invariant subset of Ω
    (Definition 7): from each of its states some admissible input keeps every
    successor inside it. Each state keeps a counter of its inputs whose
    successors all lie in the current set."""
    omega = _as_mask(system, omega)
    n, m = system.n_states, system.n_inputs
    fr = _Frontiers(system, omega)
    # Ω = every state (Live): every admissible pair stays in Ω, no pass over the transitions needed
    good = system.pair_nonempty.copy() if omega.all() else good_pairs(system, omega)
    n_good = good.reshape(n, m).sum(axis=1).astype(np.int32)
    inset = omega.copy()
    frontier = np.flatnonzero(inset & (n_good == 0))
    while len(frontier):
        inset[frontier] = False
        if fr.pull(frontier):
            fmask = np.zeros(n, dtype=bool)
            fmask[frontier] = True
            lost = good & (_hits_per_pair(system, fmask) > 0)
            good &= ~lost
            n_good -= lost.reshape(n, m).sum(axis=1).astype(np.int32)
            frontier = np.flatnonzero(inset & (n_good == 0) & lost.reshape(n, m).any(axis=1))
        else:
            found = []
            for part in fr.blocks(frontier):
                pairs = fr.gather(part)
                pairs = np.unique(pairs[good[pairs]])  # a sort: no pair-sized scratch array
                good[pairs] = False  # before the next piece: a pair is counted once
                states = pairs // m
                st, cnt = _counts(states, fr.state_scratch)
                n_good[st] -= cnt
                found.append(states[(n_good[states] == 0) & inset[states]])
            frontier = _unique(np.concatenate(found), fr.state_scratch)
    return inset


def live(system: CTS) -> np.ndarray:
    """``Live = RCI(all states)``: the states from which the controller can
    keep the system running forever (docs/semantics.md §4)."""
    return rci(system, np.ones(system.n_states, dtype=bool))


#: Sentinel of :func:`max_successor_layer`: unreachable, and no successor.
UNREACHED = np.iinfo(np.int32).max


def max_successor_layer(system: CTS, layer: np.ndarray) -> np.ndarray:
    """The largest layer among the successors of every pair (states × inputs, int32);
    a pair with an unreachable successor, or with none, gets :data:`UNREACHED`.

    The successors are read a block of whole pairs (about ``PULL_BLOCK``
    transitions) at a time, from the system (a grid abstraction's boxes): no
    transition-sized list or temporary.

    Examples
    --------
    >>> s = CTS.from_edges(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [1, 2, 2, 2])
    >>> max_successor_layer(s, np.array([2, 1, 0], dtype=np.int32)).tolist() == [[1, 0], [0, UNREACHED], [0, UNREACHED]]
    True
    """
    s = system
    out = np.full(s.n_pairs, UNREACHED, dtype=np.int32)
    # layers fit 32 bits; unreachable is the largest int32, as no successor is
    lay32 = np.where(layer < 0, UNREACHED, layer).astype(np.int32)
    post_len = s.post_len
    cum = np.cumsum(post_len, dtype=np.int64)
    a = 0
    while a < s.n_pairs:
        b = int(np.searchsorted(cum, (cum[a - 1] if a else 0) + PULL_BLOCK, side="right"))
        b = min(max(b, a + 1), s.n_pairs)
        nz = np.flatnonzero(post_len[a:b])
        if len(nz):
            lens, succ = s.successors_of(a + nz)
            out[a + nz] = np.maximum.reduceat(lay32[succ], np.cumsum(lens) - lens)
        a = b
    return out.reshape(s.n_states, s.n_inputs)
