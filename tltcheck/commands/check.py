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

import argparse
import json
import sys

from . import UNTIL_HELP, add_out_argument, add_rules_argument, resolve_rules, states_text, variant_text, with_names, with_plugins


def register(sub) -> None:
    p = sub.add_parser("check", help="check the TLT controller's closed loop exactly, with witnesses")
    p.add_argument("system", help="system file (tltcheck.cts/1 JSON) or built-in system name, or a scenario: a "
                                  "scenario file or built-in scenario name (the formula is then read by polarity)")
    p.add_argument("--formula", "-f", help="LTL formula (Spot syntax); for a scenario, default: its specification")
    p.add_argument("--solver", choices=["ours", "spot"], default="ours", help="solver of the exact winning set")
    p.add_argument("--no-exact", action="store_true",
                   help="do not solve the exact game: only the closed loop is checked (exact is null in --json)")
    p.add_argument("--until", choices=["set", "layered"], default=None, help=UNTIL_HELP)
    p.add_argument("--selection", choices=["any", "time-optimal", "first", "lexicographic"], default="any",
                   help="which inputs of the control set the closed loop may use (default: any: all of them)")
    add_rules_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON record (every state and violation)")
    p.add_argument("--max-violations", type=_count("--max-violations"), default=DEFAULT_MAX_VIOLATIONS,
                   metavar="N", help=f"text output: show the first N violations (default {DEFAULT_MAX_VIOLATIONS})")
    p.add_argument("--all", action="store_true", dest="show_all",
                   help="text output: list every state of each set and every violation")
    add_out_argument(p, "a directory: write a witness file per violation into it (at most --max-witnesses), "
                        "named by state", old=["--witness-dir"], metavar="DIR")
    p.add_argument("--max-witnesses", type=_count("--max-witnesses"), default=DEFAULT_MAX_WITNESSES, metavar="N",
                   help=f"with --out: write the witnesses of the first N violations "
                        f"(default {DEFAULT_MAX_WITNESSES}; 0: all of them)")
    p.set_defaults(func=run_check)

    r = sub.add_parser("replay", help="replay witness files and check that each shows a violation",
                       description="Replay each witness file (or campaign failure file) on its own; exit 0 "
                                   "when every one shows its violation, 1 otherwise.")
    r.add_argument("witness", nargs="+", help="witness files (tltcheck.witness/1 JSON), e.g. witness/witness-*.json")
    r.add_argument("--json", action="store_true", help="print each verdict as one JSON record per line")
    r.set_defaults(func=run_replay)


#: violations the text output shows unless --max-violations or --all says otherwise
DEFAULT_MAX_VIOLATIONS = 5
#: witness files check --out writes unless --max-witnesses says otherwise
DEFAULT_MAX_WITNESSES = 10
#: a system whose JSON is larger than this (bytes) is written once beside the witnesses, which
#: refer to it by name and SHA-256, instead of being embedded in every witness file
EMBED_LIMIT = 64 * 1024
#: a set of at most this many states is listed in the summary; a larger one is counted
LISTED_SET = 12
#: states of a violation's path shown in the summary before the middle is elided
SHOWN_PATH = 8


def _count(option: str):
    """An argparse type: a whole number at least 0, the error naming ``option``."""
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if n < 0:
            raise argparse.ArgumentTypeError(f"must be at least 0, got {n}")
        return n
    parse.__name__ = option  # argparse names the type in its message
    return parse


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
    """A reused --out directory must not mix witnesses of different runs: refuse one that holds
    a witness of another formula, controller or system (same ones are overwritten)."""
    from pathlib import Path

    from ..errors import OutputError
    from ..logic import canonical_text

    from ..exact.witness import is_system_ref

    mine = (canonical_text(res.formula), res.controller)
    for p in sorted(Path(directory).glob("witness-*.json")):
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
            theirs = (data.get("formula"), data.get("controller"))
            # the same system, whether embedded or referred to by hash
            same_system = (data.get("system") == res.system_ref() if is_system_ref(data.get("system"))
                           else data.get("system") == res.system.to_dict())
            if not same_system:
                theirs = (theirs[0], None)
        except (OSError, ValueError, RecursionError, AttributeError):
            theirs = None
        if theirs != mine:
            what = f"formula {theirs[0]!r}" if theirs and theirs[0] != mine[0] else "another controller or system"
            raise OutputError(f"{p}: --out already holds a witness of {what}; "
                              "use an empty directory (witnesses of different runs would mix)")


def _path_text(label, states: list[int], full: bool) -> str:
    """A path of states, its middle elided in the summary so that a line stays a line."""
    if full or len(states) <= SHOWN_PATH:
        return " ".join(label(x) for x in states)
    head, tail = states[: SHOWN_PATH - 2], states[-2:]
    return (" ".join(label(x) for x in head) + f" ... ({len(states) - len(head) - len(tail)} more) ... "
            + " ".join(label(x) for x in tail))


def _violation_text(label, v: dict, full: bool) -> str:
    path = _path_text(label, [s["state"] for s in v["prefix"]], full)
    if v["kind"] == "lasso":
        cyc = _path_text(label, [s["state"] for s in v["cycle"]], full)
        return f"{path} ({cyc})^w".strip()
    return f"{path} stuck: {v['reason']}"


