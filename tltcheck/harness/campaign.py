"""Resumable property-based soundness campaigns (``tltcheck campaign``).

A campaign is a TOML file naming how cases are drawn (a system generator
and a formula generator from :mod:`tltcheck.harness.strategies`, with their knobs),
which properties of :mod:`tltcheck.harness.properties` to check, the until variants
× selections of the controller, the number of cases, the seed, per-case time
and memory limits and the number of workers. ``docs/campaigns.md`` describes
the file; ``corpus/campaigns/`` holds the project's campaigns.

How a campaign keeps its promises
---------------------------------
*Deterministic cases.* Case ``i`` is drawn from a numpy generator seeded by
``(seed, i)`` alone (:meth:`~tltcheck.harness.strategies.RandomSource.for_case`), so
it is the same case on every run, every worker and every machine, whatever
order cases run in.

*Isolation.* Cases run in worker processes with an address-space limit
(``setrlimit``) and a per-case timer. A case that raises, times out, runs out
of memory or kills its worker is recorded as ``error``, ``timeout``,
``memory`` or ``crash``; a dead worker is replaced and the campaign goes on.

*Resumable.* Every finished case is appended to
``reports/<campaign>/results.jsonl`` as one line, flushed and fsynced
(:func:`~tltcheck.records.append_jsonl`). On start the file is read, a torn
last line (a kill in mid-write) is cut off, and only the cases without a
line are run: a run killed with SIGKILL and started again neither loses nor
duplicates a finished case.

*Shrinking.* The first violation of each property in a case is shrunk
greedily (delete states, simplify the formula, delete inputs, transitions
and labels, keeping the violation) and stored as a self-contained, replayable
file under ``reports/<campaign>/failures/``.

*Distributed.* ``--scheduler tcp://HOST:PORT`` sends chunks of case indices
to a Dask cluster; each chunk runs in the same isolated worker processes, so
the records are identical to a local run.

Examples
--------
>>> cfg = CampaignConfig.from_dict({"campaign": {"name": "t", "seed": 3, "cases": 2},
...     "system": {"max_states": 3}, "formula": {"generator": "exact"},
...     "check": {"properties": ["root_equals_winning_exact"]}}, source="<doc>")
>>> generate_case(cfg, 0).system.n_states == generate_case(cfg, 0).system.n_states
True
>>> cfg.controller_runs
[('set', 'any'), ('set', 'time-optimal'), ('layered', 'any'), ('layered', 'time-optimal')]
"""

from __future__ import annotations

import hashlib
import inspect
import json
import os
import resource
import signal
import sys
import time
import traceback
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np
import spot

from ..errors import InvalidArgument, ScenarioError, TltcheckError
from ..logic import atoms, formula_size, parse
from .properties import PROPERTIES, VIOLATED, CaseContext, PropertyResult, run_property
from ..records import append_jsonl, make_dir, read_data_file, to_jsonable, write_json_atomic
from .strategies import FORMULA_GENERATORS, SYSTEM_GENERATORS, Case, RandomSource, formula_text
from ..system import CTS

__all__ = [
    "CampaignConfig",
    "load_config",
    "generate_case",
    "evaluate_case",
    "shrink_case",
    "run_campaign",
    "read_results",
    "summarize",
    "replay_failure",
    "CASE_FORMAT",
    "UNTIL_VARIANTS",
    "SELECTIONS",
]

#: Format tag of a stored (shrunk) failing case.
CASE_FORMAT = "tltcheck.campaign-case/1"

try:  # the controller module names its variants; fall back while it is absent
    from ..tlt.controller import SELECTIONS, UNTIL_VARIANTS
except ImportError:  # pragma: no cover
    UNTIL_VARIANTS, SELECTIONS = ("set", "layered"), ("any", "time-optimal", "first")

#: Fields that change how a campaign runs, not what it finds; they may
#: differ between a run and its resumption.
_EXECUTION_FIELDS = ("workers", "time_limit", "memory_limit", "output", "chunk", "cases")


# ------------------------------------------------------------ configuration
def _fail(source: str, fld: str, msg: str) -> ScenarioError:
    return ScenarioError(f"{source}: field {fld!r}: {msg}")


def _typed(source: str, section: Mapping, sect: str, key: str, kind: type | tuple, default: Any,
           check: Callable[[Any], bool] | None = None, what: str = "") -> Any:
    if key not in section:
        return default
    v = section[key]
    ok = isinstance(v, kind) and not (isinstance(v, bool) and kind in (int, float, (int, float)))
    if kind is float and isinstance(v, int) and not isinstance(v, bool):
        v, ok = float(v), True
    if not ok or (check is not None and not check(v)):
        raise _fail(source, f"{sect}.{key}", f"must be {what or getattr(kind, '__name__', kind)}, got {v!r}")
    return v


