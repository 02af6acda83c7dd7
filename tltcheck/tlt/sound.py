"""The sound rules: a TLT construction whose claims hold (rule set ``sound``, docs/rules.md).

The paper's tree claims a state when every node's set holds it; nothing
checks that *one* policy serves every node at once. This rule set keeps
the tree and its online controller and adds the three things the claim
needs (the argument, operator by operator, is in docs/rules.md):

1. **Progress.** An until node offers only inputs one layer down
   (``R_{k(x)-1}``), so a pending until is fulfilled within ``k(x)`` steps
   as long as it is pending; ``G p`` re-instantiates ``p`` at every step.
2. **Commitment.** A disjunction offers the control set of *one* child: the
   first, in canonical order, that holds the state. The task is updated with
   that choice: the progressed task is the progression of the *committed*
   formula (``p`` for ``p | q``; ``q`` for ``p U q`` on ``Y_q``, else
   ``p & X(p U q)``; ``p & X G p`` for ``G p``), which implies the task. No
   run can alternate between disjuncts forever.
3. **Consistency.** The tasks the committed progression reaches from the
   formula are finitely many (canonical boolean form). Each task's claim is
   the greatest set of states from which its committed control set has an
   input whose every successor lies in the claim of the next task: a
   greatest fixpoint over the tasks, each step a ``Pre`` on the system.
   From a claimed state the controller is never stuck.

4. **Recurrence.** ``G ψ`` over a temporal ``ψ`` is the greatest ``Y = RCI(ψ_Y ∩ Y)``
   with ``ψ``'s until layers inside ``Y`` (a Büchi game's ``νY.μZ``); generalised
   Büchi conditions are met in turn (:func:`recurrence_chain`), and an invariant
   whose eventualities hold from the next step need not spawn them beside other
   obligations (:func:`lazy_invariant`).

The node sets themselves are built by the reachability operators (``Pre``,
``R``, ``RCI``, fixpoints over them); the automaton and the game are never used.

Examples
--------
The ``G F a`` counterexample of the paper's rules: ``x -u-> y -> z -> z``,
``x -v-> x``, ``a`` at ``y``; no strategy visits ``a`` twice.

>>> from tltcheck.system import CTS
>>> from tltcheck.tlt.tree import build_tree
>>> s = CTS.from_edges(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [1, 0, 2, 2], {"a": [1]})
>>> build_tree(s, "G F a").root.tolist(), build_tree(s, "G F a", rules="sound").root.tolist()
([True, False, False], [False, False, False])
>>> build_tree(s, "F a", rules="sound").root.tolist()
[True, True, False]
"""

from __future__ import annotations

import numpy as np
import spot

from ..logic import canonical_text, to_tree_form
from .monitor import Monitor
from .operators import good_pairs, max_successor_layer, pre, rci, reach
from .paper import PaperRules, paper_approximation
from .rules import RuleSet, register_rules

__all__ = ["SoundRules", "Closure", "Plan"]

_TT = spot.formula.tt()


