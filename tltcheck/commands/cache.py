"""``tltcheck cache info|clear``: the cache of built abstractions.

Abstractions of continuous dynamics (``tltcheck abstract``, ``run``,
``solve-scenario``, ``simulate``, scenario systems in a corpus) are cached by
the content hash of their transition parameters, in ``$TLTCHECK_CACHE_DIR``,
else ``$XDG_CACHE_HOME/tltcheck/abstractions`` (``~/.cache/tltcheck/abstractions``).
An entry is a pair ``KEY.npz`` (the transitions) and ``KEY.json`` (what they
were built from, and by which code); the four built-in scenarios take a few
hundred MB. ``clear`` deletes only the files that are entries by their own
content (the arrays' names inside the zip; the format tag and key in the
JSON) and the temporary files of interrupted saves; any other file in the
directory is left alone and counted.
"""

from __future__ import annotations

import json
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("cache", help="show or clear the cache of built abstractions",
                       description="Where built abstractions are cached, how much space they take, and clearing it. "
                                   "Location: $TLTCHECK_CACHE_DIR, else $XDG_CACHE_HOME/tltcheck/abstractions "
                                   "(~/.cache/tltcheck/abstractions).")
    s = p.add_subparsers(dest="action", metavar="ACTION")
    s.required = True
    q = s.add_parser("info", help="print the cache's location, entries and size")
    q.add_argument("--json", action="store_true", help="print a JSON record instead of text")
    q.set_defaults(func=cmd_info)
    q = s.add_parser("clear", help="delete every cached abstraction (they are rebuilt when needed)")
    q.add_argument("--json", action="store_true", help="print a JSON record instead of text")
    q.set_defaults(func=cmd_clear)


def cache_info(directory: Path | None = None) -> dict:
    """The cache's location, number of entries, their size in bytes, and the files of
    interrupted saves (files that are not the cache's own by their content are not counted)."""
    from ..abstraction.store import cache_dir, cache_entries

    d = Path(directory) if directory is not None else cache_dir()
    files = cache_entries(d)
    return {"directory": str(d), "exists": d.is_dir(),
            "entries": sum(1 for p in files["entries"] if p.suffix == ".npz"),
            "bytes": sum(p.stat().st_size for p in files["entries"]),
            "temporary": len(files["temporary"]), "temporary_bytes": sum(p.stat().st_size for p in files["temporary"]),
            "other_files": len(files["other"]), "_files": files}


def _size(n: int) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n} B"  # pragma: no cover


def _others(rec: dict) -> str:
    n = rec["other_files"]
    return f" ({n} other file{'s' if n != 1 else ''} there, not cache entries: left alone)" if n else ""


def cmd_info(args) -> int:
    rec = cache_info()
    rec.pop("_files")
    if args.json:
        print(json.dumps(rec))
    else:
        where = rec["directory"] + ("" if rec["exists"] else " (does not exist yet)")
        tmp = (f"; {rec['temporary']} temporary file(s) of interrupted saves, {_size(rec['temporary_bytes'])}"
               if rec["temporary"] else "")
        print(f"cache: {where}\nentries: {rec['entries']} abstractions, {_size(rec['bytes'])}{tmp}{_others(rec)}")
    return 0


def cmd_clear(args) -> int:
    """Delete the cache's own files only: entries and temporary files recognised by their
    content (:func:`~tltcheck.abstraction.store.cache_entries`), never a file that merely
    has the suffix ``.json`` or ``.npz``."""
    from ..errors import OutputError

    rec = cache_info()
    files = rec.pop("_files")
    d = Path(rec["directory"])
    for p in files["entries"] + files["temporary"]:
        try:
            p.unlink()
        except FileNotFoundError:  # removed meanwhile (another run, another clear)
            pass
        except OSError as exc:
            raise OutputError(f"{p}: cannot delete: {exc.strerror or exc}") from None
    size = rec["bytes"] + rec["temporary_bytes"]
    out = {"directory": str(d), "removed_entries": rec["entries"], "removed_temporary": rec["temporary"],
           "removed_bytes": size, "other_files": rec["other_files"]}
    if args.json:
        print(json.dumps(out))
    else:
        tmp = f" and {rec['temporary']} temporary file(s)" if rec["temporary"] else ""
        print(f"cache: {d}: removed {rec['entries']} abstractions{tmp}, {_size(size)}{_others(rec)}")
    return 0
