"""Subcommands of ``tltcheck``: one module per area, each with ``register(subparsers)``.

The helpers below are shared by the commands that read an explicit system:
loading it (with the deadlock warning on stderr), reading ``--state`` as an
index or a name, and printing states by name.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Iterable

if TYPE_CHECKING:  # pragma: no cover
    from ..system import CTS

#: help text of the options every system command shares
SYSTEM_HELP = "system file (tltcheck.cts/1 JSON), or a built-in system by name (tltcheck corpus list)"
FORMULA_HELP = "LTL formula in Spot's syntax, e.g. 'F goal & G !wall' (docs/semantics.md §2)"
STATE_HELP = "a state, by index or by name"


def load_system_arg(path: str) -> "CTS":
    """Load the system of a command and warn (stderr) when some of its states are deadlocks."""
    from ..system import load_system

    system = load_system(path)
    warning = system.deadlock_warning()
    if warning:
        print(f"tltcheck: warning: {system.name}: {warning} (docs/semantics.md §1)", file=sys.stderr)
    return system


#: how many states a text line lists before it says how many more there are (--json lists all)
MAX_LISTED = 60


def states_text(system: "CTS", states: Iterable[int]) -> str:
    """States as a space-separated line of names (indices when the system has none),
    cut after :data:`MAX_LISTED` with a count of the rest."""
    states = list(states)
    shown = " ".join(system.state_names_of(states[:MAX_LISTED]))
    if len(states) > MAX_LISTED:
        shown += f" ... and {len(states) - MAX_LISTED} more (--json lists all)"
    return shown


def with_plugins(rec: dict) -> dict:
    """``rec`` with ``"plugins": {name: version}`` of every plug-in loaded (docs/extending.md),
    so that a command's JSON record names the plug-ins it was computed with; unchanged when none is."""
    from ..plugins import fingerprint_records

    used = fingerprint_records()
    return {**rec, "plugins": dict(used)} if used else rec
