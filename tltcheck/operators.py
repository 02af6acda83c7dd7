"""Exact reachability operators on a finite CTS (paper Definitions 6–7, DESIGN §4).

Sets of states are boolean masks. Every operator is a counter (worklist)
algorithm run frontier by frontier on numpy arrays: each transition is
looked at a bounded number of times, so the cost is linear in the number of
transitions, and there is no Python loop over transitions.

Reading of Definition 6. ``R(Ω1, Ω2, k)`` is taken as "the controller can
force a visit to Ω2 *within* k steps, staying in Ω1 before it" (the layers
of the classical attractor). Read literally, with every trajectory hitting Ω2
at exactly step k, the union over k is strictly smaller than the set of
states satisfying ``Ω1 U Ω2`` under nondeterminism (two successors that
reach Ω2 at different times), and DESIGN §6 requires ``root = W`` for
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

import numpy as np

from .system import CTS

__all__ = ["ReachResult", "good_pairs", "pre", "inputs_into", "reach", "rci", "live"]


def _as_mask(system: CTS, s: np.ndarray) -> np.ndarray:
    s = np.asarray(s, dtype=bool)
    if s.shape != (system.n_states,):
        raise ValueError(f"a state set must be a boolean mask of length {system.n_states}, got shape {s.shape}")
    return s


def good_pairs(system: CTS, target: np.ndarray) -> np.ndarray:
    """Boolean array over pairs ``(x, u)``: ``∅ ≠ Post(x, u) ⊆ target``."""
    target = _as_mask(system, target)
    outside = np.bincount(system.pair_of_edge[~target[system.succ]], minlength=system.n_pairs)
    return system.pair_nonempty & (outside == 0)


def pre(system: CTS, target: np.ndarray) -> np.ndarray:
    """``Pre(Y) = {x : ∃u ∈ U(x), Post(x, u) ⊆ Y}``."""
    return good_pairs(system, target).reshape(system.n_states, system.n_inputs).any(axis=1)


def inputs_into(system: CTS, x: int, target: np.ndarray) -> np.ndarray:
    """Boolean mask over inputs: ``u ∈ U(x)`` and ``Post(x, u) ⊆ target``."""
    m = system.n_inputs
    lo, hi = system.indptr[x * m], system.indptr[x * m + m]
    ok = system.pair_nonempty[x * m : x * m + m].copy()
    if hi > lo:
        bad = ~target[system.succ[lo:hi]]
        if bad.any():
            local = (system.pair_of_edge[lo:hi] - x * m)[bad]
            ok[local] = False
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
    # position i of the output reads values[starts[row(i)] + offset within row]
    offsets = np.repeat(starts - np.concatenate(([0], np.cumsum(lens)[:-1])), lens)
    return values[offsets + np.arange(total)]


def _count_hits(pairs: np.ndarray, n_pairs: int) -> tuple[np.ndarray, np.ndarray]:
    """Distinct pairs among ``pairs`` and how often each occurs.

    A dense ``bincount`` costs O(n_pairs); a sort costs O(k log k). Choosing
    by size keeps the whole fixpoint linear in the transitions even when it
    runs for many thin layers.
    """
    if len(pairs) * 8 >= n_pairs:
        counts = np.bincount(pairs, minlength=n_pairs)
        hit = np.flatnonzero(counts)
        return hit, counts[hit]
    return np.unique(pairs, return_counts=True)


def _distinct(states: np.ndarray, mark: np.ndarray) -> np.ndarray:
    """Distinct entries of ``states`` whose ``mark`` is False; sets their mark."""
    if len(states) == 0:
        return states
    states = states[~mark[states]]
    states = np.unique(states)
    mark[states] = True
    return states


def reach(system: CTS, omega1: np.ndarray, omega2: np.ndarray) -> ReachResult:
    """``R(Ω1, Ω2)``: states from which the controller forces a visit to Ω2,
    staying in Ω1 until then, with the layer of each state (Definition 6).

    Layer 0 is Ω2; layer k+1 are the states of Ω1 outside layers ≤ k that
    have an input all of whose successors lie in layers ≤ k.
    """
    omega1 = _as_mask(system, omega1)
    omega2 = _as_mask(system, omega2)
    n, m = system.n_states, system.n_inputs
    rindptr, rpair = system.reverse
    remaining = np.diff(system.indptr).astype(np.int32)  # successors not yet in the set
    inset = omega2.copy()
    layer = np.full(n, -1, dtype=np.int32)
    frontier = np.flatnonzero(omega2)
    layer[frontier] = 0
    # states outside Ω1 can never join: mark them so they are filtered out cheaply
    blocked = inset | ~omega1
    k = 0
    while len(frontier):
        pairs = _gather(rindptr, rpair, frontier)
        hit, cnt = _count_hits(pairs, system.n_pairs)
        remaining[hit] -= cnt.astype(np.int32)
        done = hit[remaining[hit] == 0]
        k += 1
        frontier = _distinct(done // m if m else done, blocked)
        inset[frontier] = True
        layer[frontier] = k
    return ReachResult(inset, layer)


def rci(system: CTS, omega: np.ndarray) -> np.ndarray:
    """``RCI(Ω)``: the largest robust controlled invariant subset of Ω
    (Definition 7): from each of its states some admissible input keeps every
    successor inside it."""
    omega = _as_mask(system, omega)
    n, m = system.n_states, system.n_inputs
    rindptr, rpair = system.reverse
    good = good_pairs(system, omega)
    n_good = good.reshape(n, m).sum(axis=1).astype(np.int32)
    inset = omega.copy()
    frontier = np.flatnonzero(inset & (n_good == 0))
    while len(frontier):
        inset[frontier] = False
        pairs = _gather(rindptr, rpair, frontier)
        pairs = pairs[good[pairs]]
        if len(pairs) == 0:
            break
        pairs = np.unique(pairs) if len(pairs) * 8 < system.n_pairs else np.flatnonzero(np.bincount(pairs, minlength=system.n_pairs))
        good[pairs] = False
        states, cnt = _count_hits(pairs // m, n)
        n_good[states] -= cnt.astype(np.int32)
        states = states[(n_good[states] == 0) & inset[states]]
        frontier = states
    return inset


def live(system: CTS) -> np.ndarray:
    """``Live = RCI(all states)``: the states from which the controller can
    keep the system running forever (DESIGN §4)."""
    return rci(system, np.ones(system.n_states, dtype=bool))
