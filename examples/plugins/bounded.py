"""A tltcheck plug-in: a rule set of one's own (docs/extending.md, docs/semantics.md §10).

``bounded``: the paper's rules, except that an until must be fulfilled within
``horizon`` steps. An until node's set is its first ``horizon`` layers,
``R_0 ∪ … ∪ R_horizon`` of ``R(Y_p, Y_q)``, instead of the whole reach set;
every other rule is the paper's. Every operator is monotone in its
children's sets, so each node's set is a subset of the paper's: a node the
paper's calculus calls exact becomes an under-approximation once a
truncated until lies below it. The testbed judges it like any rule set
(``root ⊆ W``, ``certified ⊆ root``). Load it with
``--plugin examples/plugins/bounded.py`` or ``plugins = ["bounded.py"]``,
and name it with ``--rules bounded`` or a file's ``rules = [...]`` axis.
"""

import numpy as np

import tltcheck
from tltcheck.tlt.paper import PaperRules, paper_approximation


@tltcheck.register_rules
class BoundedRules(PaperRules):
    """The paper's rules with every until fulfilled within ``horizon`` steps."""

    name = "bounded"
    PARAMS = {"until": ("layered", "set"), "cut_to_live": (True, False), "horizon": None}
    DEFAULTS = {"horizon": 25}
    TREE_PARAMS = ("cut_to_live", "horizon")

    def __init__(self, **params):
        super().__init__(**params)
        h = self.params["horizon"]
        if isinstance(h, bool) or not isinstance(h, int) or h < 0:
            raise tltcheck.TltcheckError(f"rule set 'bounded': horizon must be a non-negative integer, not {h!r}")

    def make_node(self, builder, f):
        n = super().make_node(builder, f)
        truncated = False
        if n.kind == "until":
            keep = n.reach.within(self.params["horizon"])
            truncated = bool((n.set & ~keep).any())
            if truncated:
                # replaced before anything reads the node (the builder made the set read-only)
                n.set = keep.copy()
                n.set.flags.writeable = False
                n.reach = type(n.reach)(keep, np.where(keep, n.reach.layer, -1).astype(n.reach.layer.dtype))
        d = paper_approximation(n)
        below = truncated or any(c.approx != paper_approximation(c) for c in n.children)
        n.approx = "under" if d == "exact" and below else d
        return n

    def approximation(self, node):
        return node.approx if node.approx is not None else paper_approximation(node)
