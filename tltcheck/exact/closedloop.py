"""The reachable closed loop of a system and a controller (docs/semantics.md §6).

Configurations are pairs ``(x, m)`` of a state and a controller memory. From
``(x, m)``, for every offered ``u`` and every ``x' ∈ Post(x, u)`` there is an
edge to ``(x', update(m, x, u, x'))``. A configuration is *stuck* when the
controller offers nothing, or offers an input with ``Post(x, u) = ∅`` (an
inadmissible input, or one out of range); stuck configurations are not
expanded. Only configurations reachable from the start states are built.

Two constructions, one result:

* :func:`build_closed_loop` — one ``control`` call per configuration and one
  ``update`` call per edge, breadth first; works for every controller;
* :func:`build_closed_loop_bulk` — for controllers with the bulk interface
  (:class:`tltcheck.protocol.BulkController`): memory by memory, the offered
  inputs of every pending state come from one mask, the successors from the
  system's CSR, and ``update`` is called once per class pair.

Both end in the same *canonical* form, so that everything computed from the
closed loop — verdicts, witnesses — is the same whichever built it: the
distinct memories are ordered by their JSON text (:func:`memory_to_json`),
configurations by ``(memory, state)``, and edges by ``(source, target)``
with parallel edges merged into one carrying the smallest input (emptiness
does not depend on inputs, and a witness needs one input per step).

Examples
--------
>>> from tltcheck.system import CTS
>>> from tltcheck.protocol import MaskController
>>> s = CTS.from_edges(2, 2, [0, 0, 1], [0, 1, 0], [1, 1, 0], {"a": [1]})
>>> c = MaskController(np.array([[True, True], [True, False]]))
>>> a, b = build_closed_loop(s, c, [0, 1]), build_closed_loop_bulk(s, c, [0, 1])
>>> a.src.tolist(), a.dst.tolist(), a.inp.tolist(), a.same_as(b)
([0, 1], [1, 0], [0, 0], True)
"""

from __future__ import annotations

import json
from collections import deque
from dataclasses import dataclass
from typing import Any, Hashable, Iterable

import numpy as np

from ..protocol import Controller
from ..system import CTS
from .witness import memory_to_json

__all__ = ["ClosedLoop", "build_closed_loop", "build_closed_loop_bulk"]


@dataclass
class ClosedLoop:
    """The reachable closed loop, in canonical form (see the module notes).

    Attributes
    ----------
    state : ndarray of int, the system state of each configuration
    memory_id : ndarray of int, index into ``memories`` of each configuration's memory
    memories : list, the distinct memories
    src, dst, inp : ndarray of int, edges ``src --inp--> dst``, sorted by ``(src, dst)``
    stuck : dict, configuration -> ``(offered inputs, blocked input or None)``
    start_config : dict, start state -> its configuration
    """

    state: np.ndarray
    memory_id: np.ndarray
    memories: list
    src: np.ndarray
    dst: np.ndarray
    inp: np.ndarray
    stuck: dict[int, tuple[list[int], int | None]]
    start_config: dict[int, int]

    @property
    def n_configs(self) -> int:
        return int(len(self.state))

    @property
    def memory(self) -> list:
        """The memory of every configuration."""
        return [self.memories[k] for k in self.memory_id.tolist()]

    def same_as(self, other: "ClosedLoop") -> bool:
        """The same configurations, memories (by ``==``), edges, stuck records and starts."""
        return (np.array_equal(self.state, other.state) and np.array_equal(self.memory_id, other.memory_id)
                and len(self.memories) == len(other.memories)
                and all(a == b for a, b in zip(self.memories, other.memories))
                and np.array_equal(self.src, other.src) and np.array_equal(self.dst, other.dst)
                and np.array_equal(self.inp, other.inp) and self.stuck == other.stuck
                and self.start_config == other.start_config)


