"""Named benchmarks run by ``tltcheck bench NAME``.

A benchmark is a function returning a JSON-ready dict of figures; it is
registered with :func:`benchmark` in a module of this package. Every module
of the package is imported when the registry is first read, so adding a
benchmark means adding a function to one of these modules.

The runner adds the machine, the command and a timestamp, and writes the
record to ``reports/benchmarks/NAME.json``.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
import time
from pathlib import Path
from typing import Callable

from ..errors import InvalidArgument
from ..records import machine_info, write_json_atomic

__all__ = ["benchmark", "registry", "run_benchmark"]

_REGISTRY: dict[str, tuple[Callable[..., dict], str]] = {}


def benchmark(name: str) -> Callable[[Callable[..., dict]], Callable[..., dict]]:
    """Register ``fn(quick: bool) -> dict`` under ``name``."""

    def deco(fn: Callable[..., dict]) -> Callable[..., dict]:
        _REGISTRY[name] = (fn, (fn.__doc__ or "").strip().splitlines()[0] if fn.__doc__ else "")
        return fn

    return deco


def registry() -> dict[str, tuple[Callable[..., dict], str]]:
    for mod in pkgutil.iter_modules(__path__):
        importlib.import_module(f"{__name__}.{mod.name}")
    return dict(sorted(_REGISTRY.items()))


def run_benchmark(name: str, out_dir: str | Path = "reports/benchmarks", quick: bool = False, **options) -> dict:
    """Run a named benchmark and write its record; returns the record.

    ``options`` (those not ``None``) go to the benchmark function as keyword
    arguments; a benchmark that takes none rejects them. A benchmark that takes
    ``out_dir`` gets it (to write files beside its record), and one whose figures
    hold ``record_name`` is written to ``RECORD_NAME.json`` instead of ``NAME.json``
    (``record["written"]`` says where)."""
    reg = registry()
    if name not in reg:
        raise InvalidArgument(f"unknown benchmark {name!r}; known: {', '.join(reg) or 'none'}")
    fn, _ = reg[name]
    t0 = time.time()
    options = {k: v for k, v in options.items() if v is not None}
    import inspect

    accepted = set(inspect.signature(fn).parameters)
    bad = sorted(set(options) - accepted)
    if bad:
        raise InvalidArgument(f"benchmark {name!r} takes no option --{bad[0].replace('_', '-')}")
    if "out_dir" in accepted:  # a benchmark that writes files beside its record (a plot)
        options["out_dir"] = Path(out_dir)
    figures = fn(quick=quick, **options)
    # a benchmark may name its record otherwise (bench scots --refine: scots-refine.json)
    record_name = figures.pop("record_name", name)
    record = {
        "benchmark": name,
        "quick": quick,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(t0)),
        "command": " ".join(["tltcheck"] + sys.argv[1:]) if sys.argv and sys.argv[0].endswith("tltcheck") else f"tltcheck bench {name}",
        "machine": machine_info(),
        "figures": figures,
    }
    write_json_atomic(Path(out_dir) / f"{record_name}.json", record)
    record["written"] = str(Path(out_dir) / f"{record_name}.json")
    return record