@register_rules
class SoundRules(RuleSet):
    """Progress, commitment and consistency on top of the paper's sets: ``certified = root``.

    Its only until variant is ``layered`` (progress is part of the argument);
    leaves are cut to ``Live``.
    """

    name = "sound"
    PARAMS = {"until": ("layered",)}
    sound = True
    own_update = True
    SELECTIONS = ("any", "time-optimal", "first", "lexicographic")

    _sets = PaperRules(until="layered")

    # ------------------------------------------------------------------ tree
    def make_node(self, builder, f: spot.formula):
        k = f.kind()
        if k == spot.op_And:
            n = _sequenced_node(self, builder, f)
            if n is None:
                n = _invariant_and(builder, f)
            if n is not None:
                return n
        elif k == spot.op_G and not f[0].is_boolean():
            chained = recurrence_chain(f)
            if chained is not None:
                return builder.node(to_tree_form(chained))
            return _recurrent_node(builder, f)
        return self._sets.make_node(builder, f)

    def approximation(self, node) -> str:
        # the node sets are the paper's; the claim (the task level) is the rule set's
        return paper_approximation(node)

    def claim(self, builder, node, monitor=None) -> np.ndarray:
        if exact_combination(node.formula):
            # the fixpoint removes nothing there (docs/rules.md; a test compares): the
            # claim is the node's set, without the closure
            return node.set
        return closure(builder, monitor).plan(node.formula).claim

    def claim_approximation(self, builder, node) -> str:
        return "under"

    # ------------------------------------------------------------ controller
    def control_all(self, ctl, node) -> np.ndarray:
        return closure(ctl.builder, ctl.monitor).commit(node)[1]

    def control_at(self, ctl, node, x: int) -> np.ndarray:
        return closure(ctl.builder, ctl.monitor).commit(node)[1][x]

    def control_set_at(self, ctl, task, x: int) -> np.ndarray:
        return closure(ctl.builder, ctl.monitor).plan(task).offered[x]

    def offered_all(self, ctl, task) -> np.ndarray:
        plan = closure(ctl.builder, ctl.monitor).plan(task)
        return _select(ctl, plan)

    def offered_at(self, ctl, task, x: int) -> np.ndarray:
        return self.offered_all(ctl, task)[x]

    def next_task(self, ctl, task, x: int, u: int, x_next: int):
        c = closure(ctl.builder, ctl.monitor)
        plan = c.plan(task)
        j = int(plan.nxt[x])
        # a state the plan does not hold is stuck: no step leaves it under this controller
        return c.tasks[j].formula if j >= 0 else c.monitor.progress(task, ctl.system.label_of(x))

    def shared_monitor(self, builder) -> Monitor:
        """The monitor of the builder's closure: a controller shares it, so that its tasks
        are those the tree's claim was computed with."""
        return closure(builder).monitor

    def update_classes(self, ctl, task):
        plan = closure(ctl.builder, ctl.monitor).plan(task)
        n = ctl.system.n_states
        return plan.nxt.astype(np.int64), np.zeros(n, dtype=np.int64)


#: Untils a conjunction sequences at most (the right child has one disjunct per until,
#: each a conjunction of the others: 2^k nodes); beyond, the paper's intersection
MAX_SEQUENCED = 4


def _is_until(g: spot.formula) -> bool:
    return g.kind() in (spot.op_U, spot.op_F)


def _until_parts(g: spot.formula) -> tuple[spot.formula, spot.formula]:
    return (_TT, g[0]) if g.kind() == spot.op_F else (g[0], g[1])


def sequencing(f: spot.formula) -> tuple[spot.formula, spot.formula] | None:
    """For a conjunction ``f = G g_1 & … & (p_1 U q_1) & …`` of at least two untils, or of
    untils and ``G`` conjuncts: ``(left, right)`` with ``f ≡ left U right`` (docs/rules.md,
    "sequencing"); ``None`` for any other shape.

    ``left = p_1 & … & G g_1 & …`` and ``right = ∨_i (q_i & ∧_{j≠i} (p_j U q_j) & G g_1 & …)``:
    the untils progress together and whichever is fulfilled first is fulfilled first; the
    ``G`` conjuncts hold on the way and after. Only the formula's own subformulas appear,
    so the tasks the controller progresses stay finitely many.

    Examples
    --------
    >>> from tltcheck.logic import canonical_text
    >>> [canonical_text(g) for g in sequencing(spot.formula("F a & F b"))]
    ['1', '(Fa & b) | (Fb & a)']
    >>> [canonical_text(g) for g in sequencing(spot.formula("G c & (a U b)"))]
    ['Gc & a', 'Gc & b']
    >>> sequencing(spot.formula("F a & G b & c")) is None
    True
    """
    kids = list(f)
    us = sorted((g for g in kids if not g.is_boolean() and _is_until(g)), key=canonical_text)
    gs = [g for g in kids if g.kind() == spot.op_G]
    if len(us) + len(gs) != len(kids) or not us or len(us) + len(gs) < 2 or len(us) > MAX_SEQUENCED:
        return None
    if any(not _until_parts(u)[0].is_boolean() for u in us) or any(not g[0].is_boolean() for g in gs):
        return None
    parts = [_until_parts(u) for u in us]
    left = spot.formula.And([p for p, _ in parts] + gs)
    right = spot.formula.Or([spot.formula.And([q] + us[:i] + us[i + 1:] + gs) for i, (_, q) in enumerate(parts)])
    return left, right


