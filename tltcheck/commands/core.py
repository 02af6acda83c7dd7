"""``tltcheck solve``, ``tltcheck tlt`` and ``tltcheck control``."""

from __future__ import annotations

import json
import time

import numpy as np

from ..errors import InvalidArgument
from ..logic import display_text
from . import (FORMULA_HELP, add_out_argument, STATE_HELP, SYSTEM_HELP, UNTIL_HELP, add_rules_argument, load_system_arg, resolve_rules,
               states_text, with_names, with_plugins)


def register(sub) -> None:
    p = sub.add_parser("solve", help="print the winning/root set of a formula on a system or scenario")
    p.add_argument("system", help=TARGET_HELP)
    p.add_argument("--formula", "-f", help=FORMULA_HELP + "; for a scenario, default: its specification")
    p.add_argument("--engine", choices=["tlt", "automaton"], default="tlt",
                   help="tlt: the tree's root set (the method's claim); automaton: the exact winning set "
                        "of the parity game (default: tlt)")
    p.add_argument("--solver", choices=["ours", "spot"], default="ours",
                   help="automaton engine: our Zielonka on the implicit product, or Spot's solve_parity_game")
    add_rules_argument(p)
    p.add_argument("--json", action="store_true", help="print a JSON record")
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("tlt", help="print the Temporal Logic Tree of a formula")
    p.add_argument("system", help=SYSTEM_HELP)
    p.add_argument("--formula", "-f", required=True, help=FORMULA_HELP)
    add_out_argument(p, "a file: also write the tree to it as Graphviz DOT", old=["--dot"], metavar="FILE")
    add_rules_argument(p)
    p.add_argument("--json", action="store_true", help="print the tree as JSON")
    p.set_defaults(func=cmd_tlt)

    p = sub.add_parser("control", help="print the control set at a state and the progressed task")
    p.add_argument("system", help=SYSTEM_HELP)
    p.add_argument("--formula", "-f", required=True, help=FORMULA_HELP)
    p.add_argument("--state", "-x", required=True, help=STATE_HELP)
    p.add_argument("--until", choices=["set", "layered"], default=None, help=UNTIL_HELP)
    p.add_argument("--selection", choices=["any", "time-optimal", "first", "lexicographic"], default="any",
                   help="which inputs of the control set are used (default: any)")
    add_rules_argument(p)
    p.add_argument("--monitor-rule", "--rule", dest="rule", action="append", default=[], choices=["commit-fg"],
                   help="an optional monitor rule (repeatable); commit-fg: commit to G p once in RCI(Y_p) for a conjunct F G p")
    p.add_argument("--json", action="store_true", help="print a JSON record")
    p.set_defaults(func=cmd_control)


TARGET_HELP = ("system file (tltcheck.cts/1 JSON) or built-in system name, or a scenario: a scenario file or "
               "built-in scenario name (its abstraction is the system; the formula is read by polarity); "
               "see tltcheck corpus list")


def _load(path: str):
    return load_system_arg(path)


def _is_system_file(path) -> bool:
    """A system file (rather than a scenario): a JSON file tagged ``tltcheck.cts/1``,
    or a path that names no scenario (the system loader then says what is wrong)."""
    from pathlib import Path

    p = Path(path)
    if p.suffix.lower() == ".toml":
        return False
    if p.is_file():
        if p.suffix.lower() != ".json":
            return True
        with open(p, "rb") as fh:
            return b"tltcheck.cts/1" in fh.read(4096)
    # not a file: a built-in system's name is a system (systems and scenarios have distinct names),
    # another bare name a scenario name; anything that looks like a path is a (missing) file
    if len(p.parts) == 1:
        from ..resources import builtin

        if p.stem in builtin("system"):
            return True
    return p.suffix.lower() == ".json" or len(p.parts) > 1


def load_target(spec: str, formula: str | None, no_cache: bool = False):
    """The system, the parsed formula and the scenario record of a command that takes a system
    *or* a scenario: :func:`load_target_with_abstraction` without the abstraction."""
    system, f, where, _ab = load_target_with_abstraction(spec, formula, no_cache)
    return system, f, where


