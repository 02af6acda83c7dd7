"""``tltcheck solve``, ``tltcheck tlt`` and ``tltcheck control``."""

from __future__ import annotations

import json
import time

import numpy as np

from ..errors import InvalidArgument


def register(sub) -> None:
    p = sub.add_parser("solve", help="print the winning/root set of a formula on a system")
    p.add_argument("system", help="system file (tltcheck.cts/1 JSON)")
    p.add_argument("--formula", "-f", required=True)
    p.add_argument("--engine", choices=["tlt", "automaton"], default="tlt")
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


def _load(path: str):
    from ..system import load_system

    return load_system(path)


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
        **extra,
    }


def cmd_solve(args) -> int:
    system = _load(args.system)
    rec = solve_record(system, args.formula, args.engine)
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
