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
   reachable from the start states are built (breadth first).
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

import json
import time
from collections import deque
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Hashable, Iterable, Mapping

import numpy as np
import spot
import buddy  # noqa: E402  (spot must be imported first: it ships buddy)
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from ..errors import FormulaError, InvalidArgument, SystemFormatError, WitnessError
from ..logic import canonical_text, parse, translate as translate_safely
from ..protocol import Controller
from ..records import read_data_file, to_jsonable
from ..system import CTS

__all__ = [
    "WITNESS_FORMAT",
    "CheckResult",
    "ClosedLoop",
    "ReplayResult",
    "Witness",
    "build_closed_loop",
    "check_closed_loop",
    "no_controller",
    "describe_controller",
    "lasso_word_violates",
    "memory_to_json",
    "replay_witness",
]

WITNESS_FORMAT = "tltcheck.witness/1"


# ------------------------------------------------------------------ memories
def memory_to_json(memory: Any, controller: Any = None) -> Any:
    """A JSON value standing for a controller memory.

    A controller may define ``memory_to_json(m)`` and it is used first.
    Otherwise: ``None``, booleans, integers (numpy included), floats and
    strings as themselves, a :class:`spot.formula` as its Spot syntax
    (:func:`~tltcheck.logic.canonical_text`, the same in every process),
    tuples, lists and frozensets as lists (frozensets sorted), and anything
    else as its ``repr`` (readable, and still comparable on replay because
    the replaying controller's memory goes through the same function).

    Examples
    --------
    >>> memory_to_json(spot.formula("F a & G b")), memory_to_json(np.int64(3)), memory_to_json((1, None))
    ('Fa & Gb', 3, [1, None])
    """
    hook = getattr(controller, "memory_to_json", None)
    if callable(hook):
        return to_jsonable(hook(memory))
    if memory is None or isinstance(memory, (bool, str, float)):
        return memory
    if isinstance(memory, (int, np.integer)):
        return int(memory)
    if isinstance(memory, spot.formula):
        # canonical: Spot's own text orders the operands of & and | by creation
        return canonical_text(memory)
    if isinstance(memory, (tuple, list)):
        return [memory_to_json(v) for v in memory]
    if isinstance(memory, (set, frozenset)):
        return sorted((memory_to_json(v) for v in memory), key=lambda v: json.dumps(v, sort_keys=True))
    return repr(memory)


def _json_equal(a: Any, b: Any) -> bool:
    # compare through a JSON round trip, so tuples and lists, ints and equal floats agree
    return json.dumps(to_jsonable(a), sort_keys=True) == json.dumps(to_jsonable(b), sort_keys=True)


def _recorded_memory_is(recorded: Any, memory: Any, controller: Any) -> bool:
    """Is the JSON value ``recorded`` (read from a witness) the memory ``memory``?

    Formulas are compared as formulas, not as text: a witness written by
    another process (or by an older tltcheck, which wrote ``str``) may print
    the operands of ``&`` and ``|`` in another order.
    """
    if callable(getattr(controller, "memory_to_json", None)):
        return _json_equal(recorded, memory_to_json(memory, controller))
    if isinstance(memory, spot.formula):
        if not isinstance(recorded, str):
            return False
        try:
            return spot.formula(recorded) == memory
        except SyntaxError:
            return False
    if isinstance(memory, (tuple, list)):
        return (isinstance(recorded, list) and len(recorded) == len(memory)
                and all(_recorded_memory_is(r, m, None) for r, m in zip(recorded, memory)))
    return _json_equal(recorded, memory_to_json(memory, controller))


# --------------------------------------------------------- controller naming
def describe_controller(controller: Any) -> dict:
    """How to rebuild ``controller`` from a witness file.

    Uses the controller's own ``describe()`` when it has one (the tree
    controller and the game strategy do); otherwise ``{"kind": "none",
    "class": ...}``: a user's controller that replay cannot rebuild, so only
    the system and formula parts of its witnesses can be checked (unless the
    controller is passed to :func:`replay_witness`).
    """
    describe = getattr(controller, "describe", None)
    if callable(describe):
        d = to_jsonable(describe())
        if isinstance(d, dict) and "kind" in d:
            return d
    cls = type(controller)
    if cls.__module__ == "tltcheck.exact.game" and cls.__name__ == "AutomatonStrategy":
        # the baseline strategy is a function of (system, formula): re-solving rebuilds it
        return {"kind": "game"}
    return {"kind": "none", "class": f"{cls.__module__}.{cls.__qualname__}"}


