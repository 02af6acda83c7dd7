"""Subcommands of ``tltcheck``: one module per area, each with ``register(subparsers)``.

The helpers below are shared by the commands that read an explicit system:
loading it (with the deadlock warning on stderr), reading ``--state`` as an
index or a name, and printing states by name.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Iterable

if TYPE_CHECKING:  # pragma: no cover
    from ..system import CTS

#: help text of the options every system command shares
SYSTEM_HELP = "system file (tltcheck.cts/1 JSON), or a built-in system by name (tltcheck corpus list)"
FORMULA_HELP = "LTL formula in Spot's syntax, e.g. 'F goal & G !wall' (tltcheck docs semantics §2)"
STATE_HELP = "a state, by index or by name"


#: old spellings already warned about in this process (each warns once)
_WARNED: set[str] = set()


def warn_once(key: str, message: str) -> None:
    """``tltcheck: warning: MESSAGE`` on stderr, the first time ``key`` comes up in this process."""
    if key in _WARNED:
        return
    _WARNED.add(key)
    import warnings

    from ..errors import TltcheckWarning

    warnings.warn(message, TltcheckWarning, stacklevel=3)


class OldSpelling(argparse.Action):
    """A hidden old spelling of an option (``--out-dir`` for ``--out``): it sets the new
    option's value and warns once that the option is now spelt ``new``."""

    def __init__(self, option_strings, dest, new: str = "", **kwargs):
        kwargs.setdefault("default", argparse.SUPPRESS)
        super().__init__(option_strings, dest, **kwargs)
        self.new = new

    def __call__(self, parser, namespace, values, option_string=None):
        warn_once(option_string or self.dest,
                  f"{option_string} is now {self.new} (the old spelling still works; tltcheck docs cli)")
        setattr(namespace, self.dest, values)


def add_old_spellings(p, new: str, dest: str, old: Iterable[str], **kwargs) -> None:
    """Hidden options ``old`` that set ``dest`` as ``new`` does, each warning once."""
    for o in old:
        p.add_argument(o, dest=dest, action=OldSpelling, new=new, help=argparse.SUPPRESS, **kwargs)


def add_out_argument(p, what: str, *, old: Iterable[str] = (), metavar: str = "PATH", default=None) -> None:
    """``--out PATH``: where the command writes (``what`` says whether a file or a directory, and
    what goes there); ``old`` spellings stay as hidden aliases that warn once (docs/cli.md)."""
    p.add_argument("--out", metavar=metavar, default=default, help=what)
    add_old_spellings(p, "--out", "out", old)


def warn_whole_time_limit(args) -> None:
    """``campaign``/``compare --time-limit`` bounded one case before it bounded the whole command:
    say so once when it is given without ``--case-time-limit``."""
    if getattr(args, "time_limit", None) is not None and getattr(args, "case_time_limit", None) is None:
        warn_once("--time-limit", f"{args.command} --time-limit bounds the whole command; the bound of one "
                                  "case is --case-time-limit (before, --time-limit was that; tltcheck docs cli)")


def load_system_arg(path: str) -> "CTS":
    """Load the system of a command and warn (stderr) when some of its states are deadlocks."""
    from ..system import load_system

    system = load_system(path)
    warning = system.deadlock_warning()
    if warning:
        print(f"tltcheck: warning: {system.name}: {warning} (tltcheck docs semantics §1)", file=sys.stderr)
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


def state_label(system: "CTS", abstraction=None):
    """How a command shows one state: its name, or for a grid abstraction's cell its centre
    ``(0.5,-4.5)`` (``outside`` for the state beyond the grid), or else its index.

    >>> from tltcheck.system import CTS
    >>> state_label(CTS.from_dict({"format": "tltcheck.cts/1", "states": ["a", "b"], "inputs": ["u"],
    ...                            "transitions": [["a", "u", ["b"]], ["b", "u", ["b"]]]}))(1)
    'b'
    """
    if system.state_names or abstraction is None:
        return system.state_name
    import numpy as np

    centres = abstraction.grid.centers(np.arange(abstraction.n_cells))

    def label(x: int) -> str:
        x = int(x)
        if x >= abstraction.n_cells:
            return "outside"
        return "(" + ",".join(f"{c:.6g}" for c in centres[x]) + ")"
    return label


