"""Naive references for the tree and the controller (docs/semantics.md §4–5).

The exactness properties of :mod:`tltcheck.harness.properties` compare the
method under test with what is written here. Everything is computed
straight from the definitions, with Python sets and loops over states,
inputs and successors, and shares nothing with :mod:`tltcheck.tlt` (no
operator, tree node or controller code): only the system model (``post``,
labels) and the logic front end (``to_tree_form``). It is slow, and meant
for the small systems of tests and campaigns.

=============================  ============================================
quantity                       definition used here
=============================  ============================================
``Live``                       greatest ``Z`` with ``x ∈ Z ⇒ ∃u: ∅≠Post(x,u) ⊆ Z``
leaf ``s``                     ``{x : L(x) ⊨ s} ∩ Live``
``p & q`` / ``p | q``          ``Y_p ∩ Y_q`` / ``Y_p ∪ Y_q``
``X p``                        ``{x : ∃u: ∅≠Post(x,u) ⊆ Y_p}``
``p U q`` (``F p = 1 U p``)    layers ``R_0 = Y_q``, ``R_{k+1} = R_k ∪ {x ∈ Y_p :
                               ∃u: ∅≠Post(x,u) ⊆ R_k}``; ``k(x)`` the first
``G p``                        greatest ``Z ⊆ Y_p`` with ``x ∈ Z ⇒ ∃u: ∅≠Post(x,u) ⊆ Z``
=============================  ============================================

Examples
--------
>>> from tltcheck.system import CTS
>>> s = CTS.from_edges(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [0, 1, 2, 2], {"a": [2]})
>>> ref = NaiveTree(s)
>>> sorted(ref.root("F a")), sorted(ref.layers("F a").items())
([0, 1, 2], [(0, 2), (1, 1), (2, 0)])
>>> sorted(ref.control_set("F a", 0, "set")), sorted(ref.control_set("F a", 0, "layered"))
([0, 1], [1])
>>> ref.costs("F a", 0)
[2, 1]
"""

from __future__ import annotations

from typing import Iterable

import spot

from ..logic import canonical_text, to_tree_form
from ..system import CTS

__all__ = ["NaiveTree", "INF", "holds"]

#: The cost of an input from which the pending until is unreachable (same
#: role as the controller's, compared by value).
INF = 2**40


def holds(f: spot.formula, letter: Iterable[str]) -> bool:
    """Whether the letter (a set of proposition names) satisfies the state formula ``f``."""
    letter = set(letter)
    k = f.kind()
    if k == spot.op_tt:
        return True
    if k == spot.op_ff:
        return False
    if k == spot.op_ap:
        return f.ap_name() in letter
    if k == spot.op_Not:
        return not holds(f[0], letter)
    if k == spot.op_And:
        return all(holds(g, letter) for g in f)
    if k == spot.op_Or:
        return any(holds(g, letter) for g in f)
    raise ValueError(f"{str(f)!r} is not a state formula")


