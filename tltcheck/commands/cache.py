"""``tltcheck cache info|clear``: the cache of built abstractions.

Abstractions of continuous dynamics (``tltcheck abstract``, ``run``,
``solve-scenario``, ``simulate``, scenario systems in a corpus) are cached by
the content hash of their transition parameters, in ``$TLTCHECK_CACHE_DIR``,
else ``$XDG_CACHE_HOME/tltcheck/abstractions`` (``~/.cache/tltcheck/abstractions``).
An entry is a pair ``KEY.npz`` (the transitions) and ``KEY.json`` (what they
were built from); the four built-in scenarios take a few hundred MB.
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


def _entries(d: Path) -> list[Path]:
    """The cache's own files: KEY.npz / KEY.json, and .KEY.PID.tmp.npz of an interrupted save."""
    if not d.is_dir():
        return []
    return sorted(p for p in d.iterdir() if p.is_file() and p.suffix in (".npz", ".json"))


def cache_info(directory: Path | None = None) -> dict:
    """The cache's location, number of entries and size in bytes."""
    from ..abstraction.store import cache_dir

    d = Path(directory) if directory is not None else cache_dir()
    files = _entries(d)
    return {"directory": str(d), "exists": d.is_dir(),
            "entries": sum(1 for p in files if p.suffix == ".npz"),
            "bytes": sum(p.stat().st_size for p in files)}


def _size(n: int) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n} B"  # pragma: no cover


def cmd_info(args) -> int:
    rec = cache_info()
    if args.json:
        print(json.dumps(rec))
    else:
        where = rec["directory"] + ("" if rec["exists"] else " (does not exist yet)")
        print(f"cache: {where}\nentries: {rec['entries']} abstractions, {_size(rec['bytes'])}")
    return 0


def cmd_clear(args) -> int:
    from ..errors import OutputError

    rec = cache_info()
    d = Path(rec["directory"])
    for p in _entries(d):
        try:
            p.unlink()
        except FileNotFoundError:  # removed meanwhile (another run, another clear)
            pass
        except OSError as exc:
            raise OutputError(f"{p}: cannot delete: {exc.strerror or exc}") from None
    out = {"directory": str(d), "removed_entries": rec["entries"], "removed_bytes": rec["bytes"]}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"cache: {d}: removed {rec['entries']} abstractions, {_size(rec['bytes'])}")
    return 0
