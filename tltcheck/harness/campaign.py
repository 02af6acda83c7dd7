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

*Isolation.* Every case runs in a process of its own forked from a clean
worker process (itself forked once from a clean fork server), with an address-space limit and a time limit
(:mod:`tltcheck.harness.runner`). A case that raises, times out, runs out
of memory or dies is recorded as ``error``, ``timeout``, ``memory`` or
``crash`` and the campaign goes on. Since every case starts from the same
Spot state, its record is the same on every run.

*Resumable.* Every finished case is appended to
``reports/<campaign>/results.jsonl`` as one line the moment it arrives
(synced at most once a second), and stamped with the campaign's fingerprint (its configuration, the tltcheck
and Spot versions). On start the directory is locked against a second
run, the file is read (only a torn last line is cut off; a corrupt line
elsewhere is an error), records of another fingerprint are refused, and
only the cases without a line are run: a run killed with SIGKILL and
started again neither loses nor duplicates a finished case.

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

import inspect
import math
import os
import time
import traceback
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import spot

from ..errors import InvalidArgument, ScenarioError
from ..logic import formula_size
from .properties import (PROPERTIES, VIOLATED, CaseContext, PropertyResult, builtin_property_names, get_property,
                         run_property)
from ..records import read_data_file, to_jsonable, write_json_atomic
from .runner import CaseTimeout, ResultsStore, job_fingerprint, read_results, run_and_record
from .shrinking import shrink_case
from .strategies import FORMULA_GENERATORS, SYSTEM_GENERATORS, Case, RandomSource, formula_text
from ..system import CTS
from ..tlt.rules import DEFAULT_RULES, rule_set