#: Description kinds the default factory rebuilds.
TREE_KINDS = ("tlt", "tree")
GAME_KINDS = ("game", "automaton", "strategy", "parity-game")


def no_controller(description: Mapping, system: CTS, formula: spot.formula) -> None:
    """The default ``controller_factory`` of :func:`replay_witness`: rebuild nothing.

    The oracle cannot rebuild a tree controller without importing the method
    under test; :func:`tltcheck.harness.replay.replay_witness` passes a factory
    that can.
    """
    return None


# --------------------------------------------------------------- closed loop
@dataclass
class ClosedLoop:
    """The reachable closed loop of a system and a controller.

    Attributes
    ----------
    state : ndarray of int, the system state of each configuration
    memory : list, the controller memory of each configuration
    src, dst, inp : ndarray of int, edges ``src --inp--> dst`` between configurations
    stuck : dict, configuration -> ``(offered inputs, blocked input or None)``
    start_config : dict, start state -> its configuration
    """

    state: np.ndarray
    memory: list
    src: np.ndarray
    dst: np.ndarray
    inp: np.ndarray
    stuck: dict[int, tuple[list[int], int | None]]
    start_config: dict[int, int]

    @property
    def n_configs(self) -> int:
        return len(self.memory)


def build_closed_loop(system: CTS, controller: Controller, starts: Iterable[int]) -> ClosedLoop:
    """Breadth-first construction of the configurations reachable from ``starts``.

    Stuck configurations are not expanded: every start that reaches one is
    already a violation, whatever follows.
    """
    index: dict[tuple[int, Hashable], int] = {}
    states: list[int] = []
    memories: list = []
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
            states.append(x)
            memories.append(m)
            queue.append(c)
        return c

    for x0 in starts:
        x0 = int(x0)
        start_config[x0] = config(x0, controller.initial_memory(x0))
    while queue:
        c = queue.popleft()
        x, m = states[c], memories[c]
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
    as_arr = lambda v: np.asarray(v, dtype=np.int64)  # noqa: E731
    return ClosedLoop(as_arr(states), memories, as_arr(src), as_arr(dst), as_arr(inp), stuck, start_config)


# ------------------------------------------------------------------ automaton
def _negated_automaton(formula: spot.formula) -> spot.twa_graph:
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
class Witness:
    """Why one start state is not certified.

    ``prefix`` and ``cycle`` are step records ``{"state", "input", "memory",
    "label"}``: at ``state`` with ``memory`` the loop applied ``input``; the
    next step's state is a successor. For a lasso the last cycle step leads
    back to ``cycle[0]``. For ``stuck`` the cycle is empty and the last
    prefix step is the stuck configuration: its ``input`` is ``None`` when
    nothing is offered, or the offered input whose ``Post`` is empty.
    """

    initial: int
    kind: str
    prefix: list[dict]
    cycle: list[dict]
    reason: str = ""
    offered: list[int] | None = None

    @property
    def prefix_states(self) -> list[int]:
        return [s["state"] for s in self.prefix]

    @property
    def cycle_states(self) -> list[int]:
        return [s["state"] for s in self.cycle]

    def to_dict(self) -> dict:
        """The violation record of the ``check`` command."""
        d: dict[str, Any] = {"initial": self.initial, "kind": self.kind, "prefix": self.prefix, "cycle": self.cycle}
        if self.kind == "stuck":
            d["reason"] = self.reason
            d["offered"] = self.offered
        return to_jsonable(d)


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

    @property
    def certified_states(self) -> list[int]:
        return np.flatnonzero(self.certified).tolist()

    def witness_for(self, x0: int) -> Witness | None:
        return next((w for w in self.witnesses if w.initial == int(x0)), None)

    def witness_record(self, x0: int | Witness) -> dict:
        """The self-contained witness file for start ``x0``."""
        from .. import __version__

        w = x0 if isinstance(x0, Witness) else self.witness_for(x0)
        if w is None:
            raise InvalidArgument(f"state {x0} has no witness (certified or not checked)")
        rec = {
            "format": WITNESS_FORMAT,
            "tool": f"tltcheck {__version__}",
            "spot": spot.version(),
            "formula": canonical_text(self.formula),
            "controller": self.controller,
            "system": self.system.to_dict(),
        }
        rec.update(w.to_dict())
        return rec

    def write_witnesses(self, directory: str | Path, states: Iterable[int] | None = None) -> dict[int, Path]:
        """Write one ``witness-<x0>.json`` per witness (or per state of ``states``)."""
        from ..records import write_json_atomic

        directory = Path(directory)
        wanted = None if states is None else {int(s) for s in states}
        out = {}
        for w in self.witnesses:
            if wanted is None or w.initial in wanted:
                p = directory / f"witness-{w.initial}.json"
                write_json_atomic(p, self.witness_record(w))
                out[w.initial] = p
        return out

    def to_dict(self) -> dict:
        return to_jsonable({
            "formula": canonical_text(self.formula),
            "controller": self.controller,
            "checked": np.flatnonzero(self.checked),
            "certified": np.flatnonzero(self.certified),
            "violations": [w.to_dict() for w in self.witnesses],
            "stats": self.stats,
        })


