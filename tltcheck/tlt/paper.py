"""The paper's rules (docs/semantics.md §4–§5): the method under test, rule set ``paper``.

===========  ==========  =================================  =============================================
formula      operator    root set                           control set at ``x``
===========  ==========  =================================  =============================================
state ``s``  leaf        ``⟦s⟧ ∩ Live``                     ``{u : Post(x,u) ⊆ Live}``
``p & q``    ∧           ``Y_p ∩ Y_q``                      ``C_p ∩ C_q``
``p | q``    ∨           ``Y_p ∪ Y_q``                      union over the children holding ``x``
``X p``      ○           ``Pre(Y_p)``                       ``{u : Post(x,u) ⊆ Y_p}``
``p U q``    U           ``R(Y_p, Y_q)`` with layers        ``C_q`` on ``Y_q``, else ``C_p ∩ {u : Post(x,u) ⊆ T}``
``G p``      □           ``RCI(Y_p)``                       ``{u : Post(x,u) ⊆ RCI(Y_p)} ∩ C_p``
===========  ==========  =================================  =============================================

with ``T = R(Y_p, Y_q)`` (``until="set"``) or ``T = R_{k(x)-1}`` (``until="layered"``).
Its parameters are the until variant and the ``Live`` cut (``cut_to_live``;
without it the leaves are the uncut labels, which over-claim on systems
that can block).

Examples
--------
>>> from tltcheck.system import CTS
>>> from tltcheck.tlt.tree import TreeBuilder
>>> s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 2], {"a": [2]})
>>> b = TreeBuilder(s, rules=PaperRules())
>>> b.tree("X a").root.tolist()
[False, True, True]
"""

from __future__ import annotations

import numpy as np
import spot

from ..errors import InvalidArgument
from .operators import pre, rci, reach
from .rules import RuleSet, register_rules

__all__ = ["PaperRules", "paper_approximation"]


@register_rules
class PaperRules(RuleSet):
    """The paper's rules, as written (docs/semantics.md §4–§5).

    Parameters
    ----------
    until : {"set", "layered"}
        The control set of an until node: into ``R(Y_p, Y_q)`` or one layer down.
    cut_to_live : bool
        Cut leaves to ``Live`` (default).
    """

    name = "paper"
    PARAMS = {"until": ("set", "layered"), "cut_to_live": (True, False)}
    TREE_PARAMS = ("cut_to_live",)

    # ------------------------------------------------------------------ tree
    def make_node(self, builder, f: spot.formula):
        from .tree import state_formula_mask

        if f.is_boolean():
            return builder._new("leaf", f, state_formula_mask(builder.system, f) & builder.live)
        k = f.kind()
        if k == spot.op_And or k == spot.op_Or:
            kids = [builder.node(g) for g in f]
            acc = kids[0].set.copy()
            for c in kids[1:]:
                if k == spot.op_And:
                    acc &= c.set
                else:
                    acc |= c.set
            return builder._new("and" if k == spot.op_And else "or", f, acc, kids)
        if k == spot.op_X:
            c = builder.node(f[0])
            return builder._new("next", f, pre(builder.system, c.set), [c])
        if k == spot.op_G:
            c = builder.node(f[0])
            return builder._new("always", f, rci(builder.system, c.set), [c])
        if k == spot.op_U or k == spot.op_F:
            left = builder.node(spot.formula.tt() if k == spot.op_F else f[0])
            right = builder.node(f[0] if k == spot.op_F else f[1])
            r = reach(builder.system, left.set, right.set)
            return builder._new("until", f, r.mask.copy(), [left, right], r)
        raise InvalidArgument(f"{str(f)!r} is not in tree form (use logic.to_tree_form)")

    def approximation(self, node) -> str:
        return paper_approximation(node)

    # ------------------------------------------------------------ controller
    def control_all(self, ctl, n) -> np.ndarray:
        nS, m = ctl.system.n_states, ctl.system.n_inputs
        k = n.kind
        if k == "leaf":
            out = ctl._into_all(ctl.builder.live).copy()
        elif k == "and":
            out = np.ones((nS, m), dtype=bool)
            for c in n.children:
                out &= ctl._cset_all(c)
        elif k == "or":
            out = np.zeros((nS, m), dtype=bool)
            for c in n.children:
                out |= ctl._cset_all(c)
        elif k == "next":
            out = ctl._into_all(n.children[0].set).copy()
        elif k == "always":
            out = ctl._into_all(n.set) & ctl._cset_all(n.children[0])
        elif k == "until":
            left, right = n.children
            if self.params["until"] == "set":
                step = ctl._into_all(n.set)
            else:
                # into R_{k(x)-1}: every successor has a layer in [0, k(x) - 1]
                lay = n.reach.layer.astype(np.int64)
                step = ctl._max_layer_all(n.reach.layer) <= (lay - 1)[:, None]
            out = np.where(right.set[:, None], ctl._cset_all(right), ctl._cset_all(left) & step)
        else:
            raise AssertionError(f"unknown node kind {k}")
        out &= n.set[:, None]
        return out

    def control_at(self, ctl, n, x: int) -> np.ndarray:
        m = ctl.system.n_inputs
        if not n.set[x]:
            return np.zeros(m, dtype=bool)
        k = n.kind
        if k == "leaf":
            return ctl._into(x, ctl.builder.live)
        if k == "and":
            out = np.ones(m, dtype=bool)
            for c in n.children:
                out &= ctl._cset(c, x)
            return out
        if k == "or":
            out = np.zeros(m, dtype=bool)
            for c in n.children:
                out |= ctl._cset(c, x)
            return out
        if k == "next":
            return ctl._into(x, n.children[0].set)
        if k == "always":
            return ctl._into(x, n.set) & ctl._cset(n.children[0], x)
        if k == "until":
            left, right = n.children
            if right.set[x]:
                return ctl._cset(right, x)
            if self.params["until"] == "set":
                target = n.set
            else:
                target = n.reach.within(int(n.reach.layer[x]) - 1)
            return ctl._cset(left, x) & ctl._into(x, target)
        raise AssertionError(f"unknown node kind {k}")


