"""The exact side's commands.

``tltcheck export``: write what the automaton baseline solves in standard formats.

``tltcheck export SYSTEM.json --formula F --game FILE.gm --automaton FILE.hoa
[--arena FILE.hoa] [--json]`` writes the product game in PGSolver format, the
deterministic parity automaton in HOA and, optionally, the arena exactly as
handed to Spot; it prints the sizes and the exact winning set.

``tltcheck modelcheck SYSTEM.json --formula F [--json]``: model checking
without control (inputs become nondeterminism): the universal TLT set, the
all-paths set (Spot) and the existential TLT set, which nest in that order.
"""

from __future__ import annotations

import json

from . import SYSTEM_HELP, with_names


def register(sub) -> None:
    p = sub.add_parser("export", help="write the product game (PGSolver) and the automaton (HOA)")
    p.add_argument("system", help=SYSTEM_HELP)
    p.add_argument("--formula", "-f", required=True, help="LTL formula (Spot syntax)")
    p.add_argument("--game", metavar="FILE.gm", help="write the game in PGSolver format")
    p.add_argument("--automaton", metavar="FILE.hoa", help="write the parity automaton in HOA")
    p.add_argument("--arena", metavar="FILE.hoa", help="write the arena as given to Spot (HOA, spot-state-player)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON record")
    p.set_defaults(func=run_export)
    q = sub.add_parser("modelcheck", help="model checking without control: universal ⊆ all paths ⊆ existential")
    q.add_argument("system", help=SYSTEM_HELP)
    q.add_argument("--formula", "-f", required=True, help="LTL formula (Spot syntax)")
    q.add_argument("--json", action="store_true", help="print the result as one JSON record")
    q.set_defaults(func=run_modelcheck)


def _write(path: str, text: str) -> None:
    from ..records import write_text_atomic

    write_text_atomic(path, text)


def run_export(args) -> int:
    from ..errors import InvalidArgument
    from ..exact.export import arena_hoa_text, automaton_hoa, game_pgsolver
    from ..exact.game import solve_game
    from ..logic import parse
    from . import load_system_arg

    if not (args.game or args.automaton or args.arena):
        raise InvalidArgument("nothing to export: give --game, --automaton and/or --arena")
    system = load_system_arg(args.system)  # warns about deadlocks
    result = solve_game(system, parse(args.formula, system.ap), solver="spot")  # the export is of the explicit arena
    written = {}
    if args.game:
        _write(args.game, game_pgsolver(result, system))
        written["game"] = args.game
    if args.automaton:
        _write(args.automaton, automaton_hoa(result))
        written["automaton"] = args.automaton
    if args.arena:
        _write(args.arena, arena_hoa_text(result))
        written["arena"] = args.arena
    record = with_names(system, result.to_dict() | {"written": written}, states=("winning",))
    if args.json:
        print(json.dumps(record))
    else:
        s = record["sizes"]
        print(f"{result.formula}: {s['automaton_states']} automaton states, {s['vertices']} vertices, "
              f"{s['edges']} edges; {len(record['winning'])} of {record['states']} states winning")
        for what, path in written.items():
            print(f"written {what}: {path}")
    return 0


def run_modelcheck(args) -> int:
    from . import states_text
    from ..logic import parse
    from ..exact.modelcheck import model_check
    from . import load_system_arg

    system = load_system_arg(args.system)  # warns about deadlocks
    rec = with_names(system, model_check(system, parse(args.formula, system.ap)),
                     states=("universal", "all_paths", "existential"))
    if args.json:
        print(json.dumps(rec))
    else:
        for name in ("universal", "all_paths", "existential"):
            print(f"{name:12s} {len(rec[name])} of {rec['states']} states: {states_text(system, rec[name])}")
    return 0
