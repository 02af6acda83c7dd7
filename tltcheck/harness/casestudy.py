"""The paper's case studies: adaptive scenarios, realizations and their exact verification.

An adaptive scenario (format ``tltcheck.adaptive/1``, see ``docs/adaptive.md``)
names an abstraction scenario, the task, the adaptive controller's options, the
exploration and the operator events. :func:`realization` runs the adaptive
controller on the concrete dynamics; :func:`verify` checks its closed loop
exactly on the true system (the oracle judges the method here, so this module
sits in the harness, above both).

Examples
--------
>>> import numpy as np
>>> from tltcheck.system import CTS
>>> from tltcheck.tlt.adaptive import AdaptiveController
>>> from tltcheck.tlt.planner import Exploration, Planner
>>> s = CTS.from_edges(4, 2, [0, 0, 1, 2, 3], [0, 1, 0, 0, 0], [1, 2, 3, 3, 3], {"t": [3], "o": [1]})
>>> ctl = AdaptiveController(s, "F t", Planner(Exploration({"o": np.array([True, False, False, False])})))
>>> verify(ctl, "F t & G !o", [0]).certified_states
[0]
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import spot

from ..abstraction.scenario import scenario_error
from ..errors import InvalidArgument, ScenarioError
from ..logic import canonical_text, parse
from ..records import read_data_file
from ..tlt.adaptive import ADAPTIVE_SELECTIONS, AdaptiveController
from ..tlt.monitor import Monitor
from ..tlt.planner import Event, Exploration, Planner, PlanState, sensing_masks
from ..tlt.tree import state_formula_mask

__all__ = ["verify", "AdaptiveSpec", "load_adaptive", "load_adaptive_data", "resolve_adaptive", "ADAPTIVE_FORMAT",
           "ADAPTIVE_DIR", "nearest_input", "realization", "regions_visited", "latency_record", "LATENCY_PARTS"]


def verify(controller: AdaptiveController, formula: str | spot.formula | None = None, starts=None, **kw):
    """Exact check of the adaptive closed loop on the true system.

    ``formula`` defaults to the initial specification conjoined with every
    explored region's conjunct (the full specification in the true
    environment). Returns the checker's
    :class:`~tltcheck.exact.checker.CheckResult` (certified starts, witnesses).
    """
    from ..exact.checker import check_closed_loop

    if formula is None:
        p = controller.planner
        formula = spot.formula.And([controller.formula] + [p.conjunct_of(r, controller.system.ap)
                                                           for r in p.exploration.sensed_at])
    return check_closed_loop(controller.system, formula, controller, starts, **kw)


# ===================================================== adaptive scenarios
ADAPTIVE_FORMAT = "tltcheck.adaptive/1"
#: Where ``tltcheck run`` looks for a scenario given by bare name.
ADAPTIVE_DIR = Path("corpus") / "adaptive"

_TOP = {"format", "name", "description", "plugins", "scenario", "task", "controller", "exploration", "events", "run",
        "verify", "figures", "notes"}


_err = scenario_error


@dataclass(eq=False)
class AdaptiveSpec:
    """A validated adaptive scenario (format ``tltcheck.adaptive/1``); see ``docs/adaptive.md``."""

    source: str
    name: str
    description: str
    scenario: Any  # tltcheck.abstraction.scenario.Scenario
    formula: str
    x0: list[float]
    controller: dict
    sensing_range: float | None
    explored: dict[str, dict]
    events: list[dict]
    run: dict
    verify: dict
    figures: dict
    notes: dict = field(default_factory=dict)
    strengthen: bool = False

    def build(self, use_cache: bool = True, progress: bool | None = False):
        """``(abstraction, AdaptiveController)`` for this scenario."""
        from ..abstraction.transitions import polarize, region_props

        ab, _ = self.scenario.abstraction(use_cache=use_cache, progress=progress)
        regions = self.scenario.regions()
        names = list(regions)
        sensed = {}
        props, conj = {}, {}
        if self.explored:
            masks = sensing_masks(ab, {r: regions[r] for r in self.explored}, self.sensing_range)
            for r, spec in self.explored.items():
                sensed[r] = masks[r]
                props[r] = region_props(r)
                conj[r] = polarize(spec.get("conjunct", f"G !{r}"), names)
        events = []
        for i, e in enumerate(self.events):
            kw = {k: e[k] for k in ("at_step",) if k in e}
            for k in ("add", "remove", "replace", "by", "when"):
                if k in e:
                    kw[k] = str(polarize(e[k], names))
            try:
                events.append(Event(e.get("name", f"event{i}"), **kw))
            except InvalidArgument as exc:
                raise _err(self.source, f"events[{i}]", str(exc)) from None
        c = self.controller
        planner = Planner(Exploration(sensed, props, conj, bool(self.strengthen)), events, Monitor(c.get("simplify", "bdd")))
        try:
            ctl = AdaptiveController(ab.system, polarize(self.formula, names), planner, until=c.get("until"),
                                     selection=c.get("selection", "time-optimal"), simplify=c.get("simplify", "bdd"),
                                     monitor_rules=c.get("rules", []), rules=c.get("rule_set"),
                                     priority=[polarize(f, names) for f in c.get("priority", [])])
        except InvalidArgument as exc:
            raise _err(self.source, "controller", str(exc)) from None
        return ab, ctl

    def verify_formula(self) -> str:
        from ..abstraction.transitions import polarize

        names = list(self.scenario.regions_spec)
        f = self.verify.get("formula")
        if f is None:
            parts = [f"({self.formula})"] + [f"({s.get('conjunct', f'G !{r}')})" for r, s in self.explored.items()]
            f = " & ".join(parts)
        return str(polarize(f, names))


def _str(v, source, fld):
    if not isinstance(v, str) or not v:
        raise _err(source, fld, f"must be a non-empty string, got {v!r}")
    return v


def _formula_field(text, names, source, fld):
    from ..errors import FormulaError

    _str(text, source, fld)
    try:
        parse(text, names)
    except FormulaError as exc:
        raise _err(source, fld, str(exc)) from None
    return text


def load_adaptive_data(data: Any, source: str, base_dir: Path | None = None) -> AdaptiveSpec:
    """Validate a parsed adaptive scenario; every error names ``source`` and the field."""
    from ..abstraction.scenario import load_scenario, resolve_scenario

    if not isinstance(data, dict):
        raise _err(source, None, "the top level must be a table")
    for k in data:
        if k not in _TOP:
            raise _err(source, k, f"unknown field (allowed: {', '.join(sorted(_TOP))})")
    if data.get("format") != ADAPTIVE_FORMAT:
        raise _err(source, "format", f"expected {ADAPTIVE_FORMAT!r}, got {data.get('format')!r}")
    if "plugins" in data:  # before the scenario is read: a plug-in may provide its model or rule set
        from ..plugins import load_listed

        load_listed(data["plugins"], source, base_dir)
    ref = _str(data.get("scenario"), source, "scenario")
    path = Path(ref)
    if base_dir is not None and not path.is_absolute() and (base_dir / path).exists():
        path = base_dir / path
    try:
        sc = load_scenario(resolve_scenario(str(path)))
    except ScenarioError as exc:
        raise _err(source, "scenario", str(exc)) from None
    names = list(sc.regions_spec)
    name = data.get("name", Path(source).stem)
    _str(name, source, "name")
    task = data.get("task", {})
    if not isinstance(task, dict):
        raise _err(source, "task", "must be a table")
    for k in task:
        if k not in ("formula", "initial"):
            raise _err(source, f"task.{k}", "unknown field (allowed: formula, initial)")
    formula = task.get("formula", sc.formula)
    if formula is None:
        raise _err(source, "task.formula", "missing, and the scenario has no specification formula")
    _formula_field(formula, names, source, "task.formula")
    x0 = task.get("initial", sc.initial[0] if sc.initial else None)
    if (not isinstance(x0, list) or len(x0) != len(sc.states["lower"])
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in x0)):
        raise _err(source, "task.initial", f"must be a point with {len(sc.states['lower'])} coordinates, got {x0!r}")
    ctl = data.get("controller", {})
    if not isinstance(ctl, dict):
        raise _err(source, "controller", "must be a table")
    allowed = {"until": ("set", "layered"), "selection": ADAPTIVE_SELECTIONS, "simplify": ("bdd", "none", "spot")}
    for k, v in ctl.items():
        if k == "rules":
            if not isinstance(v, list) or not all(r in ("commit-fg",) for r in v):
                raise _err(source, "controller.rules", f"must be a list of rules from ('commit-fg',), got {v!r}")
        elif k == "rule_set":
            # (InvalidArgument is the module's: a local import here made it local to the whole
            # function, an UnboundLocalError for a bad event of a file without a rule set)
            from ..tlt.rules import rule_set

            try:
                rs = rule_set(v) if isinstance(v, str) else None
            except InvalidArgument as exc:
                raise _err(source, "controller.rule_set", str(exc)) from None
            if rs is None:
                raise _err(source, "controller.rule_set", f"must be a rule-set name, got {v!r}")
        elif k == "priority":
            if not isinstance(v, list) or ctl.get("selection") != "lexicographic":
                raise _err(source, "controller.priority",
                           "must be a list of formulas, and only with selection = 'lexicographic'")
            for i, f in enumerate(v):
                _formula_field(f, names, source, f"controller.priority[{i}]")
        elif k in allowed:
            if v not in allowed[k]:
                raise _err(source, f"controller.{k}", f"must be one of {allowed[k]}, got {v!r}")
        else:
            raise _err(source, f"controller.{k}",
                       "unknown field (allowed: until, selection, simplify, rules, rule_set, priority)")
    ex = data.get("exploration", {})
    if not isinstance(ex, dict):
        raise _err(source, "exploration", "must be a table")
    for k in ex:
        if k not in ("sensing_range", "regions", "strengthen_untils"):
            raise _err(source, f"exploration.{k}", "unknown field (allowed: sensing_range, regions, strengthen_untils)")
    strengthen = ex.get("strengthen_untils", False)
    if not isinstance(strengthen, bool):
        raise _err(source, "exploration.strengthen_untils", f"must be true or false, got {strengthen!r}")
    explored: dict[str, dict] = {}
    rng = None
    if ex:
        rng = ex.get("sensing_range")
        if isinstance(rng, bool) or not isinstance(rng, (int, float)) or not rng >= 0:
            raise _err(source, "exploration.sensing_range", f"must be a non-negative number, got {rng!r}")
        regs = ex.get("regions", {})
        if not isinstance(regs, dict) or not regs:
            raise _err(source, "exploration.regions", "must be a non-empty table of region names")
        for r, spec in regs.items():
            fld = f"exploration.regions.{r}"
            if r not in sc.regions_spec:
                raise _err(source, fld, f"no such region in scenario {sc.name!r} (it has: {', '.join(names)})")
            if "boxes" not in sc.regions_spec[r]:
                raise _err(source, fld, "sensing is implemented for box regions only")
            if not isinstance(spec, dict) or any(k not in ("conjunct",) for k in spec):
                raise _err(source, fld, "must be a table with an optional 'conjunct'")
            if "conjunct" in spec:
                _formula_field(spec["conjunct"], names, source, f"{fld}.conjunct")
            explored[r] = dict(spec)
        used = {str(a) for a in spot.atomic_prop_collect(parse(formula, names))}
        both = used & set(explored)
        if both:
            raise _err(source, "exploration.regions", f"{sorted(both)} appear in the initial task, so they cannot be unknown")
    events_raw = data.get("events", [])
    if not isinstance(events_raw, list):
        raise _err(source, "events", "must be an array of tables ([[events]])")
    events = []
    for i, e in enumerate(events_raw):
        fld = f"events[{i}]"
        if not isinstance(e, dict):
            raise _err(source, fld, "must be a table")
        for k in e:
            if k not in ("name", "at_step", "when", "add", "remove", "replace", "by"):
                raise _err(source, f"{fld}.{k}", "unknown field (allowed: name, at_step, when, add, remove, replace, by)")
        for k in ("when", "add", "remove", "replace", "by"):
            if k in e:
                _formula_field(e[k], names, source, f"{fld}.{k}")
        try:
            Event(e.get("name", f"event{i}"), **{k: (e[k] if k == "at_step" else "x") for k in e if k != "name"})
        except (InvalidArgument, TypeError) as exc:
            raise _err(source, fld, str(exc)) from None
        events.append(dict(e))
    run = data.get("run", {})
    if not isinstance(run, dict):
        raise _err(source, "run", "must be a table")
    for k, v in run.items():
        if k in ("steps", "realizations", "seed"):
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if k == "seed" else 1):
                raise _err(source, f"run.{k}", f"must be a positive integer, got {v!r}")
        elif k == "stop_when":
            _formula_field(v, names, source, "run.stop_when")
        elif k == "nominal_input":
            if not isinstance(v, list) or not all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in v):
                raise _err(source, "run.nominal_input", "must be a list of numbers")
        elif k == "disturbance":
            if v not in ("uniform", "vertices", "zero"):
                raise _err(source, "run.disturbance", f"must be uniform, vertices or zero, got {v!r}")
        else:
            raise _err(source, f"run.{k}", "unknown field (allowed: steps, realizations, seed, stop_when, nominal_input, disturbance)")
    ver = data.get("verify", {})
    if not isinstance(ver, dict) or any(k not in ("formula", "enabled") for k in ver):
        raise _err(source, "verify", "must be a table with optional 'formula' and 'enabled'")
    if "formula" in ver:
        _formula_field(ver["formula"], names, source, "verify.formula")
    figs = data.get("figures", {})
    if not isinstance(figs, dict):
        raise _err(source, "figures", "must be a table")
    notes = data.get("notes", {})
    if not isinstance(notes, dict):
        raise _err(source, "notes", "must be a table")
    return AdaptiveSpec(source, name, str(data.get("description", "")), sc, formula, [float(v) for v in x0], dict(ctl),
                        None if rng is None else float(rng), explored, events, dict(run), dict(ver), dict(figs), dict(notes), strengthen)


def load_adaptive(path: str | Path) -> AdaptiveSpec:
    """Read and validate an adaptive scenario file (TOML or JSON).

    Raises
    ------
    ScenarioError
        naming the file and the field.
    """
    path = Path(path)
    data = read_data_file(path, ScenarioError)
    return load_adaptive_data(data, str(path), path.parent)


def resolve_adaptive(name_or_path: str) -> Path:
    """A path as given, or a bare name looked up among the built-in adaptive
    scenarios (``corpus/adaptive/NAME.toml``, shipped with the package), from any directory."""
    from ..resources import resolve

    return resolve("adaptive", name_or_path)


# ============================================================ online runs
def nearest_input(points: np.ndarray, nominal: Sequence[float]):
    """A selection rule for :func:`~tltcheck.abstraction.simulation.simulate`: the offered
    input closest to ``nominal`` (Euclidean; ties to the smaller index)."""
    pts = np.asarray(points, dtype=float)
    nom = np.asarray(nominal, dtype=float)

    def rule(cset: np.ndarray, rng) -> int:
        d = np.linalg.norm(pts[cset] - nom, axis=1)
        return int(cset[int(np.argmin(d))])

    return rule


def realization(ab, ctl: AdaptiveController, x0: Sequence[float], steps: int, seed: int,
                stop_when: str | None = None, nominal_input: Sequence[float] | None = None,
                disturbance: str = "uniform", period_ms: float | None = None) -> dict:
    """One concrete closed-loop run with its tasks and events, as a JSON-ready record.

    The disturbance is sampled in ``W`` (seeded); the input is the offered one
    nearest ``nominal_input`` (else uniformly random among the offered ones).
    ``control_sets`` are the inputs offered after the controller's selection,
    ``synthesised_control_sets`` the control sets 𝕌(x_k) before it.
    ``events`` lists every planner change with the step and the concrete
    state at which it happened, and ``deviations`` the first step at or
    after each sensing event whose applied input differs from the nominal
    one (where the manoeuvre starts). With ``period_ms``, ``timings`` holds each
    step's controller time (``query_ms``, ``planner_ms``, ``tree_ms``, ``step_ms``)
    and their worst case against the period (``latency``: :func:`latency_record`).
    """
    from ..abstraction.transitions import polarize
    from ..abstraction.simulation import simulate

    until = None
    if stop_when is not None:
        mask = state_formula_mask(ab.system, spot.negative_normal_form(polarize(stop_when, list(ab.regions))))
        until = lambda c: bool(mask[c])  # noqa: E731
    selection = nearest_input(ab.inputs.points, nominal_input) if nominal_input is not None else "random"
    run = simulate(ab, ctl, x0, steps=steps, seed=seed, selection=selection, disturbance=disturbance, until=until,
                   record_timing=period_ms is not None)
    mem = ctl.trace(run.cells, run.inputs)
    # the synthesised control set U(x_k) before any selection (the paper's Fig. 9 draws it)
    synthesised = [np.flatnonzero(ctl.control_set(run.cells[k], mem[k])).tolist() for k in range(len(run.control_sets))]
    events = []
    for k in range(1, len(mem)):
        for e in ctl.planner.events_between(ctl.system, mem[k - 1], mem[k]):
            events.append({**e, "step": k, "state": run.states[k], "task": canonical_text(mem[k].task)})
        if mem[k].task != mem[k - 1].task and not any(e["step"] == k for e in events):
            events.append({"kind": "monitor", "step": k, "state": run.states[k], "task": canonical_text(mem[k].task)})
    start = PlanState(ctl.formula, ctl._root_env_known(), frozenset(), 0)
    for e in ctl.planner.events_between(ctl.system, start, mem[0]):
        events.insert(0, {**e, "step": 0, "state": run.states[0], "task": canonical_text(mem[0].task)})
    deviations = []
    if nominal_input is not None:
        nom = np.asarray(nominal_input, dtype=float)
        for e in events:
            if e["kind"] != "sensed":
                continue
            k = next((j for j in range(e["step"], len(run.input_values))
                      if not np.allclose(run.input_values[j], nom)), None)
            deviations.append({"after": e["region"], "step": k, "state": None if k is None else run.states[k],
                               "input": None if k is None else run.input_values[k]})
    reached = bool(until(run.cells[-1])) if until is not None else None
    steps = [{**t, "step": t["query"] + t["update"]} for t in run.timings]
    return {
        "seed": seed, "stop": run.stop, "steps": len(run.inputs), "reached": reached,
        "states": run.states, "cells": run.cells, "inputs": run.inputs, "input_values": run.input_values,
        "control_sets": run.control_sets, "synthesised_control_sets": synthesised, "disturbances": run.disturbances,
        "tasks": [canonical_text(m.task) for m in mem], "known": [sorted(m.known) for m in mem],
        "events": events, "deviations": deviations, "abstraction_violations": run.abstraction_violations,
        # one measured field (records.MEASURED_FIELDS: what differs between runs of the same job)
        **({"timings": {**{f"{k}_ms": [round(t.get(k, 0.0) * 1e3, 4) for t in steps] for k in LATENCY_PARTS},
                        "latency": latency_record(steps, period_ms)}} if period_ms is not None else {}),
    }


#: The parts of a closed-loop step that are timed: the control query, the planner step
#: and the tree update (the two halves of the controller's update), and the whole step.
LATENCY_PARTS = ("query", "planner", "tree", "step")


def latency_record(timings: Sequence[Mapping[str, float]], period_ms: float = 50.0) -> dict:
    """The worst case of a closed loop's step times against the sampling period.

    ``timings`` are :attr:`~tltcheck.abstraction.simulation.Run.timings` (seconds per
    step: ``query``, ``update`` and, for an adaptive controller, its ``planner`` and
    ``tree`` parts; or the whole ``step``). A step is the query plus the update, what must fit in one period;
    a *deadline miss* is a step longer than ``period_ms``. Every part gets its maximum,
    99th percentile and median (in ms): the maximum is the figure the period bounds.

    Examples
    --------
    >>> r = latency_record([{"query": 0.001, "update": 0.002, "planner": 0.001, "tree": 0.001},
    ...                     {"query": 0.06, "update": 0.0, "planner": 0.0, "tree": 0.0}], period_ms=50)
    >>> r["step"]["max_ms"], r["deadline_misses"], r["worst_step"], r["steps"]
    (60.0, 1, 1, 2)
    """
    period_ms = float(period_ms)
    if not period_ms > 0:
        raise InvalidArgument(f"the period must be a positive number of milliseconds, not {period_ms!r}")
    per = {k: np.asarray([float(t.get(k, 0.0)) for t in timings]) * 1e3 for k in ("query", "planner", "tree")}
    per["step"] = np.asarray([float(t["step"]) if "step" in t else float(t.get("query", 0.0)) + float(t.get("update", 0.0))
                              for t in timings]) * 1e3
    out: dict[str, Any] = {"period_ms": period_ms, "steps": len(timings)}
    for k in LATENCY_PARTS:
        a = per[k]
        out[k] = ({"max_ms": round(float(a.max()), 4), "p99_ms": round(float(np.quantile(a, 0.99)), 4),
                   "median_ms": round(float(np.median(a)), 4)} if len(a) else
                  {"max_ms": None, "p99_ms": None, "median_ms": None})
    out["deadline_misses"] = int(np.count_nonzero(per["step"] > period_ms))
    out["worst_step"] = int(np.argmax(per["step"])) if len(timings) else None
    return out


def regions_visited(ab, record: Mapping, regions: Iterable[str]) -> dict[str, bool]:
    """For each region, whether some recorded concrete state lies in it (closed box)."""
    st = np.asarray(record["states"], dtype=float)
    out = {}
    for r in regions:
        reg = ab.regions[r]
        hit = np.zeros(len(st), dtype=bool)
        for b in reg.members:
            dims = list(reg.dims) if reg.dims is not None else list(range(len(b)))
            hit |= np.all((st[:, dims] >= b[:, 0]) & (st[:, dims] <= b[:, 1]), axis=1)
        out[r] = bool(hit.any())
    return out