def paper_approximation(node) -> str:
    """The approximation direction the paper's rules guarantee for ``node.set``,
    by the direction calculus of docs/rules.md (the guarded rule set's).

    ``exact``: state formulas, and ``X``, ``U``, ``G`` over exact state-formula
    children (and boolean combinations with at most one temporal operand);
    ``under``: built from under-approximations by rules that keep one strategy;
    ``none``: a conjunction of two temporal children, ``G`` over a temporal child,
    an until with a temporal left child.

    Examples
    --------
    >>> from tltcheck.system import CTS
    >>> from tltcheck.tlt.tree import TreeBuilder
    >>> s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1], "b": [0]})
    >>> b = TreeBuilder(s)
    >>> [paper_approximation(b.node(b.tree(f).formula)) for f in ("F a", "X F a", "G F a", "F a & F b")]
    ['exact', 'exact', 'none', 'none']
    """
    memo: dict[int, str] = {}

    def go(n) -> str:
        got = memo.get(n.id)
        if got is not None:
            return got
        out = _direction(n, [go(c) for c in n.children])
        memo[n.id] = out
        return out

    return go(node)


_RANK = {"exact": 0, "under": 1, "none": 2, "over": 2}


def _worst(dirs) -> str:
    return max(dirs, key=_RANK.__getitem__) if dirs else "exact"


def _direction(n, kids: list[str]) -> str:
    k = n.kind
    if k == "leaf":
        return "exact"
    temporal = [not c.formula.is_boolean() for c in n.children]
    if k == "and":
        # one strategy must serve every conjunct: only with at most one temporal conjunct
        return _worst(kids) if sum(temporal) <= 1 else "none"
    if k == "or":
        # a union of sets each enforceable is enforceable; exactness is lost
        # when two disjuncts are temporal (a strategy may mix them)
        w = _worst(kids)
        return w if sum(temporal) <= 1 or w == "none" else "under"
    if k == "next":
        return kids[0]  # Pre of the exact set is exact, of an under-approximation an under-approximation
    if k == "always":
        return "exact" if not temporal[0] else "none"
    if k == "until":
        if temporal[0]:
            return "none"  # staying in Y_p does not make p hold at every step
        if kids[1] == "none":
            return "none"
        return "exact" if not temporal[1] else "under"
    raise AssertionError(f"unknown node kind {k}")