def load_target_with_abstraction(spec: str, formula: str | None, no_cache: bool = False):
    """The system and the parsed formula of a command that takes a system *or* a scenario.

    A system file is loaded as it is and ``formula`` is required. Anything
    else is a scenario (a name under ``corpus/scenarios/`` or a scenario
    file): its abstraction is the system and the formula — ``formula``, or
    the scenario's specification — is read by polarity (a positive
    occurrence of a region's proposition reads its inner labelling, a
    negative one its outer labelling), as ``solve-scenario`` does.

    Returns
    -------
    (CTS, spot.formula, dict, Abstraction or None)
        The dict names the scenario and the polarised formula (empty for a system file);
        the abstraction is the scenario's (None for a system file), so that a command can
        show a cell by its centre.
    """
    from ..errors import InvalidArgument, ScenarioError
    from ..logic import parse

    if _is_system_file(spec):
        if not formula:
            raise InvalidArgument("--formula is required with a system file")
        system = _load(spec)
        return system, parse(formula, system.ap), {}, None
    from ..abstraction.scenario import load_scenario
    from ..abstraction.transitions import polarize

    from ..resources import resolve

    # a bare name that is neither is reported as neither, with the closest built-in name of any kind
    sc = load_scenario(resolve("scenario", spec, also=("system",)))
    text = formula or sc.formula
    if not text:
        raise ScenarioError(f"{sc.source}: field 'specification.formula': none given (use --formula)")
    ab, _cached = sc.abstraction(use_cache=not no_cache)
    f = polarize(text, sc.regions_spec)
    return ab.system, parse(f, ab.system.ap), {"scenario": sc.name, "formula_as_given": text}, ab


def solve_record(system, formula, engine: str, solver: str = "ours", rules=None) -> dict:
    """The JSON record of ``tltcheck solve`` (shared by both engines)."""
    from ..logic import canonical_text, parse

    f = parse(formula, system.ap)
    t0 = time.perf_counter()
    if engine == "tlt":
        from ..tlt.tree import build_tree

        mask = build_tree(system, f, rules=rules).root
        extra = {} if rules is None or rules.name == "paper" else {"rules": rules.describe()}
    else:
        from ..exact.game import solve_game

        result = solve_game(system, f, solver=solver)
        mask = result.winning
        extra = {k: v for k, v in result.to_dict().items() if k not in ("winning", "formula", "states", "engine")}
    return {
        "engine": engine,
        "formula": canonical_text(f),
        "system": system.name,
        "states": system.n_states,
        "winning": np.flatnonzero(mask).tolist(),
        "size": int(mask.sum()),
        "seconds": time.perf_counter() - t0,
        **extra,
    } | ({"winning_names": system.state_names_of(np.flatnonzero(mask))} if system.state_names else {})


def cmd_solve(args) -> int:
    system, f, where = load_target(args.system, args.formula)
    rules = resolve_rules(args) if args.rules else None
    rec = {**solve_record(system, f, args.engine, args.solver, rules), **where}
    if args.json:
        print(json.dumps(with_plugins(rec)))
    else:
        print(f"{rec['engine']} {display_text(rec['formula'])}: {rec['size']} of {rec['states']} states")
        print(states_text(system, rec["winning"]))
    return 0


def cmd_tlt(args) -> int:
    from ..tlt.tree import build_tree

    system = _load(args.system)
    tree = build_tree(system, args.formula, rules=resolve_rules(args))
    if args.json:
        rec = with_names(system, tree.to_dict(), states=("root",))
        rec["nodes"] = [with_names(system, n, states=("set",)) for n in rec["nodes"]]
        print(json.dumps(rec))
    else:
        print(tree.render())
        if tree.rules.name != "paper":
            claim = np.flatnonzero(tree.root).tolist()
            print(f"rules {tree.rules.name}: claims {len(claim)} of {system.n_states} states "
                  f"({tree.approximation()}): {states_text(system, claim) or '-'}")
            cut = [n for n in tree.subtrees() if n.cut]
            for n in cut:
                print(f"cut to the empty set (its rule loses the under-approximation): {n.formula}")
    if args.out:
        from ..records import write_text_atomic

        write_text_atomic(args.out, tree.to_dot())
    return 0


def cmd_control(args) -> int:
    from ..tlt.controller import TreeController

    system = _load(args.system)
    try:
        x = system.state_index(args.state)
    except InvalidArgument as exc:
        raise InvalidArgument(f"--state: {exc}") from None
    ctl = TreeController(system, args.formula, selection=args.selection, monitor_rules=args.rule,
                         rules=resolve_rules(args))
    task = ctl.initial_memory(x)
    d = ctl.decide(x, task)
    from ..logic import canonical_text

    offered = d.inputs
    # the task after a step under the first offered input (the rule set's update; the paper's is
    # progression, which does not depend on the input)
    u0 = offered[0] if offered else 0
    nxt = canonical_text(ctl.update(task, x, u0, x) if offered or ctl.rule_set.name == "paper"
                         else ctl.monitor.progress(task, system.label_of(x)))
    rec = with_names(system, {**d.to_dict(), "progressed_task": nxt, "label": sorted(system.label_of(x))},
                     states=("state",), inputs=("control_set", "inputs"))
    if args.json:
        print(json.dumps(rec))
    else:
        status = f"stuck ({d.reason})" if d.stuck else "not stuck"
        names = lambda us: "{" + ", ".join(system.input_name(u) for u in us) + "}"  # noqa: E731
        print(f"state {system.state_name(x)} task {display_text(d.task)}: {status}")
        print(f"control set: {names(d.control_set)}")
        print(f"selected ({args.selection}): {names(d.inputs)}")
        print(f"progressed task: {display_text(nxt)}")
    return 0
