"""``tltcheck solve``, ``tltcheck tlt`` and ``tltcheck control``."""

from __future__ import annotations

import json
import time

import numpy as np

from ..errors import InvalidArgument


def register(sub) -> None:
    p = sub.add_parser("solve", help="print the winning/root set of a formula on a system or scenario")
    p.add_argument("system", help=TARGET_HELP)
    p.add_argument("--formula", "-f", help="LTL formula (Spot syntax); for a scenario, default: its specification")
    p.add_argument("--engine", choices=["tlt", "automaton"], default="tlt")
    p.add_argument("--solver", choices=["ours", "spot"], default="ours",
                   help="automaton engine: our Zielonka on the implicit product, or Spot's solve_parity_game")
    p.add_argument("--json", action="store_true", help="print a JSON record")
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("tlt", help="print the Temporal Logic Tree of a formula")
    p.add_argument("system")
    p.add_argument("--formula", "-f", required=True)
    p.add_argument("--dot", metavar="FILE", help="also write the tree as Graphviz DOT")
    p.add_argument("--json", action="store_true", help="print the tree as JSON")
    p.set_defaults(func=cmd_tlt)

    p = sub.add_parser("control", help="print the control set at a state and the progressed task")
    p.add_argument("system")
    p.add_argument("--formula", "-f", required=True)
    p.add_argument("--state", "-x", required=True, type=int)
    p.add_argument("--until", choices=["set", "layered"], default="set")
    p.add_argument("--selection", choices=["any", "time-optimal", "first"], default="any")
    p.add_argument("--rule", action="append", default=[], help="optional monitor rule (commit-fg)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_control)


TARGET_HELP = ("system file (tltcheck.cts/1 JSON), or a scenario: a name under corpus/scenarios/ or a "
               "scenario file (its abstraction is the system; the formula is read by polarity)")


def _load(path: str):
    from ..system import load_system

    return load_system(path)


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
    # not a file: a bare name is a scenario name, anything that looks like a path is a (missing) file
    return p.suffix.lower() == ".json" or len(p.parts) > 1


def load_target(spec: str, formula: str | None, no_cache: bool = False):
    """The system and the parsed formula of a command that takes a system *or* a scenario.

    A system file is loaded as it is and ``formula`` is required. Anything
    else is a scenario (a name under ``corpus/scenarios/`` or a scenario
    file): its abstraction is the system and the formula — ``formula``, or
    the scenario's specification — is read by polarity (a positive
    occurrence of a region's proposition reads its inner labelling, a
    negative one its outer labelling), as ``solve-scenario`` does.

    Returns
    -------
    (CTS, spot.formula, dict)
        The dict names the scenario and the polarised formula (empty for a system file).
    """
    from ..errors import InvalidArgument, ScenarioError
    from ..logic import parse

    if _is_system_file(spec):
        if not formula:
            raise InvalidArgument("--formula is required with a system file")
        system = _load(spec)
        return system, parse(formula, system.ap), {}
    from ..abstraction.scenario import load_scenario, resolve_scenario
    from ..abstraction.transitions import polarize

    sc = load_scenario(resolve_scenario(spec))
    text = formula or sc.formula
    if not text:
        raise ScenarioError(f"{sc.source}: field 'specification.formula': none given (use --formula)")
    ab, _cached = sc.abstraction(use_cache=not no_cache)
    f = polarize(text, sc.regions_spec)
    return ab.system, parse(f, ab.system.ap), {"scenario": sc.name, "formula_as_given": text}


def solve_record(system, formula, engine: str, solver: str = "ours") -> dict:
    """The JSON record of ``tltcheck solve`` (shared by both engines)."""
    from ..logic import canonical_text, parse

    f = parse(formula, system.ap)
    t0 = time.perf_counter()
    if engine == "tlt":
        from ..tlt.tree import build_tree

        mask = build_tree(system, f).root
        extra: dict = {}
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
    }


def cmd_solve(args) -> int:
    system, f, where = load_target(args.system, args.formula)
    rec = {**solve_record(system, f, args.engine, args.solver), **where}
    if args.json:
        print(json.dumps(rec))
    else:
        print(f"{rec['engine']} {rec['formula']}: {rec['size']} of {rec['states']} states")
        print(" ".join(map(str, rec["winning"])))
    return 0


def cmd_tlt(args) -> int:
    from ..tlt.tree import build_tree

    system = _load(args.system)
    tree = build_tree(system, args.formula)
    if args.json:
        print(json.dumps(tree.to_dict()))
    else:
        print(tree.render())
    if args.dot:
        from ..records import write_text_atomic

        write_text_atomic(args.dot, tree.to_dot())
    return 0


def cmd_control(args) -> int:
    from ..tlt.controller import TreeController

    system = _load(args.system)
    x = args.state
    if not 0 <= x < system.n_states:
        raise InvalidArgument(f"--state {x} is out of range (the system has {system.n_states} states)")
    ctl = TreeController(system, args.formula, until=args.until, selection=args.selection, rules=args.rule)
    task = ctl.initial_memory(x)
    d = ctl.decide(x, task)
    from ..logic import canonical_text

    nxt = canonical_text(ctl.monitor.progress(task, system.label_of(x)))
    rec = {**d.to_dict(), "progressed_task": nxt, "label": sorted(system.label_of(x))}
    if args.json:
        print(json.dumps(rec))
    else:
        status = f"stuck ({d.reason})" if d.stuck else "ok"
        print(f"state {x} task {d.task}: {status}")
        print(f"control set: {d.control_set}")
        print(f"selected ({args.selection}): {d.inputs}")
        print(f"progressed task: {nxt}")
    return 0
