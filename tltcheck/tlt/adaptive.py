"""The adaptive controller: a task planner and one incrementally updated tree per known environment.

The controller's memory is a :class:`~tltcheck.tlt.planner.PlanState`: the
current task and the known environment (plus the operator events fired and
a saturated step counter). For each known environment it keeps the system
with that labelling (the true labels of the known propositions, *false* for
the others) and a tree builder derived from the builder of the environment
it was first reached from (:meth:`~tltcheck.tlt.tree.TreeBuilder.relabel`):
every subtree whose formula reads no newly known proposition is taken over,
so after a new obstacle only the new conjunct ``G !a_new`` and the
conjunctions above it are computed.

The new conjunct's ``RCI`` is itself computed incrementally
(:class:`~tltcheck.tlt.tree.IncrementalTreeBuilder`): ``RCI(⟦s⟧ ∩ Live)`` is the greatest
fixpoint below ``Live``, which is a controlled invariant, so it is reached
by *removing* states from ``Live`` — starting from ``Live \\ ⟦s⟧`` and
propagating backwards along the reverse transitions — with the per-pair
"all successors in Live" table computed once per system. The work is the
in-degree of the states removed, not the size of the system.

Because the controller is a deterministic function of (state, memory) it is
a :class:`~tltcheck.protocol.Controller`: :func:`tltcheck.harness.casestudy.verify` runs the exact
closed-loop checker on the *true* system with the full specification, and
returns witnesses where some path violates it.

Examples
--------
>>> from tltcheck.system import CTS
>>> from tltcheck.tlt.planner import Exploration, Planner
>>> s = CTS.from_edges(4, 2, [0, 0, 1, 2, 3], [0, 1, 0, 0, 0], [1, 2, 3, 3, 3], {"t": [3], "o": [1]})
>>> ctl = AdaptiveController(s, "F t", Planner(Exploration({"o": np.array([True, False, False, False])})))
>>> m = ctl.initial_memory(0); m.task == parse("F t & G !o"), ctl.control(0, m).tolist()   # o sensed at 0
(True, [1])
"""

from __future__ import annotations

import time
from typing import Iterable, Sequence

import numpy as np
import spot

from ..errors import InvalidArgument
from ..logic import canonical_text, parse, to_tree_form
from ..system import CTS
from .controller import SELECTIONS, TreeController
from .monitor import Monitor
from .planner import Planner, PlanState
from .rules import DEFAULT_RULES, RuleSet, rule_set
from .tree import IncrementalTreeBuilder, TreeBuilder

__all__ = ["AdaptiveController", "ADAPTIVE_SELECTIONS"]

#: The adaptive controller takes every selection of the tree controller
#: (``lexicographic`` included: :meth:`TreeController.conjuncts` orders the
#: conjuncts by their canonical text).
ADAPTIVE_SELECTIONS = SELECTIONS


