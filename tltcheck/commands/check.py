"""``tltcheck check`` and ``tltcheck replay``: exact closed-loop checking (docs/semantics.md §6).

``check SYSTEM.json --formula F`` builds the TLT controller, checks its
closed loop exactly from every state and prints the root set (the tree's
claim), the certified set, the exact winning set (the automaton game) and
one violation per state of ``root \\ certified``. Exit code 0 when there is
no violation, 1 when there is one, 2 on a bad file, formula or argument.

``replay WITNESS.json`` re-walks a witness file on its own (or re-runs a
campaign's stored failing case): exit 0 when it replays and shows a
violation, 1 when it does not, 2 when the file is
malformed.
"""

from __future__ import annotations

import json
import sys

from . import UNTIL_HELP, add_rules_argument, resolve_rules, variant_text, with_plugins


def register(sub) -> None:
    p = sub.add_parser("check", help="check the TLT controller's closed loop exactly, with witnesses")
    p.add_argument("system", help="system file (tltcheck.cts/1 JSON) or built-in system name, or a scenario: a "
                                  "scenario file or built-in scenario name (the formula is then read by polarity)")
    p.add_argument("--formula", "-f", help="LTL formula (Spot syntax); for a scenario, default: its specification")
    p.add_argument("--solver", choices=["ours", "spot"], default="ours", help="solver of the exact winning set")
    p.add_argument("--until", choices=["set", "layered"], default=None, help=UNTIL_HELP)
    p.add_argument("--selection", choices=["any", "time-optimal", "first", "lexicographic"], default="any",
                   help="which inputs of the control set the closed loop may use (default: any: all of them)")
    add_rules_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON record")
    p.add_argument("--witness-dir", metavar="DIR", help="write one witness-<state>.json per violation into DIR")
    p.set_defaults(func=run_check)

    r = sub.add_parser("replay", help="replay witness files and check that each shows a violation",
                       description="Replay each witness file (or campaign failure file) on its own; exit 0 "
                                   "when every one shows its violation, 1 otherwise.")
    r.add_argument("witness", nargs="+", help="witness files (tltcheck.witness/1 JSON), e.g. witness/witness-*.json")
    r.add_argument("--json", action="store_true", help="print each verdict as one JSON record per line")
    r.set_defaults(func=run_replay)


def _ranges(states: list[int]) -> str:
    """``0-3,7`` for readable one-line output."""
    out, i = [], 0
    while i < len(states):
        j = i
        while j + 1 < len(states) and states[j + 1] == states[j] + 1:
            j += 1
        out.append(str(states[i]) if i == j else f"{states[i]}-{states[j]}")
        i = j + 1
    return ",".join(out) or "-"


def _refuse_foreign_witnesses(directory: str, res) -> None:
    """A reused --witness-dir must not mix witnesses of different runs: refuse one that holds
    a witness of another formula, controller or system (same ones are overwritten)."""
    from pathlib import Path

    from ..errors import OutputError
    from ..logic import canonical_text

    mine = (canonical_text(res.formula), res.controller, res.system.to_dict())
    for p in sorted(Path(directory).glob("witness-*.json")):
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
            theirs = (data.get("formula"), data.get("controller"), data.get("system"))
        except (OSError, ValueError, RecursionError, AttributeError):
            theirs = None
        if theirs != mine:
            what = f"formula {theirs[0]!r}" if theirs and theirs[0] != mine[0] else "another controller or system"
            raise OutputError(f"{p}: --witness-dir already holds a witness of {what}; "
                              "use an empty directory (witnesses of different runs would mix)")