class NaiveTree:
    """Root sets, layers, control sets and time-optimal costs of docs/semantics.md §4–5,
    computed naively on one system.

    Formulas are taken in tree form (or converted with
    :func:`~tltcheck.logic.to_tree_form` when given as text); results are
    memoised by formula.
    """

    def __init__(self, system: CTS):
        self.system = system
        n, m = system.n_states, system.n_inputs
        self.post = [[frozenset(int(y) for y in system.post(x, u).tolist()) for u in range(m)] for x in range(n)]
        self.letters = [frozenset(a for j, a in enumerate(system.ap) if system.labels[x, j]) for x in range(n)]
        self._sets: dict[spot.formula, frozenset] = {}
        self._layers: dict[spot.formula, dict[int, int]] = {}
        self.live = self._gfp(set(range(n)))

    # ------------------------------------------------------------ fixpoints
    def _into(self, x: int, target: frozenset | set) -> set[int]:
        """``{u : ∅ ≠ Post(x, u) ⊆ target}``."""
        return {u for u, p in enumerate(self.post[x]) if p and p <= target}

    def _gfp(self, omega: set[int]) -> frozenset:
        z = set(omega)
        changed = True
        while changed:
            changed = False
            for x in sorted(z):
                if not self._into(x, z):
                    z.discard(x)
                    changed = True
        return frozenset(z)

    def _until(self, left: frozenset, right: frozenset) -> dict[int, int]:
        layer = {x: 0 for x in right}
        k = 0
        while True:
            k += 1
            inside = frozenset(layer)
            new = [x for x in left if x not in layer and self._into(x, inside)]
            if not new:
                return layer
            for x in new:
                layer[x] = k

    # ------------------------------------------------------------- the tree
    def _f(self, f: spot.formula | str) -> spot.formula:
        return to_tree_form(spot.formula(f)) if isinstance(f, str) else f

    def root(self, f: spot.formula | str) -> frozenset:
        """The root set ``Y_f`` (docs/semantics.md §4)."""
        f = self._f(f)
        got = self._sets.get(f)
        if got is not None:
            return got
        n = self.system.n_states
        k = f.kind()
        if f.is_boolean():
            out = frozenset(x for x in range(n) if x in self.live and holds(f, self.letters[x]))
        elif k == spot.op_And:
            out = frozenset.intersection(*[self.root(g) for g in f])
        elif k == spot.op_Or:
            out = frozenset.union(*[self.root(g) for g in f])
        elif k == spot.op_X:
            y = self.root(f[0])
            out = frozenset(x for x in range(n) if self._into(x, y))
        elif k == spot.op_G:
            out = self._gfp(set(self.root(f[0])))
        elif k in (spot.op_U, spot.op_F):
            out = frozenset(self.layers(f))
        else:
            raise ValueError(f"{str(f)!r} is not in tree form")
        self._sets[f] = out
        return out

    def layers(self, f: spot.formula | str) -> dict[int, int]:
        """``{x: k(x)}`` over ``R(Y_p, Y_q)`` for an until (``F p`` is ``1 U p``)."""
        f = self._f(f)
        got = self._layers.get(f)
        if got is None:
            if f.kind() == spot.op_F:
                left, right = self.live, self.root(f[0])
            elif f.kind() == spot.op_U:
                left, right = self.root(f[0]), self.root(f[1])
            else:
                raise ValueError(f"{str(f)!r} is not an until")
            got = self._layers[f] = self._until(left, right)
        return got

    def _operands(self, f: spot.formula) -> tuple[spot.formula, spot.formula]:
        return (spot.formula.tt(), f[0]) if f.kind() == spot.op_F else (f[0], f[1])

    # ------------------------------------------------------- the controller
    def control_set(self, f: spot.formula | str, x: int, until: str) -> set[int]:
        """``C_f(x)`` of docs/semantics.md §5 for the until variant ``until``."""
        f = self._f(f)
        x = int(x)
        if x not in self.root(f):
            return set()
        k = f.kind()
        if f.is_boolean():
            return self._into(x, self.live)
        if k == spot.op_And:
            return set.intersection(*[self.control_set(g, x, until) for g in f])
        if k == spot.op_Or:
            return set().union(*[self.control_set(g, x, until) for g in f if x in self.root(g)])
        if k == spot.op_X:
            return self._into(x, self.root(f[0]))
        if k == spot.op_G:
            return self._into(x, self.root(f)) & self.control_set(f[0], x, until)
        p, q = self._operands(f)
        if x in self.root(q):
            return self.control_set(q, x, until)
        lay = self.layers(f)
        if until == "set":
            target = frozenset(lay)
        elif until == "layered":
            target = frozenset(y for y, k in lay.items() if k <= lay[x] - 1)
        else:
            raise ValueError(f"unknown until variant {until!r}")
        return self.control_set(p, x, until) & self._into(x, target)

    def costs(self, f: spot.formula | str, x: int, until: str = "set") -> list[int]:
        """The time-optimal cost of every input at ``x`` (docs/semantics.md §5):
        the worst-case layer, over ``Post(x, u)``, of the pending until after one
        step; summed over ``&``; over ``|`` the least cost among the children
        that hold ``x`` and offer ``u``; ``INF`` where unreachable."""
        f = self._f(f)
        x = int(x)
        m = self.system.n_inputs
        k = f.kind()
        if f.is_boolean() or k == spot.op_X or x not in self.root(f):
            return [0] * m
        if k == spot.op_G:
            return self.costs(f[0], x, until)
        if k == spot.op_And:
            parts = [self.costs(g, x, until) for g in f]
            return [min(INF, sum(c[u] for c in parts)) for u in range(m)]
        if k == spot.op_Or:
            best = [INF] * m
            for g in f:
                if x in self.root(g):
                    cs, c = self.control_set(g, x, until), self.costs(g, x, until)
                    best = [min(best[u], c[u] if u in cs else INF) for u in range(m)]
            return best
        p, q = self._operands(f)
        if x in self.root(q):
            return self.costs(q, x, until)
        lay = self.layers(f)
        out = []
        for u in range(m):
            succ = self.post[x][u]
            out.append(max((lay.get(y, INF) for y in succ), default=INF) if succ else INF)
        return out

    def conjuncts(self, f: spot.formula | str, priority: Iterable[str] = ()) -> list[spot.formula]:
        """The top-level conjuncts of ``f`` in ``lexicographic`` order: those
        named in ``priority`` (canonical text) first, in its order, then the
        others by canonical text; a formula that is no temporal conjunction is
        its own single conjunct."""
        f = self._f(f)
        if f.is_boolean() or f.kind() != spot.op_And:
            return [f]
        rank: dict[str, int] = {}
        for text in priority:
            rank.setdefault(text, len(rank))
        return sorted(f, key=lambda g: (rank.get(canonical_text(g), len(rank)), canonical_text(g)))

    def selected(self, f: spot.formula | str, x: int, until: str, selection: str,
                 priority: Iterable[str] = ()) -> set[int]:
        """The inputs a selection keeps from ``C_f(x)`` (``priority``: for ``lexicographic``)."""
        cs = self.control_set(f, x, until)
        if selection == "any" or not cs:
            return cs
        if selection == "first":
            return {min(cs)}
        if selection == "time-optimal":
            c = self.costs(f, x, until)
            best = min(c[u] for u in cs)
            return {u for u in cs if c[u] == best}
        if selection == "lexicographic":
            keep = set(cs)
            for g in self.conjuncts(f, priority):
                c = self.costs(g, x, until)
                best = min(c[u] for u in keep)
                keep = {u for u in keep if c[u] == best}
            return keep
        raise ValueError(f"unknown selection {selection!r}")