def _generator_spec(source: str, sect: str, data: Any, registry: Mapping[str, Callable]) -> list[dict]:
    """A generator table, or an array of them with ``weight``, validated against the generator's signature."""
    entries = data if isinstance(data, list) else [data]
    out = []
    for i, e in enumerate(entries):
        where = f"{sect}[{i}]" if isinstance(data, list) else sect
        if not isinstance(e, dict):
            raise _fail(source, where, "must be a table")
        e = dict(e)
        gen = e.pop("generator", next(iter(registry)))
        if gen not in registry:
            raise _fail(source, f"{where}.generator", f"unknown generator {gen!r}; known: {', '.join(registry)}")
        weight = e.pop("weight", 1.0)
        if isinstance(weight, bool) or not isinstance(weight, (int, float)) or weight <= 0:
            raise _fail(source, f"{where}.weight", f"must be a positive number, got {weight!r}")
        params = inspect.signature(registry[gen]).parameters
        for k, v in e.items():
            if k not in params or k == "src":
                known = ", ".join(p for p in params if p != "src")
                raise _fail(source, f"{where}.{k}", f"not a knob of generator {gen!r} (knobs: {known})")
            if isinstance(v, list):
                e[k] = tuple(v)
        # draw once: a bad knob value is reported now, naming the section
        try:
            registry[gen](RandomSource.for_case(0, 0), **e)
        except (InvalidArgument, TypeError, ValueError) as exc:
            raise _fail(source, where, str(exc)) from None
        out.append({"generator": gen, "weight": float(weight), "knobs": e})
    return out


@dataclass
class CampaignConfig:
    """A validated campaign configuration (see :func:`load_config`).

    Attributes
    ----------
    name : str
    seed : int
    cases : int
    workers : int
    time_limit : float
        Seconds per case (evaluation; shrinking has its own limit).
    memory_limit : int
        MiB of address space a worker may grow by (0: no limit).
    output : str
        Directory under which ``<name>/`` is written.
    chunk : int
        Cases per Dask task.
    systems, formulas : list of dict
        Generator specs ``{"generator", "weight", "knobs"}``.
    properties : list of str
    until, selection : list of str
    shrink : dict
        ``enabled`` (bool), ``max_steps`` (int), ``time_limit`` (float).
    source : str
        The file the configuration came from.
    """

    name: str
    seed: int
    cases: int
    workers: int
    time_limit: float
    memory_limit: int
    output: str
    chunk: int
    systems: list[dict]
    formulas: list[dict]
    properties: list[str]
    until: list[str]
    selection: list[str]
    shrink: dict
    source: str = "<dict>"

    @classmethod
    def from_dict(cls, data: Mapping, source: str = "<dict>") -> "CampaignConfig":
        """Validate a parsed TOML document.

        Raises
        ------
        ScenarioError
            naming ``source`` and the offending field.
        """
        if not isinstance(data, Mapping):
            raise ScenarioError(f"{source}: the document must be a table")
        known = {"campaign", "system", "formula", "check", "shrink"}
        for k in data:
            if k not in known:
                raise _fail(source, k, f"unknown section (known: {', '.join(sorted(known))})")
        camp = data.get("campaign", {})
        if not isinstance(camp, Mapping):
            raise _fail(source, "campaign", "must be a table")
        allowed = {"name", "seed", "cases", "workers", "time_limit", "memory_limit", "output", "chunk", "description"}
        for k in camp:
            if k not in allowed:
                raise _fail(source, f"campaign.{k}", f"unknown field (known: {', '.join(sorted(allowed))})")
        stem = Path(source).stem if not source.startswith("<") else "campaign"
        name = _typed(source, camp, "campaign", "name", str, stem,
                      lambda v: bool(v) and all(c.isalnum() or c in "-_." for c in v), "a name of letters, digits, - _ .")
        seed = _typed(source, camp, "campaign", "seed", int, 0, lambda v: v >= 0, "a non-negative integer")
        cases = _typed(source, camp, "campaign", "cases", int, 100, lambda v: v > 0, "a positive integer")
        workers = _typed(source, camp, "campaign", "workers", int, max(1, os.cpu_count() or 1), lambda v: v > 0, "a positive integer")
        time_limit = _typed(source, camp, "campaign", "time_limit", float, 30.0, lambda v: v > 0, "a positive number of seconds")
        memory_limit = _typed(source, camp, "campaign", "memory_limit", int, 2048, lambda v: v >= 0, "a non-negative number of MiB")
        output = _typed(source, camp, "campaign", "output", str, "reports")
        chunk = _typed(source, camp, "campaign", "chunk", int, 25, lambda v: v > 0, "a positive integer")
        systems = _generator_spec(source, "system", data.get("system", {}), SYSTEM_GENERATORS)
        formulas = _generator_spec(source, "formula", data.get("formula", {}), FORMULA_GENERATORS)
        check = data.get("check", {})
        if not isinstance(check, Mapping):
            raise _fail(source, "check", "must be a table")
        for k in check:
            if k not in ("properties", "until", "selection"):
                raise _fail(source, f"check.{k}", "unknown field (known: properties, selection, until)")

        def names(key: str, universe: Sequence[str], default: Sequence[str]) -> list[str]:
            v = check.get(key, list(default))
            if not isinstance(v, list) or not v or not all(isinstance(s, str) for s in v):
                raise _fail(source, f"check.{key}", f"must be a non-empty list of names, got {v!r}")
            for s in v:
                if s not in universe:
                    raise _fail(source, f"check.{key}", f"unknown name {s!r}; known: {', '.join(universe)}")
            if len(set(v)) != len(v):
                raise _fail(source, f"check.{key}", "names must not repeat")
            return list(v)

        properties = names("properties", list(PROPERTIES), list(PROPERTIES))
        until = names("until", UNTIL_VARIANTS, ("set", "layered"))
        selection = names("selection", SELECTIONS, ("any", "time-optimal"))
        sh = data.get("shrink", {})
        if not isinstance(sh, Mapping):
            raise _fail(source, "shrink", "must be a table")
        for k in sh:
            if k not in ("enabled", "max_steps", "time_limit"):
                raise _fail(source, f"shrink.{k}", "unknown field (known: enabled, max_steps, time_limit)")
        shrink = {
            "enabled": _typed(source, sh, "shrink", "enabled", bool, True, what="true or false"),
            "max_steps": _typed(source, sh, "shrink", "max_steps", int, 400, lambda v: v >= 0, "a non-negative integer"),
            "time_limit": _typed(source, sh, "shrink", "time_limit", float, 60.0, lambda v: v > 0, "a positive number of seconds"),
        }
        return cls(name, seed, cases, workers, time_limit, memory_limit, output, chunk,
                   systems, formulas, properties, until, selection, shrink, source)

    # ------------------------------------------------------------ derived
    @property
    def controller_runs(self) -> list[tuple[str, str]]:
        """The (until, selection) pairs each per-controller property runs for."""
        return [(u, s) for u in self.until for s in self.selection]

    @property
    def directory(self) -> Path:
        return Path(self.output) / self.name

    @property
    def results_path(self) -> Path:
        return self.directory / "results.jsonl"

    def to_dict(self) -> dict:
        return to_jsonable({k: getattr(self, k) for k in (
            "name", "seed", "cases", "workers", "time_limit", "memory_limit", "output", "chunk",
            "systems", "formulas", "properties", "until", "selection", "shrink", "source")})

    @classmethod
    def from_snapshot(cls, d: Mapping) -> "CampaignConfig":
        """Rebuild from :meth:`to_dict` (how workers receive the configuration)."""
        d = dict(d)
        for spec in d["systems"] + d["formulas"]:
            spec["knobs"] = {k: tuple(v) if isinstance(v, list) else v for k, v in spec["knobs"].items()}
        return cls(**d)

    def fingerprint(self) -> str:
        """Hash of everything that decides the records (not how they are run)."""
        d = self.to_dict()
        for k in _EXECUTION_FIELDS + ("source",):
            d.pop(k, None)
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def load_config(path: str | Path, overrides: Mapping[str, Any] | None = None) -> CampaignConfig:
    """Read and validate a campaign TOML file, or a built-in campaign by name.

    Parameters
    ----------
    path : str or Path
    overrides : mapping, optional
        Values replacing fields of the ``[campaign]`` table (e.g. from the
        command line: ``cases``, ``workers``, ``output``).

    Raises
    ------
    ScenarioError
        if the file cannot be read, is not TOML, or any field is wrong; the
        message names the file and the field.
    """
    from ..resources import resolve

    path = resolve("campaign", path)  # a path, or a built-in campaign by name (smoke, ...)
    data = read_data_file(path, ScenarioError, kind="toml")
    if overrides:
        data.setdefault("campaign", {})
        data["campaign"].update({k: v for k, v in overrides.items() if v is not None})
    return CampaignConfig.from_dict(data, str(path))