def run_check(args) -> int:
    import numpy as np

    from ..exact.checker import check_closed_loop
    from ..tlt.controller import TreeController
    from ..exact.game import solve_game
    from ..records import mask_to_list, to_jsonable
    from .core import load_target

    from . import states_text

    system, f, where = load_target(args.system, args.formula)  # a system file warns about its deadlocks
    rules = resolve_rules(args)
    ctrl = TreeController(system, f, selection=args.selection, rules=rules)
    root = np.asarray(ctrl.root, dtype=bool)
    exact = np.asarray(solve_game(system, f, solver=args.solver).winning, dtype=bool)
    # every state is checked (so certified ⊆ root is itself tested); witnesses only for the root
    res = check_closed_loop(system, f, ctrl, witness_starts=root)
    violating = np.flatnonzero(root & ~res.certified).tolist()
    if args.witness_dir:
        _refuse_foreign_witnesses(args.witness_dir, res)
    paths = res.write_witnesses(args.witness_dir, violating) if args.witness_dir else {}
    violations = []
    for x in violating:
        v = res.witness_for(x).to_dict()
        if x in paths:
            v["witness"] = str(paths[x])
        violations.append(v)
    record = {
        **where,
        "formula": str(f),
        "controller": res.controller,
        "root": mask_to_list(root),
        "certified": res.certified_states,
        "exact": mask_to_list(exact),
        "violations": violations,
        "stats": res.stats,
    }
    if args.json:
        print(json.dumps(with_plugins(to_jsonable(record))))
    else:
        print(f"formula    {f}  ({variant_text(rules, args.selection)})")
        shown_set = (lambda xs: states_text(system, xs) or "-") if system.state_names else _ranges
        print(f"root       {shown_set(record['root'])}")
        print(f"certified  {shown_set(record['certified'])}")
        print(f"exact      {shown_set(record['exact'])}")
        print(f"closed loop: {res.stats['configurations']} configurations, "
              f"{res.stats['product_nodes']} product nodes")
        for v in violations:
            path = states_text(system, [s["state"] for s in v["prefix"]])
            if v["kind"] == "lasso":
                cyc = states_text(system, [s["state"] for s in v["cycle"]])
                shown = f"{path} ({cyc})^w".strip()
            else:
                shown = f"{path} stuck: {v['reason']}"
            where = f"  -> {v['witness']}" if "witness" in v else ""
            print(f"violation from {system.state_name(v['initial'])}: {v['kind']}: {shown}{where}")
        if not violations:
            print("no violation: every root state is certified")
    return 1 if violations else 0


def run_replay(args) -> int:
    ok = True
    for path in args.witness:  # the report's reproduction command names every witness of a card
        ok &= _replay_one(path, args.json)
    return 0 if ok else 1


def _replay_one(path: str, as_json: bool) -> bool:
    """Replay one witness or failure file, print its verdict; whether it shows its violation."""
    from ..harness.campaign import CASE_FORMAT
    from ..harness.replay import replay_failure
    from ..harness.replay import replay_witness
    from ..errors import WitnessError
    from ..records import read_data_file

    data = read_data_file(path, WitnessError, kind="json")
    if isinstance(data, dict) and data.get("format") == CASE_FORMAT:
        # a campaign's stored failing case: re-run its property on its system and formula
        rec = replay_failure(path)
        again = rec["result"]["status"] == "violated"
        if as_json:
            print(json.dumps(rec))
        else:
            print(f"{path}: {rec['property']} on {rec['formula']!r} ({rec['states']} states) "
                  f"{'is still violated' if again else 'no longer fails'}")
        return again
    rep = replay_witness(path)
    if as_json:
        print(json.dumps(rep.to_dict()))
    else:
        verdict = "replays and violates the formula" if rep.ok else "does NOT show a violation"
        names = data.get("system", {}).get("states") if isinstance(data.get("system"), dict) else None
        who = (f"{names[rep.initial]} ({rep.initial})" if isinstance(names, list) and isinstance(rep.initial, int)
               and 0 <= rep.initial < len(names) else rep.initial)
        print(f"{path}: {rep.kind} witness from state {who} {verdict}"
              f" (controller {'checked' if rep.controller_checked else 'not rebuilt: system and formula only'})")
        for c in rep.checked:
            print(f"  checked: {c}")
        for p in rep.problems:
            print(f"  problem: {p}", file=sys.stdout)
    return rep.ok