# ------------------------------------------------------------------- checker
def _starts_array(system: CTS, starts: Any) -> np.ndarray:
    if starts is None:
        return np.arange(system.n_states, dtype=np.int64)
    arr = np.asarray(starts)
    if arr.dtype == bool:
        if arr.shape != (system.n_states,):
            raise InvalidArgument(f"a start mask must have length {system.n_states}")
        return np.flatnonzero(arr)
    arr = np.unique(arr.astype(np.int64).ravel())
    if len(arr) and (arr.min() < 0 or arr.max() >= system.n_states):
        raise InvalidArgument("a start state is out of range")
    return arr


def _next_hop(n: int, src: np.ndarray, dst: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Backward breadth-first search from ``targets`` over the edges ``src -> dst``.

    Returns, for every node, the first edge of a shortest path to a target:
    ``-1`` at a target, ``-2`` where no target is reachable. Frontier by
    frontier on numpy arrays, each edge looked at once, so every start's
    witness path is then read off in time proportional to its length (one
    search per start would be quadratic on large closed loops).
    """
    hop = np.full(n, -2, dtype=np.int64)
    hop[targets] = -1
    if not len(src) or not len(targets):
        return hop
    order = np.argsort(dst, kind="stable")  # incoming edges of each node, contiguous
    rptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(dst, minlength=n), out=rptr[1:])
    frontier = np.unique(np.asarray(targets, dtype=np.int64))
    while len(frontier):
        lo, lens = rptr[frontier], rptr[frontier + 1] - rptr[frontier]
        total = int(lens.sum())
        if not total:
            break
        pos = np.repeat(lo - np.cumsum(lens) + lens, lens) + np.arange(total)
        edges = order[pos]
        pred = src[edges]
        fresh = hop[pred] == -2
        pred, edges = pred[fresh], edges[fresh]
        pred, first = np.unique(pred, return_index=True)
        hop[pred] = edges[first]
        frontier = pred
    return hop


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
        that is not certified). The verdicts do not depend on it.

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
    f = parse(formula, system.ap)
    start_states = _starts_array(system, starts)
    loop = build_closed_loop(system, controller, start_states)
    t1 = time.perf_counter()

    aut = _negated_automaton(f)
    Q = aut.num_states()
    q0 = aut.get_init_state_number()
    all_marks = _marks(aut.acc().all_sets())
    C = loop.n_configs
    # distinct label rows, so each automaton edge condition is evaluated once per row
    rows, row_of_state = np.unique(system.labels, axis=0, return_inverse=True)
    row_of_state = np.asarray(row_of_state).ravel()
    letters = [_letter(aut, system, r) for r in rows]
    a_src, a_dst, a_marks, a_sat = [], [], [], []
    for e in aut.edges():
        a_src.append(e.src)
        a_dst.append(e.dst)
        a_marks.append(_marks(e.acc))
        a_sat.append([buddy.bdd_and(l, e.cond) != buddy.bddfalse for l in letters])
    sat = np.asarray(a_sat, dtype=bool).reshape(len(a_src), len(rows))
    row_of_edge = row_of_state[loop.state[loop.src]] if len(loop.src) else np.zeros(0, np.int64)
    p_src, p_dst, p_mark, p_cl = [], [], [], []
    for k in range(len(a_src)):
        sel = np.flatnonzero(sat[k, row_of_edge])
        if len(sel):
            p_src.append(loop.src[sel] * Q + a_src[k])
            p_dst.append(loop.dst[sel] * Q + a_dst[k])
            p_mark.append(np.full(len(sel), a_marks[k], dtype=np.int64))
            p_cl.append(sel)
    cat = lambda v: np.concatenate(v) if v else np.zeros(0, np.int64)  # noqa: E731
    p_src, p_dst, p_mark, p_cl = cat(p_src), cat(p_dst), cat(p_mark), cat(p_cl)
    N = C * Q
    t2 = time.perf_counter()

    # accepting SCCs: an internal edge, and the internal edges carry every mark
    if N:
        graph = csr_matrix((np.ones(len(p_src), dtype=np.int8), (p_src, p_dst)), shape=(N, N))
        _, scc = connected_components(graph, directed=True, connection="strong")
    else:
        scc = np.zeros(0, np.int64)
    internal = scc[p_src] == scc[p_dst] if len(p_src) else np.zeros(0, bool)
    n_scc = int(scc.max()) + 1 if N else 0
    scc_marks = np.zeros(n_scc, dtype=np.int64)
    has_cycle = np.zeros(n_scc, dtype=bool)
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
    stuck_hop = _next_hop(C, loop.src, loop.dst, stuck_ids)
    t3 = time.perf_counter()

    certified = np.zeros(system.n_states, dtype=bool)
    checked = np.zeros(system.n_states, dtype=bool)
    checked[start_states] = True
    want = None if witness_starts is None else set(_starts_array(system, witness_starts).tolist())
    witnesses: list[Witness] = []
    cycles: dict[int, tuple[list[dict], dict[int, int]]] = {}
    steps = _Steps(system, loop, controller)
    for x0 in start_states.tolist():
        c0 = loop.start_config[x0]
        if stuck_hop[c0] == -2 and lasso_hop[c0 * Q + q0] == -2:
            certified[x0] = True
            continue
        if want is not None and x0 not in want:
            continue
        if stuck_hop[c0] != -2:
            witnesses.append(_stuck_witness(steps, loop, stuck_hop, x0, c0))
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
        "stuck_configurations": int(len(loop.stuck)),
        "automaton_states": Q,
        "automaton_acceptance": str(aut.get_acceptance()),
        "product_nodes": N,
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
            got = self._memo[c] = (x, memory_to_json(self.loop.memory[c], self.controller), sorted(self._labels(x)))
        x, mem, lab = got
        return {"state": x, "input": u, "memory": mem, "label": list(lab)}

    def of_edges(self, edges: Iterable[int]) -> list[dict]:
        loop = self.loop
        return [self.step(int(loop.src[e]), int(loop.inp[e])) for e in edges]


def _stuck_witness(steps: _Steps, loop: ClosedLoop, hop: np.ndarray, x0: int, c0: int) -> Witness:
    path, last = _follow(hop, loop.dst, c0)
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


# ------------------------------------------------------------------- replay
@dataclass
class ReplayResult:
    """Verdict of :func:`replay_witness`: a record, never an exception.

    Attributes
    ----------
    ok : bool, the witness replays and shows a violation
    replays : bool, every checked step is a real transition (and, when the
        controller could be rebuilt, offered by it with the recorded memories)
    violates : bool or None, the lasso's word is accepted for ``!φ`` (Spot),
        or the last configuration is stuck; None when that cannot be decided
        without the controller
    controller_checked : bool, the controller was rebuilt and consulted
    problems : list of str, what failed, step by step
    checked : list of str, what was checked, each from which field of the witness
    """

    ok: bool
    replays: bool
    violates: bool | None
    controller_checked: bool
    kind: str
    initial: int
    problems: list[str]
    checked: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return to_jsonable(self.__dict__)


@lru_cache(maxsize=256)
def _word_check_automata(formula: spot.formula) -> tuple[spot.twa_graph, spot.twa_graph]:
    # Spot's default translation (not the checker's options): replay should
    # not share a translation setting with the checker it is checking
    # logic.translate: Spot 2.13 rewrites its argument in place (here the cache key)
    return translate_safely(spot.formula.Not(formula)), translate_safely(formula)


def lasso_word_violates(formula: spot.formula, prefix_labels: list[Iterable[str]],
                        cycle_labels: list[Iterable[str]], ap: Iterable[str]) -> bool:
    """True when Spot accepts the word ``prefix · cycle^ω`` for ``!φ``.

    Each letter is a full minterm over ``ap`` (the propositions outside it
    are irrelevant to ``φ``). Both ``translate(!φ)`` and ``translate(φ)``
    are intersected with the word's automaton; they must disagree, and an
    AssertionError says Spot contradicted itself.

    Examples
    --------
    >>> lasso_word_violates(spot.formula("F a"), [[]], [[]], ["a"])
    True
    >>> lasso_word_violates(spot.formula("F a"), [], [["a"]], ["a"])
    False
    """
    if not cycle_labels:
        raise InvalidArgument("a lasso needs a non-empty cycle")
    ap = sorted(set(ap))

    def letter(lab: Iterable[str]) -> str:
        # quoted, so that any proposition name Spot accepts is read back as itself
        lab = set(lab)
        return " & ".join(f'"{a}"' if a in lab else f'!"{a}"' for a in ap) or "1"

    pre = "; ".join(letter(l) for l in prefix_labels)
    cyc = "; ".join(letter(l) for l in cycle_labels)
    text = (pre + "; " if pre else "") + "cycle{" + cyc + "}"
    neg, pos = _word_check_automata(formula)
    word = spot.parse_word(text, neg.get_dict()).as_automaton()
    bad = neg.intersects(word)
    word_pos = spot.parse_word(text, pos.get_dict()).as_automaton()
    good = pos.intersects(word_pos)
    if bad == good:
        raise AssertionError(f"Spot says the word {text} both satisfies and violates {formula}")
    return bool(bad)


def _load_witness(witness: str | Path | Mapping) -> tuple[dict, str]:
    if isinstance(witness, Mapping):
        return dict(witness), "<witness>"
    path = Path(witness)
    data = read_data_file(path, WitnessError, kind="json")
    if not isinstance(data, dict):
        raise WitnessError(f"{path}: the top level must be a JSON object")
    return data, str(path)


def _validate(data: dict, source: str) -> tuple[CTS, spot.formula, list[dict], list[dict]]:
    def bad(msg: str) -> WitnessError:
        return WitnessError(f"{source}: {msg}")

    if data.get("format") != WITNESS_FORMAT:
        raise bad(f"field 'format' must be {WITNESS_FORMAT!r}, got {data.get('format')!r}")
    for key in ("system", "formula", "controller", "kind", "initial", "prefix", "cycle"):
        if key not in data:
            raise bad(f"missing required field {key!r}")
    try:
        system = CTS.from_dict(data["system"], source=f"{source} (field 'system')")
    except SystemFormatError as exc:
        raise WitnessError(str(exc)) from None
    if not isinstance(data["formula"], str):
        raise bad("field 'formula' must be a string")
    try:
        f = parse(data["formula"], system.ap)
    except FormulaError as exc:
        raise bad(f"field 'formula': {exc}") from None
    if not isinstance(data["controller"], dict) or "kind" not in data["controller"]:
        raise bad("field 'controller' must be an object with a 'kind'")
    if data["kind"] not in ("lasso", "stuck"):
        raise bad(f"field 'kind' must be 'lasso' or 'stuck', got {data['kind']!r}")
    x0 = data["initial"]
    if not isinstance(x0, int) or isinstance(x0, bool) or not 0 <= x0 < system.n_states:
        raise bad(f"field 'initial' must be a state index in [0, {system.n_states}), got {x0!r}")
    steps = {}
    for key in ("prefix", "cycle"):
        if not isinstance(data[key], list):
            raise bad(f"field {key!r} must be a list of steps")
        for i, s in enumerate(data[key]):
            where = f"{key}[{i}]"
            if not isinstance(s, dict) or "state" not in s or "input" not in s:
                raise bad(f"{where} must be an object with 'state' and 'input'")
            x, u = s["state"], s["input"]
            if not isinstance(x, int) or isinstance(x, bool) or not 0 <= x < system.n_states:
                raise bad(f"{where}: 'state' must be a state index in [0, {system.n_states}), got {x!r}")
            if not (u is None or (isinstance(u, int) and not isinstance(u, bool))):
                raise bad(f"{where}: 'input' must be an integer or null, got {u!r}")
            if "label" in s and not (isinstance(s["label"], list) and all(isinstance(a, str) for a in s["label"])):
                raise bad(f"{where}: 'label' must be a list of proposition names, got {s['label']!r}")
        steps[key] = data[key]
    if data["kind"] == "lasso" and not steps["cycle"]:
        raise bad("a lasso witness needs a non-empty 'cycle'")
    if data["kind"] == "stuck" and (steps["cycle"] or not steps["prefix"]):
        raise bad("a stuck witness has a non-empty 'prefix' and an empty 'cycle'")
    return system, f, steps["prefix"], steps["cycle"]


def replay_witness(
    witness: str | Path | Mapping,
    controller_factory: Callable[[Mapping, CTS, spot.formula], Controller | None] = no_controller,
    *,
    controller: Controller | None = None,
) -> ReplayResult:
    """Re-walk a witness on its own system and check that it shows a violation.

    Independent of :func:`check_closed_loop`: it reads only the file. Every
    step must be a real transition ``x' ∈ Post(x, u)``; when the controller
    can be had (``controller``, or rebuilt by ``controller_factory`` from
    the recorded description) every input must be offered, every recorded
    memory must be the controller's, and a lasso's last step must return to
    the configuration (state *and* memory) of ``cycle[0]``. A lasso's word
    must be accepted for ``!φ`` (Spot); a stuck witness's last configuration
    must offer nothing or an input with no successor.

    Raises
    ------
    WitnessError
        only for a malformed file; a witness that does not replay is a
        verdict (``ok=False`` with the reasons in ``problems``).
    """
    data, source = _load_witness(witness)
    system, f, prefix, cycle = _validate(data, source)
    kind, x0 = data["kind"], data["initial"]
    problems: list[str] = []
    desc = data["controller"]
    checked = [f"system: {system.n_states} states, {system.n_inputs} inputs, {system.n_transitions} transitions "
               "(field 'system')",
               f"formula: {canonical_text(f)} (field 'formula')"]
    if controller is None:
        try:
            controller = controller_factory(desc, system, f)
        except WitnessError as exc:
            raise WitnessError(f"{source}: {exc}") from None
        if controller is not None:
            opts = ", ".join(f"{k}={desc[k]}" for k in ("until", "selection", "rules") if k in desc)
            checked.append(f"controller: {desc.get('kind')} ({opts or 'default options'}) rebuilt from field "
                           f"'controller' for the witness's formula")
            # everything confirmed is derived from the witness's own fields: the controller is
            # rebuilt for field 'formula', and must be the controller the witness describes
            again = describe_controller(controller).get("formula")
            if "formula" in desc and again is not None and again != desc["formula"]:
                problems.append(f"the controller rebuilt for the witness's formula (field 'formula') has formula "
                                f"{again!r}, but field 'controller.formula' says {desc['formula']!r}: the "
                                "witness does not describe one run of one controller")
        else:
            checked.append("controller: not rebuilt (field 'controller' is of kind 'none'): steps checked against "
                           "the system only")
    else:
        checked.append("controller: the one given by the caller")
    path = prefix + cycle
    m_in = system.n_inputs
    if path[0]["state"] != x0:
        problems.append(f"the first step is at state {path[0]['state']}, not at the initial state {x0}")
    mem = controller.initial_memory(x0) if controller is not None else None
    mems: list = []
    empty_offer_seen = False
    for i, s in enumerate(path):
        where = f"prefix[{i}]" if i < len(prefix) else f"cycle[{i - len(prefix)}]"
        x, u = s["state"], s["input"]
        if "label" in s and sorted(s["label"]) != sorted(system.label_of(x)):
            problems.append(f"{where}: recorded label {s['label']} is not L({x}) = {sorted(system.label_of(x))}")
        last_stuck = kind == "stuck" and i == len(path) - 1
        if controller is not None:
            mems.append(mem)
            if "memory" in s and not _recorded_memory_is(s["memory"], mem, controller):
                problems.append(f"{where}: recorded memory {s['memory']!r} is not the controller's "
                                f"{memory_to_json(mem, controller)!r}")
            offered = [int(v) for v in np.asarray(controller.control(x, mem)).ravel().tolist()]
            if u is not None and u not in offered:
                problems.append(f"{where}: input {u} is not offered at state {x} (offered: {offered})")
            if last_stuck and u is None:
                if offered:
                    problems.append(f"{where}: the configuration is not stuck: it offers {offered}")
                else:
                    empty_offer_seen = True
        if last_stuck:
            break
        if u is None:
            problems.append(f"{where}: a step that moves needs an input")
            break
        nxt = path[i + 1] if i + 1 < len(path) else cycle[0]
        ok_pair = 0 <= u < m_in and system.pair_nonempty[x * m_in + u]
        if not ok_pair or nxt["state"] not in system.post(x, u).tolist():
            problems.append(f"{where}: {nxt['state']} is not a successor of state {x} under input {u}")
        if controller is not None:
            mem = controller.update(mem, x, u, nxt["state"])
    else:
        if kind == "lasso" and controller is not None and mems:
            back = mems[len(prefix)]
            if not (mem == back and _json_equal(memory_to_json(mem, controller), memory_to_json(back, controller))):
                problems.append(f"the cycle does not close: memory {memory_to_json(mem, controller)!r} after the "
                                f"last step, {memory_to_json(back, controller)!r} at cycle[0]")
    checked.append(f"{len(path)} steps from state {x0}: each x' in Post(x, u) of the system"
                   + (", each input offered by the controller with the recorded memory" if controller is not None
                      else ""))
    if kind == "lasso" and controller is not None:
        checked.append("the cycle closes in state and controller memory")
    replays = not problems
    violates: bool | None
    if kind == "lasso":
        checked.append(f"Spot accepts the lasso's word (labels from field 'system') for !({canonical_text(f)})")
        violates = lasso_word_violates(f, [system.label_of(s["state"]) for s in prefix],
                                       [system.label_of(s["state"]) for s in cycle], system.ap)
        if not violates:
            problems.append(f"Spot does not accept the lasso's word for !({f}): the word satisfies the formula")
    else:
        checked.append("the last configuration is stuck (a deadlock, a blocked input or an empty offer)")
        x, u = path[-1]["state"], path[-1]["input"]
        blocked = u is not None and not (0 <= u < m_in and system.pair_nonempty[x * m_in + u])
        if u is not None and not blocked:
            problems.append(f"the last step's input {u} has successors at state {x}: not stuck")
            violates = False
        elif blocked or empty_offer_seen or not system.admissible[x].any():
            # a blocked input and a deadlock are facts of the system; an empty
            # offer was asked of the controller above
            violates = True
        elif controller is not None:
            violates = False
        else:
            violates = None
            problems.append("the controller could not be rebuilt, so an empty offer cannot be confirmed")
    return ReplayResult(ok=bool(replays and violates), replays=replays, violates=violates,
                        controller_checked=controller is not None, kind=kind, initial=x0, problems=problems,
                        checked=checked)