def _sequenced_node(rules, builder, f: spot.formula):
    """The node of a conjunction with untils that must progress together (``None``: the paper's)."""
    kids = list(f)
    xs = [g for g in kids if g.kind() == spot.op_X]
    gs = [g for g in kids if g.kind() == spot.op_G]
    if len(xs) > 1 or len(gs) > 1:
        # X a & X b = X(a & b) and G a & G b = G(a & b): one input serves both
        merged = [g for g in kids if g.kind() not in (spot.op_X, spot.op_G)]
        if xs:
            merged.append(spot.formula.X(spot.formula.And([g[0] for g in xs])))
        if gs:
            merged.append(spot.formula.G(spot.formula.And([g[0] for g in gs])))
        return builder.node(to_tree_form(spot.formula.And(merged)))
    us = [g for g in kids if not g.is_boolean() and _is_until(g)]
    ors = sorted((g for g in kids if g.kind() == spot.op_Or and not g.is_boolean()), key=canonical_text)
    if ors and us and len(ors[0]) <= MAX_SEQUENCED:
        # (A | B) & C = (A & C) | (B & C): each disjunct's untils can then progress together,
        # and the disjunction commits to one of them
        rest = [g for g in kids if g is not ors[0]]
        return builder.node(to_tree_form(spot.formula.Or([spot.formula.And([d] + rest) for d in ors[0]])))
    if not us or len(us) + len(gs) < 2 or len(us) > MAX_SEQUENCED:
        return None
    if any(not _until_parts(u)[0].is_boolean() for u in us) or any(not g[0].is_boolean() for g in gs):
        # a conjunct that spawns untils at every step (G over a temporal formula, an until whose
        # left side is temporal) would join the group again and again and reset its layers:
        # the untils then progress each on its own (docs/rules.md, "sequencing")
        return None
    core = us + gs
    if len(core) < len(kids):
        # the state formulas and other conjuncts beside the sequenced core
        others = [builder.node(g) for g in kids if g not in core]
        c = builder.node(spot.formula.And(core))
        acc = c.set.copy()
        for o in others:
            acc &= o.set
        return builder._new("and", f, acc, others + [c])
    left_f, right_f = sequencing(f)
    left, right = builder.node(to_tree_form(left_f)), builder.node(to_tree_form(right_f))
    r = reach(builder.system, left.set, right.set)
    # an until node whose formula is the conjunction itself: the controller's committed
    # continuation is ``left & X f``, in the formula's own subformulas
    return builder._new("until", f, r.mask.copy(), [left, right], r)


