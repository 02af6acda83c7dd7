"""Exact closed-loop checking with replayable witnesses (docs/semantics.md §6).

Given a system, an LTL formula ``φ`` and any controller of the
:mod:`~tltcheck.protocol` (initial memory, set-valued control map, memory
update), :func:`check_closed_loop` decides *exactly*, for every start state,
whether every path of the closed loop satisfies ``φ`` and none gets stuck.

How it decides
--------------
1. **Closed loop.** Configurations are pairs ``(x, m)``. From ``(x, m)``, for
   every offered ``u`` and every ``x' ∈ Post(x, u)`` there is an edge to
   ``(x', update(m, x, u, x'))``. A configuration is *stuck* when the
   controller offers nothing, or offers an input with ``Post(x, u) = ∅``
   (an inadmissible input, or one out of range). Only configurations
   reachable from the start states are built (:mod:`tltcheck.exact.closedloop`):
   memory by memory with array operations for a controller with the bulk
   interface (:class:`tltcheck.protocol.BulkController`), one call per
   configuration otherwise; both give the same canonical closed loop.
2. **Automaton.** Spot translates ``!φ`` into a transition-based generalised
   Büchi automaton (nondeterminism is fine: we only ask for emptiness).
3. **Product.** Node ``(c, q)`` means "at configuration ``c``, the automaton
   in ``q`` has not yet read ``L(x_c)``"; so the product's start node for
   ``x0`` is ``((x0, m0), q_init)`` and the first letter read is ``L(x0)``
   (docs/semantics.md §1). Each automaton edge is evaluated once per *distinct* label
   of the system, not once per transition.
4. **Emptiness.** Strongly connected components of the explicit product
   (``scipy.sparse.csgraph``); an SCC is accepting when it has an internal
   edge and its internal edges carry every acceptance mark. A start state is
   *certified* iff its configuration reaches no stuck configuration and its
   product node reaches no accepting SCC. The emptiness check is ours (so we
   can answer every start at once and extract witnesses); the tests
   cross-check it against Spot's own ``product`` + ``is_empty`` and against
   a brute force that does not use Spot at all.

Witnesses
---------
For every start that is not certified, a :class:`Witness`: either a finite
path to a stuck configuration (``kind="stuck"``; preferred when one is
reachable, since it is the shorter and simpler certificate) or a lasso
``prefix · cycle^ω`` (``kind="lasso"``) whose word Spot accepts for ``!φ``.
Steps are ``{"state", "input", "memory", "label"}``; memories go through
:func:`memory_to_json`. :meth:`CheckResult.witness_record` makes a
self-contained file (system inline, formula, controller description) that
:func:`replay_witness` re-walks independently of this checker.

Examples
--------
>>> from tltcheck.system import CTS
>>> from tltcheck.protocol import MaskController
>>> import numpy as np
>>> s = CTS.from_edges(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [0, 1, 2, 2], {"a": [2]})
>>> always0 = MaskController(np.array([[True, False], [True, False], [True, False]]))
>>> r = check_closed_loop(s, "F a", always0)
>>> r.certified_states, [(w.initial, w.kind, w.cycle_states) for w in r.witnesses]
([1, 2], [(0, 'lasso', [0])])
>>> replay_witness(r.witness_record(0), controller=always0).ok
True
"""

from __future__ import annotations

import functools
import json
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import numpy as np
import spot
import buddy  # noqa: E402  (spot must be imported first: it ships buddy)
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from .. import arguments as A
from ..errors import InvalidArgument
from ..logic import canonical_text, parse
from ..protocol import Controller, is_bulk
from ..records import to_jsonable
from ..system import CTS
from .closedloop import ClosedLoop, build_closed_loop, build_closed_loop_bulk
from .witness import (GAME_KINDS, TREE_KINDS, WITNESS_FORMAT, ReplayResult, Witness, describe_controller,
                      lasso_word_violates, memory_to_json, no_controller, replay_witness)

__all__ = [
    "WITNESS_FORMAT",
    "CLOSED_LOOP_BUILDS",
    "CheckResult",
    "ClosedLoop",
    "ReplayResult",
    "Witness",
    "build_closed_loop",
    "build_closed_loop_bulk",
    "check_closed_loop",
    "no_controller",
    "describe_controller",
    "lasso_word_violates",
    "memory_to_json",
    "replay_witness",
    "TREE_KINDS",
    "GAME_KINDS",
]