# ------------------------------------------------------------------- cases
def _pick(src: RandomSource, specs: list[dict]) -> dict:
    return specs[src.pick([s["weight"] for s in specs])] if len(specs) > 1 else specs[0]


def generate_case(cfg: CampaignConfig, index: int) -> Case:
    """Case ``index`` of the campaign: a function of ``(seed, index)`` and the generators only.

    The system and the formula come from separate streams, so changing the
    formula generator of a campaign keeps its systems.
    """
    src_sys = RandomSource.for_case(cfg.seed, index, 0)
    spec = _pick(src_sys, cfg.systems)
    knobs = dict(spec["knobs"])
    system = SYSTEM_GENERATORS[spec["generator"]](src_sys, name=f"{cfg.name}-{index}", **knobs)
    src_f = RandomSource.for_case(cfg.seed, index, 1)
    fspec = _pick(src_f, cfg.formulas)
    fknobs = dict(fspec["knobs"])
    fknobs.setdefault("ap", system.ap)
    formula = FORMULA_GENERATORS[fspec["generator"]](src_f, **fknobs)
    return Case(system, formula, {"campaign": cfg.name, "seed": cfg.seed, "index": int(index),
                                  "system_generator": spec["generator"], "formula_generator": fspec["generator"]})


def _system_summary(s: CTS) -> dict:
    return {"states": s.n_states, "inputs": s.n_inputs, "transitions": s.n_transitions,
            "deadlocks": int(len(s.deadlocks()))}


def _runs(cfg: CampaignConfig) -> list[tuple[str, str | None, str | None]]:
    out: list[tuple[str, str | None, str | None]] = []
    for p in cfg.properties:
        if PROPERTIES[p].per_controller:
            out.extend((p, u, s) for u, s in cfg.controller_runs)
        else:
            out.append((p, None, None))
    return out


def _evaluate(case: Case, runs: Iterable[tuple[str, str | None, str | None]]) -> list[dict]:
    ctx = CaseContext(case.system, case.formula)
    out = []
    for p, u, s in runs:
        try:
            out.append(run_property(p, ctx, u, s).to_dict())
        except (KeyboardInterrupt, _CaseTimeout, MemoryError):
            raise
        except Exception as exc:  # a bug in the pipeline is a finding, not the end of the campaign
            rec = {"property": p, "status": "error", "detail": {"error": f"{type(exc).__name__}: {exc}",
                                                                 "traceback": traceback.format_exc(limit=6)[-2000:]}}
            if u is not None:
                rec.update(until=u, selection=s)
            out.append(rec)
    return out


# ----------------------------------------------------------------- shrinking
def _rebuild(f: spot.formula, kids: list[spot.formula]) -> spot.formula:
    k = f.kind()
    if f.size() == 0 or not kids:
        return f
    if len(list(f)) == 1 and k not in (spot.op_And, spot.op_Or):
        return spot.formula.unop(k, kids[0])
    if k in (spot.op_And, spot.op_Or):
        return spot.formula.multop(k, kids)
    return spot.formula.binop(k, kids[0], kids[1])


