"""The method under test: Temporal Logic Trees and their online controller.

``operators``  exact ``Pre``, ``R`` with layers, ``RCI``, ``Live`` (docs/semantics.md §4)
``tree``       the tree, memoised subtrees, exports, incremental relabelling
``monitor``    the task monitor: LTL progression in a canonical boolean form
``controller`` the control sets, until variants, selections and monitor rules (§5)
``planner``    adaptive task planning: environments, events, sensing
``adaptive``   the adaptive controller: one incrementally updated tree per environment
``rules``      the seam: a rule set builds the nodes and control sets (docs/rules.md)
``paper``      the paper's rules (the default, the method under test)
``guarded``    the paper's rules with approximation directions; nodes that lose them are cut
``sound``      progress, commitment and a consistency fixpoint: certified = root

Nothing here imports :mod:`tltcheck.exact` (the oracle), and the oracle never
imports this package: a bug both shared would be invisible to every check.
"""
