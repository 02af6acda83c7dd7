"""The method under test: Temporal Logic Trees and their online controller.

``operators``  exact ``Pre``, ``R`` with layers, ``RCI``, ``Live`` (docs/semantics.md §4)
``tree``       the tree, memoised subtrees, exports, incremental relabelling
``monitor``    the task monitor: LTL progression in a canonical boolean form
``controller`` the control sets, until variants, selections and monitor rules (§5)
``planner``    adaptive task planning: environments, events, sensing
``adaptive``   the adaptive controller: one incrementally updated tree per environment

Nothing here imports :mod:`tltcheck.exact` (the oracle), and the oracle never
imports this package: a bug both shared would be invisible to every check.
"""