#: How :func:`check_closed_loop` builds the closed loop.
CLOSED_LOOP_BUILDS = ("auto", "bulk", "per-configuration")


# ------------------------------------------------------------------ automaton
@functools.lru_cache(maxsize=32)
def _negated_automaton(formula: spot.formula) -> spot.twa_graph:
    """Spot's automaton of ``!formula`` (only read: a check of every until variant and selection of
    one formula translates it once; a campaign's case process empties the table after each case)."""
    aut = spot.translate(spot.formula.Not(formula), "GeneralizedBuchi", "small", "high")
    if not aut.is_existential() or not (aut.acc().is_generalized_buchi() or aut.acc().is_t() or aut.acc().is_f()):
        raise AssertionError(f"Spot returned an automaton with acceptance {aut.acc()} for !({formula})")
    return aut


def _letter(aut: spot.twa_graph, system: CTS, row: np.ndarray) -> Any:
    """The minterm (over the automaton's propositions) of one label row."""
    d = aut.get_dict()
    b = buddy.bddtrue
    for a in aut.ap():
        v = d.varnum(a)
        b = buddy.bdd_and(b, buddy.bdd_ithvar(v) if row[system.ap_index(a.ap_name())] else buddy.bdd_nithvar(v))
    return b


def _marks(acc: Any) -> int:
    return sum(1 << int(i) for i in acc.sets())


