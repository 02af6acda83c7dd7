"""``tltcheck plugins``: the models, properties and rule sets found, by kind, with origin and version.

Installed plug-ins (entry points of the groups ``tltcheck.models``,
``tltcheck.properties``, ``tltcheck.rules``) are loaded to be listed, so a
broken one is one line naming it and exit 2, as on every other command;
``--plugin`` adds more (docs/extending.md).
"""

from __future__ import annotations

import importlib
import json

#: each kind's registry: the module and the function that says where each name came from
_REGISTRIES = {"models": ("tltcheck.abstraction.dynamics", "model_origins"),
               "properties": ("tltcheck.harness.properties", "property_origins"),
               "rules": ("tltcheck.tlt.rules", "rule_set_origins")}


def register(sub) -> None:
    p = sub.add_parser("plugins", help="list the models, properties and rule sets found, with origin and version",
                       description="Lists every registered name by kind: tltcheck's own, those of installed "
                                   "plug-ins (entry points tltcheck.models, tltcheck.properties, tltcheck.rules) "
                                   "and those of --plugin MODULE_OR_FILE.")
    p.add_argument("--kind", choices=sorted(_REGISTRIES), help="only this kind")
    p.add_argument("--json", action="store_true", help="print a JSON record instead of text")
    p.set_defaults(func=cmd_plugins, uses_scipy=False)


def listing(kinds=None) -> dict:
    """Every registered name of each kind with its origin, and the plug-ins loaded."""
    from .. import plugins
    from ..errors import PluginError
    from ..plugins import Plugin, origin_text

    out: dict = {"kinds": {}}
    for kind in kinds or _REGISTRIES:
        module, func = _REGISTRIES[kind]
        try:
            registry = importlib.import_module(module)
        except ModuleNotFoundError as exc:  # a kind whose registry this version does not have
            if exc.name != module:
                raise
            continue
        loaded = {p.spec: p for p in plugins.load_entry_points(kind)}
        origins = getattr(registry, func)()
        for name in plugins.entry_point_names(kind):
            p = loaded.get(f"{plugins.GROUPS[kind]}:{name}")
            if p is not None and origins.get(name) is not p:  # the name is built in, or another's
                holder = origins.get(name)
                raise PluginError(f"plug-in {p.name} ({p.origin}) provides {plugins.NOUNS[kind]} {name!r}, but "
                                  + (f"that name is held by {origin_text(holder)}" if holder is not None
                                     else "did not register it"))
        rows = []
        for name, origin in origins.items():
            p = origin if isinstance(origin, Plugin) else None
            rows.append({"name": name, "origin": origin_text(origin), "builtin": origin_text(origin).endswith("(built in)"),
                         "plugin": p.name if p else None, "version": p.version if p else None})
        out["kinds"][kind] = sorted(rows, key=lambda r: (not r["builtin"], r["name"]))
    out["plugins"] = plugins.records()
    return out


def cmd_plugins(args) -> int:
    from .. import __version__

    rec = listing([args.kind] if args.kind else None)
    if args.json:
        print(json.dumps(rec))
        return 0
    for kind, rows in rec["kinds"].items():
        print(f"{kind}:")
        for r in rows:
            where = f"tltcheck {__version__} (built in)" if r["builtin"] else r["origin"]
            print(f"  {r['name']:<34} {where}")
    loaded = rec["plugins"]
    print(f"plug-ins loaded: {len(loaded)}" + "".join(f"\n  {p['name']:<34} {p['origin']}, {p['version']}"
                                                     for p in loaded))
    return 0
