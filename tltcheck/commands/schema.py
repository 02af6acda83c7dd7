"""``tltcheck schema KIND``: print the JSON Schema of a file format (shipped in the package)."""

from __future__ import annotations

import json


def register(sub) -> None:
    from ..resources import SCHEMA_KINDS

    p = sub.add_parser("schema", help="print the JSON Schema of a file format",
                       description="Prints the JSON Schema (draft 2020-12) of one of tltcheck's file formats: "
                                   + ", ".join(SCHEMA_KINDS) + ". The loaders check more than a schema can say "
                                   "(tltcheck docs scenarios).")
    p.add_argument("kind", choices=SCHEMA_KINDS, help="the file format")
    p.add_argument("--json", action="store_true", help="print the schema on one line (it is JSON either way)")
    p.set_defaults(func=cmd_schema, uses_scipy=False)


def cmd_schema(args) -> int:
    from ..resources import schema

    print(json.dumps(schema(args.kind), indent=None if args.json else 1))
    return 0
