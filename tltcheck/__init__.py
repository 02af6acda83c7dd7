"""tltcheck: a verification testbed for control synthesis with Temporal Logic Trees.

The packages name the architecture (``docs/architecture.md``):

the ground      ``system``, ``gridworld``, ``logic``, ``protocol``, ``errors``, ``records``
``tlt``         the method under test: operators, tree, monitor, controller, planner, adaptive
``exact``       the oracle: parity game, closed-loop checker, model checking, export
``abstraction`` sound finite abstraction of continuous dynamics
``harness``     strategies, properties, campaigns, corpora, comparisons, case studies
``report``      HTML, JUnit and figures

The names most users need are re-exported here (imported on first use, so
``import tltcheck`` stays cheap), among them the decorators a plug-in
registers its own models, properties and rule sets with
(``docs/extending.md``).
"""

from __future__ import annotations

import importlib
from typing import Any

from .errors import TltcheckError
from .system import CTS, load_system

__version__ = "0.1.0"

_LAZY = {
    "build_tree": "tltcheck.tlt.tree",
    "TreeBuilder": "tltcheck.tlt.tree",
    "TreeController": "tltcheck.tlt.controller",
    "solve_game": "tltcheck.exact.game",
    "check_closed_loop": "tltcheck.exact.checker",
    "replay_witness": "tltcheck.harness.replay",
    "parse": "tltcheck.logic",
    # extension points (docs/extending.md): what a plug-in module registers its names with
    "register_model": "tltcheck.abstraction.dynamics",
    "Model": "tltcheck.abstraction.dynamics",
    "GrowthBoundModel": "tltcheck.abstraction.dynamics",
    "register_property": "tltcheck.harness.properties",
    "PropertyResult": "tltcheck.harness.properties",
    "CaseContext": "tltcheck.harness.properties",
    "register_rules": "tltcheck.tlt.rules",
    "RuleSet": "tltcheck.tlt.rules",
}

__all__ = ["CTS", "load_system", "TltcheckError", "__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'tltcheck' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
