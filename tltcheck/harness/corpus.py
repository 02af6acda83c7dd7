"""Comparison corpora: systems × formula sets as data (``tltcheck.corpus/1``).

(Why one module of about 650 lines: it is one concern, the corpus file — its
format, the validation that names every field, and the expansion into pairs —
and the validation reads the format's table field by field; the formula sets
it names are in :mod:`tltcheck.harness.patterns`.)

A corpus file (TOML, or JSON with the same structure) lists *systems* —
grid worlds, random systems drawn by seed, explicit system files and the
seed scenarios (finite abstractions of continuous dynamics) — and *formula
sets* — Spot's pattern families (:mod:`spot.gen`, the families of
``genltl``) and formulas written out. :func:`load_corpus` validates it, every
mistake reported as a :class:`~tltcheck.errors.ScenarioError` that names the
file and the field; :meth:`Corpus.pairs` expands it into the (system,
formula) pairs that ``tltcheck compare`` runs. ``docs/reports.md`` describes
the file; ``corpus/compare/`` holds the project's corpora::

    format = "tltcheck.corpus/1"
    name = "small"                      # optional, default: the file stem
    description = "..."                 # optional
    plugins = ["mymodel.py"]            # optional: plug-ins to load first (tltcheck docs extending)

    [compare]                           # optional: how the pairs are run
    until = ["set", "layered"]
    selection = ["any", "time-optimal"]
    time_limit = 120                    # seconds per pair
    memory_limit = 2048                 # MiB per worker (0: none)
    workers = 2

    [formulas]                          # formula sets, given to every system
    families = ["dac", "eh", "sb", "p"] # or spot.gen names: "LTL_DAC_PATTERNS", ...
    per_family = 0                      # the first N of each family (0: all)
    extra = ["p0 U (p1 & G p2)"]        # more formulas over pattern atoms p0, p1, ...

    [[systems]]
    kind = "grid"                       # grid world (tltcheck.gridworld)
    name = "office"
    width = 5
    height = 4
    slip = true                         # optional; drift = true also
    # a cell [col, row] or an inclusive rectangle [col0, row0, col1, row1]
    regions = { goal = [[4, 3]], hazard = [[2, 0, 2, 2]] }
    propositions = ["goal", "hazard"]   # optional: the order atoms map onto
    formulas = ["!hazard U goal"]       # optional: formulas of this system only

    [[systems]]
    kind = "random"                     # tltcheck.harness.strategies.draw_system
    name = "rnd"
    seeds = [1, 2, 3]                   # one system per seed
    knobs = { max_states = 8, ap = ["a", "b", "c", "d"] }

    [[systems]]
    kind = "scenario"                   # a seed scenario, by name or path
    scenario = "lane_change"
    families = ["sb"]                   # optional: override [formulas].families

    [[systems]]
    kind = "file"                       # a tltcheck.cts/1 file
    path = "corpus/systems/example.json"

Mapping pattern atoms onto a system
-----------------------------------
Spot's patterns are written over ``p0, p1, …``. For each system the atom
``p<i>`` becomes the ``i``-th name of the system's *propositions*: the
``propositions`` field when given, otherwise the system's propositions in
their own order (for a scenario: its region names, sorted). A pattern that
needs an atom ``p<i>`` with ``i`` beyond that list is *not* run on the
system (counted in :attr:`Expansion.skipped`): folding two atoms onto one
proposition would change the formula's meaning and its class. On a scenario
the mapped formula, written over region names, is then read by polarity
(:func:`~tltcheck.abstraction.transitions.polarize`): positive literals on the inner
labelling, negative ones on the outer (docs/semantics.md §7).

Examples
--------
>>> c = load_corpus_data({"format": "tltcheck.corpus/1", "name": "demo",
...     "formulas": {"families": ["sb"], "per_family": 2},
...     "systems": [{"kind": "grid", "name": "g", "width": 2, "height": 1,
...                  "regions": {"goal": [[1, 0]], "wall": [[0, 0]]}}]}, "<demo>")
>>> [(p.system, p.formula, p.source) for p in c.pairs()]
[('g', 'goal U wall', 'sb-patterns:1')]
>>> c.expand().skipped       # sb-patterns:2 is p0 U (p1 U p2): the grid has two propositions
{'g': 1}
>>> load_corpus_data({"format": "tltcheck.corpus/1", "systems": [{"kind": "grid", "width": 0}]}, "c.toml")
Traceback (most recent call last):
...
tltcheck.errors.ScenarioError: c.toml: field 'systems[0].width': must be a positive integer, got 0
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import spot
import spot.gen as sgen

from ..errors import FormulaError, InvalidArgument, ScenarioError, SystemFormatError
from .patterns import FAMILIES, FORMULA_CLASSES, formula_class, map_atoms, pattern_family
from ..records import read_data_file
from ..system import CTS

__all__ = [
    "FORMAT_TAG",
    "FAMILIES",
    "FORMULA_CLASSES",
    "Corpus",
    "SystemSpec",
    "Pair",
    "Expansion",
    "load_corpus",
    "load_corpus_data",
    "pattern_family",
    "formula_class",
    "map_atoms",
]

FORMAT_TAG = "tltcheck.corpus/1"

_SYSTEM_KINDS = ("grid", "random", "scenario", "file")
# one path component under the output directory: never "." or ".."
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")


def _err(source: str, fld: str | None, msg: str) -> ScenarioError:
    return ScenarioError(f"{source}: field {fld!r}: {msg}" if fld else f"{source}: {msg}")


# ------------------------------------------------------------------ systems
@dataclass
class SystemSpec:
    """One system of a corpus (or, for ``random`` with several seeds, one per seed).

    Attributes
    ----------
    id : str
        Unique in the corpus (``name``, or ``name-<seed>`` for random systems).
    kind : {"grid", "random", "scenario", "file"}
    params : dict
        The validated fields of the entry (JSON-ready).
    propositions : list of str or None
        Atom mapping order (None: the system's own order, known once built).
    formulas : list of str
        Formulas of this system only (over its propositions / region names).
    families : list of str or None
        Families overriding the corpus's ``[formulas].families``.
    """

    id: str
    kind: str
    params: dict
    propositions: list[str] | None = None
    formulas: list[str] = field(default_factory=list)
    families: list[str] | None = None
    per_family: int | None = None
    source: str = "<corpus>"
    until: list[str] | None = None
    selection: list[str] | None = None

    def build(self) -> CTS:
        """The system (for a scenario: its abstraction, from the cache when there)."""
        p = self.params
        if self.kind == "grid":
            from ..gridworld import grid_world

            regions = {r: _cells(spec) for r, spec in p["regions"].items()}
            return grid_world(p["width"], p["height"], regions, slip=p.get("slip", False),
                              drift=p.get("drift", False), name=self.id)
        if self.kind == "random":
            from .strategies import RandomSource, draw_system

            return draw_system(RandomSource.for_case(p["seed"], 0, 0), name=self.id, **p.get("knobs", {}))
        if self.kind == "file":
            from ..system import load_system

            return load_system(p["path"])
        sc = self.scenario()
        abstraction, _ = sc.abstraction(use_cache=True, progress=False)
        return abstraction.system

    def scenario(self):
        """The scenario of a ``scenario`` system."""
        from ..abstraction.scenario import load_scenario, resolve_scenario

        return load_scenario(resolve_scenario(self.params["scenario"]))

    def layout(self, system: CTS) -> dict | None:
        """Where each state sits on a 2-D map, for the report's maps (None: no map).

        Returns ``{"shape": [columns, rows], "cells": n, "column_major": bool,
        "box": [x0, x1, y0, y1] or None}``: state ``x < cells`` is at column
        ``x % columns``, row ``x // columns`` (or, with ``column_major``, column
        ``x // rows``, row ``x % rows``); states beyond are not drawn.
        """
        if self.kind == "grid":
            return {"shape": [self.params["width"], self.params["height"]], "cells": system.n_states,
                    "column_major": False, "box": None}
        if self.kind == "scenario":
            grid = self.scenario().grid()
            if grid.dim != 2:
                return None
            # cells are numbered in C order: the last dimension (y) runs fastest
            return {"shape": [int(grid.shape[0]), int(grid.shape[1])], "cells": int(grid.n_cells),
                    "column_major": True,
                    "box": [float(grid.lower[0]), float(grid.upper[0]), float(grid.lower[1]), float(grid.upper[1])]}
        return None

    def mapping_names(self, system: CTS) -> list[str]:
        """The names pattern atoms map onto (see the module docstring)."""
        if self.propositions is not None:
            return list(self.propositions)
        if self.kind == "scenario":
            return sorted(self.scenario().regions_spec)
        return list(system.ap)

    def to_dict(self) -> dict:
        return {"id": self.id, "kind": self.kind, "params": self.params, "propositions": self.propositions,
                "formulas": self.formulas, "families": self.families, "per_family": self.per_family,
                **({"until": self.until} if self.until else {}), **({"selection": self.selection} if self.selection else {})}


def _cells(spec: list) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    for e in spec:
        if len(e) == 2:
            out.append((e[0], e[1]))
        else:
            c0, r0, c1, r1 = e
            out.extend((c, r) for r in range(r0, r1 + 1) for c in range(c0, c1 + 1))
    return out


# -------------------------------------------------------------------- pairs
@dataclass(frozen=True)
class Pair:
    """One (system, formula) pair of a corpus, in expansion order.

    ``formula`` is what is checked (on a scenario: after polarisation);
    ``spec`` the formula before polarisation (over region names);
    ``pattern`` Spot's pattern before the atoms were mapped (or None).
    """

    index: int
    system: str
    formula: str
    spec: str
    source: str
    pattern: str | None

    def to_dict(self) -> dict:
        return {"index": self.index, "system": self.system, "formula": self.formula, "spec": self.spec,
                "source": self.source, "pattern": self.pattern}


@dataclass
class Expansion:
    """The pairs of a corpus and what was left out.

    ``skipped`` counts, per system, the patterns that need more propositions
    than the system has; ``duplicates`` the formulas dropped because the same
    formula was already paired with that system.
    """

    pairs: list[Pair]
    skipped: dict[str, int]
    duplicates: dict[str, int]


@dataclass
class Corpus:
    """A validated corpus (see :func:`load_corpus`)."""

    name: str
    description: str
    source: str
    systems: list[SystemSpec]
    families: list[str]
    per_family: int
    extra: list[str]
    compare: dict
    raw: dict = field(default_factory=dict)
    _built: dict = field(default_factory=dict, repr=False)
    _expansion: Expansion | None = field(default=None, repr=False)

    def system(self, system_id: str) -> CTS:
        """The built system ``system_id`` (built once per process)."""
        if system_id not in self._built:
            spec = self.spec(system_id)
            try:
                self._built[system_id] = spec.build()
            except (InvalidArgument, SystemFormatError) as exc:
                raise ScenarioError(f"{self.source}: system {system_id!r}: {exc}") from None
        return self._built[system_id]

    def spec(self, system_id: str) -> SystemSpec:
        for s in self.systems:
            if s.id == system_id:
                return s
        raise InvalidArgument(f"corpus {self.name!r} has no system {system_id!r}")

    def expand(self) -> Expansion:
        """All pairs, systems in file order, then each system's formulas in order:
        the system's own, the extra formulas, then the families."""
        if self._expansion is not None:
            return self._expansion
        from ..abstraction.transitions import polarize
        from ..logic import parse

        from ..limits import limit as size_limit

        _max_pairs = size_limit("max_pairs")
        pairs: list[Pair] = []
        skipped: dict[str, int] = {}
        dups: dict[str, int] = {}
        for si, spec in enumerate(self.systems):
            system = self.system(spec.id)
            names = spec.mapping_names(system)
            cands: list[tuple[str, spot.formula, str | None]] = []
            for j, text in enumerate(spec.formulas):
                cands.append((f"system:{j + 1}", _parse_at(text, self.source, f"systems[{si}].formulas[{j}]"), None))
            for j, text in enumerate(self.extra):
                cands.append((f"extra:{j + 1}", _parse_at(text, self.source, f"formulas.extra[{j}]"), text))
            per = self.per_family if spec.per_family is None else spec.per_family
            for fam in (self.families if spec.families is None else spec.families):
                try:
                    cands.extend((src, f, str(f)) for src, f in pattern_family(fam, per))
                except InvalidArgument as exc:
                    raise _err(self.source, f"systems[{si}]", str(exc)) from None
            seen: set[str] = set()
            for src, f, pattern in cands:
                g = f if pattern is None else map_atoms(f, names)
                if g is None:
                    skipped[spec.id] = skipped.get(spec.id, 0) + 1
                    continue
                spec_text = str(g)
                if spec.kind == "scenario":
                    try:
                        checked = polarize(spec_text, names)
                    except FormulaError as exc:
                        raise _err(self.source, f"systems[{si}]", f"formula {spec_text!r}: {exc}") from None
                else:
                    try:
                        checked = parse(spec_text, system.ap)
                    except FormulaError as exc:
                        raise _err(self.source, f"systems[{si}]", f"formula {spec_text!r}: {exc}") from None
                key = str(checked)
                if key in seen:
                    dups[spec.id] = dups.get(spec.id, 0) + 1
                    continue
                seen.add(key)
                pairs.append(Pair(len(pairs), spec.id, key, spec_text, src, pattern))
                if len(pairs) > _max_pairs:
                    from ..limits import check_size

                    try:
                        check_size("(system, formula) pairs", len(pairs), "max_pairs")
                    except InvalidArgument as exc:
                        raise _err(self.source, None, str(exc)) from None
        self._expansion = Expansion(pairs, skipped, dups)
        return self._expansion

    def pairs(self) -> list[Pair]:
        """The (system, formula) pairs (see :meth:`expand`)."""
        return self.expand().pairs

    def to_dict(self) -> dict:
        return {"format": FORMAT_TAG, "name": self.name, "description": self.description, "source": self.source,
                "systems": [s.to_dict() for s in self.systems], "families": self.families,
                "per_family": self.per_family, "extra": self.extra, "compare": self.compare}


def _parse_at(text: str, source: str, fld: str) -> spot.formula:
    from ..logic import parse

    try:
        return parse(text)
    except FormulaError as exc:
        raise _err(source, fld, str(exc)) from None


# ---------------------------------------------------------------- validation
class _V:
    """Field checks that name the file and the field."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, fld: str, msg: str) -> ScenarioError:
        return _err(self.source, fld, msg)

    def table(self, v: Any, fld: str, allowed: Sequence[str]) -> dict:
        if not isinstance(v, Mapping):
            raise self.fail(fld, f"must be a table, got {type(v).__name__}")
        for k in v:
            if k not in allowed:
                raise self.fail(f"{fld}.{k}" if fld else k, f"unknown field (known: {', '.join(sorted(allowed))})")
        return dict(v)

    def int_(self, v: Any, fld: str, least: int) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or v < least:
            what = "a positive integer" if least == 1 else "a non-negative integer"
            raise self.fail(fld, f"must be {what}, got {v!r}")
        return v

    def num(self, v: Any, fld: str) -> float:
        from ..limits import MAX_SECONDS

        # nan passes no comparison and inf no timer: neither is a setting
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v <= MAX_SECONDS:
            raise self.fail(fld, f"must be a positive number of at most {MAX_SECONDS:.0f}, got {v!r}")
        return float(v)

    def bool_(self, v: Any, fld: str) -> bool:
        if not isinstance(v, bool):
            raise self.fail(fld, f"must be true or false, got {v!r}")
        return v

    def str_(self, v: Any, fld: str) -> str:
        if not isinstance(v, str) or not v:
            raise self.fail(fld, f"must be a non-empty string, got {v!r}")
        return v

    def strs(self, v: Any, fld: str, nonempty: bool = False) -> list[str]:
        if not isinstance(v, list) or not all(isinstance(s, str) and s for s in v) or (nonempty and not v):
            raise self.fail(fld, f"must be a {'non-empty ' if nonempty else ''}list of strings, got {v!r}")
        return list(v)

    def name(self, v: Any, fld: str) -> str:
        v = self.str_(v, fld)
        if not _NAME.match(v):
            raise self.fail(fld, f"must be a name of letters, digits, - _ . starting with a letter or digit (got {v!r})")
        return v


def _families(v: _V, data: Any, fld: str) -> list[str]:
    fams = v.strs(data, fld)
    for i, f in enumerate(fams):
        const = FAMILIES.get(f, f)
        if not const.startswith("LTL_") or not hasattr(sgen, const):
            raise v.fail(f"{fld}[{i}]", f"unknown pattern family {f!r}; known: {', '.join(FAMILIES)} "
                                        "or a spot.gen LTL_* name")
    return fams


def _rules_axis(v: _V, value: Any, fld: str) -> list[str]:
    """A list of rule-set names, each of which resolves (docs/rules.md)."""
    from ..errors import InvalidArgument
    from ..tlt.rules import rule_set

    names = v.strs(value, fld, nonempty=True)
    if len(set(names)) != len(names):
        raise v.fail(fld, "names must not repeat")
    for j, name in enumerate(names):
        try:
            rule_set(name)
        except InvalidArgument as exc:
            raise v.fail(f"{fld}[{j}]", str(exc)) from None
    return names


def _system_entries(v: _V, i: int, e: Any, base: Path) -> list[SystemSpec]:
    specs = _system_entries_plain(v, i, e, base)
    # optional per-system controller variants (a large abstraction may run fewer than the corpus's)
    from ..tlt.controller import SELECTIONS, UNTIL_VARIANTS

    for key, universe in (("until", UNTIL_VARIANTS), ("selection", SELECTIONS)):
        if key in e:
            names = v.strs(e[key], f"systems[{i}].{key}", nonempty=True)
            for j, name in enumerate(names):
                if name not in universe:
                    raise v.fail(f"systems[{i}].{key}[{j}]", f"unknown name {name!r}; known: {', '.join(universe)}")
            for spec in specs:
                setattr(spec, key, names)
    return specs


def _system_entries_plain(v: _V, i: int, e: Any, base: Path) -> list[SystemSpec]:
    fld = f"systems[{i}]"
    common = ("kind", "name", "propositions", "formulas", "families", "per_family", "description", "until",
              "selection")
    if not isinstance(e, Mapping):
        raise v.fail(fld, "must be a table")
    kind = e.get("kind")
    if kind not in _SYSTEM_KINDS:
        raise v.fail(f"{fld}.kind", f"must be one of {', '.join(_SYSTEM_KINDS)}, got {kind!r}")
    per_kind = {
        "grid": ("width", "height", "regions", "slip", "drift"),
        "random": ("seed", "seeds", "knobs"),
        "scenario": ("scenario",),
        "file": ("path",),
    }[kind]
    e = v.table(e, fld, common + per_kind)
    props = v.strs(e["propositions"], f"{fld}.propositions", nonempty=True) if "propositions" in e else None
    if props is not None and len(set(props)) != len(props):
        raise v.fail(f"{fld}.propositions", "names must not repeat")
    formulas = v.strs(e.get("formulas", []), f"{fld}.formulas")
    fams = _families(v, e["families"], f"{fld}.families") if "families" in e else None
    per = v.int_(e["per_family"], f"{fld}.per_family", 0) if "per_family" in e else None
    params: dict[str, Any] = {}
    if kind == "grid":
        for k in ("width", "height"):
            if k not in e:
                raise v.fail(f"{fld}.{k}", "missing required field")
            params[k] = v.int_(e[k], f"{fld}.{k}", 1)
        from ..limits import SizeLimitError, check_size

        try:  # before any cell is made
            check_size("grid cells", params["width"] * params["height"], "max_cells")
        except SizeLimitError as exc:
            raise v.fail(fld, str(exc)) from None
        for k in ("slip", "drift"):
            if k in e:
                params[k] = v.bool_(e[k], f"{fld}.{k}")
        regions = v.table(e.get("regions", {}), f"{fld}.regions", list(e.get("regions", {})) if isinstance(e.get("regions", {}), Mapping) else [])
        params["regions"] = {}
        for r, cells in regions.items():
            rf = f"{fld}.regions.{r}"
            if not isinstance(cells, list):
                raise v.fail(rf, "must be a list of cells [col, row] or rectangles [col0, row0, col1, row1]")
            for j, c in enumerate(cells):
                ok = isinstance(c, list) and len(c) in (2, 4) and all(isinstance(t, int) and not isinstance(t, bool) for t in c)
                if not ok:
                    raise v.fail(f"{rf}[{j}]", f"must be [col, row] or [col0, row0, col1, row1], got {c!r}")
                pts = [(c[0], c[1])] + ([(c[2], c[3])] if len(c) == 4 else [])
                for col, row in pts:
                    if not (0 <= col < params["width"] and 0 <= row < params["height"]):
                        raise v.fail(f"{rf}[{j}]", f"cell ({col}, {row}) is outside the "
                                                   f"{params['width']}x{params['height']} grid")
                if len(c) == 4 and (c[2] < c[0] or c[3] < c[1]):
                    raise v.fail(f"{rf}[{j}]", f"an empty rectangle {c!r}")
            params["regions"][r] = [list(c) for c in cells]
        if not params["regions"]:
            raise v.fail(f"{fld}.regions", "a grid world needs at least one region (its propositions)")
        name = v.name(e.get("name", f"grid{i}"), f"{fld}.name")
        return [SystemSpec(name, kind, params, props, formulas, fams, per, v.source)]
    if kind == "random":
        if ("seed" in e) == ("seeds" in e):
            raise v.fail(f"{fld}.seeds", "give exactly one of 'seed' and 'seeds'")
        seeds = [e["seed"]] if "seed" in e else e["seeds"]
        if not isinstance(seeds, list) or not seeds:
            raise v.fail(f"{fld}.seeds", f"must be a non-empty list of integers, got {seeds!r}")
        for j, s in enumerate(seeds):
            v.int_(s, f"{fld}.seeds[{j}]" if "seeds" in e else f"{fld}.seed", 0)
        knobs = v.table(e.get("knobs", {}), f"{fld}.knobs", _random_knobs())
        knobs = {k: list(x) if isinstance(x, list) else x for k, x in knobs.items()}
        from ..limits import limit as size_limit
        from .strategies import RandomSource, draw_system

        for k, x in knobs.items():  # bounded before the validation draw
            most = size_limit("max_knob")
            if isinstance(x, float) and not math.isfinite(x):
                raise v.fail(f"{fld}.knobs.{k}", f"must be a finite number, got {x!r}")
            if isinstance(x, int) and not isinstance(x, bool) and abs(x) > most:
                raise v.fail(f"{fld}.knobs.{k}", f"{x} is over the limit of {most} for a generator knob "
                                                 "(set TLTCHECK_MAX_KNOB to raise it; tltcheck docs limits)")
            if isinstance(x, list) and len(x) > most:
                raise v.fail(f"{fld}.knobs.{k}", f"{len(x)} entries, over the limit of {most} (tltcheck docs limits)")

        try:  # draw once, so a bad knob value is reported here, naming the field
            draw_system(RandomSource.for_case(0, 0, 0), **knobs)
        except (InvalidArgument, TypeError, ValueError) as exc:
            raise v.fail(f"{fld}.knobs", str(exc)) from None
        name = v.name(e.get("name", f"random{i}"), f"{fld}.name")
        return [SystemSpec(f"{name}-{s}" if "seeds" in e else name, kind, {"seed": s, "knobs": knobs},
                           props, formulas, fams, per, v.source) for s in seeds]
    if kind == "scenario":
        if "scenario" not in e:
            raise v.fail(f"{fld}.scenario", "missing required field")
        ref = v.str_(e["scenario"], f"{fld}.scenario")
        from ..abstraction.scenario import load_scenario, resolve_scenario

        near = Path(base) / ref  # a scenario file beside the corpus file, as for kind = "file"
        if not Path(ref).is_absolute() and not Path(ref).exists() and near.is_file():
            ref = str(near)

        try:
            sc = load_scenario(resolve_scenario(ref))
        except ScenarioError as exc:
            raise v.fail(f"{fld}.scenario", str(exc)) from None
        name = v.name(e.get("name", sc.name), f"{fld}.name")
        own = list(formulas)
        if not own and "formulas" not in e:
            # the scenario's own specification, unless the entry lists formulas
            own = ([sc.formula] if sc.formula else []) + list(sc.formulas.values())
        if props is not None:
            for j, pr in enumerate(props):
                if pr not in sc.regions_spec:
                    raise v.fail(f"{fld}.propositions[{j}]", f"scenario {ref!r} has no region {pr!r}")
        return [SystemSpec(name, kind, {"scenario": ref}, props, own, fams, per, v.source)]
    if "path" not in e:
        raise v.fail(f"{fld}.path", "missing required field")
    path = v.str_(e["path"], f"{fld}.path")
    resolved = Path(path)
    if not resolved.is_absolute() and not resolved.exists() and (base / path).exists():
        resolved = base / path
    if not resolved.exists():
        raise v.fail(f"{fld}.path", f"no such file {path!r}")
    name = v.name(e.get("name", resolved.stem), f"{fld}.name")
    return [SystemSpec(name, kind, {"path": str(resolved)}, props, formulas, fams, per, v.source)]


def _random_knobs() -> list[str]:
    import inspect

    from .strategies import draw_system

    return [p for p in inspect.signature(draw_system).parameters if p not in ("src", "name")]


def load_corpus_data(data: Any, source: str = "<data>", base: str | Path = ".") -> Corpus:
    """Validate a parsed corpus document (see the module docstring).

    Parameters
    ----------
    data : mapping
    source : str
        The file it came from (named in every error).
    base : str or Path
        Directory against which relative system paths are also tried.

    Raises
    ------
    ScenarioError
        naming ``source`` and the offending field.
    """
    v = _V(source)
    d = v.table(data, "", ("format", "name", "description", "plugins", "compare", "formulas", "systems"))
    if "plugins" in d:  # before the systems' scenarios are read: a plug-in may provide their models
        from ..plugins import load_listed

        load_listed(d["plugins"], source, base)
    if d.get("format") != FORMAT_TAG:
        raise v.fail("format", f"must be {FORMAT_TAG!r}, got {d.get('format')!r}")
    stem = Path(source).stem if not source.startswith("<") else "corpus"
    name = v.name(d.get("name", stem), "name")
    description = d.get("description", "")
    if not isinstance(description, str):
        raise v.fail("description", "must be a string")
    cmp = v.table(d.get("compare", {}), "compare", ("until", "selection", "rules", "time_limit", "memory_limit",
                                                      "workers", "output", "chunk"))
    from ..tlt.controller import SELECTIONS, UNTIL_VARIANTS

    compare: dict[str, Any] = {}
    for key, universe, default in (("until", UNTIL_VARIANTS, ["set", "layered"]),
                                   ("selection", SELECTIONS, ["any", "time-optimal"])):
        names = v.strs(cmp.get(key, default), f"compare.{key}", nonempty=True)
        for j, s in enumerate(names):
            if s not in universe:
                raise v.fail(f"compare.{key}[{j}]", f"unknown name {s!r}; known: {', '.join(universe)}")
        if len(set(names)) != len(names):
            raise v.fail(f"compare.{key}", "names must not repeat")
        compare[key] = names
    compare["rules"] = _rules_axis(v, cmp.get("rules", ["paper"]), "compare.rules")
    compare["time_limit"] = v.num(cmp.get("time_limit", 120.0), "compare.time_limit")
    compare["memory_limit"] = v.int_(cmp.get("memory_limit", 2048), "compare.memory_limit", 0)
    compare["workers"] = v.int_(cmp.get("workers", 2), "compare.workers", 1)
    compare["chunk"] = v.int_(cmp.get("chunk", 10), "compare.chunk", 1)
    compare["output"] = v.str_(cmp.get("output", "reports"), "compare.output")
    fm = v.table(d.get("formulas", {}), "formulas", ("families", "per_family", "extra"))
    families = _families(v, fm.get("families", []), "formulas.families")
    per_family = v.int_(fm.get("per_family", 0), "formulas.per_family", 0)
    extra = v.strs(fm.get("extra", []), "formulas.extra")
    for j, text in enumerate(extra):
        _parse_at(text, source, f"formulas.extra[{j}]")
    entries = d.get("systems")
    if not isinstance(entries, list) or not entries:
        raise v.fail("systems", "must be a non-empty array of tables ([[systems]])")
    systems: list[SystemSpec] = []
    for i, e in enumerate(entries):
        systems.extend(_system_entries(v, i, e, Path(base)))
    ids = [s.id for s in systems]
    for i, s in enumerate(ids):
        if ids.index(s) != i:
            raise v.fail("systems", f"two systems are named {s!r}")
    return Corpus(name, description, source, systems, families, per_family, extra, compare, dict(d))


def load_corpus(path: str | Path) -> Corpus:
    """Read and validate a corpus file (``.toml`` or ``.json``), or a built-in corpus by name.

    Raises
    ------
    ScenarioError
        if the file cannot be read or parsed, or a field is wrong; the
        message names the file and the field.
    """
    from ..resources import resolve

    path = resolve("corpus", path)  # a path, or a built-in corpus by name (small, whole)
    data = read_data_file(path, ScenarioError)
    return load_corpus_data(data, str(path), path.parent)