def with_names(system: "CTS", rec: dict, states: Iterable[str] = (), inputs: Iterable[str] = ()) -> dict:
    """``rec`` with names beside indices, the one convention of every command's JSON (docs/cli.md):
    for each key of ``states`` (``inputs``) holding a state (input) index or a list of them,
    ``KEY_name`` or ``KEY_names`` holding the names, in the same order; unchanged where the
    system has no names.

    >>> from tltcheck.system import CTS
    >>> s = CTS.from_dict({"format": "tltcheck.cts/1", "states": ["a", "b"], "inputs": ["u"],
    ...                    "transitions": [["a", "u", ["b"]], ["b", "u", ["b"]]]})
    >>> with_names(s, {"root": [1], "state": 0}, states=("root", "state"))
    {'root': [1], 'state': 0, 'root_names': ['b'], 'state_name': 'a'}
    """
    out = dict(rec)
    for keys, has, name_of in ((states, system.state_names, system.state_name),
                               (inputs, system.input_names, system.input_name)):
        if not has:
            continue
        for k in keys:
            v = rec.get(k)
            if isinstance(v, list):
                out[f"{k}_names"] = [name_of(int(x)) for x in v]
            elif v is not None and not isinstance(v, (bool, str, dict)):
                out[f"{k}_name"] = name_of(int(v))
    return out


def with_plugins(rec: dict) -> dict:
    """``rec`` with ``"plugins": {name: version}`` of every plug-in loaded (docs/extending.md),
    so that a command's JSON record names the plug-ins it was computed with; unchanged when none is."""
    from ..plugins import fingerprint_records

    used = fingerprint_records()
    return {**rec, "plugins": dict(used)} if used else rec


RULES_HELP = ("the TLT construction (rule set, tltcheck docs rules): paper (the method under test, default), "
              "guarded (the authors' approximation directions), sound (certified = root), "
              "or MODULE:ATTRIBUTE for one's own")
UNTIL_HELP = ("until variant, a parameter of the rule set: set (stay in R(Y_p, Y_q)) or layered (go down one "
              "layer each step) (default: the rule set's own; paper: set, sound: layered)")


def add_rules_argument(p, many: bool = False) -> None:
    """``--rules NAME`` (one rule set), or with ``many`` a comma-separated list that
    overrides a corpus's or campaign's ``rules`` axis."""
    if many:
        p.add_argument("--rules", metavar="NAMES", type=_rule_list, default=None,
                       help="comma-separated rule sets to judge, overriding the file's rules axis; " + RULES_HELP)
    else:
        p.add_argument("--rules", metavar="NAME", default=None, help=RULES_HELP)


def _rule_list(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise ValueError("no rule set named")
    return names


def resolve_rules(args) -> "object":
    """The rule set an ``args.rules`` names, with ``args.until`` applied where it has one
    (an InvalidArgument names the option)."""
    from ..errors import InvalidArgument
    from ..tlt.rules import rule_set

    try:
        rs = rule_set(getattr(args, "rules", None))
        until = getattr(args, "until", None)
        if until is not None:
            if "until" not in rs.PARAMS:
                raise InvalidArgument(f"rule set {rs.name!r} has no until variant")
            rs = rs.with_params(until=until)
        return rs
    except InvalidArgument as exc:
        raise InvalidArgument(f"--rules: {exc}") from None


def variant_text(rs, selection: str) -> str:
    """``until=set, selection=any`` (and ``rules=NAME`` for a rule set other than paper)."""
    from ..tlt.rules import rules_label

    text = f"until={rs.params.get('until', '-')}, selection={selection}"
    return text if rs.name == "paper" else f"rules={rules_label(rs)}, {text}"


def checked_rule_names(names: list[str]) -> list[str]:
    """``--rules NAMES`` validated: each resolves, none repeats (an InvalidArgument names the option)."""
    from ..errors import InvalidArgument
    from ..tlt.rules import rule_set

    if len(set(names)) != len(names):
        raise InvalidArgument("--rules: names must not repeat")
    for name in names:
        try:
            rule_set(name)
        except InvalidArgument as exc:
            raise InvalidArgument(f"--rules: {exc}") from None
    return list(names)