# ==================================================== adaptive controller
class AdaptiveController:
    """Planner + per-environment trees, as a controller of the true system.

    Parameters
    ----------
    system : CTS
        The true system: every proposition with its true labels.
    formula : str or spot.formula
        The initial specification ``φ_0``.
    planner : Planner, optional
    until, simplify, monitor_rules, priority, rules
        As for :class:`~tltcheck.tlt.controller.TreeController`.
    selection : one of :data:`ADAPTIVE_SELECTIONS`
    incremental : bool
        Derive each environment's builder from the previous one (default);
        ``False`` builds every environment's trees from scratch (the
        reference the tests and benchmarks compare with).
    """

    def __init__(self, system: CTS, formula: str | spot.formula, planner: Planner | None = None,
                 until: str | None = None, selection: str = "any", simplify: str = "bdd",
                 monitor_rules: Iterable[str] = (), incremental: bool = True, priority: Iterable[str | spot.formula] = (),
                 rules: "RuleSet | str | None" = None):
        if selection not in ADAPTIVE_SELECTIONS:
            raise InvalidArgument(f"selection must be one of {ADAPTIVE_SELECTIONS}, not {selection!r}")
        self.system = system
        self.planner = planner if planner is not None else Planner(monitor=Monitor(simplify))
        if self.planner.monitor.simplify != simplify:
            raise InvalidArgument("the planner's monitor and the controller must use the same simplify mode")
        self.until, self.selection, self.simplify = until, selection, simplify
        self.rules = tuple(monitor_rules)
        #: the construction of every environment's tree (docs/rules.md)
        self.rule_set = rule_set(rules) if until is None else _with_until(rule_set(rules), until)
        self.until = self.rule_set.params.get("until")
        self.priority = tuple(canonical_text(to_tree_form(parse(f, system.ap))) for f in priority)
        self.incremental = incremental
        self.formula = to_tree_form(parse(formula, system.ap))
        self._env: dict[frozenset, TreeController] = {}
        self._cache: dict[tuple, np.ndarray] = {}
        self._upd: dict[tuple, PlanState] = {}
        #: per environment: how many subtrees were taken over, and seconds to derive it
        self.env_stats: dict[frozenset, dict] = {}
        #: the last :meth:`update`'s seconds: the planner step (progress, sense, operate) and
        #: the tree update (derive the environment's builder, build the new task's tree);
        #: zero for an update answered from the cache
        self.last_update_seconds: dict[str, float] = {"planner": 0.0, "tree": 0.0}
        hidden = self.planner.exploration.hidden_props(frozenset())
        unknown = hidden - set(system.ap)
        if unknown:
            raise InvalidArgument(f"explored propositions not in the system: {sorted(unknown)}")
        # derived transition arrays (the fixpoints' predecessor index, the admissible pairs)
        # are computed once on the true system and shared by every environment's system
        # (CTS.with_labels). The push index, not the full reverse CSR: on a grid abstraction
        # the two are distinct arrays of a transition each, and no fixpoint of these trees
        # reads the full one (its target never holds the outside state)
        rel = system.relation
        if rel is not None and callable(getattr(rel, "generates_predecessors", None)) and rel.generates_predecessors():
            # a large factored relation: the fixpoints generate the lists instead (no index,
            # a transition-sized build saved from the initial tree), and keep doing so for
            # the relation's life: once the budget is spent the next fixpoint would build the
            # index, and that fixpoint may be a sensing step's (issue 26: nothing lazy in a step)
            rel.keep_generating()
        else:
            system.push_reverse  # noqa: B018
        system.pair_nonempty  # noqa: B018
        self._root_env = self.env(frozenset(system.ap) - hidden, None)

    # --------------------------------------------------------- environments
    def env_labels(self, known: frozenset) -> np.ndarray:
        """The label matrix of the known environment: hidden propositions read false."""
        hidden = self.planner.exploration.hidden_props(known)
        lab = self.system.labels.copy()
        for i, a in enumerate(self.system.ap):
            if a in hidden:
                lab[:, i] = False
        return lab

    def _visible(self, known: frozenset) -> frozenset:
        """The propositions with their true labels in the environment ``known``
        (a proposition of two regions stays hidden until both are known, so
        ``known`` itself is not the key)."""
        return frozenset(self.system.ap) - self.planner.exploration.hidden_props(known)

    def env(self, known: frozenset, parent: frozenset | None) -> TreeController:
        """The tree controller of the environment ``known`` (built on first use,
        derived from the environment ``parent``'s builder)."""
        props = self._visible(known)
        got = self._env.get(props)
        if got is not None:
            return got
        t0 = time.perf_counter()
        sys_k = self.system.with_labels(self.env_labels(known), self.system.ap)
        base = self._env.get(self._visible(parent)) if parent is not None else None
        if self.incremental and base is not None:
            builder = base.builder.relabel(sys_k)
        else:
            builder = (IncrementalTreeBuilder if self.incremental else TreeBuilder)(sys_k, rules=self.rule_set)
        ctl = TreeController(sys_k, self.formula, selection=self.selection, simplify=self.simplify,
                             monitor_rules=self.rules, builder=builder, priority=self.priority, rules=self.rule_set)
        ctl.monitor = self.planner.monitor  # one canonical form for every environment's tasks
        self._env[props] = ctl
        self.env_stats[props] = {"known": sorted(props), "reused": builder.stats["reused"],
                                 "derive_seconds": time.perf_counter() - t0}
        return ctl

    def _ctl(self, m: PlanState) -> TreeController:
        got = self._env.get(self._visible(m.known))
        return got if got is not None else self.env(m.known, None)

    # ------------------------------------------------------------- protocol
    def initial_memory(self, x0: int) -> PlanState:
        m = self.planner.initial(self.system, self.formula, int(x0))
        ctl = self.env(m.known, self._root_env_known())
        # the commit rule needs the tree; it is a no-op without rules
        m = m._replace(task=ctl.apply_rules(m.task, int(x0)))
        ctl.builder.node(m.task)  # the tree now, not in the first control query (issue 26)
        return m

    def _root_env_known(self) -> frozenset:
        return frozenset(self.system.ap) - self.planner.exploration.hidden_props(frozenset())

    def control(self, x: int, m: PlanState) -> np.ndarray:
        key = (int(x), m.task, m.known)
        got = self._cache.get(key)
        if got is None:
            ctl = self._ctl(m)
            got = ctl.control(int(x), m.task)
            self._cache[key] = got
        return got

    def update(self, m: PlanState, x: int, u: int, x_next: int) -> PlanState:
        # the planner reads the states, never the input: one computation per (m, x, x')
        key = (m, int(x), int(x_next))
        got = self._upd.get(key)
        if got is None:
            got = self._update(m, int(x), int(x_next))
            self._upd[key] = got
        else:
            self.last_update_seconds = {"planner": 0.0, "tree": 0.0}
        return got

    def _update(self, m: PlanState, x: int, x_next: int) -> PlanState:
        t0 = time.perf_counter()
        ctl = self._ctl(m)
        letter = ctl.system.label_of(int(x))  # the label in the known environment
        # a rule set with its own update (the sound rules' committed progression) progresses the task
        progressed = ctl.rule_set.next_task(ctl, m.task, int(x), 0, int(x_next)) if ctl.rule_set.own_update else None
        nxt = self.planner.step(self.system, m, int(x), int(x_next), letter, progressed=progressed)
        t1 = time.perf_counter()
        ctl2 = self.env(nxt.known, m.known)
        nxt = nxt._replace(task=ctl2.apply_rules(nxt.task, int(x_next)))
        # the new task's tree belongs to the update, not to the next control query (issue 26)
        ctl2.builder.node(nxt.task)
        self.last_update_seconds = {"planner": t1 - t0, "tree": time.perf_counter() - t1}
        return nxt

    # ----------------------------------------------------------------- bulk
    def offered_mask(self, m: PlanState) -> np.ndarray:
        """:meth:`control` at every state for ``m`` (the bulk interface of
        :class:`tltcheck.protocol.BulkController`): the known environment's tree controller's mask."""
        return self._ctl(m).offered_mask(m.task)

    def update_classes(self, m: PlanState) -> tuple[np.ndarray, np.ndarray]:
        """Classes such that :meth:`update` depends only on the class of the state
        left — its label in the known environment — and of the state entered:
        which unknown regions it senses and which pending event conditions hold
        there (with monitor rules, which read the tree at the state entered,
        every state is its own class)."""
        n = self.system.n_states
        ctl = self._ctl(m)
        by_state = ctl._label_class()
        if ctl.rule_set.own_update:
            # the rule set's update reads the state left beyond its label (the sound rules' commitment)
            own = ctl.update_classes(m.task)[0]
            _, inv = np.unique(np.stack([by_state, own], axis=1), axis=0, return_inverse=True)
            by_state = np.asarray(inv).reshape(-1).astype(np.int64)
        if self.rules:
            return by_state, np.arange(n, dtype=np.int64)
        cols = [np.asarray(mask, dtype=bool) for r, mask in sorted(self.planner.exploration.sensed_at.items())
                if r not in m.known]
        for e in self.planner.events:
            if e.name not in m.fired and e.at_step is None:
                self.planner._holds(self.system, e.when, 0)  # builds and caches the condition's mask
                cols.append(self.planner._when[(e.when, id(self.system))])
        if not cols or not n:
            return by_state, np.zeros(n, dtype=np.int64)
        _, inv = np.unique(np.stack(cols, axis=1), axis=0, return_inverse=True)
        return by_state, np.asarray(inv).reshape(-1).astype(np.int64)

    def memory_to_json(self, m: PlanState) -> dict:
        return m.to_json()

    def describe(self) -> dict:
        return {"kind": "adaptive", "formula": canonical_text(self.formula), "until": self.until, "selection": self.selection,
                "simplify": self.simplify, "rules": list(self.rules), "priority": list(self.priority),
                "explored": sorted(self.planner.exploration.sensed_at), "events": [e.name for e in self.planner.events],
                **({"rule_set": {k: v for k, v in self.rule_set.describe().items() if k != "until"}}
                   if self.rule_set.name != DEFAULT_RULES else {})}

    # -------------------------------------------------------------- queries
    def control_set(self, x: int, m: PlanState) -> np.ndarray:
        """``C_{φ_k}(x)`` in the known environment, as a boolean mask (before selection)."""
        return self._ctl(m).control_set(int(x), m.task)

    def tree_of(self, m: PlanState):
        return self._ctl(m).tree_of(m.task)

    def trace(self, cells: Sequence[int], inputs: Sequence[int]) -> list[PlanState]:
        """The memories along a recorded run (cells ``x_0..x_K``, inputs ``u_0..``)."""
        mem = [self.initial_memory(int(cells[0]))]
        for k, u in enumerate(inputs):
            if k + 1 >= len(cells):
                break
            mem.append(self.update(mem[-1], int(cells[k]), int(u), int(cells[k + 1])))
        return mem


def _with_until(rules: "RuleSet", until: str) -> "RuleSet":
    """``rules`` with the until variant, where the rule set has one (the others fix their own)."""
    return rules.with_params(until=until) if "until" in rules.PARAMS else rules
