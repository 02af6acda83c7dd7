"""``tltcheck solve``, ``tltcheck tlt`` and ``tltcheck control``."""

from __future__ import annotations

import json
import time

import numpy as np

from ..errors import InvalidArgument
from . import FORMULA_HELP, STATE_HELP, SYSTEM_HELP, load_system_arg, states_text


def register(sub) -> None:
    p = sub.add_parser("solve", help="print the winning/root set of a formula on a system")
    p.add_argument("system", help=SYSTEM_HELP)
    p.add_argument("--formula", "-f", required=True, help=FORMULA_HELP)
    p.add_argument("--engine", choices=["tlt", "automaton"], default="tlt",
                   help="tlt: the tree's root set (the method's claim); automaton: the exact winning set "
                        "of the parity game (default: tlt)")
    p.add_argument("--json", action="store_true", help="print a JSON record")
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("tlt", help="print the Temporal Logic Tree of a formula")
    p.add_argument("system", help=SYSTEM_HELP)
    p.add_argument("--formula", "-f", required=True, help=FORMULA_HELP)
    p.add_argument("--dot", metavar="FILE", help="also write the tree as Graphviz DOT")
    p.add_argument("--json", action="store_true", help="print the tree as JSON")
    p.set_defaults(func=cmd_tlt)

    p = sub.add_parser("control", help="print the control set at a state and the progressed task")
    p.add_argument("system", help=SYSTEM_HELP)
    p.add_argument("--formula", "-f", required=True, help=FORMULA_HELP)
    p.add_argument("--state", "-x", required=True, help=STATE_HELP)
    p.add_argument("--until", choices=["set", "layered"], default="set",
                   help="until variant: set (stay in R(Y_p, Y_q)) or layered (go down one layer each step) "
                        "(default: set)")
    p.add_argument("--selection", choices=["any", "time-optimal", "first", "lexicographic"], default="any",
                   help="which inputs of the control set are used (default: any)")
    p.add_argument("--rule", action="append", default=[], help="optional monitor rule (commit-fg)")
    p.add_argument("--json", action="store_true", help="print a JSON record")
    p.set_defaults(func=cmd_control)


def _load(path: str):
    return load_system_arg(path)


def solve_record(system, formula: str, engine: str) -> dict:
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

        result = solve_game(system, f)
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
        **({"winning_names": system.state_names_of(np.flatnonzero(mask))} if system.state_names else {}),
        **extra,
    }


def cmd_solve(args) -> int:
    system = _load(args.system)
    rec = solve_record(system, args.formula, args.engine)
    if args.json:
        print(json.dumps(rec))
    else:
        print(f"{rec['engine']} {rec['formula']}: {rec['size']} of {rec['states']} states")
        print(states_text(system, rec["winning"]))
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
    try:
        x = system.state_index(args.state)
    except InvalidArgument as exc:
        raise InvalidArgument(f"--state: {exc}") from None
    ctl = TreeController(system, args.formula, until=args.until, selection=args.selection, rules=args.rule)
    task = ctl.initial_memory(x)
    d = ctl.decide(x, task)
    from ..logic import canonical_text

    nxt = canonical_text(ctl.monitor.progress(task, system.label_of(x)))
    rec = {**d.to_dict(), "progressed_task": nxt, "label": sorted(system.label_of(x))}
    if system.state_names:
        rec["state_name"] = system.state_name(x)
    if system.input_names:
        rec["control_set_names"] = [system.input_name(u) for u in d.control_set]
        rec["inputs_names"] = [system.input_name(u) for u in d.inputs]
    if args.json:
        print(json.dumps(rec))
    else:
        status = f"stuck ({d.reason})" if d.stuck else "ok"
        names = lambda us: "{" + ", ".join(system.input_name(u) for u in us) + "}"  # noqa: E731
        print(f"state {system.state_name(x)} task {d.task}: {status}")
        print(f"control set: {names(d.control_set)}")
        print(f"selected ({args.selection}): {names(d.inputs)}")
        print(f"progressed task: {nxt}")
    return 0
