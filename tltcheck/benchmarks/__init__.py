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

__all__ = ["benchmark", "registry", "run_benchmark", "compare_ratios"]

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


def compare_ratios(fresh: dict, committed: dict, floor: float = 0.5) -> list[str]:
    """The ratios of ``fresh`` that fell below ``floor`` times the committed record's, one line each.

    A benchmark that wants this check puts the figures it guards in
    ``figures["ratios"]`` (higher is better; each a ratio measured within one
    run, such as the runner's rate over the raw work's, so that the check
    holds on a loaded machine as on a quiet one). A ratio missing from the
    fresh record is a failure too.

    Examples
    --------
    >>> old = {"figures": {"ratios": {"a": 0.8, "b": 0.4}}}
    >>> compare_ratios({"figures": {"ratios": {"a": 0.5, "b": 0.1}}}, old)
    ['b: 0.1 is under half of the committed 0.4']
    >>> compare_ratios({"figures": {"ratios": {"a": 0.8}}}, old)
    ['b: missing from the fresh record (committed 0.4)']
    """
    out = []
    now = fresh.get("figures", {}).get("ratios", {})
    for key, was in sorted(committed.get("figures", {}).get("ratios", {}).items()):
        if key not in now:
            out.append(f"{key}: missing from the fresh record (committed {was})")
        elif now[key] < floor * was:
            out.append(f"{key}: {now[key]} is under {'half' if floor == 0.5 else floor} of the committed {was}")
    return out