__all__ = [
    "CampaignConfig",
    "CaseTimeout",
    "load_config",
    "generate_case",
    "evaluate_case",
    "shrink_case",
    "run_campaign",
    "read_results",
    "summarize",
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
#: Largest number of cases of one campaign (cases are run lazily, but a
#: number past this is a typo, not a plan).
MAX_CASES = 10**9
#: Largest value of an integer generator knob: campaigns draw small cases
#: (one validation draw at this size takes about a second).
MAX_KNOB = 10_000
#: Largest time limit, in seconds (a week): ``inf`` is refused.
MAX_SECONDS = 7 * 86400.0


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
    if ok and isinstance(v, float) and not math.isfinite(v):
        ok = False  # nan passes no comparison and inf no timer: neither is a setting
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
        if isinstance(weight, bool) or not isinstance(weight, (int, float)) or not 0 < weight < math.inf:
            raise _fail(source, f"{where}.weight", f"must be a positive finite number, got {weight!r}")
        params = inspect.signature(registry[gen]).parameters
        for k, v in e.items():
            if k not in params or k == "src":
                known = ", ".join(p for p in params if p != "src")
                raise _fail(source, f"{where}.{k}", f"not a knob of generator {gen!r} (knobs: {known})")
            if isinstance(v, list):
                e[k] = tuple(v)
            if isinstance(v, float) and not math.isfinite(v):
                raise _fail(source, f"{where}.{k}", f"must be a finite number, got {v!r}")
            if isinstance(v, int) and not isinstance(v, bool) and abs(v) > MAX_KNOB:
                raise _fail(source, f"{where}.{k}", f"{v} is over the limit of {MAX_KNOB} for a generator knob "
                                                    "(tltcheck docs limits)")
            if isinstance(v, (list, tuple)) and len(v) > MAX_KNOB:
                raise _fail(source, f"{where}.{k}", f"{len(v)} entries, over the limit of {MAX_KNOB} (tltcheck docs limits)")
        # draw once (bounded by MAX_KNOB): a bad knob value is reported now, naming the section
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
    rules : list of str
        The rule sets to judge (docs/rules.md): registered names or ``module:attribute``;
        default ``["paper"]``, the method under test. Each rule set runs the until
        variants it has.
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
    rules: list[str] = dataclasses.field(default_factory=lambda: [DEFAULT_RULES])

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
        known = {"campaign", "system", "formula", "check", "shrink", "plugins"}
        for k in data:
            if k not in known:
                raise _fail(source, k, f"unknown section (known: {', '.join(sorted(known))})")
        if "plugins" in data:  # before the properties are looked up: a plug-in may register them
            from ..plugins import load_listed

            load_listed(data["plugins"], source, Path(source).parent if not source.startswith("<") else None)
        camp = data.get("campaign", {})
        if not isinstance(camp, Mapping):
            raise _fail(source, "campaign", "must be a table")
        allowed = {"name", "seed", "cases", "workers", "time_limit", "memory_limit", "output", "chunk", "description"}
        for k in camp:
            if k not in allowed:
                raise _fail(source, f"campaign.{k}", f"unknown field (known: {', '.join(sorted(allowed))})")
        stem = Path(source).stem if not source.startswith("<") else "campaign"
        # a name is one path component inside the output directory: never "." or ".."
        name = _typed(source, camp, "campaign", "name", str, stem,
                      lambda v: bool(v) and v[0].isalnum() and all(c.isalnum() or c in "-_." for c in v),
                      "a name of letters, digits, - _ . starting with a letter or digit")
        seed = _typed(source, camp, "campaign", "seed", int, 0, lambda v: v >= 0, "a non-negative integer")
        cases = _typed(source, camp, "campaign", "cases", int, 100, lambda v: 0 < v <= MAX_CASES,
                       f"a positive integer of at most {MAX_CASES}")
        workers = _typed(source, camp, "campaign", "workers", int, max(1, os.cpu_count() or 1), lambda v: v > 0, "a positive integer")
        time_limit = _typed(source, camp, "campaign", "time_limit", float, 30.0, lambda v: 0 < v <= MAX_SECONDS,
                            f"a positive number of seconds, at most {MAX_SECONDS:.0f}")
        memory_limit = _typed(source, camp, "campaign", "memory_limit", int, 2048, lambda v: 0 <= v <= 2**30,
                              "a non-negative number of MiB")
        output = _typed(source, camp, "campaign", "output", str, "reports")
        chunk = _typed(source, camp, "campaign", "chunk", int, 25, lambda v: v > 0, "a positive integer")
        systems = _generator_spec(source, "system", data.get("system", {}), SYSTEM_GENERATORS)
        formulas = _generator_spec(source, "formula", data.get("formula", {}), FORMULA_GENERATORS)
        check = data.get("check", {})
        if not isinstance(check, Mapping):
            raise _fail(source, "check", "must be a table")
        for k in check:
            if k not in ("properties", "until", "selection", "rules"):
                raise _fail(source, f"check.{k}", "unknown field (known: properties, rules, selection, until)")

        def names(key: str, universe: Callable[[], Sequence[str]], default: Sequence[str]) -> list[str]:
            v = check.get(key, list(default))
            if not isinstance(v, list) or not v or not all(isinstance(s, str) for s in v):
                raise _fail(source, f"check.{key}", f"must be a non-empty list of names, got {v!r}")
            for s in v:
                if key == "properties":
                    try:  # a property an installed plug-in provides is loaded here
                        get_property(s)
                    except InvalidArgument:
                        pass
                if s not in universe():
                    raise _fail(source, f"check.{key}", f"unknown name {s!r}; known: {', '.join(universe())}")
            if len(set(v)) != len(v):
                raise _fail(source, f"check.{key}", "names must not repeat")
            return list(v)

        # the default is tltcheck's own properties: loading a plug-in never changes what a
        # campaign that names no properties checks (nor its fingerprint's configuration)
        properties = names("properties", lambda: list(PROPERTIES), builtin_property_names())
        until = names("until", lambda: UNTIL_VARIANTS, ("set", "layered"))
        selection = names("selection", lambda: SELECTIONS, ("any", "time-optimal"))
        rules = _rule_names(source, "check.rules", check.get("rules", [DEFAULT_RULES]))
        sh = data.get("shrink", {})
        if not isinstance(sh, Mapping):
            raise _fail(source, "shrink", "must be a table")
        for k in sh:
            if k not in ("enabled", "max_steps", "time_limit"):
                raise _fail(source, f"shrink.{k}", "unknown field (known: enabled, max_steps, time_limit)")
        shrink = {
            "enabled": _typed(source, sh, "shrink", "enabled", bool, True, what="true or false"),
            "max_steps": _typed(source, sh, "shrink", "max_steps", int, 400, lambda v: v >= 0, "a non-negative integer"),
            "time_limit": _typed(source, sh, "shrink", "time_limit", float, 60.0, lambda v: 0 < v <= MAX_SECONDS,
                                 f"a positive number of seconds, at most {MAX_SECONDS:.0f}"),
        }
        return cls(name, seed, cases, workers, time_limit, memory_limit, output, chunk,
                   systems, formulas, properties, until, selection, shrink, source, rules)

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
        d = {k: getattr(self, k) for k in (
            "name", "seed", "cases", "workers", "time_limit", "memory_limit", "output", "chunk",
            "systems", "formulas", "properties", "until", "selection", "shrink", "source")}
        if self.rules != [DEFAULT_RULES]:
            # absent means paper alone: a campaign of the method under test keeps its fingerprint
            d["rules"] = self.rules
            d["rule_sets"] = [rule_set(_rule_entry(r)[0]).describe() for r in self.rules]
        return to_jsonable(d)

    @classmethod
    def from_snapshot(cls, d: Mapping) -> "CampaignConfig":
        """Rebuild from :meth:`to_dict` (how workers receive the configuration)."""
        d = dict(d)
        d.pop("rule_sets", None)
        for spec in d["systems"] + d["formulas"]:
            spec["knobs"] = {k: tuple(v) if isinstance(v, list) else v for k, v in spec["knobs"].items()}
        return cls(**d)

    def fingerprint(self) -> str:
        """Hash of everything that decides the records (not how they are run), with the
        tltcheck and Spot versions (:func:`~tltcheck.harness.runner.job_fingerprint`)."""
        d = self.to_dict()
        for k in _EXECUTION_FIELDS + ("source",):
            d.pop(k, None)
        return job_fingerprint({"campaign": d})

    # ------------------------------------------------ the runner's job protocol
    def case_payload(self, index: int) -> None:
        return None  # a case is a function of (seed, index): nothing to send

    def describe_case(self, index: int, payload: Any = None) -> dict:
        case = generate_case(self, index)
        # the case process evaluates the case it has just described: drawn once, not twice
        # (drawing costs 1-2 ms, a tenth of a small case)
        self._described = (int(index), case)
        return {"formula": formula_text(case.formula), "system": _system_summary(case.system)}

    def evaluate_case(self, index: int, payload: Any = None, arm_shrink: Callable[[], float] | None = None) -> dict:
        described = self.__dict__.pop("_described", None)
        case = described[1] if described is not None and described[0] == int(index) else None
        return evaluate_case(self, index, arm_shrink, case)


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
    given = isinstance(data, Mapping) and "campaign" in data
    if overrides:
        data.setdefault("campaign", {})
        data["campaign"].update({k: v for k, v in overrides.items() if v is not None})
    cfg = CampaignConfig.from_dict(data, str(path))  # the fields' own errors first
    if not given:
        # an empty file (or one of other sections only) is no campaign: it would run 100 default cases
        raise ScenarioError(f"{path}: no [campaign] table: a campaign file names at least its [campaign] "
                            "(name, cases, seed, ...; tltcheck docs campaigns)")
    return cfg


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


def _rule_names(source: str, field: str, v: Any) -> list:
    """A validated list of rule sets: names (a registered name or ``module:attribute``), or
    tables ``{name = ..., until = [...], selection = [...]}`` that restrict the variants
    that rule set runs (the campaign's axes otherwise)."""
    if not isinstance(v, list) or not v:
        raise _fail(source, field, f"must be a non-empty list of rule-set names, got {v!r}")
    out: list = []
    names: list[str] = []
    for j, item in enumerate(v):
        where = f"{field}[{j}]"
        if isinstance(item, Mapping):
            extra = set(item) - {"name", "until", "selection"}
            if extra:
                raise _fail(source, f"{where}.{sorted(extra)[0]}", "unknown field (known: name, selection, until)")
            name = item.get("name")
            for key in ("until", "selection"):
                if key in item and (not isinstance(item[key], list) or not item[key]
                                    or not all(isinstance(s, str) for s in item[key])):
                    raise _fail(source, f"{where}.{key}", f"must be a non-empty list of names, got {item[key]!r}")
            entry: Any = {k: (list(item[k]) if k != "name" else item[k]) for k in item}
        else:
            name, entry = item, item
        if not isinstance(name, str) or not name:
            raise _fail(source, where, f"must be a rule-set name or a table with a name, got {item!r}")
        try:
            rs = rule_set(name)
        except InvalidArgument as exc:
            raise _fail(source, where, str(exc)) from None
        if isinstance(entry, dict):
            bad = [u for u in entry.get("until", []) if u not in (rs.PARAMS.get("until") or ())]
            if bad:
                raise _fail(source, f"{where}.until", f"rule set {name!r} has no until variant {bad[0]!r}")
            bad = [s for s in entry.get("selection", []) if s not in rs.SELECTIONS]
            if bad:
                raise _fail(source, f"{where}.selection", f"rule set {name!r} does not support the selection {bad[0]!r}")
        names.append(name)
        out.append(entry)
    if len(set(names)) != len(names):
        raise _fail(source, field, "names must not repeat")
    return out


def _rule_entry(entry: Any) -> tuple[str, dict]:
    """``(name, restriction)`` of a ``rules`` entry (a name, or a table)."""
    if isinstance(entry, Mapping):
        return entry["name"], {k: v for k, v in entry.items() if k != "name"}
    return entry, {}


def _runs(cfg: CampaignConfig) -> list[tuple[str, str | None, str | None, str | None]]:
    out: list[tuple[str, str | None, str | None, str | None]] = []
    for entry in cfg.rules:
        r, only = _rule_entry(entry)
        tag = None if r == DEFAULT_RULES else r  # paper's records name no rule set: they never change
        until, selection = only.get("until", cfg.until), only.get("selection", cfg.selection)
        for p in cfg.properties:
            if PROPERTIES[p].per_controller:
                pairs = ([(u, s) for u in until for s in selection] if tag is None and not only
                         else rule_set(r).variants(until, selection))
                out.extend((p, u, s, tag) for u, s in pairs)
            else:
                out.append((p, None, None, tag))
    return out


def _evaluate(case: Case, runs: Iterable[tuple[str, str | None, str | None, str | None]]) -> list[dict]:
    base = CaseContext(case.system, case.formula)
    contexts: dict[str | None, CaseContext] = {None: base}
    out = []
    for p, u, s, r in runs:
        ctx = contexts.get(r)
        if ctx is None:
            ctx = contexts[r] = base.with_rules(r)
        try:
            rec = run_property(p, ctx, u, s).to_dict()
        except (KeyboardInterrupt, CaseTimeout, MemoryError):
            raise
        except Exception as exc:  # a bug in the pipeline is a finding, not the end of the campaign
            rec = {"property": p, "status": "error", "detail": {"error": f"{type(exc).__name__}: {exc}",
                                                                 "traceback": traceback.format_exc(limit=6)[-2000:]}}
            if u is not None:
                rec.update(until=u, selection=s)
        if r is not None:
            rec["rules"] = r
        out.append(rec)
    return out


def _failure_name(index: int, prop: str, until: str | None, sel: str | None, rules: str | None = None) -> str:
    parts = [f"{index:06d}", prop] + ([until, sel] if until else []) + ([_safe_name(rules)] if rules else [])
    return "-".join(parts) + ".json"


def _safe_name(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text)


def _shrink_and_store(cfg: CampaignConfig, case: Case, rec: dict, deadline: float | None) -> dict:
    p, u, s, r = rec["property"], rec.get("until"), rec.get("selection"), rec.get("rules")

    def still_fails(c: Case) -> bool:
        return run_property(p, CaseContext(c.system, c.formula, rules=r), u, s).status == VIOLATED

    if cfg.shrink["enabled"]:
        small, stats = shrink_case(case, still_fails, cfg.shrink["max_steps"], deadline)
    else:
        small, stats = case, {"evaluations": 0, "accepted": 0, "complete": False}
    result = run_property(p, CaseContext(small.system, small.formula, rules=r), u, s)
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
    if r is not None:
        data["rules"] = r
    from ..plugins import records as plugin_records

    if plugin_records():  # what --replay loads again (a property or rule set of a plug-in)
        data["plugins"] = plugin_records()
    data.update(_closed_loop_witness(small, result, u, s or "any", r))
    name = _failure_name(int(case.meta.get("index", 0)), p, u, s, r)
    write_json_atomic(cfg.directory / "failures" / name, data)
    out = {"property": p, "until": u, "selection": s, "file": f"failures/{name}",
           "states": small.system.n_states, "formula": formula_text(small.formula), "still_violated": result.violated}
    if r is not None:
        out["rules"] = r
    return out


def _closed_loop_witness(case: Case, result: PropertyResult, until: str | None, selection: str,
                         rules: str | None = None) -> dict:
    """For a state the tree claims but cannot deliver: the closed-loop run that shows it."""
    x = (result.witness or {}).get("state")
    if not result.violated or x is None:
        return {}
    try:
        from ..exact.checker import check_closed_loop
        from ..tlt.controller import TreeController

        if until is None and rules is None:
            until = "set"
        ctl = TreeController(case.system, case.formula, until=until, selection=selection, rules=rules)
        res = check_closed_loop(case.system, case.formula, ctl, starts=[int(x)])
        w = res.witness_for(int(x))
        return {"closed_loop_witness": res.witness_record(w)} if w is not None else {}
    except (KeyboardInterrupt, CaseTimeout, MemoryError):
        raise
    except Exception:
        return {}


def evaluate_case(cfg: CampaignConfig, index: int, arm_shrink: Callable[[], float] | None = None,
                  case: Case | None = None) -> dict:
    """Generate, check and (on a violation) shrink case ``index``; the record of ``results.jsonl``.

    ``arm_shrink`` is called once before the first shrink and returns the
    deadline (:func:`time.monotonic`) shared by all shrinks of the case;
    by default ``shrink.time_limit`` seconds from then. ``case``, if given,
    is :func:`generate_case` of ``index``, drawn already.
    """
    if case is None:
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


# ----------------------------------------------------------------- results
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
            if "rules" in r:
                variant = f"{r['rules']}:{variant}" if variant != "-" else r["rules"]
            cell = table.setdefault(key, {}).setdefault(variant, {})
            cell[r["status"]] = cell.get(r["status"], 0) + 1
        for fl in rec.get("failures", []):
            kind = fl["property"] + (f" [{fl['rules']}]" if "rules" in fl else "")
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
    # a status ok is said ran: the case ran to its end, whatever its verdict (docs/cli.md)
    lines = [f"campaign {summary['campaign']} (seed {summary['seed']}): "
             f"{summary['cases_done']} of {summary['cases_planned']} cases done ("
             + ", ".join(f"{'ran' if k == 'ok' else k} {v}" for k, v in sorted(summary["statuses"].items())) + ")"]
    for prop, variants in summary["properties"].items():
        for variant, cell in sorted(variants.items()):
            counts = ", ".join(f"{k} {v}" for k, v in sorted(cell.items()))
            lines.append(f"  {prop:32s} {variant:20s} {counts}")
    for kind, fl in summary["smallest_failures"].items():
        lines.append(f"  smallest {kind}: {fl['states']} states, {fl['formula']!r} -> {fl['file']}")
    return "\n".join(lines)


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
    import itertools

    store = ResultsStore(cfg.directory, "campaign.json", cfg.fingerprint(), cfg.source,
                         owned=("summary.json", "failures/*.json"))
    with store:
        done = store.open({"format": "tltcheck.campaign/1", "config": cfg.to_dict(), "spot": spot.version()},
                          fresh=fresh)
        # lazily: a campaign of a billion cases has no billion-entry list
        todo = (i for i in range(cfg.cases) if i not in done)
        if max_new is not None:
            todo = itertools.islice(todo, max_new)
        run_and_record(cfg, store, todo, done, total=cfg.cases, desc=cfg.name, unit="case", counter="failures",
                       counts=_case_failed, progress=progress, scheduler=scheduler, connect_timeout=connect_timeout)
        summary = summarize(cfg, done)
        write_json_atomic(cfg.directory / "summary.json", summary)
    return summary


def __getattr__(name: str):
    # replay_failure lives with the other replays (harness/replay.py), which imports this module
    if name == "replay_failure":
        from .replay import replay_failure

        return replay_failure
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
