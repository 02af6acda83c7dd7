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


#: Commands whose every case runs in its own bounded process (--case-time-limit,
#: --case-memory-limit); --time-limit bounds the whole command, by default not at all
#: (a campaign runs as long as its cases take). Every other command runs under
#: --time-limit and --memory-limit (tltcheck docs limits).
PER_CASE = ("campaign", "compare")
#: ``bench``'s default bound on the whole command (a benchmark's series takes minutes); it has
#: no default memory bound (a benchmark measures memory, up to 4 GiB at its largest size)
BENCH_TIME_LIMIT = 3600.0


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    from .commands import add_old_spellings
    from .limits import DEFAULT_MEMORY_LIMIT, DEFAULT_TIME_LIMIT

    parser = _Parser(prog="tltcheck", description="Verification testbed for Temporal Logic Tree control synthesis.",
                     epilog="Built-in systems, scenarios, corpora and campaigns: tltcheck corpus list. "
                            "Semantics: tltcheck docs semantics; every page of the docs: tltcheck docs.")
    parser.add_argument("--version", action="version", version=f"tltcheck {__version__}",
                        help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for mod in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        importlib.import_module(f"{commands.__name__}.{mod.name}").register(sub)
    for p in _leaves(sub):
        p.add_argument("--plugin", action="append", default=[], metavar="MODULE_OR_FILE",
                       help="load a plug-in first: a module name or a .py file registering models, properties "
                            "or rule sets (repeatable; tltcheck docs extending)")
    for p in _leaves(sub):  # after the command's name, as its own options (tltcheck cache info --time-limit 5)
        name = p.prog.split()[1]
        g = p.add_argument_group("bounds (tltcheck docs limits)")
        if name in PER_CASE:
            g.add_argument("--time-limit", type=float, default=None, metavar="SECONDS",
                           help="stop the whole command after this many seconds (default: no limit; finished "
                                "results are kept and a run again resumes)")
            g.add_argument("--case-time-limit", type=float, metavar="SECONDS",
                           help=f"bound of one case: override {name}.time_limit of the file")
            g.add_argument("--case-memory-limit", type=int, metavar="MIB",
                           help=f"bound of one case: override {name}.memory_limit of the file")
            add_old_spellings(g, "--case-memory-limit", "case_memory_limit", ["--memory-limit"], type=int)
            p.set_defaults(bounded=True, memory_limit=0)
            continue
        default_time = BENCH_TIME_LIMIT if name == "bench" else DEFAULT_TIME_LIMIT
        default_memory = 0 if name == "bench" else DEFAULT_MEMORY_LIMIT
        g.add_argument("--time-limit", type=float, default=default_time, metavar="SECONDS",
                       help=f"stop the whole command after this many seconds (default {default_time:g}; 0: no limit)")
        g.add_argument("--memory-limit", type=int, default=default_memory, metavar="MIB",
                       help=f"address space the computation may grow by (default {default_memory or 'none'}; "
                            "0: no limit)")
        p.set_defaults(bounded=True)
    return parser


def _leaves(sub) -> list[argparse.ArgumentParser]:
    """The parsers that run a command (``cache info``, not ``cache``), so that every command's
    own options, ``--plugin`` among them, go after its name."""
    out = []
    for p in sub.choices.values():
        nested = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        out.extend(_leaves(nested[0]) if nested else [p])
    return out


def _show_warning(message, category, filename, lineno, file=None, line=None, _default=None):
    """tltcheck's own warnings as one line on stderr (``tltcheck: warning: ...``)."""
    from .errors import TltcheckWarning

    if issubclass(category, TltcheckWarning):
        print(f"tltcheck: warning: {message}", file=file or sys.stderr)
    else:
        _default(message, category, filename, lineno, file, line)


def main(argv: list[str] | None = None) -> int:
    import functools
    import warnings

    if getattr(warnings.showwarning, "func", None) is not _show_warning:
        warnings.showwarning = functools.partial(_show_warning, _default=warnings.showwarning)
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "bounded", False):
        from .limits import ResourceLimitError, mib_flag, run_bounded, seconds_flag

        try:
            tl = seconds_flag(args.time_limit or 0, "--time-limit")
            ml = mib_flag(args.memory_limit, "--memory-limit")
            if args.command in PER_CASE:  # every case is bounded in its own process: a timer here
                from .commands import warn_whole_time_limit
                from .limits import deadline_in_process

                warn_whole_time_limit(args)
                with deadline_in_process(tl):
                    return _dispatch(args)
            if ml:  # the memory limit is on growth beyond the libraries, as in campaigns
                wants = getattr(args, "uses_scipy", True)  # a command may say it never imports SciPy
                if wants(args) if callable(wants) else wants:
                    import scipy.sparse.csgraph  # noqa: F401
                # a command may load Spot later, inside the bound (its 32 MiB of address
                # space then count), so that its first step does not wait for it
                if getattr(args, "preload_spot", True):
                    import spot  # noqa: F401
            return run_bounded(lambda: _dispatch(args), time_limit=tl, memory_limit=ml)
        except (ResourceLimitError, TltcheckError) as exc:
            print(f"tltcheck {args.command}: error: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print(f"tltcheck {args.command}: interrupted", file=sys.stderr)
            return 130
    return _dispatch(args)


def _dispatch(args) -> int:
    """Run the command, turning every expected failure into one line on stderr and an exit code."""
    try:
        if getattr(args, "plugin", None):
            from .plugins import load_many

            load_many(args.plugin)
        code = args.func(args)
    except TltcheckError as exc:
        print(f"tltcheck {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # pragma: no cover - e.g. piping into head
        return 0
    except KeyboardInterrupt as exc:
        from .limits import TimeUp

        if isinstance(exc, TimeUp):  # a whole-command --time-limit, stopped as Ctrl-C stops it
            print(f"tltcheck {args.command}: error: {exc}", file=sys.stderr)
            return 2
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
        limit = getattr(args, "memory_limit", 0)
        bound = f" (the limit is {limit} MiB: raise it with --memory-limit; tltcheck docs limits)" if limit else ""
        print(f"tltcheck {args.command}: error: out of memory{': ' + str(exc) if str(exc) else ''}{bound}",
              file=sys.stderr)
        return 2
    except RecursionError:
        print(f"tltcheck {args.command}: error: input nested too deeply to process (tltcheck docs limits)", file=sys.stderr)
        return 2
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