def _memory_order(memories: list, controller: Any) -> np.ndarray:
    """Rank of each distinct memory: by its JSON text, ties by discovery order."""
    keys = [json.dumps(memory_to_json(m, controller), sort_keys=True) for m in memories]
    order = sorted(range(len(memories)), key=lambda i: (keys[i], i))
    rank = np.empty(len(memories), dtype=np.int64)
    rank[order] = np.arange(len(memories))
    return rank


def _merge_edges(src: np.ndarray, dst: np.ndarray, inp: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Edges sorted by ``(src, dst)``, parallel ones merged with their smallest input."""
    if not len(src):
        z = np.zeros(0, np.int64)
        return z, z.copy(), z.copy()
    C = int(max(src.max(), dst.max())) + 1
    m = int(inp.max()) + 1
    if C * C * m < 2**62:
        # one int64 key (src, dst, inp): a plain sort, no index array
        key = np.sort((src * C + dst) * m + inp)
        pair = key // m
        first = np.ones(len(key), dtype=bool)
        first[1:] = pair[1:] != pair[:-1]
        pair = pair[first]
        return pair // C, pair % C, key[first] % m
    order = np.lexsort((inp, dst, src))
    src, dst, inp = src[order], dst[order], inp[order]
    first = np.ones(len(src), dtype=bool)
    first[1:] = (src[1:] != src[:-1]) | (dst[1:] != dst[:-1])
    return src[first], dst[first], inp[first]


def _first_of_each(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct values of a small non-negative ``key`` array, the first position of each,
    and (second result) each entry's index among the distinct values — by a table
    over the key range when it is small, by sorting otherwise."""
    R = int(key.max()) + 1 if len(key) else 0
    if R <= 4 * len(key) + 1024:
        first = np.full(R, -1, dtype=np.int64)
        pos = np.arange(len(key) - 1, -1, -1, dtype=np.int64)
        first[key[::-1]] = pos  # the last write is the first occurrence
        vals = np.flatnonzero(first >= 0)
        index = np.full(R, -1, dtype=np.int64)
        index[vals] = np.arange(len(vals))
        return first[vals], index[key]
    vals, rep, inv = np.unique(key, return_index=True, return_inverse=True)
    return rep, np.asarray(inv).reshape(-1)


def _canonical(controller: Any, state: np.ndarray, mem_of: np.ndarray, memories: list, src: np.ndarray,
               dst: np.ndarray, inp: np.ndarray, stuck: dict, start_config: dict) -> ClosedLoop:
    """Renumber memories and configurations canonically and merge parallel edges."""
    rank = _memory_order(memories, controller)
    C = len(state)
    perm = np.lexsort((state, rank[mem_of])) if C else np.zeros(0, np.int64)
    new_id = np.empty(C, dtype=np.int64)
    new_id[perm] = np.arange(C)
    inv_rank = np.empty(len(memories), dtype=np.int64)
    inv_rank[rank] = np.arange(len(memories))
    s2, d2, i2 = _merge_edges(new_id[src], new_id[dst], inp)
    return ClosedLoop(
        state=state[perm].astype(np.int64), memory_id=rank[mem_of][perm].astype(np.int64),
        memories=[memories[i] for i in inv_rank.tolist()], src=s2, dst=d2, inp=i2,
        stuck={int(new_id[c]): v for c, v in sorted(stuck.items(), key=lambda kv: new_id[kv[0]])},
        start_config={x0: int(new_id[c]) for x0, c in start_config.items()})


def build_closed_loop(system: CTS, controller: Controller, starts: Iterable[int]) -> ClosedLoop:
    """Breadth-first construction, one controller call per configuration and edge.

    Stuck configurations are not expanded: every start that reaches one is
    already a violation, whatever follows.
    """
    index: dict[tuple[int, Hashable], int] = {}
    mem_index: dict[Hashable, int] = {}
    memories: list = []
    states: list[int] = []
    mem_of: list[int] = []
    src: list[int] = []
    dst: list[int] = []
    inp: list[int] = []
    stuck: dict[int, tuple[list[int], int | None]] = {}
    start_config: dict[int, int] = {}
    queue: deque[int] = deque()
    m_in = system.n_inputs

    def config(x: int, m: Hashable) -> int:
        key = (x, m)
        c = index.get(key)
        if c is None:
            c = index[key] = len(states)
            k = mem_index.get(m)
            if k is None:
                k = mem_index[m] = len(memories)
                memories.append(m)
            states.append(x)
            mem_of.append(k)
            queue.append(c)
        return c

    for x0 in starts:
        x0 = int(x0)
        start_config[x0] = config(x0, controller.initial_memory(x0))
    while queue:
        c = queue.popleft()
        x, m = states[c], memories[mem_of[c]]
        offered = [int(u) for u in np.asarray(controller.control(x, m)).ravel().tolist()]
        if not offered:
            stuck[c] = ([], None)
            continue
        blocked = next((u for u in offered if not (0 <= u < m_in) or not system.pair_nonempty[x * m_in + u]), None)
        if blocked is not None:
            stuck[c] = (offered, blocked)
            continue
        for u in offered:
            for y in system.post(x, u).tolist():
                d = config(y, controller.update(m, x, u, y))
                src.append(c)
                dst.append(d)
                inp.append(u)
    arr = lambda v: np.asarray(v, dtype=np.int64)  # noqa: E731
    return _canonical(controller, arr(states), arr(mem_of), memories, arr(src), arr(dst), arr(inp), stuck, start_config)


#: Transitions expanded at once by the bulk build (whole states): its per-edge
#: temporaries stay a few tens of MiB whatever the size of a frontier.
BULK_BLOCK = 1 << 22


def _uint_for(bound: int) -> type:
    """The smallest unsigned dtype holding ``0..bound-1`` (inputs: usually 8 bits)."""
    for t in (np.uint8, np.uint16, np.uint32):
        if bound <= np.iinfo(t).max + 1:
            return t
    return np.int64


def _bits(v: int) -> int:
    """Bits to hold ``0..v-1`` (at least one)."""
    return max(int(v - 1).bit_length(), 1)


def _dedupe_sorted(ls: np.ndarray, xp: np.ndarray, ue: np.ndarray, n_local: int, n: int,
                   m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Edges ``(ls, xp, ue)`` sorted by ``(ls, xp)``, one per ``(ls, xp)`` with its smallest input."""
    bl, bx, bu = _bits(n_local), _bits(n), _bits(m)
    if bl + bx + bu <= 63:
        # one key packed with shifts (a plain sort; no index array, no division), in 32
        # bits when it fits (the bulk build cuts its blocks so that it does: a faster sort)
        kt = np.uint32 if bl + bx + bu <= 32 else np.int64
        key = (ls.astype(kt) << kt(bx + bu)) | (xp.astype(kt) << kt(bu)) | ue.astype(kt)
        key.sort()
        pair = key >> kt(bu)
        head = np.ones(len(key), dtype=bool)
        np.not_equal(pair[1:], pair[:-1], out=head[1:])
        key = key[head]
        return key >> kt(bx + bu), (key >> kt(bu)) & kt((1 << bx) - 1), key & kt((1 << bu) - 1)
    order = np.lexsort((ue, xp, ls))
    ls, xp, ue = ls[order], xp[order], ue[order]
    head = np.ones(len(ls), dtype=bool)
    head[1:] = (ls[1:] != ls[:-1]) | (xp[1:] != xp[:-1])
    return ls[head], xp[head], ue[head]


def build_closed_loop_bulk(system: CTS, controller: Any, starts: Iterable[int]) -> ClosedLoop:
    """The same closed loop, memory by memory with array operations.

    For one memory ``m``, the pending states (reached with ``m``, not yet
    expanded) are expanded at once: their offered inputs are rows of
    ``controller.offered_mask(m)``, stuck ones are set aside, the
    successors of the rest come from the system's CSR, and the next memory
    of every edge is looked up by its class pair (``update_classes``),
    calling ``update`` once per class pair. No Python loop runs over
    configurations or edges, only over memories, their frontiers and blocks
    of about :data:`BULK_BLOCK` transitions.

    Parallel edges (several offered inputs to one successor) are merged in
    the block that expands their state, so the result is built directly in
    the canonical form: no edge is stored twice, and the final order is a
    permutation of whole per-configuration runs.
    """
    n, m_in = system.n_states, system.n_inputs
    adm = system.admissible
    # successors block by block from the system (a grid abstraction's boxes: no forward list)
    post_len = system.post_len
    u_t = _uint_for(max(m_in, 1))
    # states per block, so that a block's merge key (local state, successor, input) fits 32 bits
    state_cap = 1 << (32 - _bits(n) - _bits(m_in)) if _bits(n) + _bits(m_in) <= 24 else None
    mem_index: dict[Hashable, int] = {}
    memories: list = []
    reached: list[np.ndarray] = []
    done: list[np.ndarray] = []
    offered_of: dict[int, np.ndarray] = {}
    classes_of: dict[int, tuple[np.ndarray, np.ndarray, int]] = {}
    pending: set[int] = set()

    def mem_id(m: Hashable) -> int:
        k = mem_index.get(m)
        if k is None:
            k = mem_index[m] = len(memories)
            memories.append(m)
            reached.append(np.zeros(n, dtype=bool))
            done.append(np.zeros(n, dtype=bool))
        return k

    starts = np.asarray(list(starts) if not isinstance(starts, np.ndarray) else starts, dtype=np.int64)
    classes = getattr(controller, "initial_classes", None)
    cls = np.asarray(classes(), dtype=np.int64).reshape(n) if callable(classes) else None
    if cls is not None and len(starts):
        # initial_memory depends only on the class of the start: one call per class
        rep, inv = _first_of_each(cls[starts])
        ks = np.array([mem_id(controller.initial_memory(int(starts[i]))) for i in rep.tolist()], dtype=np.int64)[inv]
    else:
        ks = np.array([mem_id(controller.initial_memory(int(x0))) for x0 in starts.tolist()], dtype=np.int64)
    for k in np.unique(ks).tolist():
        reached[k][starts[ks == k]] = True
        pending.add(k)
    start_mem = dict(zip(starts.tolist(), ks.tolist()))
    stuck_k: list[int] = []
    stuck_x: list[int] = []
    stuck_v: list[tuple[list[int], int | None]] = []
    # per block: (memory, source states, successors, inputs, next memory: an int or one per edge)
    parts: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, Any]] = []
    while pending:
        k = min(pending)  # deterministic order (the result does not depend on it)
        pending.discard(k)
        F = np.flatnonzero(reached[k] & ~done[k])
        if not len(F):
            continue
        done[k][F] = True
        mem = memories[k]
        M = offered_of.get(k)
        if M is None:
            M = offered_of[k] = np.asarray(controller.offered_mask(mem), dtype=bool).reshape(n, -1)
        off = M[F]
        width = off.shape[1]
        extra = off[:, m_in:].any(axis=1) if width > m_in else np.zeros(len(F), dtype=bool)
        off = off[:, :m_in] if width >= m_in else np.pad(off, ((0, 0), (0, m_in - width)))
        bad_in = off & ~adm[F]
        is_stuck = ~(off.any(axis=1) | extra) | extra | bad_in.any(axis=1)
        nothing = ~(off.any(axis=1) | extra)
        empty_rows = F[nothing]
        stuck_k.extend([k] * len(empty_rows))
        stuck_x.extend(empty_rows.tolist())
        stuck_v.extend([([], None)] * len(empty_rows))
        for i in np.flatnonzero(is_stuck & ~nothing).tolist():
            row = np.flatnonzero(M[F[i]]).tolist()
            blocked = next((u for u in row if u >= m_in or not adm[F[i], u]), None)
            stuck_k.append(k)
            stuck_x.append(int(F[i]))
            stuck_v.append((row, blocked))
        live = F[~is_stuck]
        if not len(live):
            continue
        offl = off[~is_stuck]
        n_off = offl.sum(axis=1)  # >= 1: a live state offers something admissible
        rows, us = np.nonzero(offl)  # row-major: the pairs of each state together, inputs increasing
        pair = live[rows] * m_in + us
        lens = post_len[pair].astype(np.int64)
        first_pair = np.zeros(len(live) + 1, dtype=np.int64)
        np.cumsum(n_off, out=first_pair[1:])
        deg = np.add.reduceat(lens, first_pair[:-1])  # transitions of each live state
        cum = np.cumsum(deg)
        cl = classes_of.get(k)
        if cl is None:
            by_state, by_next = controller.update_classes(mem)
            by_state = np.asarray(by_state, dtype=np.int64).reshape(n)
            by_next = np.asarray(by_next, dtype=np.int64).reshape(n)
            cl = classes_of[k] = (by_state, by_next, int(by_next.max()) + 1 if n else 1)
        by_state, by_next, T = cl
        a = 0
        while a < len(live):
            # whole states, up to about BULK_BLOCK transitions (at least one state)
            b = int(np.searchsorted(cum, (cum[a - 1] if a else 0) + BULK_BLOCK, side="right"))
            b = min(max(b, a + 1), len(live))
            if state_cap is not None:
                b = min(b, a + state_cap)
            S = live[a:b]
            pa, pb = int(first_pair[a]), int(first_pair[b])
            ln = lens[pa:pb]
            xp = system.successors_of(pair[pa:pb])[1]
            x_t = xp.dtype
            ls = np.repeat(np.arange(b - a, dtype=np.int32), deg[a:b])  # local source state of each edge
            ue = np.repeat(us[pa:pb].astype(u_t), ln)
            if T == 1:
                # the next memory depends on the state left only: one lookup per state, its first edge
                rep, inv = _first_of_each(by_state[S])
                first_edge = np.cumsum(deg[a:b]) - deg[a:b]
                reps = [(int(S[i]), int(ue[first_edge[i]]), int(xp[first_edge[i]])) for i in rep.tolist()]
            multi = n_off[a:b] > 1
            if multi.any():
                # parallel edges only at states that offer several inputs: merge them there
                em = multi[ls]
                if em.all():
                    ls, xp, ue = _dedupe_sorted(ls, xp, ue, b - a, n, m_in)
                else:
                    ml, mx, mu = _dedupe_sorted(ls[em], xp[em], ue[em], b - a, n, m_in)
                    keep = ~em
                    ls = np.concatenate([ls[keep], ml.astype(np.int32)])
                    xp = np.concatenate([xp[keep], mx.astype(xp.dtype)])
                    ue = np.concatenate([ue[keep], mu.astype(u_t)])
                ls, xp, ue = ls.astype(np.int32), xp.astype(x_t), ue.astype(u_t)
            if T == 1:
                nxt = np.array([mem_id(controller.update(mem, x, u, y)) for x, u, y in reps], dtype=np.int64)
                nk: Any = int(nxt[0]) if len(nxt) == 1 else nxt[inv][ls]
            else:
                key = by_state[S[ls]] * T + by_next[xp]
                rep, inv = _first_of_each(key)
                nxt = np.array([mem_id(controller.update(mem, int(S[ls[e]]), int(ue[e]), int(xp[e])))
                                for e in rep.tolist()], dtype=np.int64)
                nk = int(nxt[0]) if len(nxt) == 1 else nxt[inv]
            # the block's edges come in one run per source state: kept as runs, not per edge
            cut = np.flatnonzero(ls[1:] != ls[:-1]) + 1
            run_first = np.concatenate([[0], cut]) if len(ls) else np.zeros(0, np.int64)
            run_x = S[ls[run_first]].astype(np.int32)
            run_len = np.diff(np.concatenate([run_first, [len(ls)]]))
            del ls
            if isinstance(nk, int):
                targets = [(nk, xp)]
            else:
                nk = nk.astype(np.int32)
                targets = [(j, xp[nk == j]) for j in np.unique(nk).tolist()]
            for j, tgt in targets:
                fresh = tgt[~reached[j][tgt]]
                if len(fresh):
                    reached[j][fresh] = True
                    pending.add(j)
            parts.append((k, run_x, run_len, xp.astype(np.int32), ue, nk))
            a = b
    return _assemble(controller, n, memories, reached, parts, list(zip(stuck_k, stuck_x, stuck_v)), start_mem)


def _assemble(controller: Any, n: int, memories: list, reached: list[np.ndarray], parts: list, stuck: list,
              start_mem: dict[int, int]) -> ClosedLoop:
    """The canonical :class:`ClosedLoop` of the bulk build's parts.

    Configurations are numbered in the canonical order directly (memories by
    rank, then states: no sort of configurations); every configuration's
    edges are one run, sorted by successor, written straight to its place
    (after the out-degrees of the configurations before it), unless a run's
    next memories do not follow the successors' order (then one sort)."""
    K = len(memories)
    rank = _memory_order(memories, controller)
    by_rank = np.empty(K, dtype=np.int64)
    by_rank[rank] = np.arange(K)
    counts = np.array([int(r.sum()) for r in reached], dtype=np.int64)
    C = int(counts.sum())
    id_t = np.int32 if C < 2**31 else np.int64
    offset = np.zeros(K, dtype=np.int64)
    offset[by_rank] = np.concatenate([[0], np.cumsum(counts[by_rank])[:-1]]) if K else np.zeros(0, np.int64)
    id_of = np.zeros((K, n), dtype=id_t)
    for k in range(K):
        np.cumsum(reached[k], out=id_of[k])
        id_of[k] += offset[k] - 1
    state = np.concatenate([np.flatnonzero(reached[k]) for k in by_rank.tolist()]) if K else np.zeros(0, np.int64)
    memory_id = np.repeat(np.arange(K, dtype=np.int64), counts[by_rank])
    # every configuration's edges are one run (it is expanded once): its canonical place
    # is the sum of the out-degrees of the configurations before it
    deg = np.zeros(C, dtype=np.int64)
    for k, run_x, run_len, _, _, _ in parts:
        deg[id_of[k][run_x]] = run_len
    start_of = np.zeros(C + 1, dtype=np.int64)
    np.cumsum(deg, out=start_of[1:])
    E = int(start_of[-1])
    dst = np.empty(E, dtype=id_t)
    inp = np.empty(E, dtype=parts[0][4].dtype if parts else np.uint8)
    parts.reverse()
    while parts:
        k, run_x, run_len, xp, ue, nk = parts.pop()  # freed as they are placed
        first = np.cumsum(run_len) - run_len
        pos = np.repeat(start_of[id_of[k][run_x]] - first, run_len) + np.arange(len(xp), dtype=np.int64)
        dst[pos] = id_of[nk][xp] if isinstance(nk, int) else id_of[nk, xp]
        inp[pos] = ue
        del pos
    src = np.repeat(np.arange(C, dtype=id_t), deg)
    del deg, start_of
    if E:
        unsorted = (dst[1:] <= dst[:-1]) & (src[1:] == src[:-1])
        if unsorted.any():
            order = np.lexsort((dst, src))
            src, dst, inp = src[order], dst[order], inp[order]
    stuck_d = {int(id_of[k, x]): v for k, x, v in stuck}
    return ClosedLoop(
        state=state.astype(np.int64), memory_id=memory_id, memories=[memories[k] for k in by_rank.tolist()],
        src=src, dst=dst, inp=inp, stuck=dict(sorted(stuck_d.items())),
        start_config=_start_configs(id_of, start_mem))


def _start_configs(id_of: np.ndarray, start_mem: dict[int, int]) -> dict[int, int]:
    """Start state -> its configuration, looked up at once."""
    xs = np.fromiter(start_mem.keys(), dtype=np.int64, count=len(start_mem))
    ks = np.fromiter(start_mem.values(), dtype=np.int64, count=len(start_mem))
    return dict(zip(xs.tolist(), id_of[ks, xs].tolist()))