def recurrence_chain(f: spot.formula) -> spot.formula | None:
    """``G(s & F φ_1 & … & F φ_k)`` (state ``s`` and ``φ_i``, ``k ≥ 2``, in canonical order) as
    ``G(s & F(φ_1 & F(φ_2 & … F φ_k)))``, an LTL equivalence (``GF φ_1 & GF φ_2 ≡ GF(φ_1 & F φ_2)``):
    one eventuality at a time, met in turn (a generalised Büchi game's counter, as the
    formula's own subformulas); ``None`` for any other shape.

    Examples
    --------
    >>> str(recurrence_chain(spot.formula("G(F a & F b)")))
    'GF(a & Fb)'
    >>> str(recurrence_chain(spot.formula("G(c & F a & F b & F d)")))
    'G(c & F(a & F(b & Fd)))'
    >>> recurrence_chain(spot.formula("G(F a & (b | F c))")) is None, recurrence_chain(spot.formula("G(F a & F X b)")) is None
    (True, True)
    """
    if f.kind() != spot.op_G:
        return None
    kids = list(f[0]) if f[0].kind() == spot.op_And else [f[0]]
    fs = sorted((g for g in kids if g.kind() == spot.op_F), key=canonical_text)
    state = [g for g in kids if g.is_boolean()]
    if len(fs) < 2 or len(fs) + len(state) != len(kids) or not all(g[0].is_boolean() for g in fs):
        # state eventualities only: a chain over temporal ones would merge with the G's it
        # spawns into ever larger chains, and the tasks would no longer be finitely many
        return None
    chain = fs[-1]
    for g in reversed(fs[:-1]):
        chain = spot.formula.F(spot.formula.And([g[0], chain]))
    return spot.formula.G(spot.formula.And(state + [chain]))


def lazy_invariant(f: spot.formula) -> bool:
    """``G ψ`` with ``ψ`` a conjunction of state formulas and at least one ``F``: then
    ``s & X G ψ`` implies ``G ψ`` (an eventuality holds now if it holds from the next step on), so
    beside other obligations the invariant need not spawn its eventualities (docs/rules.md).

    >>> [lazy_invariant(spot.formula(g)) for g in ("GFa", "G(b & F(a & Fc))", "G(!a | Fb)", "Gb")]
    [True, True, False, False]
    """
    if f.kind() != spot.op_G or f[0].is_boolean():
        return False
    kids = list(f[0]) if f[0].kind() == spot.op_And else [f[0]]
    return all(g.is_boolean() or g.kind() == spot.op_F for g in kids)


def _relativized(builder, n, inv: np.ndarray, key: spot.formula):
    """The subtree ``n`` with every until's layers computed inside ``inv`` (the set of the
    invariant ``key = G ψ`` the subtree lives under): ``R(Y_p ∩ inv, Y_q ∩ inv)``.

    Leaves and ``G`` nodes are shared (a ``G`` node has its own invariant); the copies are
    memoised by ``(formula, key)``, so that a pending until is the same node whether the
    invariant's child spawned it or a task holds it beside the invariant (docs/rules.md,
    "recurrence").
    """
    if n.kind in ("leaf", "always"):
        return n
    table = builder.__dict__.setdefault("_sound_relativized", {})
    got = table.get((n.formula, key))
    if got is None:
        kids = [_relativized(builder, c, inv, key) for c in n.children]
        if n.kind != "until" and all(a is b for a, b in zip(kids, n.children)):
            got = n
        else:
            mask, r = _relativized_step(builder.system, n.kind, [c.set for c in kids], inv)
            got = builder._new(n.kind, n.formula, mask, kids, r)
        table[(n.formula, key)] = got
    return got


def _relativized_set(builder, n, inv: np.ndarray, memo: dict) -> np.ndarray:
    """The set of :func:`_relativized` ``(n, inv)`` without building nodes (the fixpoint's step)."""
    if n.kind in ("leaf", "always"):
        return n.set
    if n.id not in memo:
        kids = [_relativized_set(builder, c, inv, memo) for c in n.children]
        memo[n.id] = _relativized_step(builder.system, n.kind, kids, inv)[0]
    return memo[n.id]


def _relativized_step(s, kind: str, kids: list[np.ndarray], inv: np.ndarray):
    """``(set, reach result or None)`` of a node of ``kind`` over its children's sets, its
    until layers inside ``inv``."""
    if kind == "until":
        r = reach(s, kids[0] & inv, kids[1] & inv)
        return r.mask.copy(), r
    if kind == "next":
        return pre(s, kids[0]), None
    acc = kids[0].copy()
    for c in kids[1:]:
        if kind == "and":
            acc &= c
        else:
            acc |= c
    return acc, None


