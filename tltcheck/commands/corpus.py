"""``tltcheck corpus list``: what is built in (systems, scenarios, corpora, campaigns, adaptive case studies).

Every name listed resolves from any directory: ``tltcheck run lane_change``,
``tltcheck compare small``, ``tltcheck campaign smoke``, ``tltcheck abstract vehicle_maze``.
"""

from __future__ import annotations

import json

_USES = {"system": "tltcheck solve|check|... SYSTEM.json (path)", "scenario": "tltcheck abstract|solve-scenario|simulate NAME",
         "adaptive": "tltcheck run NAME", "corpus": "tltcheck compare NAME", "campaign": "tltcheck campaign NAME"}


def register(sub) -> None:
    p = sub.add_parser("corpus", help="list the built-in systems, scenarios, corpora and campaigns",
                       description="The built-in corpus ships with the package; its names resolve from any directory.")
    s = p.add_subparsers(dest="action", metavar="ACTION")
    s.required = True
    q = s.add_parser("list", help="list what is built in, by kind")
    q.add_argument("--kind", choices=sorted(_USES), help="only this kind")
    q.add_argument("--json", action="store_true", help="print a JSON record instead of text")
    q.set_defaults(func=cmd_list)
    q = s.add_parser("path", help="print the file a built-in name resolves to")
    q.add_argument("kind", choices=sorted(_USES), help="what kind of file")
    q.add_argument("name", help="a built-in name, e.g. lane_change")
    q.add_argument("--json", action="store_true", help="print a JSON record instead of the bare path")
    q.set_defaults(func=cmd_path)


def cmd_list(args) -> int:
    from ..resources import listing

    rec = listing()
    if args.kind:
        rec["kinds"] = {args.kind: rec["kinds"][args.kind]}
    if args.json:
        print(json.dumps(rec))
        return 0
    print(f"built-in corpus: {rec['root']}")
    for kind, k in rec["kinds"].items():
        print(f"\n{kind} — {k['description']}; use: {_USES[kind]}")
        for name, rel in k["names"].items():
            print(f"  {name:<22} {rel}")
    return 0


def cmd_path(args) -> int:
    from ..resources import resolve

    path = resolve(args.kind, args.name)
    print(json.dumps({"kind": args.kind, "name": args.name, "path": str(path)}) if args.json else path)
    return 0