def _formula_candidates(f: spot.formula) -> list[spot.formula]:
    """Formulas obtained from ``f`` by replacing one subformula by a child or a constant."""
    out: list[spot.formula] = []
    kids = list(f)
    out.extend(kids)
    if f.kind() not in (spot.op_tt, spot.op_ff):
        out.extend((spot.formula.tt(), spot.formula.ff()))
    for i, c in enumerate(kids):
        for c2 in _formula_candidates(c):
            out.append(_rebuild(f, kids[:i] + [c2] + kids[i + 1:]))
    return out


def _edges(s: CTS) -> list[tuple[int, int, int]]:
    m = max(s.n_inputs, 1)
    return [(int(p) // m, int(p) % m, int(y)) for p, y in zip(s.pair_of_edge.tolist(), s.succ.tolist())]


def _make(n: int, m: int, edges: Iterable[tuple[int, int, int]], labels: np.ndarray, ap, name) -> CTS:
    e = list(edges)
    return CTS.from_edges(n, m, [a for a, _, _ in e], [b for _, b, _ in e], [c for _, _, c in e],
                          labels, ap, None, name)


def _system_candidates(s: CTS):
    """Smaller systems: one state, input, transition or label fewer (in that order)."""
    edges = _edges(s)
    n, m = s.n_states, s.n_inputs
    for x in reversed(range(n)):
        if n == 1:
            break
        ren = {y: (y if y < x else y - 1) for y in range(n) if y != x}
        ne = [(ren[a], u, ren[b]) for a, u, b in edges if a != x and b != x]
        yield _make(n - 1, m, ne, np.delete(s.labels, x, axis=0), s.ap, s.name)
    for u in reversed(range(m)):
        if m == 1:
            break
        ne = [(a, v if v < u else v - 1, b) for a, v, b in edges if v != u]
        yield _make(n, m - 1, ne, s.labels, s.ap, s.name)
    for i in reversed(range(len(edges))):
        yield _make(n, m, edges[:i] + edges[i + 1:], s.labels, s.ap, s.name)
    for x in range(n):
        for j in range(len(s.ap)):
            if s.labels[x, j]:
                lab = s.labels.copy()
                lab[x, j] = False
                yield _make(n, m, edges, lab, s.ap, s.name)


def _measure(case: Case) -> tuple:
    s = case.system
    return (s.n_states, formula_size(case.formula), s.n_inputs, s.n_transitions, int(s.labels.sum()))


def shrink_case(case: Case, still_fails: Callable[[Case], bool], max_steps: int = 400,
                deadline: float | None = None) -> tuple[Case, dict]:
    """Greedy shrinking of a failing case.

    Tries, in order, smaller systems (fewer states, then inputs, transitions,
    labels) and smaller formulas (a subformula replaced by one of its
    children or a constant), keeping the first candidate that still fails,
    until none does, ``max_steps`` candidates have been evaluated, or the
    ``deadline`` (a :func:`time.monotonic` value) passes; then drops the
    propositions the formula no longer uses. Every kept
    candidate is smaller in the order (states, formula size, inputs,
    transitions, labels), so shrinking terminates.

    Returns
    -------
    (Case, dict)
        The smallest failing case found and statistics (``evaluations``,
        ``accepted``, ``complete``: whether a fixpoint was reached).

    Examples
    --------
    >>> from tltcheck.system import CTS
    >>> s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 2], {"a": [2]})
    >>> small, stats = shrink_case(Case(s, spot.formula("F a & G !a")), lambda c: c.system.n_states >= 2)
    >>> small.system.n_states, str(small.formula), stats["complete"]
    (2, '0', True)
    """
    best = case
    evaluations = accepted = 0
    complete = False
    seen: set = set()

    def candidates(c: Case):
        for s2 in _system_candidates(c.system):
            yield Case(s2, c.formula, c.meta)
        # sorted by their own text, not Spot's history-dependent identifiers
        for f2 in sorted(set(_formula_candidates(c.formula)), key=lambda g: (formula_size(g), formula_text(g))):
            if formula_size(f2) < formula_size(c.formula):
                yield Case(c.system, f2, c.meta)

    try:
        while True:
            improved = False
            for cand in candidates(best):
                if evaluations >= max_steps or (deadline is not None and time.monotonic() > deadline):
                    raise StopIteration
                if not _measure(cand) < _measure(best):
                    continue
                key = (json.dumps(cand.system.to_dict(), sort_keys=True), formula_text(cand.formula))
                if key in seen:
                    continue
                seen.add(key)
                evaluations += 1
                try:
                    ok = still_fails(cand)
                except (KeyboardInterrupt, _CaseTimeout, MemoryError):
                    raise
                except Exception:
                    ok = False  # never shrink into a different failure (a crash of the pipeline)
                if ok:
                    best, improved = cand, True
                    accepted += 1
                    break
            if not improved:
                complete = True
                break
    except (StopIteration, _CaseTimeout):
        pass
    # last, cosmetic: drop the propositions the formula does not use
    used = set(atoms(best.formula))
    keep = [j for j, a in enumerate(best.system.ap) if a in used]
    if len(keep) < len(best.system.ap) and (deadline is None or time.monotonic() < deadline):
        s = best.system
        cand = Case(s.with_labels(s.labels[:, keep], [s.ap[j] for j in keep]), best.formula, best.meta)
        try:
            if still_fails(cand):
                best = cand
        except (KeyboardInterrupt, _CaseTimeout, MemoryError):
            raise
        except Exception:
            pass
    return best, {"evaluations": evaluations, "accepted": accepted, "complete": complete}


def _failure_name(index: int, prop: str, until: str | None, sel: str | None) -> str:
    parts = [f"{index:06d}", prop] + ([until, sel] if until else [])
    return "-".join(parts) + ".json"


def _shrink_and_store(cfg: CampaignConfig, case: Case, rec: dict, deadline: float | None) -> dict:
    p, u, s = rec["property"], rec.get("until"), rec.get("selection")

    def still_fails(c: Case) -> bool:
        return run_property(p, CaseContext(c.system, c.formula), u, s).status == VIOLATED

    if cfg.shrink["enabled"]:
        small, stats = shrink_case(case, still_fails, cfg.shrink["max_steps"], deadline)
    else:
        small, stats = case, {"evaluations": 0, "accepted": 0, "complete": False}
    result = run_property(p, CaseContext(small.system, small.formula), u, s)
    data = {
        "format": CASE_FORMAT,
        "campaign": cfg.name,
        "config": cfg.source,
        "seed": cfg.seed,
        "index": case.meta.get("index"),
        "property": p,
        "until": u,
        "selection": s,
        "formula": formula_text(small.formula),
        "system": small.system.to_dict(),
        "result": result.to_dict(),
        "shrink": stats,
        "original": {"formula": formula_text(case.formula), "system": case.system.to_dict(), "result": rec},
    }
    data.update(_closed_loop_witness(small, result, u or "set", s or "any"))
    name = _failure_name(int(case.meta.get("index", 0)), p, u, s)
    write_json_atomic(cfg.directory / "failures" / name, data)
    return {"property": p, "until": u, "selection": s, "file": f"failures/{name}",
            "states": small.system.n_states, "formula": formula_text(small.formula), "still_violated": result.violated}


def _closed_loop_witness(case: Case, result: PropertyResult, until: str, selection: str) -> dict:
    """For a state the tree claims but cannot deliver: the closed-loop run that shows it."""
    x = (result.witness or {}).get("state")
    if not result.violated or x is None:
        return {}
    try:
        from ..exact.checker import check_closed_loop
        from ..tlt.controller import TreeController

        ctl = TreeController(case.system, case.formula, until=until, selection=selection)
        res = check_closed_loop(case.system, case.formula, ctl, starts=[int(x)])
        w = res.witness_for(int(x))
        return {"closed_loop_witness": res.witness_record(w)} if w is not None else {}
    except (KeyboardInterrupt, _CaseTimeout, MemoryError):
        raise
    except Exception:
        return {}


def evaluate_case(cfg: CampaignConfig, index: int, arm_shrink: Callable[[], float] | None = None) -> dict:
    """Generate, check and (on a violation) shrink case ``index``; the record of ``results.jsonl``.

    ``arm_shrink`` is called once before the first shrink and returns the
    deadline (:func:`time.monotonic`) shared by all shrinks of the case;
    by default ``shrink.time_limit`` seconds from then.
    """
    case = generate_case(cfg, index)
    results = _evaluate(case, _runs(cfg))
    rec = {"index": int(index), "status": "ok", "formula": formula_text(case.formula), "system": _system_summary(case.system),
           "generators": [case.meta["system_generator"], case.meta["formula_generator"]], "results": results}
    failures = []
    done: set[str] = set()
    deadline: float | None = None
    for r in results:
        if r["status"] == VIOLATED and r["property"] not in done:
            if deadline is None:
                deadline = arm_shrink() if arm_shrink else time.monotonic() + cfg.shrink["time_limit"]
            done.add(r["property"])
            failures.append(_shrink_and_store(cfg, case, r, deadline))
    if failures:
        rec["failures"] = failures
    return rec


# ------------------------------------------------------------------ workers
class _CaseTimeout(BaseException):
    """Raised by the per-case timer (a BaseException so that no ``except Exception`` swallows it)."""


def _on_alarm(signum, frame):
    raise _CaseTimeout()


def _limit_memory(mib: int) -> None:
    if mib <= 0:
        return
    # the limit is on growth beyond what the worker holds after its imports
    # (spot, numpy and scipy map a few hundred MiB of address space)
    with open("/proc/self/statm") as fh:
        base = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    limit = base + mib * 2**20
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def _run_guarded(cfg: CampaignConfig, index: int) -> dict:
    t0 = time.perf_counter()
    signal.signal(signal.SIGALRM, _on_alarm)

    def arm_shrink() -> float:
        # shrinking gets its own budget; the timer stays a little beyond the
        # shrinker's own deadline so that storing the shrunk case can finish
        budget = cfg.shrink["time_limit"]
        signal.setitimer(signal.ITIMER_REAL, budget + max(5.0, cfg.time_limit))
        return time.monotonic() + budget

    try:
        signal.setitimer(signal.ITIMER_REAL, cfg.time_limit)
        evaluate = getattr(cfg, "evaluate_case", None)  # a job other than a campaign (see _job_from_snapshot)
        rec = evaluate(index, arm_shrink) if evaluate else evaluate_case(cfg, index, arm_shrink)
        status_extra: dict = {}
    except _CaseTimeout:
        rec, status_extra = {"index": int(index), "status": "timeout"}, {"limit_s": cfg.time_limit}
    except MemoryError:
        rec, status_extra = {"index": int(index), "status": "memory"}, {"limit_mib": cfg.memory_limit}
    except Exception as exc:
        rec, status_extra = {"index": int(index), "status": "error"}, {
            "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(limit=6)[-2000:]}
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
    rec.update(status_extra)
    rec["seconds"] = round(time.perf_counter() - t0, 4)
    return rec


def _worker_main(conn, snapshot: dict, parent_end=None, parent_pid: int | None = None) -> None:
    """A worker process: receive case indices, send back records, until told to stop.

    The worker also stops when its parent is gone (killed with SIGKILL, say):
    it closes the parent's end of its pipe, which it inherited through the
    fork, and checks every second that the parent is still its parent (other
    workers forked later hold copies of the parent's ends, so EOF alone
    cannot be relied on).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when to stop
    if parent_end is not None:
        parent_end.close()
    cfg = _job_from_snapshot(snapshot)
    _limit_memory(cfg.memory_limit)
    while True:
        try:
            while not conn.poll(1.0):
                if parent_pid is not None and os.getppid() != parent_pid:
                    return  # orphaned: nobody will read what we compute
            index = conn.recv()
        except (EOFError, OSError):
            return
        if index is None:
            return
        rec = _run_guarded(cfg, index)
        try:
            conn.send(rec)
        except OSError:  # the parent is gone
            return
        if rec["status"] == "memory":
            return  # a process that ran out of memory is not trusted with the next case


def _job_from_snapshot(snapshot: dict) -> Any:
    """The job a worker runs: a campaign, or another job that reuses these isolated workers.

    Other jobs (for instance :class:`tltcheck.harness.compare.CompareJob`) put
    ``"job": "module:Class"`` in their snapshot; the class has
    ``from_snapshot``, ``evaluate_case(index, arm_shrink)``,
    ``describe_case(index)`` and the attributes ``time_limit``,
    ``memory_limit``, ``workers``, ``chunk``, ``name`` and ``shrink``
    that :func:`run_local` and :func:`run_dask` read.
    """
    job = snapshot.get("job")
    if job is None:
        return CampaignConfig.from_snapshot(snapshot)
    import importlib

    module, _, cls = str(job).partition(":")
    if not module.startswith("tltcheck."):
        raise InvalidArgument(f"job {job!r} is not a tltcheck class")
    return getattr(importlib.import_module(module), cls).from_snapshot(snapshot)


def _hard_deadline(cfg: CampaignConfig) -> float:
    # the in-process timer cannot interrupt a long call into C++ (Spot);
    # past this the parent kills the worker
    extra = cfg.shrink["time_limit"] + max(5.0, cfg.time_limit) if cfg.shrink["enabled"] else 0.0
    return cfg.time_limit + extra + max(5.0, 0.5 * cfg.time_limit)


def _describe_lost(cfg: CampaignConfig, index: int, status: str, **extra) -> dict:
    rec: dict[str, Any] = {"index": int(index), "status": status, **extra}
    describe = getattr(cfg, "describe_case", None)  # a job other than a campaign
    if describe is not None:
        rec.update(describe(index))
        return rec
    try:  # regenerate the case (cheap) so the record still says what it was
        case = generate_case(cfg, index)
        rec["formula"] = formula_text(case.formula)
        rec["system"] = _system_summary(case.system)
    except Exception:
        pass
    return rec


class _Daemonless:
    """Let a daemonic process (a Dask worker under its nanny) start worker processes.

    The restriction exists because a daemon's children could outlive it; the
    pool always kills its workers before returning, so it is lifted for the
    pool's lifetime only.
    """

    def __enter__(self):
        import multiprocessing.process as mpp

        self._cfg = mpp.current_process()._config
        self._was = self._cfg.get("daemon")
        self._cfg["daemon"] = False

    def __exit__(self, *exc):
        self._cfg["daemon"] = self._was


def run_local(cfg: CampaignConfig, indices: Sequence[int], on_result: Callable[[dict], None],
              workers: int | None = None) -> None:
    """Run ``indices`` in isolated worker processes, calling ``on_result`` as each finishes."""
    import multiprocessing as mp
    from multiprocessing.connection import wait

    ctx = mp.get_context("fork")
    snapshot = cfg.to_dict()
    pending = deque(int(i) for i in indices)
    n_workers = max(1, min(workers or cfg.workers, len(pending)))
    limit = _hard_deadline(cfg)

    class W:
        def __init__(self):
            parent, child = ctx.Pipe()
            self.conn = parent
            self.proc = ctx.Process(target=_worker_main, args=(child, snapshot, parent, os.getpid()), daemon=True)
            self.proc.start()
            child.close()
            self.index: int | None = None
            self.deadline = 0.0

        def give(self) -> bool:
            if not pending:
                self.index = None
                return False
            self.index = pending.popleft()
            self.deadline = time.monotonic() + limit
            self.conn.send(self.index)
            return True

        def kill(self):
            if self.proc.is_alive():
                self.proc.kill()
            self.proc.join()
            self.conn.close()

    pool: list[W] = []
    with _Daemonless():
        try:
            for _ in range(n_workers):
                w = W()
                pool.append(w)
                w.give()
            while any(w.index is not None for w in pool):
                busy = [w for w in pool if w.index is not None]
                timeout = max(0.0, min(w.deadline for w in busy) - time.monotonic())
                wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=timeout)
                for i, w in enumerate(pool):
                    if w.index is None:
                        continue
                    rec = None
                    replace = False
                    try:
                        if w.conn.poll():
                            rec = w.conn.recv()
                    except (EOFError, OSError):
                        rec = None
                    if rec is not None:
                        replace = rec.get("status") == "memory"
                    elif not w.proc.is_alive():
                        code = w.proc.exitcode
                        sig = -code if code is not None and code < 0 else None
                        rec = _describe_lost(cfg, w.index, "crash", exitcode=code,
                                             signal=signal.Signals(sig).name if sig else None)
                        replace = True
                    elif time.monotonic() > w.deadline:
                        w.kill()
                        rec = _describe_lost(cfg, w.index, "timeout", limit_s=cfg.time_limit, killed=True)
                        replace = True
                    if rec is None:
                        continue
                    on_result(rec)
                    if replace:
                        w.kill()
                        pool[i] = w = W()
                    w.give()
        finally:
            for w in pool:
                try:
                    if w.proc.is_alive() and w.index is None:
                        w.conn.send(None)
                        w.proc.join(timeout=2)
                except OSError:
                    pass
                w.kill()


def _dask_chunk(snapshot: dict, indices: list[int]) -> list[dict]:
    """A Dask task: one chunk of cases, run in the same isolated workers as a local run."""
    cfg = _job_from_snapshot(snapshot)
    out: list[dict] = []
    run_local(cfg, indices, out.append, workers=1)
    return out


def run_dask(cfg: CampaignConfig, indices: Sequence[int], on_result: Callable[[dict], None], address: str,
             connect_timeout: float = 30.0) -> None:
    """Run ``indices`` on the Dask cluster at ``address``, in chunks of ``cfg.chunk`` cases."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise TltcheckError("--scheduler needs the 'dask' extra: pip install 'tltcheck[dask]'") from None
    if not connect_timeout > 0:
        raise InvalidArgument(f"--connect-timeout must be a positive number of seconds, not {connect_timeout!r}")
    try:
        client = Client(address, timeout=connect_timeout)
    except (OSError, TimeoutError, ValueError) as exc:  # ValueError: an address Dask cannot parse
        raise TltcheckError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    try:
        snapshot = cfg.to_dict()
        idx = list(indices)
        chunks = [idx[i:i + cfg.chunk] for i in range(0, len(idx), cfg.chunk)]
        futures = [client.submit(_dask_chunk, snapshot, c, pure=False, key=f"tltcheck-{cfg.name}-{c[0]}-{os.getpid()}")
                   for c in chunks]
        for fut in as_completed(futures):
            for rec in fut.result():
                on_result(rec)
    finally:
        client.close()


# ----------------------------------------------------------------- results
def read_results(path: str | Path, repair: bool = False) -> dict[int, dict]:
    """The finished cases of a results file, by index (the first line of an index wins).

    A torn last line (the run was killed while writing it) is ignored, and
    with ``repair`` cut off the file so that appending continues cleanly.
    """
    path = Path(path)
    out: dict[int, dict] = {}
    if not path.exists():
        return out
    with open(path, "rb") as fh:
        data = fh.read()
    good_end = 0
    pos = 0
    while pos < len(data):
        nl = data.find(b"\n", pos)
        if nl < 0:
            break  # torn last line
        line = data[pos:nl]
        try:
            rec = json.loads(line)
            out.setdefault(int(rec["index"]), rec)
        except (ValueError, KeyError, TypeError):
            break  # a corrupt line: everything after it is suspect
        pos = good_end = nl + 1
    if repair and good_end < len(data):
        with open(path, "r+b") as fh:
            fh.truncate(good_end)
            fh.flush()
            os.fsync(fh.fileno())
    return out


def _case_failed(rec: dict) -> bool:
    return rec.get("status") != "ok" or any(r["status"] in (VIOLATED, "error") for r in rec.get("results", []))


def summarize(cfg: CampaignConfig, results: Mapping[int, dict]) -> dict:
    """Counts per property × (until, selection), case statuses and the smallest shrunk failures."""
    statuses: dict[str, int] = {}
    table: dict[str, dict[str, dict[str, int]]] = {}
    smallest: dict[str, dict] = {}
    for i in sorted(results):
        rec = results[i]
        statuses[rec["status"]] = statuses.get(rec["status"], 0) + 1
        for r in rec.get("results", []):
            key = r["property"]
            variant = f"{r['until']}/{r['selection']}" if "until" in r else "-"
            cell = table.setdefault(key, {}).setdefault(variant, {})
            cell[r["status"]] = cell.get(r["status"], 0) + 1
        for fl in rec.get("failures", []):
            kind = fl["property"]
            size = (fl["states"], formula_size(spot.formula(fl["formula"])), i)
            if kind not in smallest or size < tuple(smallest[kind]["_key"]):
                smallest[kind] = {**fl, "index": i, "_key": list(size)}
    for v in smallest.values():
        v.pop("_key", None)
    return {"campaign": cfg.name, "seed": cfg.seed, "cases_planned": cfg.cases, "cases_done": len(results),
            "statuses": statuses, "properties": table, "smallest_failures": smallest,
            "failed_cases": sum(1 for r in results.values() if _case_failed(r))}


def format_summary(summary: dict) -> str:
    """The summary as a plain-text table."""
    lines = [f"campaign {summary['campaign']} (seed {summary['seed']}): "
             f"{summary['cases_done']}/{summary['cases_planned']} cases, statuses {summary['statuses']}"]
    for prop, variants in summary["properties"].items():
        for variant, cell in sorted(variants.items()):
            counts = ", ".join(f"{k} {v}" for k, v in sorted(cell.items()))
            lines.append(f"  {prop:32s} {variant:20s} {counts}")
    for kind, fl in summary["smallest_failures"].items():
        lines.append(f"  smallest {kind}: {fl['states']} states, {fl['formula']!r} -> {fl['file']}")
    return "\n".join(lines)


# ------------------------------------------------------------------ runner
def run_and_record(job, todo: Sequence[int], done: dict[int, dict], *, total: int, desc: str, unit: str,
                   counter: str, counts: Callable[[dict], Any], progress: bool, scheduler: str | None = None,
                   connect_timeout: float = 30.0) -> int:
    """Run the indices ``todo`` of ``job`` (local workers, or Dask at ``scheduler``)
    and append every record to ``job.results_path`` the moment it arrives, so
    that a killed run keeps everything finished. ``done`` is updated in place;
    a progress bar shows how many records ``counts`` flags (failures,
    over-claims). Shared by campaigns and comparisons; returns that count."""
    count = sum(1 for r in done.values() if counts(r))
    if done:  # a rerun says that it reuses earlier records (--fresh starts over)
        print(f"{desc}: resuming: {len(done)} of {total} done" if todo else
              f"{desc}: all {len(done)} of {total} already done (--fresh starts over)", file=sys.stderr)
    bar = None
    if progress and todo:
        from tqdm import tqdm

        # disable=None: no bar off a terminal (tqdm's TTY detection), so logs get no carriage returns
        bar = tqdm(total=total, initial=len(done), unit=unit, desc=desc, dynamic_ncols=True,
                   file=sys.stderr, smoothing=0.05, disable=None)
        bar.set_postfix({counter: count})

    def on_result(rec: dict) -> None:
        nonlocal count
        append_jsonl(job.results_path, rec)
        done[int(rec["index"])] = rec
        count += bool(counts(rec))
        if bar is not None:
            bar.update(1)
            bar.set_postfix({counter: count})

    try:
        if todo:
            if scheduler:
                run_dask(job, todo, on_result, scheduler, connect_timeout)
            else:
                run_local(job, todo, on_result)
    finally:
        if bar is not None:
            bar.close()
    return count


def run_campaign(cfg: CampaignConfig, *, scheduler: str | None = None, connect_timeout: float = 30.0, progress: bool = True,
                 fresh: bool = False, max_new: int | None = None) -> dict:
    """Run (or resume) a campaign; returns its summary.

    Parameters
    ----------
    cfg : CampaignConfig
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler; local worker processes otherwise.
    connect_timeout : float
        Seconds to wait for the scheduler before giving up.
    progress : bool
        Show a progress bar (cases done, failures, rate) on stderr.
    fresh : bool
        Discard earlier results of this campaign instead of resuming.
    max_new : int, optional
        Stop after this many new cases (for tests and partial runs).

    Raises
    ------
    ScenarioError
        when the directory holds results of a configuration with another
        fingerprint (resume would mix two campaigns).
    """
    d = make_dir(cfg.directory)
    meta_path = d / "campaign.json"
    if fresh:
        for p in [cfg.results_path, d / "summary.json"]:
            if p.exists():
                p.unlink()
        fdir = d / "failures"
        if fdir.is_dir():
            for p in fdir.glob("*.json"):
                p.unlink()
    elif meta_path.exists() and cfg.results_path.exists():
        old = json.loads(meta_path.read_text())
        if old.get("fingerprint") != cfg.fingerprint():
            raise ScenarioError(f"{cfg.source}: {cfg.results_path} holds results of another configuration "
                                f"(fingerprint {old.get('fingerprint')}, now {cfg.fingerprint()}); "
                                "use --fresh to start over or another campaign name")
    write_json_atomic(meta_path, {"format": "tltcheck.campaign/1", "fingerprint": cfg.fingerprint(),
                                  "config": cfg.to_dict(), "spot": spot.version()})
    done = read_results(cfg.results_path, repair=True)
    todo = [i for i in range(cfg.cases) if i not in done]
    if max_new is not None:
        todo = todo[:max_new]
    run_and_record(cfg, todo, done, total=cfg.cases, desc=cfg.name, unit="case", counter="failures",
                   counts=_case_failed, progress=progress, scheduler=scheduler, connect_timeout=connect_timeout)
    summary = summarize(cfg, done)
    write_json_atomic(d / "summary.json", summary)
    return summary


# ------------------------------------------------------------------ replay
def replay_failure(path: str | Path) -> dict:
    """Re-run the property of a stored failing case; returns the new verdict record.

    Raises
    ------
    ScenarioError
        if the file is not a readable ``tltcheck.campaign-case/1`` record.
    """
    path = Path(path)
    data = read_data_file(path, ScenarioError, kind="json")
    if not isinstance(data, dict) or data.get("format") != CASE_FORMAT:
        raise ScenarioError(f"{path}: field 'format': expected {CASE_FORMAT!r}")
    for k in ("property", "formula", "system"):
        if k not in data:
            raise ScenarioError(f"{path}: field {k!r}: missing required field")
    if data["property"] not in PROPERTIES:
        raise ScenarioError(f"{path}: field 'property': unknown property {data['property']!r}")
    system = CTS.from_dict(data["system"], f"{path} (system)")
    formula = parse(data["formula"], system.ap)
    res = run_property(data["property"], CaseContext(system, formula), data.get("until"), data.get("selection"))
    return {"file": str(path), "property": data["property"], "until": data.get("until"),
            "selection": data.get("selection"), "formula": data["formula"], "states": system.n_states,
            "recorded": data.get("result", {}).get("status"), "result": res.to_dict()}