def witness_filenames(system, ab, states: list[int]) -> dict[int, str]:
    """File names of the witnesses of ``states``, by state: ``witness-<name>.json`` for a named
    state, ``witness-cell-<centre>.json`` for a grid cell, ``witness-<index>.json`` otherwise.
    A name that is not a safe file name, or that two states would share, gets its index too."""
    import re

    from . import state_label

    label = state_label(system, ab)
    out, seen = {}, set()
    for x in states:
        if system.state_names:
            stem = system.state_name(x)
        elif ab is not None:
            stem = "cell-" + label(x).strip("()").replace(",", "_") if x < ab.n_cells else "outside"
        else:
            stem = str(x)
        safe = re.sub(r"[^A-Za-z0-9._+-]", "_", stem)
        if safe != stem or safe.lower() in seen or safe.startswith("."):
            safe = f"{x}-{safe}"
        seen.add(safe.lower())
        out[x] = f"witness-{safe}.json"
    return out


def _write_witness_files(args, res, system, ab, violating: list[int]) -> dict:
    """The witness files of the first --max-witnesses violations, with a progress bar on a terminal."""
    _refuse_foreign_witnesses(args.out, res)
    chosen = violating if args.max_witnesses == 0 else violating[: args.max_witnesses]
    bar = None
    if sys.stderr.isatty() and len(chosen) > 1:
        from tqdm import tqdm

        bar = tqdm(total=len(chosen), desc="witnesses", unit="file", leave=False)
    try:
        return res.write_witnesses(args.out, chosen, filenames=witness_filenames(system, ab, chosen),
                                   progress=bar.update if bar is not None else None, embed_limit=EMBED_LIMIT)
    finally:
        if bar is not None:
            bar.close()


def run_check(args) -> int:
    import numpy as np

    from ..exact.checker import check_closed_loop
    from ..tlt.controller import TreeController
    from ..exact.game import solve_game
    from ..logic import display_text
    from ..records import mask_to_list, to_jsonable
    from .core import load_target_with_abstraction

    from . import state_label

    # a system file warns about its deadlocks
    system, f, where, ab = load_target_with_abstraction(args.system, args.formula)
    rules = resolve_rules(args)
    ctrl = TreeController(system, f, selection=args.selection, rules=rules)
    root = np.asarray(ctrl.root, dtype=bool)
    exact = None if args.no_exact else np.asarray(solve_game(system, f, solver=args.solver).winning, dtype=bool)
    # every state is checked (so certified ⊆ root is itself tested); witnesses only for the root
    res = check_closed_loop(system, f, ctrl, witness_starts=root)
    violating = np.flatnonzero(root & ~res.certified).tolist()
    paths = _write_witness_files(args, res, system, ab, violating) if args.out else {}
    violations = []
    for x in violating:
        v = with_names(system, res.witness_for(x).to_dict(), states=("initial",))
        if x in paths:
            v["witness"] = str(paths[x])
        violations.append(v)
    record = {
        **where,
        "formula": str(f),
        "controller": res.controller,
        "root": mask_to_list(root),
        "certified": mask_to_list(res.certified),
        "exact": None if exact is None else mask_to_list(exact),
        "violations": violations,
        "stats": res.stats,
    }
    record = with_names(system, record, states=("root", "certified", "exact"))
    if args.json:
        print(json.dumps(with_plugins(to_jsonable(record))))
        return 1 if violations else 0
    full = args.show_all
    label = state_label(system, ab)
    n = system.n_states

    def shown_set(xs: list[int]) -> str:
        counted = f"{len(xs)} of {n} states"
        if not xs:
            return counted
        if full or len(xs) <= LISTED_SET:
            listed = (states_text(system, xs) if system.state_names
                      else " ".join(label(x) for x in xs) if ab is not None else _ranges(xs))
            return f"{counted}: {listed}"
        return f"{counted} (--all lists them)"

    print(f"formula    {display_text(f)}  ({variant_text(rules, args.selection)})")
    print(f"root       {shown_set(record['root'])}")
    print(f"certified  {shown_set(record['certified'])}")
    print(f"exact      {'not solved (--no-exact)' if exact is None else shown_set(record['exact'])}")
    print(f"closed loop: {res.stats['configurations']} configurations, "
          f"{res.stats['product_nodes']} product nodes")
    if not violations:
        print("no violation: every root state is certified")
        return 0
    kinds = {k: sum(v["kind"] == k for v in violations) for k in ("lasso", "stuck")}
    print(f"violations: {len(violations)} of the {len(record['root'])} root states {'is' if len(violations) == 1 else 'are'} not certified "
          f"({kinds['lasso']} lasso, {kinds['stuck']} stuck)")
    limit = len(violations) if full else args.max_violations
    for v in violations[:limit]:
        at = f"  -> {v['witness']}" if "witness" in v else ""
        print(f"violation from {label(v['initial'])}: {v['kind']}: {_violation_text(label, v, full)}{at}")
    if limit < len(violations):
        print(f"... and {len(violations) - limit} more violations (--max-violations N or --all shows them, "
              "--json lists all)")
    if paths:
        print(f"witnesses: {len(paths)} files in {args.out}"
              + (f" (--max-witnesses {args.max_witnesses} of {len(violations)})" if len(paths) < len(violations)
                 else ""))
    return 1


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
    names = data.get("system", {}).get("states") if isinstance(data.get("system"), dict) else None
    name = (names[rep.initial] if isinstance(names, list) and isinstance(rep.initial, int)
            and 0 <= rep.initial < len(names) and isinstance(names[rep.initial], str) else None)
    if as_json:
        print(json.dumps(rep.to_dict() | ({"initial_name": name} if name is not None else {})))
    else:
        verdict = "replays and violates the formula" if rep.ok else "does NOT show a violation"
        who = f"{name} ({rep.initial})" if name is not None else rep.initial
        print(f"{path}: {rep.kind} witness from state {who} {verdict}"
              f" (controller {'checked' if rep.controller_checked else 'not rebuilt: system and formula only'})")
        for c in rep.checked:
            print(f"  checked: {c}")
        for p in rep.problems:
            print(f"  problem: {p}", file=sys.stdout)
    return rep.ok