def _recurrent_node(builder, f: spot.formula):
    """``G ψ`` with a temporal ``ψ``: the greatest ``Y = RCI(ψ_Y ∩ Y)``, where ``ψ_Y`` is ``ψ``
    with the layers of its untils inside ``Y`` (a Büchi game's ``νY.μZ``: the states from which
    ``ψ``'s eventualities can be met again and again without leaving ``Y``). The child is the
    relativized ``ψ``, so that its until instances progress on layers inside ``Y``."""
    s = builder.system
    child = builder.node(f[0])
    inv = rci(s, child.set)
    while inv.any():
        nxt = rci(s, _relativized_set(builder, child, inv, {}) & inv)
        if np.array_equal(nxt, inv):
            break
        inv = nxt
    return builder._new("always", f, inv, [_relativized(builder, child, inv, f)])


def _invariant_and(builder, f: spot.formula):
    """A conjunction beside an invariant ``G ψ`` over a temporal ``ψ`` (after the merge of the
    ``G`` conjuncts, at most one): its other conjuncts with their untils' layers inside the
    invariant's set, where every run from the conjunction stays (``None``: no such ``G``)."""
    kids = list(f)
    gs = [g for g in kids if g.kind() == spot.op_G and not g[0].is_boolean()]
    if len(gs) != 1:
        return None
    g = builder.node(gs[0])
    parts = [g if h is gs[0] else _relativized(builder, builder.node(h), g.set, g.formula) for h in kids]
    acc = g.set.copy()
    for c in parts:
        acc &= c.set
    return builder._new("and", f, acc, parts)


def _lazy_child(n):
    """The lazy invariant of an ``and`` node that has other temporal conjuncts (``None``: none)."""
    lazy = [c for c in n.children if c.kind == "always" and lazy_invariant(c.formula)]
    others = [c for c in n.children if c.kind != "always" and not c.formula.is_boolean()]
    return lazy[0] if len(lazy) == 1 and others else None


def exact_combination(f: spot.formula) -> bool:
    """A boolean combination of state formulas and one temporal subformula ``X s``,
    ``F s``, ``G s`` or ``s U t`` (state ``s``, ``t``): where the sound rules claim the
    paper's set, every state of it keeping the committed control set non-empty and
    leading into the next task's set (docs/rules.md).

    >>> [exact_combination(spot.formula(f)) for f in ("a U b", "a & (b | F a)", "F a & F b", "G F a")]
    [True, True, False, False]
    """
    temporal: set[spot.formula] = set()

    def walk(g: spot.formula) -> bool:
        if g.is_boolean():
            return True
        k = g.kind()
        if k in (spot.op_And, spot.op_Or):
            return all(walk(h) for h in g)
        temporal.add(g)
        if k in (spot.op_X, spot.op_F, spot.op_G):
            return g[0].is_boolean()
        return k == spot.op_U and g[0].is_boolean() and g[1].is_boolean()

    return walk(f) and len(temporal) <= 1


def _select(ctl, plan: "Plan") -> np.ndarray:
    got = plan.selected.get(ctl.selection)
    if got is not None:
        return got
    offered = plan.offered
    if ctl.selection == "any" or not offered.shape[1]:
        out = offered
    elif ctl.selection == "first":
        out = np.zeros_like(offered)
        rows = np.flatnonzero(offered.any(axis=1))
        out[rows, np.argmax(offered[rows], axis=1)] = True
    elif ctl.selection == "lexicographic":  # the paper's cost of each conjunct in turn
        out = offered.copy()
        for c in ctl.conjuncts(ctl.builder.node(plan.formula), ctl._rank):
            cost = np.where(out, ctl._costs_all(c), np.iinfo(np.int64).max)
            out &= cost == cost.min(axis=1, keepdims=True)
    else:  # time-optimal: the least worst-case layer of the pending untils (the paper's cost)
        cost = np.where(offered, ctl._costs_all(ctl.builder.node(plan.formula)), np.iinfo(np.int64).max)
        out = offered & (cost == cost.min(axis=1, keepdims=True))
    out.flags.writeable = False
    plan.selected[ctl.selection] = out
    return out