# ---------------------------------------------------------------- the result
@dataclass
class CheckResult:
    """Verdict of :func:`check_closed_loop`: a record, never an exception.

    Attributes
    ----------
    certified : ndarray of bool over states (False outside the checked starts)
    checked : ndarray of bool over states, the start states that were checked
    witnesses : list of Witness, one per checked start that is not certified
    stats : dict, sizes and the time of each stage
    """

    system: CTS
    formula: spot.formula
    controller: dict
    certified: np.ndarray
    checked: np.ndarray
    witnesses: list[Witness]
    stats: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        c = self.controller
        how = " ".join(f"{k}={c[k]}" for k in ("until", "selection") if k in c)
        n = len(self.witnesses)
        return (f"CheckResult({canonical_text(self.formula)!r}, {c.get('kind', 'controller')}{' ' + how if how else ''}: "
                f"certified {int(self.certified.sum())} of {int(self.checked.sum())} checked, "
                f"{n} witness{'es' if n != 1 else ''})")

    @property
    def certified_states(self) -> list[str] | list[int]:
        """The certified states, by name where the system names its states, else by index
        (``np.flatnonzero(result.certified)`` is always the indices)."""
        xs = np.flatnonzero(self.certified).tolist()
        return self.system.state_names_of(xs) if self.system.state_names else xs

    def witness_for(self, x0: int | str) -> Witness | None:
        """The witness of start ``x0`` (an index or a name), or None when it has none
        (certified, not checked, or not among ``witness_starts``)."""
        x = self.system.state_index(x0) if isinstance(x0, str) else int(x0)
        return next((w for w in self.witnesses if w.initial == x), None)

    def _repr_html_(self) -> str:
        from ..drawing import html_card, shown_states

        s = self.system
        kinds = {k: sum(w.kind == k for w in self.witnesses) for k in ("lasso", "stuck")}
        return html_card(repr(self).split("(", 1)[0], [
            ("formula", canonical_text(self.formula)),
            ("controller", " ".join(f"{k}={v}" for k, v in self.controller.items() if k in ("kind", "until", "selection"))),
            ("certified", f"{int(self.certified.sum())} of {int(self.checked.sum())} checked: "
                          + shown_states(s.state_names_of(np.flatnonzero(self.certified).tolist()))),
            ("witnesses", f"{len(self.witnesses)} ({kinds['lasso']} lasso, {kinds['stuck']} stuck): "
                          + shown_states(s.state_names_of([w.initial for w in self.witnesses]))),
        ])

    def witness_record(self, x0: int | Witness, _header: dict | None = None) -> dict:
        """The self-contained witness file for start ``x0``."""
        w = x0 if isinstance(x0, Witness) else self.witness_for(x0)
        if w is None:
            raise InvalidArgument(f"state {x0} has no witness (certified or not checked)")
        rec = dict(_header or self._witness_header())
        rec.update(w.to_dict())
        return rec

    def _witness_header(self, system_part: Any = None) -> dict:
        """What every witness file of this result shares: the system itself, or ``system_part``
        (a reference to a system file) in its place."""
        from .. import __version__

        return {
            "format": WITNESS_FORMAT,
            "tool": f"tltcheck {__version__}",
            "spot": spot.version(),
            "formula": canonical_text(self.formula),
            "controller": self.controller,
            "system": self.system.to_dict() if system_part is None else system_part,
        }

    def system_file(self) -> tuple[str, bytes]:
        """The system as the file a witness may refer to: ``(name, bytes)``, the name
        ``system-<first 16 hex digits of the bytes' SHA-256>.json``."""
        import hashlib

        got = self.__dict__.get("_system_file")
        if got is None:
            raw = (json.dumps(to_jsonable(self.system.to_dict())) + "\n").encode("utf-8")
            got = (f"system-{hashlib.sha256(raw).hexdigest()[:16]}.json", raw)
            self.__dict__["_system_file"] = got
        return got

    def system_ref(self) -> dict:
        """The ``system`` field of a witness that refers to :meth:`system_file` beside it."""
        import hashlib

        name, raw = self.system_file()
        return {"file": name, "sha256": hashlib.sha256(raw).hexdigest()}

    def write_witnesses(self, directory: str | Path, states: Iterable[int] | None = None, *,
                        filenames: Mapping[int, str] | None = None,
                        progress: Callable[[int], None] | None = None,
                        embed_limit: int | None = None) -> dict[int, Path]:
        """Write one witness file per witness (or per state of ``states``).

        Parameters
        ----------
        directory : path
            Where the files go.
        states : iterable of int, optional
            The start states whose witnesses are written (default: every witness).
        filenames : mapping of int to str, optional
            The file name of each start state (default ``witness-<x0>.json``).
        progress : callable, optional
            Called with 1 after each file (e.g. a progress bar's ``update``).
        embed_limit : int, optional
            A system whose JSON is larger than this many bytes is written once, as
            :meth:`system_file` in ``directory``, and each witness refers to it by
            name and SHA-256 (replay refuses it if the file changed); default: always
            embed the system in every file.

        Returns
        -------
        dict of int to Path
            The file written for each start state.
        """
        from ..records import write_text_atomic

        directory = Path(directory)
        wanted = None if states is None else {int(s) for s in states}
        out: dict[int, Path] = {}
        head = None
        for w in self.witnesses:
            if wanted is None or w.initial in wanted:
                if head is None:
                    # the header (the system above all) is made JSON once: serialising the whole
                    # system again for every file made a 400-cell check take minutes
                    part = None
                    if embed_limit is not None:
                        name, raw = self.system_file()
                        if len(raw) > embed_limit:
                            write_text_atomic(directory / name, raw)
                            part = self.system_ref()
                    head = json.dumps(to_jsonable(self._witness_header(part)))[:-1]
                name = (filenames or {}).get(w.initial, f"witness-{w.initial}.json")
                p = directory / name
                body = json.dumps(to_jsonable(w.to_dict()))
                write_text_atomic(p, f"{head}, {body[1:]}\n" if body != "{}" else head + "}\n")
                out[w.initial] = p
                if progress is not None:
                    progress(1)
        return out

    def to_dict(self) -> dict:
        """JSON-ready record: ``formula``, ``controller``, ``checked`` and ``certified``
        (state indices), ``violations`` (:meth:`Witness.to_dict` of each witness), ``stats``."""
        return to_jsonable({
            "formula": canonical_text(self.formula),
            "controller": self.controller,
            "checked": np.flatnonzero(self.checked),
            "certified": np.flatnonzero(self.certified),
            "violations": [w.to_dict() for w in self.witnesses],
            "stats": self.stats,
        })


# ------------------------------------------------------------------- checker
def _starts_array(system: CTS, starts: Any, name: str = "starts") -> np.ndarray:
    if starts is None:
        return np.arange(system.n_states, dtype=np.int64)
    if isinstance(starts, np.ndarray) and starts.dtype == bool:
        if starts.shape != (system.n_states,):
            raise InvalidArgument(f"{name}: a start mask must have length {system.n_states}")
        return np.flatnonzero(starts)
    return np.unique(A.indices(name, starts, system.n_states))


