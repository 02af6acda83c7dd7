"""The guarded rules: the paper's construction with approximation directions (rule set ``guarded``).

The method's authors, in a follow-up on the conjunction problem, check the
approximation direction of every node and reject the trees that fail. This
rule set does that node by node (tltcheck docs rules, "guarded"):

- every node carries the direction its set is guaranteed to have with
  respect to the states that can enforce its formula — ``exact`` or
  ``under`` — by the calculus of :func:`~tltcheck.tlt.paper.paper_approximation`;
- a node whose rule loses the under-approximation (direction ``none``: a
  conjunction of two temporal children, ``G`` over a temporal child, an
  until with a temporal left child) is *cut*: its set becomes ``∅``, the
  one set that can still be claimed without a further argument, and the
  node says so (``Node.cut``, the tree record, ``tltcheck tlt``);
- a cut node is an under-approximation of its formula (``∅`` is below
  everything), so its parent's direction is computed with ``under``.

The control sets are the paper's, with its until variant as a parameter.
The rule set does not declare itself sound: its root is an
under-approximation of ``W`` by construction, but the paper's controller can
still get stuck or violate from it (``set`` variant, disjunctions).

Examples
--------
>>> from tltcheck.system import CTS
>>> from tltcheck.tlt.tree import build_tree
>>> s = CTS.from_edges(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [1, 0, 2, 2], {"a": [1]})
>>> build_tree(s, "G F a").root.tolist(), build_tree(s, "G F a", rules="guarded").root.tolist()
([True, False, False], [False, False, False])
>>> t = build_tree(s, "G F a", rules="guarded"); t.top.cut, t.approximation()
(True, 'under')
"""

from __future__ import annotations

import numpy as np
import spot

from .paper import PaperRules, _direction
from .rules import register_rules

__all__ = ["GuardedRules"]


@register_rules
class GuardedRules(PaperRules):
    """The paper's rules with every node's approximation direction checked;
    a node that loses the under-approximation is cut to ``∅``.

    Parameters
    ----------
    until : {"set", "layered"}
        The paper's until variant.
    """

    name = "guarded"
    PARAMS = {"until": ("set", "layered")}
    TREE_PARAMS = ()

    def make_node(self, builder, f: spot.formula):
        n = super().make_node(builder, f)
        kids = ["under" if c.cut else builder.rules.approximation(c) for c in n.children]
        d = _direction(n, kids)
        if d == "none":
            # the set is replaced before anything reads it (the builder made it read-only)
            n.set = np.zeros_like(n.set)
            n.set.flags.writeable = False
            if n.reach is not None:
                n.reach = type(n.reach)(n.set, np.full_like(n.reach.layer, -1))
            n.cut = True
            d = "under"
        n.approx = d
        return n

    def approximation(self, node) -> str:
        return node.approx if node.approx is not None else "none"
