"""The ``tltcheck`` command.

Subcommands live in the modules of :mod:`tltcheck.commands`; each module
defines ``register(subparsers)`` and sets ``func`` on its parsers. Any
:class:`~tltcheck.errors.TltcheckError` (a bad file, formula or argument)
becomes one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from . import commands
from .errors import TltcheckError

__all__ = ["main", "build_parser"]


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr (exit 2),
    like every other error of the command."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(prog="tltcheck", description="Verification testbed for Temporal Logic Tree control synthesis.",
                     epilog="Built-in systems, scenarios, corpora and campaigns: tltcheck corpus list. "
                            "Semantics: docs/semantics.md in the source distribution.")
    parser.add_argument("--version", action="version", version=f"tltcheck {__version__}",
                        help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for mod in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        importlib.import_module(f"{commands.__name__}.{mod.name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = args.func(args)
    except TltcheckError as exc:
        print(f"tltcheck {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # pragma: no cover - e.g. piping into head
        return 0
    except KeyboardInterrupt:
        # long runs append every finished record as it comes, so nothing finished is lost
        print(f"tltcheck {args.command}: interrupted (finished results are kept; run again to resume)",
              file=sys.stderr)
        return 130
    except OSError as exc:  # a file error no reader or writer turned into a TltcheckError
        where = exc.filename2 or exc.filename
        print(f"tltcheck {args.command}: error: {where + ': ' if where else ''}{exc.strerror or exc}",
              file=sys.stderr)
        return 2
    except MemoryError as exc:
        print(f"tltcheck {args.command}: error: out of memory{': ' + str(exc) if str(exc) else ''}", file=sys.stderr)
        return 2
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