class Plan:
    """One task of the closure: its committed control and next tasks, and its claim.

    Attributes
    ----------
    formula : spot.formula
    holds : bool mask
        States where the committed structure holds (before the consistency fixpoint).
    cset : bool array (states × inputs)
        The committed control set (before the fixpoint).
    nxt : int array over states
        Index (in :attr:`Closure.tasks`) of the task after a step from the state; -1 where not held.
    claim : bool mask
        The greatest consistent subset of :attr:`holds`.
    offered : bool array (states × inputs)
        ``cset`` restricted to inputs whose successors all lie in the next task's claim.
    """

    __slots__ = ("formula", "index", "holds", "cset", "nxt", "claim", "offered", "selected", "succ", "_into")

    def __init__(self, formula, index, holds, cset, nxt):
        self.formula, self.index = formula, index
        self.holds, self.cset, self.nxt = holds, cset, nxt
        self.claim = holds.copy()
        self.offered = cset.copy()
        self.succ = np.unique(nxt[nxt >= 0])
        self.selected: dict[str, np.ndarray] = {}
        self._into = None

    def into_claim(self, system) -> np.ndarray:
        """``{(x, u) : ∅ ≠ Post(x, u) ⊆ claim}`` (states × inputs), kept until the claim changes."""
        if self._into is None:
            self._into = good_pairs(system, self.claim).reshape(system.n_states, system.n_inputs)
        return self._into


def closure(builder, monitor: Monitor | None = None) -> "Closure":
    """The closure of the sound rules on a tree builder, with the tasks in ``monitor``'s
    canonical form (default: the builder's own monitor, which a controller of the
    rule set shares unless it is given another, as the adaptive controller does)."""
    table = builder.__dict__.setdefault("_sound_closures", {})
    key = None if monitor is None else id(monitor)
    got = table.get(key)
    if got is None or (monitor is not None and got.monitor is not monitor):
        if monitor is None:
            monitor = Monitor("bdd")
        got = table[key] = Closure(builder, monitor)
        if key is None:
            table[id(monitor)] = got
    return got


