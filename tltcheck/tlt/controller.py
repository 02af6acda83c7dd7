"""The online TLT controller (docs/semantics.md §5), the method under test.

The controller's memory is the current task ``ψ`` (a formula in tree form).
At state ``x`` it offers ``C_ψ(x) ⊆ U(x)``, computed on the tree of ``ψ`` by
the paper's three steps: every set node that holds ``x`` gets the inputs
that keep the run feasible for its operator (construct), fragments without
logic operators collapse to one control set (compress), and ``∧``/``∨``
combine them bottom-up (backtrack). In one recursive pass:

- state formula holding at ``x``: ``{u : Post(x,u) ⊆ Live}``;
- ``p & q``: ``C_p ∩ C_q``;  ``p | q``: union over the children holding ``x``;
- ``X p``: ``{u : Post(x,u) ⊆ Y_p}``;
- ``G p``: ``{u : Post(x,u) ⊆ RCI(Y_p)} ∩ C_p``;
- ``p U q``: ``C_q`` if ``x ∈ Y_q``, else ``C_p ∩ {u : Post(x,u) ⊆ T}`` with
  ``T = R(Y_p, Y_q)`` (variant ``set``) or ``T = R_{k(x)-1}`` (``layered``);

and every node that does not hold ``x`` offers nothing. After the system
moves, the task is progressed through the label of the state it left.

A *selection* says which inputs of the set may be used: ``any`` (all: the
least-restrictive claim), ``time-optimal`` (those minimising the worst-case
remaining layer of the pending untils after the step — summed over a
conjunction, the best disjunct of a disjunction — the paper's choice), ``first`` (the
smallest input index, a deterministic rule), ``lexicographic`` (the inputs minimising
the ``time-optimal`` cost of the task's first top-level conjunct, then among
those of the second, …; the paper's Example 4 minimises the completion time of
one conjunct first). The conjuncts are ranked by the optional ``priority`` list
(conjuncts whose canonical text equals a listed formula's, in the list's order),
the rest after them by :func:`~tltcheck.logic.canonical_text` — never by Spot's
operand order, which depends on the order formulas were created in the process
and would make the choice differ between runs.

Examples
--------
>>> from tltcheck.system import CTS
>>> s = CTS.from_edges(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [0, 1, 2, 2], {"a": [2]})
>>> c = TreeController(s, "F a")
>>> d = c.decide(0, c.initial_memory(0))
>>> d.inputs, d.stuck
([0, 1], False)
>>> TreeController(s, "F a", until="layered").decide(0, c.initial_memory(0)).inputs
[1]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np
import spot

from .. import arguments as A
from ..errors import InvalidArgument
from ..logic import canonical_text, parse, to_tree_form
from .monitor import Monitor
from .operators import good_pairs, inputs_into, max_successor_layer
from .rules import DEFAULT_RULES, RuleSet, rule_set, rules_label
from ..system import CTS
from .tree import Node, TreeBuilder, state_formula_mask

__all__ = ["TreeController", "Decision", "UNTIL_VARIANTS", "SELECTIONS", "MONITOR_RULES"]

UNTIL_VARIANTS = ("set", "layered")
SELECTIONS = ("any", "time-optimal", "first", "lexicographic")
#: Optional monitor rules. ``commit-fg``: once the state is in ``RCI(Y_p)``
#: for a top-level conjunct ``F G p`` (``p`` a state formula), replace it by
#: ``G p`` and drop top-level conjuncts ``G s`` (``s`` a state formula) with
#: ``⟦p⟧ ⊆ ⟦s⟧`` on the system — the last step of the paper's Example 4.
MONITOR_RULES = ("commit-fg",)

_INF = 2**40  # "unreachable" layer; sums of many stay far below int64 overflow
_UNREACHED = np.iinfo(np.int32).max  # the same in the 32-bit table of successor layers


@dataclass(frozen=True)
class Decision:
    """What the controller offers at one state: a record, never an exception.

    ``stuck`` is True when ``x ∉ Y_ψ`` or the offered set is empty; ``reason``
    then says which.
    """

    state: int
    task: str
    inputs: list[int]
    control_set: list[int]
    stuck: bool
    reason: str = ""

    def to_dict(self) -> dict:
        """JSON-ready record: ``state``, ``task``, ``inputs``, ``control_set``, ``stuck``, ``reason``."""
        return {"state": self.state, "task": self.task, "inputs": self.inputs,
                "control_set": self.control_set, "stuck": self.stuck, "reason": self.reason}


class TreeController:
    """The TLT controller of docs/semantics.md §5, implementing the controller protocol.

    Parameters
    ----------
    system : CTS
    formula : str or spot.formula
    until : {"set", "layered"}, optional
        The until variant, a parameter of the rule set (``paper``'s default: ``set``).
    selection : {"any", "time-optimal", "first", "lexicographic"}
    simplify : {"bdd", "none", "spot"}
        Canonical form of progressed tasks (see :class:`~tltcheck.tlt.monitor.Monitor`).
    monitor_rules : iterable of str
        Optional monitor rules (:data:`MONITOR_RULES`).
    priority : iterable of str or spot.formula
        For ``lexicographic``: the conjuncts to rank first, in this order.
    builder : TreeBuilder, optional
        Share memoised subtrees with other controllers on the same system (its
        rule set must build the same sets: :meth:`RuleSet.tree_key`).
    rules : RuleSet or str, optional
        The construction (docs/rules.md): ``paper`` (default, with ``until`` as its
        parameter), ``guarded``, ``sound`` or one's own. A rule set without an until
        parameter takes ``until=None``.
    """

    def __init__(
        self,
        system: CTS,
        formula: str | spot.formula,
        until: str | None = None,
        selection: str = "any",
        simplify: str = "bdd",
        monitor_rules: Iterable[str] = (),
        builder: TreeBuilder | None = None,
        priority: Iterable[str | spot.formula] = (),
        rules: RuleSet | str | None = None,
    ):
        """Build the tree of ``formula`` on ``system`` under the rule set (the parameters are
        the class's); every argument is checked here, each error naming it."""
        A.system(system)
        A.formula(formula)
        if until is not None and not isinstance(until, str):
            raise A.type_error("until", until, f"an until variant, one of {UNTIL_VARIANTS}")
        self.rule_set = _resolve_rules(rules, until, builder)
        until = self.rule_set.params.get("until")
        if until is not None and until not in UNTIL_VARIANTS:
            raise InvalidArgument(f"until variant must be one of {UNTIL_VARIANTS}, not {until!r}")
        if not isinstance(selection, str):
            raise A.type_error("selection", selection, f"one of {SELECTIONS}")
        if selection not in SELECTIONS:
            raise InvalidArgument(f"selection must be one of {SELECTIONS}, not {selection!r}")
        if isinstance(monitor_rules, str) or not isinstance(monitor_rules, Iterable):
            raise A.type_error("monitor_rules", monitor_rules, f"a list of monitor rules from {MONITOR_RULES}")
        if not isinstance(simplify, str):
            raise A.type_error("simplify", simplify, "a simplification name ('bdd', 'none', 'spot')")
        if selection not in self.rule_set.SELECTIONS:
            raise InvalidArgument(f"rule set {self.rule_set.name!r} supports the selections "
                                  f"{', '.join(self.rule_set.SELECTIONS)}, not {selection!r}")
        self.rules = tuple(monitor_rules)
        for r in self.rules:
            if not isinstance(r, str):
                raise A.type_error("monitor_rules", r, f"a monitor rule from {MONITOR_RULES}")
            if r not in MONITOR_RULES:
                raise InvalidArgument(f"unknown monitor rule {r!r}; known: {MONITOR_RULES}")
        if self.rules and self.rule_set.own_update:
            raise InvalidArgument(f"rule set {self.rule_set.name!r} updates the task itself (its until rule commits "
                                  f"to G p as soon as the state is in RCI(Y_p), as commit-fg does); "
                                  f"monitor rules do not apply")
        self.system = system
        self.until = until
        self.selection = selection
        self.builder = builder if builder is not None else TreeBuilder(system, rules=self.rule_set)
        shared = self.rule_set.shared_monitor(self.builder)
        if shared is not None and simplify != shared.simplify:
            raise InvalidArgument(f"rule set {self.rule_set.name!r} progresses tasks in the {shared.simplify!r} "
                                  f"canonical form, not {simplify!r}")
        self.monitor = shared if shared is not None else Monitor(simplify)
        if self.builder.system is not system:
            raise InvalidArgument("the tree builder belongs to another system")
        if self.builder.rules.tree_key() != self.rule_set.tree_key():
            raise InvalidArgument(f"the tree builder's rule set {self.builder.rules!r} builds other sets than "
                                  f"{self.rule_set!r}")
        # the initial task keeps the user's syntax (the tree depends on it);
        # only progressed tasks are put in canonical form
        self.formula = to_tree_form(parse(formula, system.ap))
        self.priority = tuple(canonical_text(to_tree_form(parse(f, system.ap))) for f in priority)
        if self.priority and selection != "lexicographic":
            raise InvalidArgument("a conjunct priority is only used by the 'lexicographic' selection")
        self._rank = {text: i for i, text in reversed(list(enumerate(self.priority)))}
        self._cache: dict[tuple[spot.formula, int], np.ndarray] = {}
        self._bulk: dict = {}  # whole-array results of the bulk interface

    # ------------------------------------------------------------ protocol
    def initial_memory(self, x0: int) -> spot.formula:
        """The task at the start state ``x0``: the formula (the optional monitor rules applied).

        >>> from tltcheck.system import load_system
        >>> ctl = TreeController(load_system("rooms"), "home U out")
        >>> str(ctl.initial_memory(0))
        'home U out'
        """
        return self.apply_rules(self.formula, x0)

    def control(self, x: int, memory: spot.formula) -> np.ndarray:
        """The inputs offered at state ``x`` with task ``memory``: the control set of the task's
        tree, narrowed by the selection (sorted input indices; empty when the loop is stuck).

        >>> from tltcheck.system import load_system
        >>> s = load_system("rooms")
        >>> ctl = TreeController(s, "home U out", until="layered")
        >>> [s.input_name(u) for u in ctl.control(0, ctl.initial_memory(0))]
        ['go']
        """
        key = (memory, int(x))
        got = self._cache.get(key)
        if got is None:
            got = np.flatnonzero(self.rule_set.offered_at(self, memory, int(x)))
            self._cache[key] = got
        return got

    def update(self, memory: spot.formula, x: int, u: int, x_next: int) -> spot.formula:
        """The task after the step ``x --u--> x_next`` with task ``memory``: the rule set's
        update (for ``paper``, the progression of the task through the label of ``x``).

        >>> from tltcheck.system import load_system
        >>> ctl = TreeController(load_system("rooms"), "home U out")
        >>> str(ctl.update(ctl.initial_memory(1), 1, 1, 2))
        'home U out'
        """
        return self.rule_set.next_task(self, memory, int(x), int(u), int(x_next))

    def __repr__(self) -> str:
        d = self.describe()
        extra = "".join(f", {k}={d[k]!r}" for k in ("rules", "priority") if d.get(k))
        if "rule_set" in d:
            extra += f", rule_set={rules_label(d['rule_set'])!r}"
        return f"TreeController({d['formula']!r}, until={self.until!r}, selection={self.selection!r}{extra})"

    def describe(self) -> dict:
        """How to rebuild this controller (stored in witnesses)."""
        out = {"kind": "tlt", "formula": canonical_text(self.formula), "until": self.until, "selection": self.selection,
               "simplify": self.monitor.simplify, "rules": list(self.rules)}
        if self.priority:
            out["priority"] = list(self.priority)
        if self.rule_set.name != DEFAULT_RULES or self.rule_set.params.get("cut_to_live") is False:
            # absent means the method under test, paper, whose records never change (docs/rules.md)
            out["rule_set"] = {k: v for k, v in self.rule_set.describe().items() if k != "until"}
        return out

    # ----------------------------------------------------------------- bulk
    def offered_mask(self, memory: spot.formula) -> np.ndarray:
        """The inputs :meth:`control` offers at every state for ``memory``, as one
        boolean matrix (states × inputs): the same rules, on whole arrays
        (the bulk interface of :class:`tltcheck.protocol.BulkController`)."""
        key = ("offered", memory)
        got = self._bulk.get(key)
        if got is None:
            got = self._bulk[key] = self.rule_set.offered_all(self, memory)
        return got

    def update_classes(self, memory: spot.formula) -> tuple[np.ndarray, np.ndarray]:
        """Classes of states such that :meth:`update` depends only on the class
        of the state left (its label) and the class of the state entered
        (which committed ``F G p`` conjuncts hold there: only with ``commit-fg``)."""
        key = ("classes", memory)
        got = self._bulk.get(key)
        if got is None:
            got = self.rule_set.update_classes(self, memory)
            if got is None:
                got = (self._label_class(), self._rule_class(memory))
            self._bulk[key] = got
        return got

    def initial_classes(self) -> np.ndarray:
        """Classes of start states with the same :meth:`initial_memory` (optional part
        of the bulk interface): one class without monitor rules, else every state its own."""
        n = self.system.n_states
        return np.arange(n, dtype=np.int64) if "commit-fg" in self.rules else np.zeros(n, dtype=np.int64)

    def _label_class(self) -> np.ndarray:
        got = self._bulk.get("labels")
        if got is None:
            s = self.system
            if s.n_states and s.labels.shape[1]:
                got = s.label_rows[1]
            else:
                got = np.zeros(s.n_states, dtype=np.int64)
            self._bulk["labels"] = got
        return got

    def _rule_class(self, memory: spot.formula) -> np.ndarray:
        n = self.system.n_states
        if "commit-fg" not in self.rules or not n:
            return np.zeros(n, dtype=np.int64)
        labels = self._label_class()
        reps = np.unique(labels, return_index=True)[1]
        inner: dict[str, spot.formula] = {}
        for x in reps.tolist():
            task = self.monitor.progress(memory, self.system.label_of(x))
            for c in (list(task) if task.kind() == spot.op_And else [task]):
                if c.kind() == spot.op_F and c[0].kind() == spot.op_G and c[0][0].is_boolean():
                    inner[canonical_text(c[0])] = c[0]
        if not inner:
            return np.zeros(n, dtype=np.int64)
        bits = np.stack([self.builder.node(inner[k]).set for k in sorted(inner)], axis=1)
        _, inv = np.unique(bits, axis=0, return_inverse=True)
        return np.asarray(inv).reshape(-1).astype(np.int64)

    def _shared(self) -> dict:
        """Whole-array results that depend only on the tree's sets, kept on the
        tree builder so that controllers sharing it (several variants) share them."""
        got = self.builder.__dict__.get("_bulk_arrays")
        if got is None:
            got = self.builder.__dict__["_bulk_arrays"] = {}
        return got

    def _memo(self, key: tuple, owner: object, compute) -> np.ndarray:
        """``compute(owner)``, kept in :meth:`_shared` under ``key``; ``owner``
        (the array or node whose ``id`` is in the key) is kept with the result,
        so that a reused ``id`` of a dead object is never mistaken for it."""
        shared = self._shared()
        got = shared.get(key)
        if got is None or got[0] is not owner:
            got = shared[key] = (owner, compute(owner))
        return got[1]

    def _into_all(self, target: np.ndarray) -> np.ndarray:
        """``inputs_into`` at every state: ``u ∈ U(x)`` and ``Post(x, u) ⊆ target``
        (read-only: shared between controllers)."""
        return self._memo(("into", id(target)), target, self._into_all_fresh)

    def _into_all_fresh(self, target: np.ndarray) -> np.ndarray:
        s = self.system
        # operators.good_pairs: Post ⊆ target for every pair (from the boxes on a grid abstraction)
        return good_pairs(s, target).reshape(s.n_states, s.n_inputs)

    def _max_layer_all(self, layer: np.ndarray) -> np.ndarray:
        """The largest layer among the successors of every pair, in 32 bits
        (unreachable and no successor: :data:`_UNREACHED`; read-only: shared
        between controllers)."""
        return self._memo(("layer", id(layer)), layer, self._max_layer_fresh)

    def _max_layer_fresh(self, layer: np.ndarray) -> np.ndarray:
        return max_successor_layer(self.system, layer)

    def _cset_all(self, n: Node) -> np.ndarray:
        """:meth:`_cset` at every state at once (states × inputs)."""
        return self._memo(("cset", self.until, id(n)), n, self._cset_all_fresh)

    def _cset_all_fresh(self, n: Node) -> np.ndarray:
        return self.rule_set.control_all(self, n)

    def _costs_all(self, n: Node) -> np.ndarray:
        """:meth:`input_costs` at every state at once (states × inputs)."""
        return self._memo(("costs", self.until, id(n)), n, self._costs_all_fresh)

    def _costs_all_fresh(self, n: Node) -> np.ndarray:
        nS, m = self.system.n_states, self.system.n_inputs
        k = n.kind
        if k in ("leaf", "next"):
            # no pending until: zero everywhere, as a read-only view of one number (no n × m array)
            return np.broadcast_to(np.zeros(1, dtype=np.int64).reshape(1, 1), (nS, m))
        elif k == "always":
            out = self._costs_all(n.children[0])
        elif k == "and":
            out = np.zeros((nS, m), dtype=np.int64)
            for c in n.children:  # summed in place: no children × states × inputs stack
                out += self._costs_all(c)
            np.minimum(out, _INF, out=out)
        elif k == "or":
            out = np.full((nS, m), _INF, dtype=np.int64)
            for c in n.children:
                out = np.minimum(out, np.where(self._cset_all(c), self._costs_all(c), _INF))
        else:  # until
            left, right = n.children
            top = self._max_layer_all(n.reach.layer)
            out = np.where(right.set[:, None], self._costs_all(right), np.where(top == _UNREACHED, _INF, top))
        out = np.where(n.set[:, None], out, 0)
        return out

    def _selected_all(self, node: Node) -> np.ndarray:
        """:meth:`_selected` at every state at once."""
        cset = self._cset_all(node)
        if self.selection == "any" or not cset.shape[1]:
            return cset.copy()
        if self.selection == "first":
            out = np.zeros_like(cset)
            rows = np.flatnonzero(cset.any(axis=1))
            out[rows, np.argmax(cset[rows], axis=1)] = True
            return out
        if self.selection == "lexicographic":
            keep = cset.copy()
            for c in self.conjuncts(node, self._rank):
                cost = np.where(keep, self._costs_all(c), _INF)
                keep &= cost == cost.min(axis=1, keepdims=True)
            return keep
        cost = np.where(cset, self._costs_all(node), _INF)
        return cset & (cost == cost.min(axis=1, keepdims=True))

    # -------------------------------------------------------------- queries
    @property
    def root(self) -> np.ndarray:
        """Root set of the initial task's tree: what the rule set claims."""
        return self.rule_set.claim(self.builder, self.builder.node(self.formula), self.monitor)

    def tree_of(self, task: spot.formula):
        """The :class:`~tltcheck.tlt.tree.Tree` of ``task`` (built on first use, shared with
        the controller's builder)."""
        from .tree import Tree

        return Tree(self.builder, self.builder.node(task))

    def control_set(self, x: int, task: spot.formula) -> np.ndarray:
        """``C_ψ(x)`` as a boolean mask over inputs (before selection)."""
        return self.rule_set.control_set_at(self, task, int(x))

    def decide(self, x: int, task: spot.formula | None = None) -> Decision:
        """The decision at ``x`` for ``task`` (default: the initial task) as a record."""
        task = self.initial_memory(x) if task is None else task
        cset = self.control_set(x, task)
        inputs = self.control(x, task)
        reason = ""
        if not self.rule_set.claim(self.builder, self.builder.node(task), self.monitor)[x]:
            reason = "state outside the root set of the task"
        elif not cset.any():
            reason = "empty control set"
        return Decision(int(x), canonical_text(task), inputs.tolist(), np.flatnonzero(cset).tolist(), bool(reason), reason)

    # ------------------------------------------------------------ internals
    def _into(self, x: int, target: np.ndarray) -> np.ndarray:
        return inputs_into(self.system, x, target)

    def _cset(self, n: Node, x: int) -> np.ndarray:
        return self.rule_set.control_at(self, n, x)

    def input_costs(self, n: Node, x: int) -> np.ndarray:
        """The ``time-optimal`` cost of every input at ``x`` for the subtree ``n``:
        the worst-case remaining layer of its pending untils after one step
        (summed over ``∧``, the best offering child of ``∨``; ``2**40`` stands
        for unreachable). Public so that other selections can build on it."""
        s, m = self.system, self.system.n_inputs
        k = n.kind
        if k in ("leaf", "next") or not n.set[x]:
            return np.zeros(m, dtype=np.int64)
        if k == "always":
            return self.input_costs(n.children[0], x)
        if k == "and":
            return np.sum([self.input_costs(c, x) for c in n.children], axis=0).clip(max=_INF)
        if k == "or":
            best = np.full(m, _INF, dtype=np.int64)
            for c in n.children:
                if c.set[x]:
                    cost = np.where(self._cset(c, x), self.input_costs(c, x), _INF)
                    best = np.minimum(best, cost)
            return best
        # until
        left, right = n.children
        if right.set[x]:
            return self.input_costs(right, x)
        # from the relation's boxes on a grid abstraction: the first query must not build
        # the forward CSR (seconds and gigabytes at 10^6 cells, issue 26)
        inputs, succ = s.state_successors(x)
        lay = n.reach.layer[succ].astype(np.int64)
        lay[lay < 0] = _INF
        out = np.full(m, _INF, dtype=np.int64)
        if len(succ):
            out[inputs] = 0
            np.maximum.at(out, inputs, lay)
        return out

    def _selected(self, node: Node, x: int) -> np.ndarray:
        cset = self._cset(node, x)
        if self.selection == "any" or not cset.any():
            return cset
        if self.selection == "first":
            out = np.zeros_like(cset)
            out[np.argmax(cset)] = True
            return out
        if self.selection == "lexicographic":
            keep = cset.copy()
            for c in self.conjuncts(node, self._rank):
                cost = np.where(keep, self.input_costs(c, x), _INF)
                keep &= cost == cost.min()
            return keep
        cost = np.where(cset, self.input_costs(node, x), _INF)
        best = cost.min()
        return cset & (cost == best)

    @staticmethod
    def conjuncts(node: Node, rank: dict[str, int] | None = None) -> list[Node]:
        """The top-level conjuncts of ``node`` in the order ``lexicographic``
        ranks them: those named in ``rank`` (canonical text → position) first,
        then the others, each group by :func:`~tltcheck.logic.canonical_text`
        (a node that is not a conjunction is its own single conjunct).

        Examples
        --------
        >>> from tltcheck.system import CTS
        >>> s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1], "b": [0]})
        >>> b = TreeBuilder(s); n = b.node(parse("F b & F a & G b", s.ap))
        >>> [canonical_text(c.formula) for c in TreeController.conjuncts(n)]
        ['Fa', 'Fb', 'Gb']
        >>> [canonical_text(c.formula) for c in TreeController.conjuncts(n, {"Gb": 0, "Fb": 1})]
        ['Gb', 'Fb', 'Fa']
        """
        if node.kind != "and":
            return [node]
        rank = rank or {}
        texts = [canonical_text(c.formula) for c in node.children]
        order = sorted(range(len(texts)), key=lambda i: (rank.get(texts[i], len(rank)), texts[i]))
        return [node.children[i] for i in order]

    def apply_rules(self, task: spot.formula, x: int) -> spot.formula:
        """The task after this controller's optional monitor rules at state ``x``
        (the identity without rules)."""
        if "commit-fg" not in self.rules:
            return task
        conj = list(task) if task.kind() == spot.op_And else [task]
        committed: dict[int, np.ndarray] = {}  # position of a committed G p -> ⟦p⟧
        for i, c in enumerate(conj):
            if c.kind() == spot.op_F and c[0].kind() == spot.op_G and c[0][0].is_boolean():
                if self.builder.node(c[0]).set[x]:
                    conj[i] = c[0]
                    committed[i] = state_formula_mask(self.system, c[0][0])
        if not committed:
            return task

        def implied(i: int, c: spot.formula) -> bool:
            # G p with ⟦p⟧ ⊆ ⟦s⟧ implies G s on every trajectory of this system.
            # Committed conjuncts are kept: two of them with the same ⟦p⟧ would
            # otherwise each drop the other and the task would lose both.
            if i in committed or c.kind() != spot.op_G or not c[0].is_boolean():
                return False
            s_mask = state_formula_mask(self.system, c[0])
            return any(not (p & ~s_mask).any() for p in committed.values())

        return self.monitor.canonical(spot.formula.And([c for i, c in enumerate(conj) if not implied(i, c)]))


def _resolve_rules(rules, until, builder) -> RuleSet:
    """The controller's rule set: ``rules`` (default: the builder's, else ``paper``)
    with the until variant applied where the rule set has one."""
    if until is not None and until not in UNTIL_VARIANTS:
        raise InvalidArgument(f"until variant must be one of {UNTIL_VARIANTS}, not {until!r}")
    if rules is None and builder is not None:
        rules = builder.rules
    base = rule_set(rules)
    if until is None:
        return base
    if "until" not in base.PARAMS:
        raise InvalidArgument(f"rule set {base.name!r} has no until variant (it is fixed by the rule set)")
    return base.with_params(until=until)
