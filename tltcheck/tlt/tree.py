"""The Temporal Logic Tree (paper Definition 9, docs/semantics.md §4).

A tree alternates *set nodes* and *operator nodes*: every subtree is stored
as a :class:`Node` holding its root set ``Y``, its operator (``leaf``,
``and``, ``or``, ``next``, ``until``, ``always``) and its children. Leaves
are maximal state subformulas, cut to ``Live``. Subtrees are memoised by
subformula in a :class:`TreeBuilder`, so the tree of a progressed task
reuses every subtree already built.

===========  ==========  =================================
formula      operator    root set
===========  ==========  =================================
state ``s``  leaf        ``⟦s⟧ ∩ Live``
``p & q``    ∧           ``Y_p ∩ Y_q``
``p | q``    ∨           ``Y_p ∪ Y_q``
``X p``      ○           ``Pre(Y_p)``
``p U q``    U           ``R(Y_p, Y_q)`` with layers
``F p``      U           ``R(Live, Y_p)`` (``true U p``)
``G p``      □           ``RCI(Y_p)``
===========  ==========  =================================

Examples
--------
>>> from tltcheck.system import CTS
>>> s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 2], {"a": [2]})
>>> t = build_tree(s, "F a")
>>> t.root.tolist(), t.top.kind
([True, True, True], 'until')
>>> print(t.render())
Y={0,1,2}  U  Fa
  Y={0,1,2}  leaf  true
  Y={2}  leaf  a
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np
import spot

from .. import arguments as A
from ..errors import InvalidArgument
from ..logic import canonical_text, parse, to_tree_form
from .operators import ReachResult, _Frontiers, _gather, _hits_per_pair, _next_layer, good_pairs, live
from .rules import DEFAULT_RULES, RuleSet, rule_set
from ..system import CTS

__all__ = ["Node", "TreeBuilder", "IncrementalTreeBuilder", "rci_below_invariant", "reach_after_removal", "Tree", "build_tree",
           "state_formula_mask", "OPERATOR_SYMBOL"]

OPERATOR_SYMBOL = {"leaf": "", "and": "∧", "or": "∨", "next": "○", "until": "U", "always": "□"}


@dataclass(eq=False)
class Node:
    """One subtree: its root set node and the operator below it.

    Attributes
    ----------
    id : int
        Position in the builder's node table.
    kind : str
        ``leaf``, ``and``, ``or``, ``next``, ``until`` or ``always``.
    formula : spot.formula
        The subformula (in tree form) this subtree stands for.
    set : ndarray of bool
        The root set ``Y`` of the subtree.
    children : tuple of Node
        ``until`` has (left, right); ``next``/``always`` one child.
    reach : ReachResult or None
        For ``until``: the reachable set with its layer index ``k(x)``.
    approx : str or None
        The approximation direction the rule set records for this node
        (``exact``, ``under``, ``over``, ``none``), where it records one.
    cut : bool
        The rule set cut this node's set because its rule lost the
        under-approximation (the ``guarded`` rules).
    """

    id: int
    kind: str
    formula: spot.formula
    set: np.ndarray
    children: tuple["Node", ...] = ()
    reach: ReachResult | None = None
    approx: str | None = None
    cut: bool = False

    def __repr__(self) -> str:
        return f"Node({self.id}, {self.kind}, {str(self.formula)!r}, |Y|={int(self.set.sum())})"


def state_formula_mask(system: CTS, f: spot.formula) -> np.ndarray:
    """``⟦f⟧``: the states whose label satisfies the state formula ``f``."""
    k = f.kind()
    if k == spot.op_tt:
        return np.ones(system.n_states, dtype=bool)
    if k == spot.op_ff:
        return np.zeros(system.n_states, dtype=bool)
    if k == spot.op_ap:
        return system.label_set(f.ap_name())
    if k == spot.op_Not:
        return ~state_formula_mask(system, f[0])
    if k == spot.op_And:
        out = np.ones(system.n_states, dtype=bool)
        for g in f:
            out &= state_formula_mask(system, g)
        return out
    if k == spot.op_Or:
        out = np.zeros(system.n_states, dtype=bool)
        for g in f:
            out |= state_formula_mask(system, g)
        return out
    raise InvalidArgument(f"{str(f)!r} is not a state formula in negation normal form")


class TreeBuilder:
    """Builds trees on one system, memoising subtrees by subformula.

    Parameters
    ----------
    system : CTS
    cut_to_live : bool
        Cut leaves to ``Live`` (docs/semantics.md §4; default). ``False`` gives the
        paper's uncut rules, which over-claim on systems that can block. A
        parameter of the ``paper`` rule set, used when ``rules`` is not given.
    rules : RuleSet or str, optional
        The construction (:mod:`tltcheck.tlt.rules`); default ``paper``.
    """

    def __init__(self, system: CTS, cut_to_live: bool = True, rules: "RuleSet | str | None" = None):
        """An empty memo table on ``system`` for the rule set (the parameters are the class's)."""
        self.system = system
        if rules is None:
            rules = rule_set(DEFAULT_RULES, cut_to_live=cut_to_live)
        elif not isinstance(rules, RuleSet):
            rules = rule_set(rules)
        #: the construction (docs/rules.md): how every node's set is built
        self.rules = rules
        self.cut_to_live = bool(rules.params.get("cut_to_live", True))
        self.live = live(system) if self.cut_to_live else np.ones(system.n_states, dtype=bool)
        self.nodes: list[Node] = []
        self._memo: dict[spot.formula, Node] = {}
        self._next_id = 0
        #: how many subtrees were computed / taken over from a previous builder
        self.stats = {"built": 0, "reused": 0}


    def __repr__(self) -> str:
        return f"TreeBuilder({self.system.name!r}: rules {self.rules.name}, {len(self._memo)} subtrees)"
    def __len__(self) -> int:
        return len(self.nodes)

    def node(self, f: spot.formula) -> Node:
        """The memoised subtree of ``f`` (which must be in tree form)."""
        got = self._memo.get(f)
        if got is not None:
            return got
        n = self._make(f)
        self._memo[f] = n
        return n

    def _new(self, kind, f, mask, children=(), reach_result=None) -> Node:
        n = Node(self._next_id, kind, f, mask, tuple(children), reach_result)
        self._next_id += 1
        n.set.flags.writeable = False
        self.nodes.append(n)
        self.stats["built"] += 1
        return n

    def relabel(self, system: CTS) -> "TreeBuilder":
        """A builder for ``system`` — the same transitions, another labelling —
        that takes over every memoised subtree whose formula mentions no
        proposition whose labels changed.

        This is the incremental tree update of the adaptive planner: when a
        region is sensed, only the subtrees that read it are recomputed.
        ``Live`` depends on the transitions only and is shared.

        Examples
        --------
        >>> s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 2], {"a": [2], "o": []})
        >>> b = TreeBuilder(s); _ = b.tree("F a & G !o")
        >>> s2 = s.with_labels(np.array([[False, False], [False, True], [True, False]]), ["a", "o"])
        >>> b2 = b.relabel(s2); t = b2.tree("F a & G !o")
        >>> t.root.tolist(), b2.stats
        ([False, False, True], {'built': 3, 'reused': 3})
        """
        if not system.same_transitions(self.system):
            raise InvalidArgument("relabel needs a system with the same transitions")
        if tuple(system.ap) == tuple(self.system.ap):
            # one pass over both label matrices: the column of every differing entry (a column of
            # a row-major matrix is a strided read, and numpy reduces slowly along the long axis)
            moved = np.flatnonzero((self.system.labels != system.labels).ravel())
            changed = {system.ap[i] for i in np.unique(moved % max(len(system.ap), 1)).tolist()}
        else:
            old = {a: self.system.labels[:, i] for i, a in enumerate(self.system.ap)}
            new = {a: system.labels[:, i] for i, a in enumerate(system.ap)}
            changed = {a for a in set(old) | set(new)
                       if a not in old or a not in new or not np.array_equal(old[a], new[a])}
        out = type(self).__new__(type(self))  # a subclass keeps its class and its extra tables (copied below)
        out.system = system
        out.rules = self.rules
        out.cut_to_live = self.cut_to_live
        out.live = self.live
        out.nodes = []
        out._memo = {}
        out._next_id = self._next_id
        out.stats = {"built": 0, "reused": 0}
        for f, node in self._memo.items():
            if not changed.intersection(a.ap_name() for a in spot.atomic_prop_collect(f)):
                out._memo[f] = node
                out.nodes.append(node)
                out.stats["reused"] += 1
        return out

    def _make(self, f: spot.formula) -> Node:
        return self.rules.make_node(self, f)

    def tree(self, formula: str | spot.formula) -> "Tree":
        """The tree of ``formula`` (parsed against the system's propositions)."""
        f = to_tree_form(parse(formula, self.system.ap))
        return Tree(self, self.node(f))


@dataclass(eq=False)
class Tree:
    """A tree: a top node in a builder's memo table."""

    builder: TreeBuilder
    top: Node

    @property
    def root(self) -> np.ndarray:
        """The root set: what the method claims (docs/semantics.md §6); under a rule
        set that takes over the task level, its claim (:meth:`RuleSet.claim`)."""
        return self.builder.rules.claim(self.builder, self.top)

    @property
    def rules(self) -> RuleSet:
        """The rule set the tree was built with."""
        return self.builder.rules

    def approximation(self, node: Node | None = None) -> str:
        """What the rule set guarantees ``node.set`` to be (default: the top node):
        ``exact``, ``under``, ``over`` or ``none`` (docs/rules.md)."""
        return self.builder.rules.approximation(self.top if node is None else node)

    @property
    def formula(self) -> spot.formula:
        """The formula of the top node (in the tree's operators: ``F a`` is ``true U a``)."""
        return self.top.formula

    @property
    def root_states(self) -> list[str] | list[int]:
        """The root set's states, by name where the system names its states, else by index.

        >>> from tltcheck.system import load_system
        >>> Tree.__name__, build_tree(load_system("rooms"), "home U out").root_states
        ('Tree', ['hall', 'kitchen', 'garden'])
        """
        s = self.builder.system
        xs = np.flatnonzero(self.root).tolist()
        return s.state_names_of(xs) if s.state_names else xs

    def walk(self) -> Iterable[tuple[int, Node]]:
        """Depth-first ``(depth, node)`` pairs (shared subtrees repeated)."""
        stack = [(0, self.top)]
        while stack:
            d, n = stack.pop()
            yield d, n
            stack.extend((d + 1, c) for c in reversed(n.children))

    def subtrees(self) -> list[Node]:
        """Distinct subtrees of this tree, each once."""
        seen: dict[int, Node] = {}
        for _, n in self.walk():
            seen.setdefault(n.id, n)
        return list(seen.values())

    def render(self, max_states: int = 12) -> str:
        """An indented text picture: each line is a set node and its operator (constants
        spelt ``true``/``false``)."""
        from ..logic import display_text

        lines = []
        system = self.builder.system
        for d, n in self.walk():
            idx = np.flatnonzero(n.set)
            if len(idx) <= max_states:
                ys = "{" + ",".join(system.state_names_of(idx)) + "}"  # names where the system has them
            else:
                ys = f"|{len(idx)}| states"
            op = {"leaf": "leaf"}.get(n.kind, OPERATOR_SYMBOL[n.kind])
            note = "  [cut: the rule loses the under-approximation]" if n.cut else ""
            lines.append(f"{'  ' * d}Y={ys}  {op}  {display_text(n.formula)}{note}")
        return "\n".join(lines)

    def to_networkx(self):
        """A ``networkx.DiGraph`` of set nodes ``("set", id)`` and operator
        nodes ``("op", id)`` as in Definition 9; set nodes carry ``states``
        (sorted list) and ``formula``, operator nodes ``op``."""
        import networkx as nx

        g = nx.DiGraph(formula=canonical_text(self.formula))
        for n in self.subtrees():
            g.add_node(("set", n.id), kind="set", formula=canonical_text(n.formula), states=np.flatnonzero(n.set).tolist())
            if n.kind != "leaf":
                g.add_node(("op", n.id), kind="op", op=n.kind, symbol=OPERATOR_SYMBOL[n.kind])
                g.add_edge(("set", n.id), ("op", n.id))
                for i, c in enumerate(n.children):
                    g.add_edge(("op", n.id), ("set", c.id), position=i)
        return g

    def to_dot(self) -> str:
        """Graphviz DOT text of the tree (set nodes as boxes, operators as circles)."""

        def esc(s: str) -> str:
            return s.replace("\\", "\\\\").replace('"', '\\"')

        out = ["digraph TLT {", '  node [fontname="Helvetica"];']
        for n in self.subtrees():
            size = int(n.set.sum())
            out.append(f'  s{n.id} [shape=box, label="{esc(canonical_text(n.formula))}\\n|Y|={size}"];')
            if n.kind != "leaf":
                out.append(f'  o{n.id} [shape=circle, label="{esc(OPERATOR_SYMBOL[n.kind])}"];')
                out.append(f"  s{n.id} -> o{n.id};")
                for c in n.children:
                    out.append(f"  o{n.id} -> s{c.id};")
        out.append("}")
        return "\n".join(out) + "\n"

    def __repr__(self) -> str:
        """A short description (the sets are not printed).

        Examples
        --------
        >>> from tltcheck.gridworld import grid_world
        >>> build_tree(grid_world(3, 1, {"goal": [(2, 0)]}), "F goal")
        Tree('Fgoal': 3 subtrees, root 3 of 3 states)
        """
        return (f"Tree({str(self.formula)!r}: {len(self.subtrees())} subtrees, "
                f"root {int(self.root.sum())} of {len(self.root)} states)")

    def _repr_svg_(self) -> str | None:
        """Jupyter's picture of the tree: set nodes (formula, |Y|) above their operators;
        Graphviz ``dot`` if installed, else a plain top-down drawing."""
        subs = self.subtrees()
        if len(subs) > 80:
            return None
        from ..drawing import svg

        nodes: list[tuple[str, str]] = []
        edges: list[tuple[int, int, str]] = []
        set_at: dict[int, int] = {}
        for n in subs:
            set_at[n.id] = len(nodes)
            nodes.append((canonical_text(n.formula), f"|Y|={int(n.set.sum())}"))
        for n in subs:
            if n.kind != "leaf":
                op = len(nodes)
                nodes.append((OPERATOR_SYMBOL[n.kind], ""))
                edges.append((set_at[n.id], op, ""))
                edges.extend((op, set_at[c.id], "") for c in n.children)
        return svg(self.to_dot(), nodes, edges, layout="tree")

    def to_dict(self) -> dict:
        """JSON-ready record: every distinct subtree with its set; under a rule set
        other than ``paper``, the rule set and each node's approximation direction."""
        rules = self.builder.rules
        other = rules.name != "paper" or rules.params.get("cut_to_live") is False
        out = {
            "formula": canonical_text(self.formula),
            "root": np.flatnonzero(self.root).tolist(),
            "nodes": [
                {
                    "id": n.id,
                    "kind": n.kind,
                    "formula": canonical_text(n.formula),
                    "set": np.flatnonzero(n.set).tolist(),
                    "children": [c.id for c in n.children],
                    **({"layers": n.reach.layer.tolist()} if n.reach is not None else {}),
                    **({"approximation": rules.approximation(n), "cut": n.cut} if other else {}),
                }
                for n in self.subtrees()
            ],
        }
        if other:
            # absent for paper: its records never change (docs/rules.md)
            out["rule_set"] = {k: v for k, v in rules.describe().items() if k != "until"}
            out["approximation"] = self.approximation()
        return out


def build_tree(system: CTS, formula: str | spot.formula, cut_to_live: bool = True,
               rules: "RuleSet | str | None" = None) -> Tree:
    """Build the TLT of ``formula`` on ``system`` (docs/semantics.md §4).

    Parameters
    ----------
    system : CTS
    formula : str or spot.formula
        Any LTL formula over the system's propositions.
    cut_to_live : bool
        Cut leaves to ``Live`` (default, docs/semantics.md §4): the ``paper``
        rule set's parameter, used when ``rules`` is not given.
    rules : RuleSet or str, optional
        The construction (docs/rules.md): ``paper`` (default), ``guarded``,
        ``sound``, or a rule set of one's own.

    Returns
    -------
    Tree
        ``tree.root`` is the root set (a boolean mask).
    """
    A.system(system)
    A.formula(formula)
    return TreeBuilder(system, A.flag("cut_to_live", cut_to_live), rules=rules).tree(formula)


# ------------------------------------------------------- incremental builder
def rci_below_invariant(system: CTS, inv: np.ndarray, good_inv: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """``RCI(Ω ∩ Z)`` for a controlled invariant ``Z``, by removal from ``Z``.

    Parameters
    ----------
    system : CTS
    inv : bool mask
        ``Z``; must be controlled invariant (``Z ⊆ Pre(Z)``), e.g. ``Live``.
    good_inv : bool mask over pairs
        ``good_pairs(system, Z)``, computed once and shared: changed during the call
        and restored before it returns.
    omega : bool mask

    Returns
    -------
    bool mask
        The largest controlled invariant subset of ``Ω ∩ Z``.

    Notes
    -----
    Every controlled invariant subset of ``Ω ∩ Z`` lies below ``Z``, and the
    greatest-fixpoint iteration ``Y ↦ Ω ∩ Pre(Y)`` started at ``Z`` (an
    upper bound, since ``Z ⊆ Pre(Z)``) converges to it. The counters are
    those of :func:`~tltcheck.tlt.operators.rci`, initialised from ``Z``'s
    table; only the predecessor pairs of removed states are read (on a grid
    abstraction from the boxes, :meth:`~tltcheck.abstraction.relation.GridRelation.pairs_hitting`:
    the cells around the removed ones, not their in-degree), so the work
    follows the region removed, not the system (docs/adaptive.md, issue 26).

    Examples
    --------
    >>> from tltcheck.tlt.operators import live, rci
    >>> s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 0])
    >>> z = live(s); om = np.array([True, True, False])
    >>> rci_below_invariant(s, z, good_pairs(s, z), om).tolist() == rci(s, om & z).tolist()
    True
    """
    n, m = system.n_states, system.n_inputs
    inset = inv & omega
    frontier = np.flatnonzero(inv & ~omega)
    if len(frontier) == 0:
        return inset
    # good_inv is shared: the pairs this removal turns bad are put back at the end (an
    # undo log, not a copy: the work stays proportional to the states removed)
    good = good_inv
    undo: list[np.ndarray] = []
    try:
        while len(frontier):
            pairs = _pairs_into(system, frontier)
            pairs = pairs[good[pairs]]
            good[pairs] = False
            undo.append(pairs)
            states = pairs // m  # increasing pairs (both sources give them sorted): the distinct states in one pass
            if len(states) > 1:
                states = states[np.concatenate(([True], states[1:] != states[:-1]))]
            states = states[inset[states]]
            if len(states) == 0:
                break
            # a state leaves when none of its inputs stays good: only the touched ones are looked at
            alive = good.reshape(n, m)[states].any(axis=1)
            frontier = states[~alive]
            inset[frontier] = False
    finally:
        for pairs in undo:
            good[pairs] = True
    return inset


def _pairs_into(system: CTS, states: np.ndarray) -> np.ndarray:
    """The distinct pairs with a successor among ``states`` that can be good for a
    controlled invariant (one without the sink): from a grid abstraction's boxes where
    the relation offers it (work bounded by the region's neighbourhood), else from the
    push index.

    Z holds no sink (it has no admissible input), so no pair into it is good: the push
    index, which may list those pairs under the sink only, suffices."""
    rel = system.relation
    if rel is not None and callable(getattr(rel, "pairs_hitting", None)):
        got = rel.pairs_hitting(states)
        if got is not None:
            return got
        if callable(getattr(rel, "generates_predecessors", None)) and "push_reverse" not in system.__dict__ \
                and rel.generates_predecessors():
            return np.unique(rel.predecessors_of(states, False))
    rindptr, rpair = system.push_reverse
    return np.unique(_gather(rindptr, rpair, states))


def reach_after_removal(system: CTS, old: ReachResult, omega1_old: np.ndarray, omega1: np.ndarray,
                        omega2: np.ndarray) -> ReachResult:
    """``R(Ω1', Ω2)`` with its layers, from ``R(Ω1, Ω2)`` and ``Ω1' ⊆ Ω1``: only the layers
    the removal touches are computed again.

    Parameters
    ----------
    system : CTS
    old : ReachResult
        ``R(Ω1, Ω2)`` (:func:`~tltcheck.tlt.operators.reach` of ``omega1_old``, ``omega2``).
    omega1_old, omega1 : bool mask
        ``Ω1`` and ``Ω1' ⊆ Ω1``.
    omega2 : bool mask
        ``Ω2``, the same for both.

    Returns
    -------
    ReachResult
        Equal, sets and layers, to ``reach(system, omega1, omega2)``; ``old`` itself when
        no state of ``R(Ω1, Ω2)`` left ``Ω1`` outside ``Ω2``.

    Notes
    -----
    Let ``D = (Ω1 \\ Ω1') \\ Ω2`` and ``k* = min k(D ∩ R)``. The layered sets satisfy
    ``R'_{j+1} = R'_j ∪ (Ω1' ∩ Pre(R'_j))``; by induction ``R'_j = R_j`` for ``j < k*``
    (a state joining ``R_{j+1}`` for ``j + 1 < k*`` is not in ``D``), and
    ``R'_{k*} = R_{k*} \\ D``. From there the iteration is the usual one, started from
    ``R'_{k*}``: each pair's counter of successors outside it (one pull over the pairs),
    then pushes from each new layer, as :func:`~tltcheck.tlt.operators.reach` does. The
    layers below ``k*`` are never visited (docs/adaptive.md).

    Examples
    --------
    >>> from tltcheck.tlt.operators import reach
    >>> s = CTS.from_edges(4, 2, [0, 0, 1, 2, 3], [0, 1, 0, 0, 0], [1, 2, 3, 3, 3])
    >>> om1, om2 = np.array([True, True, True, False]), np.array([False, False, False, True])
    >>> r = reach(s, om1, om2); r.layer.tolist()
    [2, 1, 1, 0]
    >>> om1b = np.array([True, False, True, False])    # an obstacle at 1: the detour through 2
    >>> reach_after_removal(s, r, om1, om1b, om2).layer.tolist() == reach(s, om1b, om2).layer.tolist()
    True
    """
    n, m = system.n_states, system.n_inputs
    removed = old.mask & omega1_old & ~omega1 & ~omega2
    if not removed.any():
        return old
    kmin = int(old.layer[removed].min())
    inset = (old.layer >= 0) & (old.layer <= kmin) & ~removed  # R'_{k*}: kept as it is
    layer = np.where(inset, old.layer, -1).astype(np.int32)
    blocked = inset | ~omega1  # a state in the set, or outside Ω1', never joins
    sink = system.push_sink
    fr = _Frontiers(system, ~blocked, full=sink is not None and bool(inset[sink]))
    # each pair's successors outside R'_{k*} (one pull over the pairs)
    remaining = system.post_len - _hits_per_pair(system, inset)
    ready = (remaining == 0) & system.pair_nonempty
    frontier = np.flatnonzero(ready.reshape(n, m).any(axis=1) & ~blocked)
    del ready
    k = kmin
    while len(frontier):
        k += 1
        blocked[frontier] = True
        inset[frontier] = True
        layer[frontier] = k
        frontier = _next_layer(system, fr, frontier, remaining, blocked)
    return ReachResult(inset, layer)


class IncrementalTreeBuilder(TreeBuilder):
    """A :class:`~tltcheck.tlt.tree.TreeBuilder` whose ``G s`` nodes (``s`` a state
    formula) are computed by :func:`rci_below_invariant` from ``Live``.

    The sets are exactly those of the plain builder (tests compare them);
    :meth:`relabel` keeps the class and shares the ``Live`` table.

    Examples
    --------
    >>> s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 2], {"o": [1]})
    >>> IncrementalTreeBuilder(s).tree("G !o").root.tolist(), TreeBuilder(s).tree("G !o").root.tolist()
    ([False, False, True], [False, False, True])
    """

    def __init__(self, system: CTS, cut_to_live: bool = True, rules: "RuleSet | str | None" = None):
        super().__init__(system, cut_to_live, rules=rules)
        self._good_live = good_pairs(system, self.live)
        if system.relation is not None and hasattr(system.relation, "box_reach"):
            system.relation.box_reach  # noqa: B018 - with the tree, not in the first sensing step

    def relabel(self, system: CTS) -> "IncrementalTreeBuilder":
        out = super().relabel(system)
        out._good_live = self._good_live
        return out

    def _make(self, f: spot.formula):
        # removal from Live needs Live to be a controlled invariant: without the
        # cut, self.live is every state, deadlocks included
        if self.cut_to_live and self.rules.rci_of_state_formula and f.kind() == spot.op_G and f[0].is_boolean():
            c = self.node(f[0])  # the leaf ⟦s⟧ ∩ Live
            return self._new("always", f, rci_below_invariant(self.system, self.live, self._good_live, c.set), [c])
        if f.kind() in (spot.op_U, spot.op_F) and _paper_nodes(self.rules):
            left = self.node(spot.formula.tt() if f.kind() == spot.op_F else f[0])
            right = self.node(f[0] if f.kind() == spot.op_F else f[1])
            donor = self._reach_donor(left.set, right.set)
            if donor is not None:
                r = reach_after_removal(self.system, donor.reach, donor.children[0].set, left.set, right.set)
                self.stats["incremental_reach"] = self.stats.get("incremental_reach", 0) + 1
                return self._new("until", f, r.mask.copy(), [left, right], r)
        return super()._make(f)

    def _reach_donor(self, left: np.ndarray, right: np.ndarray) -> Node | None:
        """A subtree already held whose until has this right set and a left set holding
        ``left`` (a new obstacle strengthened the left operand: ``(p ∧ ¬o) U q`` after
        ``p U q``); of those, the one with the fewest states to remove."""
        best, best_removed = None, None
        for node in self._memo.values():
            if node.kind != "until" or node.reach is None:
                continue
            l_old, r_old = node.children[0].set, node.children[1].set
            if not np.array_equal(r_old, right) or (left & ~l_old).any():
                continue
            removed = int(np.count_nonzero(l_old & ~left))
            if best is None or removed < best_removed:
                best, best_removed = node, removed
        return best


def _paper_nodes(rules: RuleSet) -> bool:
    """The rule set builds its nodes as the paper's rules do (``p U q`` is ``R(Y_p, Y_q)``
    with its layers): the incremental until applies."""
    from .paper import PaperRules

    return isinstance(rules, PaperRules) and type(rules).make_node is PaperRules.make_node
