"""A tltcheck plug-in: a campaign property of one's own (docs/extending.md).

``root_excludes_deadlocks``: the tree never claims a deadlock. A state with
no admissible input has no infinite run, so it satisfies no formula
(docs/semantics.md §1); a tree whose root set holds one over-claims, and
the exact game would lose it too. Load it with
``--plugin examples/plugins/deadlocks.py`` or ``plugins = ["deadlocks.py"]``
in a campaign file, and name it in ``[check].properties``.
"""

import numpy as np

import tltcheck
from tltcheck.harness.properties import HOLDS, VIOLATED


@tltcheck.register_property("root_excludes_deadlocks", per_controller=False)
def root_excludes_deadlocks(ctx: tltcheck.CaseContext) -> tltcheck.PropertyResult:
    """No deadlock (a state without admissible input) is in the tree's root set."""
    dead = np.zeros(ctx.system.n_states, dtype=bool)
    dead[ctx.system.deadlocks()] = True
    bad = np.flatnonzero(ctx.root & dead)
    detail = {"deadlocks": int(dead.sum()), "root": int(ctx.root.sum())}
    if len(bad):
        return tltcheck.PropertyResult("root_excludes_deadlocks", VIOLATED,
                                       witness={"state": int(bad[0]), "states": bad.tolist()}, detail=detail)
    return tltcheck.PropertyResult("root_excludes_deadlocks", HOLDS, detail=detail)