def _next_hop(n: int, src: np.ndarray, dst: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Backward breadth-first search from ``targets`` over the edges ``src -> dst``.

    Returns, for every node, the first edge of a shortest path to a target:
    ``-1`` at a target, ``-2`` where no target is reachable. Frontier by
    frontier on numpy arrays, each edge looked at once, so every start's
    witness path is then read off in time proportional to its length (one
    search per start would be quadratic on large closed loops).
    """
    if not len(src) or not len(targets):
        return _backward_bfs(n, np.zeros(n + 1, dtype=np.int64), src[:0], src[:0], targets)
    # incoming edges of each node, contiguous: a counting sort in scipy's C code
    # (row = target, column = edge id: no two entries collide, the order within a row is kept)
    E = len(src)
    idx = np.int32 if max(n, E) < 2**31 else np.int64
    inc = csr_matrix((np.ones(E, dtype=np.int8), (dst, np.arange(E, dtype=idx))), shape=(n, E))
    order, rptr = inc.indices, inc.indptr.astype(np.int64)
    del inc
    return _backward_bfs(n, rptr, src[order], order, targets)


def _backward_bfs(n: int, rptr: np.ndarray, pred: np.ndarray, value: np.ndarray | None,
                  targets: np.ndarray) -> np.ndarray:
    """The frontier loop of :func:`_next_hop` and :func:`_next_node`: the
    predecessors of node ``y`` are ``pred[rptr[y]:rptr[y+1]]``; a node first
    reached through position ``i`` stores ``value[i]`` (with ``value`` None:
    the node it was reached from). ``-1`` at a target, ``-2`` if unreachable."""
    hop = np.full(n, -2, dtype=np.int64)
    hop[targets] = -1
    frontier = np.unique(np.asarray(targets, dtype=np.int64))
    while len(frontier):
        lo, lens = rptr[frontier], rptr[frontier + 1] - rptr[frontier]
        total = int(lens.sum())
        if not total:
            break
        pos = np.repeat(lo - np.cumsum(lens) + lens, lens) + np.arange(total)
        p = pred[pos]
        via = np.repeat(frontier, lens) if value is None else value[pos]
        fresh = hop[p] == -2
        p, via = p[fresh], via[fresh]
        p, first = np.unique(p, return_index=True)
        hop[p] = via[first]
        frontier = p
    return hop


def _reachable_nodes(loop: ClosedLoop, l_ptr: np.ndarray, Q: int, row_of_config: np.ndarray, n_rows: int,
                     a_src: np.ndarray, a_dst: np.ndarray, sat: np.ndarray, start_nodes: np.ndarray) -> np.ndarray:
    """The product nodes ``c * Q + q`` reachable from ``start_nodes``, as a mask.

    Breadth first, frontier by frontier on arrays, without listing the
    product's edges: a node's successors are the loop successors of its
    configuration with every automaton state its letter leads to (the
    distinct ones per automaton state and label row, from ``sat``).
    """
    C = loop.n_configs
    seen = np.zeros(C * Q, dtype=bool)
    if not len(start_nodes) or not Q:
        return seen
    # automaton successors of (q, label row), distinct, as a CSR over q * n_rows + row
    k_of, r_of = np.nonzero(sat)
    key = np.unique(((a_src[k_of] * n_rows + r_of) * Q + a_dst[k_of]).astype(np.int64))
    q_ptr = np.searchsorted(key // Q, np.arange(Q * n_rows + 1, dtype=np.int64))
    q_dst = key % Q
    frontier = np.asarray(start_nodes, dtype=np.int64)  # distinct: one configuration per start state
    seen[frontier] = True
    while len(frontier):
        c = frontier // Q
        pr = (frontier % Q) * n_rows + row_of_config[c]
        c, q2 = _expand(q_ptr, q_dst, pr, c)
        if not len(c):
            break
        lens = l_ptr[c + 1] - l_ptr[c]
        total = int(lens.sum())
        if not total:
            break
        pos = np.repeat(l_ptr[c] - (np.cumsum(lens) - lens), lens) + np.arange(total, dtype=np.int64)
        w = loop.dst[pos].astype(np.int64) * Q + np.repeat(q2, lens)
        w = np.unique(w[~seen[w]])
        seen[w] = True
        frontier = w
    return seen


def _expand(ptr: np.ndarray, values: np.ndarray, rows: np.ndarray, tag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(tag repeated, values[ptr[r]:ptr[r+1]])`` concatenated over ``rows``."""
    lens = ptr[rows + 1] - ptr[rows]
    total = int(lens.sum())
    pos = np.repeat(ptr[rows] - (np.cumsum(lens) - lens), lens) + np.arange(total, dtype=np.int64)
    return np.repeat(tag, lens), values[pos]


def _loop_pointer(loop: ClosedLoop) -> np.ndarray:
    """Where each configuration's edges start (the loop's edges are sorted by source)."""
    # searched in the edges' own dtype: no 64-bit copy of the sources (bincount would make one)
    return np.searchsorted(loop.src, np.arange(loop.n_configs + 1, dtype=loop.src.dtype)).astype(np.int64)


def _next_node(indptr: np.ndarray, dst: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """:func:`_next_hop` on a graph without parallel edges given by its CSR
    (``indptr``, ``dst``: the closed loop), giving for every node the *next
    node* of a shortest path to a target instead of the edge (``-1`` at a
    target, ``-2`` where none is reachable): the same choice, read off the
    predecessor lists, which cost half the memory of listing incoming edges."""
    n = len(indptr) - 1
    if not len(dst) or not len(targets):
        return _backward_bfs(n, np.zeros(n + 1, dtype=np.int64), dst[:0], None, targets)
    # predecessors of each node in increasing order: SciPy's CSR -> CSC counting sort
    fwd = csr_matrix((np.ones(len(dst), dtype=np.int8), dst, indptr), shape=(n, n))
    csc = fwd.tocsc()
    del fwd
    rptr, rsrc = csc.indptr.astype(np.int64), csc.indices
    del csc
    return _backward_bfs(n, rptr, rsrc, None, targets)


def _follow(hop: np.ndarray, dst: np.ndarray, v: int) -> tuple[list[int], int]:
    """The edges from ``v`` along ``hop`` to a target, and the target."""
    path = []
    while hop[v] >= 0:
        e = int(hop[v])
        path.append(e)
        v = int(dst[e])
    return path, v


def check_closed_loop(
    system: CTS,
    formula: str | spot.formula,
    controller: Controller,
    starts: Iterable[int] | np.ndarray | None = None,
    *,
    description: dict | None = None,
    witness_starts: Iterable[int] | np.ndarray | None = None,
    closed_loop: str = "auto",
    max_witnesses: int | None = None,
) -> CheckResult:
    """Decide exactly, per start state, whether the closed loop satisfies ``φ``.

    Parameters
    ----------
    system : CTS
    formula : str or spot.formula
        Checked as written (it is not rewritten into the tree's operators).
    controller : Controller
        Any object of the controller protocol; memories must be hashable.
    starts : iterable of int or boolean mask, optional
        The start states to check (default: every state).
    description : dict, optional
        How to rebuild the controller on replay (default:
        :func:`describe_controller`).
    witness_starts : iterable of int or boolean mask, optional
        Build witnesses only for these start states (default: every start
        that is not certified). The verdicts do not depend on it. The
        command ``tltcheck check`` passes the controller's root set here, so
        that it reports the violations of the claim only (a root state that
        is not certified); the default also explains the uncertified states
        outside the root (on ``rooms`` with ``home U out``: 2 witnesses, where
        ``check`` reports 1)
    max_witnesses : int, optional
        Build witnesses for at most this many of those starts (the smallest
        states first); ``stats["violation_kinds"]`` still counts the kind of
        every violation among them.
    closed_loop : {"auto", "bulk", "per-configuration"}
        How the closed loop is built: ``auto`` uses the bulk interface when
        the controller has it. The result is the same either way.

    Returns
    -------
    CheckResult
        Certified starts, one :class:`Witness` per other checked start, and
        sizes and stage timings in ``stats``.

    Notes
    -----
    A start is certified iff no path from it reaches a stuck configuration
    and no path's word ``L(x0) L(x1) …`` is accepted by the automaton for
    ``!φ``. Deadlocked start states are never certified (the controller can
    offer them nothing admissible).
    """
    t0 = time.perf_counter()
    A.system(system)
    f = parse(A.formula(formula), system.ap)
    A.controller(controller, system)
    start_states = _starts_array(system, starts)
    if max_witnesses is not None:
        A.count("max_witnesses", max_witnesses)
    if closed_loop not in CLOSED_LOOP_BUILDS:
        raise InvalidArgument(f"closed_loop must be one of {CLOSED_LOOP_BUILDS}, not {closed_loop!r}")
    bulk = closed_loop == "bulk" or (closed_loop == "auto" and is_bulk(controller))
    if bulk and not is_bulk(controller):
        raise InvalidArgument(f"{type(controller).__name__} has no bulk interface (offered_mask, update_classes)")
    loop = (build_closed_loop_bulk if bulk else build_closed_loop)(system, controller, start_states)
    t1 = time.perf_counter()

    aut = _negated_automaton(f)
    Q = aut.num_states()
    q0 = aut.get_init_state_number()
    all_marks = _marks(aut.acc().all_sets())
    C = loop.n_configs
    N = C * Q
    # product node and edge indices in 32 bits where they fit (the product is the largest thing built)
    idx_t = np.int32 if N < 2**31 and len(loop.src) < 2**31 else np.int64
    n_sets = int(aut.num_sets())
    mark_t = next((t for t in (np.uint8, np.uint16, np.uint32) if n_sets <= 8 * np.dtype(t).itemsize), np.int64)
    # distinct label rows, so each automaton edge condition is evaluated once per row
    rows, row_of_state = system.label_rows
    row_t = np.int16 if len(rows) < 2**15 else np.int64
    row_of_state = row_of_state.astype(row_t)
    letters = [_letter(aut, system, r) for r in rows]
    a_src, a_dst, a_marks, a_sat = [], [], [], []
    for e in aut.edges():
        a_src.append(e.src)
        a_dst.append(e.dst)
        a_marks.append(_marks(e.acc))
        a_sat.append([buddy.bdd_and(l, e.cond) != buddy.bddfalse for l in letters])
    sat = np.asarray(a_sat, dtype=bool).reshape(len(a_src), len(rows))
    row_of_config = row_of_state[loop.state]
    row_of_edge = row_of_config[loop.src] if len(loop.src) else np.zeros(0, row_t)
    # only the product nodes reachable from the start nodes: an SCC of a reachable node
    # is all reachable, and every path from one stays so, so verdicts and witnesses are
    # those of the whole product (whose edges these are, in the same order)
    c0s = np.fromiter(map(loop.start_config.__getitem__, start_states.tolist()), dtype=np.int64,
                      count=len(start_states))
    l_ptr = _loop_pointer(loop)
    seen = _reachable_nodes(loop, l_ptr, Q, row_of_config, len(rows), np.asarray(a_src), np.asarray(a_dst), sat,
                            c0s * Q + q0)
    # product edges, automaton edge by automaton edge, in the order of the loop's edges
    sels = []
    by_q = seen.reshape(C, Q)
    for k in range(len(a_src)):
        keep = sat[k][row_of_edge]
        keep &= by_q[:, a_src[k]][loop.src]  # the source node is reachable (no index arithmetic per edge)
        sels.append(np.flatnonzero(keep).astype(idx_t))
    P = sum(len(v) for v in sels)
    p_src, p_dst = np.empty(P, dtype=idx_t), np.empty(P, dtype=idx_t)
    p_mark, p_cl = np.empty(P, dtype=mark_t), np.empty(P, dtype=idx_t)
    o = 0
    for k, sel in enumerate(sels):
        L = len(sel)
        np.add(loop.src[sel].astype(idx_t) * Q, a_src[k], out=p_src[o:o + L])
        np.add(loop.dst[sel].astype(idx_t) * Q, a_dst[k], out=p_dst[o:o + L])
        p_mark[o:o + L] = a_marks[k]
        p_cl[o:o + L] = sel
        o += L
    del row_of_edge, sels
    t2 = time.perf_counter()

    # accepting SCCs: an internal edge, and the internal edges carry every mark
    if N:
        graph = csr_matrix((np.ones(len(p_src), dtype=np.int8), (p_src, p_dst)), shape=(N, N))
        _, scc = connected_components(graph, directed=True, connection="strong")
        del graph
    else:
        scc = np.zeros(0, np.int64)
    internal = scc[p_src] == scc[p_dst] if len(p_src) else np.zeros(0, bool)
    n_scc = int(scc.max()) + 1 if N else 0
    scc_marks = np.zeros(n_scc, dtype=np.int64)
    has_cycle = np.zeros(n_scc, dtype=bool)
    if n_sets <= 8:
        # mark by mark, a boolean scatter each (faster than bitwise_or.at for a few marks)
        in_src, in_mark = scc[p_src[internal]], p_mark[internal]
        for i in range(n_sets):
            hit = np.zeros(n_scc, dtype=bool)
            hit[in_src[(in_mark & (1 << i)) != 0]] = True
            scc_marks[hit] |= 1 << i
    else:
        np.bitwise_or.at(scc_marks, scc[p_src[internal]], p_mark[internal])
    has_cycle[scc[p_src[internal]]] = True
    accepting_scc = has_cycle & ((scc_marks & all_marks) == all_marks)
    accepting_node = accepting_scc[scc] if N else np.zeros(0, bool)
    # one representative node per accepting SCC: every node that reaches the
    # SCC reaches its representative, and each SCC's cycle is built once
    acc_nodes = np.flatnonzero(accepting_node)
    _, first_of_scc = np.unique(scc[acc_nodes], return_index=True)
    lasso_hop = _next_hop(N, p_src, p_dst, acc_nodes[first_of_scc])
    stuck_ids = np.fromiter(loop.stuck.keys(), dtype=np.int64, count=len(loop.stuck))
    stuck_hop = _next_node(l_ptr, loop.dst, stuck_ids)
    t3 = time.perf_counter()

    certified = np.zeros(system.n_states, dtype=bool)
    checked = np.zeros(system.n_states, dtype=bool)
    checked[start_states] = True
    want = None if witness_starts is None else set(_starts_array(system, witness_starts).tolist())
    witnesses: list[Witness] = []
    cycles: dict[int, tuple[list[dict], dict[int, int]]] = {}
    steps = _Steps(system, loop, controller)
    ok = (stuck_hop[c0s] == -2) & (lasso_hop[c0s * Q + q0] == -2) if len(c0s) else np.zeros(0, bool)
    certified[start_states[ok]] = True
    # the kind of every violation the caller wants, counted without building the witnesses
    bad_x, bad_c = start_states[~ok], c0s[~ok]
    if want is not None:
        keep = np.isin(bad_x, np.fromiter(want, dtype=np.int64, count=len(want)))
        bad_x, bad_c = bad_x[keep], bad_c[keep]
    n_stuck = int(np.count_nonzero(stuck_hop[bad_c] != -2)) if len(bad_c) else 0
    violation_kinds = {"stuck": n_stuck, "lasso": int(len(bad_c)) - n_stuck}
    if max_witnesses is not None:
        bad_x, bad_c = bad_x[:max_witnesses], bad_c[:max_witnesses]
    for x0, c0 in zip(bad_x.tolist(), bad_c.tolist()):
        if stuck_hop[c0] != -2:
            witnesses.append(_stuck_witness(steps, loop, l_ptr, stuck_hop, x0, c0))
        else:
            v0 = c0 * Q + q0
            prefix, v = _follow(lasso_hop, p_dst, v0)
            if v not in cycles:
                # one cycle per accepting SCC, through its representative
                edges = _accepting_cycle(v, p_src, p_dst, p_mark, scc, internal, all_marks)
                cycles[v] = (steps.of_edges(p_cl[edges]), {int(p_src[e]): i for i, e in enumerate(edges)})
            records, position = cycles[v]
            i = position.get(v0)
            if i is not None:
                # the start lies on the cycle: rotate it to start there, no prefix
                prefix, records = [], records[i:] + records[:i]
            witnesses.append(Witness(x0, "lasso", steps.of_edges(p_cl[prefix]), [dict(r) for r in records]))
    t4 = time.perf_counter()
    stats = {
        "starts": int(len(start_states)),
        "configurations": C,
        "closed_loop_edges": int(len(loop.src)),
        "closed_loop_build": "bulk" if bulk else "per-configuration",
        "stuck_configurations": int(len(loop.stuck)),
        "violation_kinds": violation_kinds,
        "automaton_states": Q,
        "automaton_acceptance": str(aut.get_acceptance()),
        "product_nodes": N,
        "product_nodes_reachable": int(np.count_nonzero(seen)),
        "product_edges": int(len(p_src)),
        "time_closed_loop_s": t1 - t0,
        "time_product_s": t2 - t1,
        "time_emptiness_s": t3 - t2,
        "time_witnesses_s": t4 - t3,
    }
    return CheckResult(system, f, description if description is not None else describe_controller(controller),
                       certified, checked, witnesses, stats)


class _Steps:
    """Step records of configurations, with the JSON memory and the label of
    each configuration computed once (many witnesses share their tails)."""

    def __init__(self, system: CTS, loop: ClosedLoop, controller: Any):
        self.system, self.loop, self.controller = system, loop, controller
        self._memo: dict[int, tuple[int, Any, list[str]]] = {}
        names = np.asarray(system.ap, dtype=object)
        self._labels = lambda x: names[system.labels[x]].tolist()

    def step(self, c: int, u: int | None) -> dict:
        got = self._memo.get(c)
        if got is None:
            x = int(self.loop.state[c])
            got = self._memo[c] = (x, memory_to_json(self.loop.memories[int(self.loop.memory_id[c])], self.controller), sorted(self._labels(x)))
        x, mem, lab = got
        # names (state_name, input_name) only when the system has them: indices stay the reference
        return {"state": x, "input": u, "memory": mem, "label": list(lab), **self.system.name_record(x, u)}

    def of_edges(self, edges: Iterable[int]) -> list[dict]:
        loop = self.loop
        return [self.step(int(loop.src[e]), int(loop.inp[e])) for e in edges]


def _stuck_witness(steps: _Steps, loop: ClosedLoop, l_ptr: np.ndarray, nxt: np.ndarray, x0: int,
                   c0: int) -> Witness:
    path, last = [], c0
    while nxt[last] >= 0:
        # the edge last -> nxt[last]: one of its source's run, sorted by successor
        w, lo, hi = int(nxt[last]), int(l_ptr[last]), int(l_ptr[last + 1])
        path.append(lo + int(np.searchsorted(loop.dst[lo:hi], w)))
        last = w
    offered, blocked = loop.stuck[last]
    records = steps.of_edges(path) + [steps.step(last, blocked)]
    reason = "no input offered" if blocked is None else f"offered input {blocked} has no successor"
    return Witness(x0, "stuck", records, [], reason=reason, offered=offered)


def _accepting_cycle(v: int, p_src, p_dst, p_mark, scc, internal, all_marks: int) -> list[int]:
    """Edges of a cycle through ``v`` inside its SCC that carries every acceptance mark.

    Walk (breadth first, inside the SCC) to an edge carrying each mark not
    yet seen, take it, and finally walk back to ``v``; with no mark to
    collect, take any internal edge first so the cycle is not empty.
    """
    comp = scc[v]
    edges = np.flatnonzero(internal & (scc[p_src] == comp))
    adj: dict[int, list[int]] = {}
    for e in edges.tolist():
        adj.setdefault(int(p_src[e]), []).append(e)

    def walk(start: int, good_edge: Callable[[int], bool]) -> list[int]:
        # shortest path of internal edges from start ending with a good edge
        parent: dict[int, int] = {start: -1}
        queue = deque([start])
        while queue:
            w = queue.popleft()
            for e in adj.get(w, ()):
                if good_edge(e):
                    path = [e]
                    while w != start:
                        e2 = parent[w]
                        path.append(e2)
                        w = int(p_src[e2])
                    return path[::-1]
                d = int(p_dst[e])
                if d not in parent:
                    parent[d] = e
                    queue.append(d)
        raise AssertionError("an edge the SCC analysis found inside the component is unreachable")

    cycle: list[int] = []
    cur, seen = v, 0
    for i in range(int(all_marks).bit_length()):
        bit = 1 << i
        if all_marks & bit and not seen & bit:
            leg = walk(cur, lambda e: bool(p_mark[e] & bit))
            cycle += leg
            seen |= int(np.bitwise_or.reduce(p_mark[leg]))
            cur = int(p_dst[leg[-1]])
    if not cycle or cur != v:
        cycle += walk(cur, lambda e: int(p_dst[e]) == v)
    return cycle