class Closure:
    """The tasks the committed progression reaches, with their consistent claims.

    Formulas of committed structures are interned (``_fid``); a task is
    planned once and its plan is final (the tasks it reaches were planned
    before the fixpoint that settles it ran).
    """

    def __init__(self, builder, monitor: Monitor):
        self.builder = builder
        self.system = builder.system
        self.monitor = monitor
        self.tasks: list[Plan] = []
        self._task_of: dict[spot.formula, int] = {}
        self._formulas: list[spot.formula] = []
        self._fid: dict[spot.formula, int] = {}
        self._commit: dict[int, tuple] = {}
        self._or_busy: set[int] = set()
        s = self.system
        self._labels = s.label_rows[1] if s.n_states and s.labels.shape[1] else np.zeros(s.n_states, dtype=np.int64)
        self._label_rep: dict[int, int] = {}
        for x, c in enumerate(self._labels.tolist()):
            self._label_rep.setdefault(c, x)
        self._into: dict[int, tuple] = {}

    # ------------------------------------------------------------ interning
    def _id(self, f: spot.formula) -> int:
        got = self._fid.get(f)
        if got is None:
            got = self._fid[f] = len(self._formulas)
            self._formulas.append(f)
        return got

    def _into_all(self, target: np.ndarray) -> np.ndarray:
        key = id(target)
        got = self._into.get(key)
        if got is None or got[0] is not target:
            s = self.system
            got = self._into[key] = (target, good_pairs(s, target).reshape(s.n_states, s.n_inputs))
        return got[1]

    def _and(self, parts: list[np.ndarray], extra: spot.formula | None = None) -> np.ndarray:
        """Per state: the id of ``And`` of the committed formulas ``parts[i][x]`` (and ``extra``),
        -1 where a part is -1."""
        n = self.system.n_states
        out = np.full(n, -1, dtype=np.int64)
        cols = np.stack(parts, axis=1) if parts else np.zeros((n, 0), dtype=np.int64)
        ok = (cols >= 0).all(axis=1)
        if not ok.any():
            return out
        rows, inv = np.unique(cols[ok], axis=0, return_inverse=True)
        ids = np.empty(len(rows), dtype=np.int64)
        for i, r in enumerate(rows.tolist()):
            fs = [self._formulas[j] for j in r]
            if extra is not None:
                fs.append(extra)
            ids[i] = self._id(spot.formula.And(fs))
        out[ok] = ids[np.asarray(inv).reshape(-1)]
        return out

    # ------------------------------------------------------ committed control
    def commit(self, node) -> tuple[np.ndarray, np.ndarray]:
        """``(cid, cset)`` of ``node``: per state the id of the committed formula
        (-1 where the node does not hold or offers nothing) and the committed
        control set (states × inputs)."""
        got = self._commit.get(node.id)
        if got is not None and got[0] is node:
            return got[1], got[2]
        cid, cset = self._commit_fresh(node)
        cset.flags.writeable = False
        self._commit[node.id] = (node, cid, cset)
        return cid, cset

    def _commit_fresh(self, n) -> tuple[np.ndarray, np.ndarray]:
        s, b = self.system, self.builder
        nS, m = s.n_states, s.n_inputs
        k = n.kind
        if k == "leaf":
            holds = n.set
            cset = self._into_all(b.live) & holds[:, None]
            cid = np.where(holds & cset.any(axis=1), self._id(_TT), -1)
        elif k == "and":
            lazy = _lazy_child(n)
            parts = [self._lazy_commit(c) if c is lazy else self.commit(c) for c in n.children]
            cset = np.ones((nS, m), dtype=bool)
            for _, c in parts:
                cset &= c
            cid = self._and([p[0] for p in parts])
        elif k == "or":
            # one child: the first in canonical order (process-independent) whose own task claims
            # the state, else the first that holds it (a heuristic: any choice keeps the argument)
            kids = sorted(n.children, key=lambda c: canonical_text(c.formula))
            cid = np.full(nS, -1, dtype=np.int64)
            cset = np.zeros((nS, m), dtype=bool)
            commits = [self.commit(c) for c in kids]
            claims = self._child_claims(n, kids)
            for claim in (claims, None):
                for (ccid, ccset), good in zip(commits, claims if claim is not None else [None] * len(kids)):
                    take = (cid < 0) & (ccid >= 0)
                    if good is not None:
                        take &= good
                    cid[take] = ccid[take]
                    cset[take] = ccset[take]
        elif k == "next":
            cset = self._into_all(n.children[0].set) & n.set[:, None]
            cid = np.where(n.set, self._id(n.formula), -1)
        elif k == "always":
            pcid, pcset = self.commit(n.children[0])
            cset = self._into_all(n.set) & pcset & n.set[:, None]
            cid = self._and([pcid], spot.formula.X(n.formula))
        elif k == "until":
            left, right = n.children
            qcid, qcset = self.commit(right)
            pcid, pcset = self.commit(left)
            layer = n.reach.layer.astype(np.int64)
            down = max_successor_layer(s, n.reach.layer) <= (layer - 1)[:, None]
            step = pcset & down & (layer >= 1)[:, None]
            cont = self._and([pcid], spot.formula.X(n.formula))
            follow = qcid >= 0
            cid = np.where(follow, qcid, cont)
            cset = np.where(follow[:, None], qcset, step)
        else:
            raise AssertionError(f"unknown node kind {k}")
        cset = cset & (cid >= 0)[:, None]
        cid = np.where(cset.any(axis=1), cid, -1)
        return cid, cset

    def _child_claims(self, n, kids) -> list[np.ndarray] | None:
        """The claim of each child's own task (``None`` when ``n``'s are being computed already:
        a task reached from a child holds the disjunction again)."""
        if n.id in self._or_busy:
            return None
        self._or_busy.add(n.id)
        try:
            return [self.commit(c)[0] >= 0 if c.formula.is_boolean() else self.plan(c.formula).claim
                    for c in kids]
        finally:
            self._or_busy.discard(n.id)

    def _lazy_commit(self, g) -> tuple[np.ndarray, np.ndarray]:
        """A lazy invariant ``G(s & F χ …)`` beside other obligations: ``s & X G(…)``, with the
        inputs that keep its set and ``s``'s (no eventuality spawned)."""
        child = g.children[0]
        leaves = [c for c in child.children if c.kind == "leaf"] if child.kind == "and" else []
        parts = [self.commit(c) for c in leaves]
        cset = self._into_all(g.set) & g.set[:, None]
        for _, c in parts:
            cset = cset & c
        cid = self._and([p[0] for p in parts], spot.formula.X(g.formula))
        return cid, cset

    # ------------------------------------------------------------- closure
    def plan(self, formula: spot.formula) -> Plan:
        """The plan of the task ``formula`` (tree form), with every task it reaches."""
        j = self._task_of.get(formula)
        if j is not None:
            return self.tasks[j]
        start = len(self.tasks)
        todo = [formula]
        self._add(formula)
        while todo:
            f = todo.pop()
            todo.extend(self._expand(self.tasks[self._task_of[f]]))
        self._settle(range(start, len(self.tasks)))
        return self.tasks[self._task_of[formula]]

    def _add(self, f: spot.formula) -> None:
        node = self.builder.node(f)
        cid, cset = self.commit(node)
        idx = len(self.tasks)
        self._task_of[f] = idx
        # nxt holds committed-formula ids until _expand maps them to tasks
        self.tasks.append(Plan(f, idx, cid >= 0, cset, cid))

    def _expand(self, plan: Plan) -> list[spot.formula]:
        cid = plan.nxt
        n = len(cid)
        nxt = np.full(n, -1, dtype=np.int64)
        held = np.flatnonzero(cid >= 0)
        out = []
        if len(held):
            L = int(self._labels.max()) + 1 if n else 1
            key = cid[held] * L + self._labels[held]
            uniq, inv = np.unique(key, return_inverse=True)
            tasks = np.empty(len(uniq), dtype=np.int64)
            for i, kv in enumerate(uniq.tolist()):
                f = self._formulas[kv // L]
                g = self.monitor.progress(f, self.system.label_of(self._label_rep[kv % L]))
                if g not in self._task_of:
                    self._add(g)
                    out.append(g)
                tasks[i] = self._task_of[g]
            nxt[held] = tasks[np.asarray(inv).reshape(-1)]
        plan.nxt = nxt
        plan.succ = np.unique(nxt[nxt >= 0])
        return out

    def _settle(self, new) -> None:
        """The consistency fixpoint over the new tasks (the old ones are final)."""
        new = list(new)
        newset = set(new)
        users: dict[int, list[int]] = {j: [] for j in new}
        for j in new:
            for t in self.tasks[j].succ.tolist():
                if t in newset:
                    users[t].append(j)
        todo = list(new)
        queued = set(todo)
        while todo:
            j = todo.pop()
            queued.discard(j)
            p = self.tasks[j]
            ok = np.zeros_like(p.cset)
            for t in p.succ.tolist():
                rows = p.nxt == t
                ok[rows] = p.cset[rows] & self.tasks[t].into_claim(self.system)[rows]
            claim = ok.any(axis=1) & p.claim
            ok &= claim[:, None]
            changed = bool((claim != p.claim).any())
            p.offered = ok
            if changed:
                p.claim = claim
                p._into = None
                for u in users.get(j, ()):
                    if u not in queued:
                        queued.add(u)
                        todo.append(u)
        for j in new:
            p = self.tasks[j]
            p.claim.flags.writeable = False
            p.offered.flags.writeable = False
