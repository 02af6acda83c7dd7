"""Corpus scenarios: continuous dynamics, grid, regions and specification as data.

A scenario file (TOML, or JSON with the same structure) names a registered
model (:mod:`tltcheck.abstraction.dynamics`) and its parameters; nothing in it is ever
executed. Every mistake is reported as a :class:`~tltcheck.errors.ScenarioError`
naming the file and the field. Format ``tltcheck.scenario/1``::

    format = "tltcheck.scenario/1"
    name = "vehicle_maze"                     # optional, default: file stem
    description = "..."                       # optional
    plugins = ["mymodel.py"]                  # optional: plug-ins to load first (tltcheck docs extending)

    [model]                                   # required
    name = "scots_vehicle"
    params = { tau = 0.3, substeps = 10 }     # optional

    [states]                                  # required: the grid
    lower = [0, 0, -3.5]
    upper = [10, 10, 3.5]
    eta = [0.2, 0.2, 0.2]                     # or one number
    align = "scots"                           # "tile" (default) or "scots"

    [inputs]                                  # required: a grid ...
    lower = [-1, -1]
    upper = [1, 1]
    eta = [0.3, 0.3]
    align = "scots"
    # ... or: points = [[0.0, 1.0], [1.0, 0.0]]

    [disturbance]                             # optional, default none
    lower = [-0.1, -0.1]
    upper = [0.1, 0.1]

    [abstraction]                             # optional
    measurement_error = "scots"               # number, list, or "scots" (η/1e10)
    label_tolerance = 1e-10

    [regions.obstacle]                        # any number of regions
    boxes = [[1, 1.2, 0, 9], ...]             # [lo0, hi0, lo1, hi1, ...]
    # or: polytopes = [[[a0, a1, b], ...], ...] (rows a·x <= b)
    dims = [0, 1]                             # optional

    [specification]                           # optional
    formula = "!obstacle U target"
    formulas = { phi1 = "..." }               # optional named extras
    initial = [[0.6, 0.6, 0.0]]               # optional start points

    [notes]                                   # optional free data, kept verbatim

Examples
--------
>>> sc = load_scenario_data({"format": "tltcheck.scenario/1", "model": {"name": "single_integrator"},
...     "states": {"lower": [0, 0], "upper": [4, 2], "eta": 1},
...     "inputs": {"points": [[1, 0], [0, 1]]},
...     "regions": {"goal": {"boxes": [[3, 4, 0, 2]]}},
...     "specification": {"formula": "F goal"}}, "<demo>")
>>> sc.grid().shape, len(sc.inputs()), sc.formula
((4, 2), 2, 'F goal')
>>> load_scenario_data({"format": "tltcheck.scenario/1"}, "demo.toml")
Traceback (most recent call last):
...
tltcheck.errors.ScenarioError: demo.toml: field 'model': missing required field
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .grid import Grid, InputSet
from .regions import Region
from .store import Abstraction, cached_transitions
from .dynamics import Model, get_model, model_class
from ..errors import InvalidArgument, ScenarioError
from ..records import read_data_file

__all__ = ["Scenario", "load_scenario", "load_scenario_data", "resolve_scenario", "FORMAT_TAG", "CORPUS_DIR"]

FORMAT_TAG = "tltcheck.scenario/1"
#: Where ``tltcheck`` looks for a scenario given by bare name.
#: where the built-in scenarios live in a source checkout (installed: tltcheck/_corpus/scenarios)
CORPUS_DIR = Path("corpus") / "scenarios"

_NAME = re.compile(r"^[a-z_][a-z0-9_]*$")
_TOP = {"format", "name", "description", "plugins", "model", "states", "inputs", "disturbance", "abstraction",
        "regions", "specification", "notes"}


def scenario_error(source: str, fld: str | None, msg: str) -> ScenarioError:
    """The error for a bad data file: names the file and, where there is one, the field."""
    return ScenarioError(f"{source}: field {fld!r}: {msg}" if fld else f"{source}: {msg}")


_err = scenario_error


@dataclass(eq=False)
class Scenario:
    """A validated scenario; the methods build the objects it describes."""

    source: str
    name: str
    description: str
    model_name: str
    model_params: dict
    states: dict
    inputs_spec: dict
    disturbance: tuple[list[float], list[float]] | None
    measurement_error: Any
    label_tolerance: float
    regions_spec: dict[str, dict]
    formula: str | None
    formulas: dict[str, str]
    initial: list[list[float]]
    notes: dict = field(default_factory=dict)

    def model(self) -> Model:
        try:
            return get_model(self.model_name, **self.model_params)
        except InvalidArgument as exc:
            raise _err(self.source, "model", str(exc)) from None

    def grid(self) -> Grid:
        s = self.states
        try:
            return Grid.from_bounds(s["lower"], s["upper"], s["eta"], s.get("align", "tile"))
        except InvalidArgument as exc:
            raise _err(self.source, "states", str(exc)) from None

    def inputs(self) -> InputSet:
        s = self.inputs_spec
        try:
            if "points" in s:
                return InputSet(np.asarray(s["points"], dtype=np.float64))
            return InputSet.from_grid(s["lower"], s["upper"], s["eta"], s.get("align", "tile"))
        except (InvalidArgument, ValueError) as exc:
            raise _err(self.source, "inputs", str(exc)) from None

    def regions(self) -> dict[str, Region]:
        out = {}
        for r, spec in self.regions_spec.items():
            try:
                if "boxes" in spec:
                    out[r] = Region.boxes(spec["boxes"], spec.get("dims"))
                else:
                    out[r] = Region.polytopes(spec["polytopes"], spec.get("dims"))
            except (InvalidArgument, ValueError, TypeError) as exc:
                raise _err(self.source, f"regions.{r}", str(exc)) from None
        return out

    def abstraction(self, use_cache: bool = True, directory: str | Path | None = None,
                    progress: bool | None = None, symmetry: bool = True) -> tuple[Abstraction, bool]:
        """Build (or load from the cache) the abstraction; ``(abstraction, cached)``
        (``symmetry=False``: without the model's translation invariance, and without the cache)."""
        model, grid, inputs = self.model(), self.grid(), self.inputs()
        if model.state_dim != grid.dim:
            raise _err(self.source, "states", f"the grid has {grid.dim} dimensions, model {self.model_name!r} {model.state_dim}")
        if model.input_dim != inputs.dim:
            raise _err(self.source, "inputs", f"the inputs have {inputs.dim} dimensions, model {self.model_name!r} {model.input_dim}")
        regions = self.regions()
        for r, reg in regions.items():
            try:
                reg.inner(grid) if reg.kind == "boxes" else reg._dims(grid, reg.members[0].shape[1] - 1)
            except InvalidArgument as exc:
                raise _err(self.source, f"regions.{r}", str(exc)) from None
        if self.disturbance is not None and len(self.disturbance[0]) != grid.dim:
            raise _err(self.source, "disturbance", f"must have {grid.dim} components")
        try:
            return cached_transitions(model, grid, inputs, self.disturbance, self.measurement_error, regions,
                                      self.label_tolerance, self.name, directory, use_cache, progress, symmetry)
        except InvalidArgument as exc:
            raise _err(self.source, None, str(exc)) from None

    def to_dict(self) -> dict:
        return {"source": self.source, "name": self.name, "model": {"name": self.model_name, "params": self.model_params},
                "states": self.states, "inputs": self.inputs_spec, "formula": self.formula,
                "regions": sorted(self.regions_spec)}


def _num_list(v: Any, source: str, fld: str, length: int | None = None) -> list[float]:
    if isinstance(v, bool) or not isinstance(v, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        raise _err(source, fld, f"must be a list of numbers, got {v!r}")
    if length is not None and len(v) != length:
        raise _err(source, fld, f"must have {length} entries, got {len(v)}")
    if not all(np.isfinite(v)):
        raise _err(source, fld, "must be finite")
    return [float(x) for x in v]


def _table(data: Mapping, key: str, source: str, required: bool, allowed: set[str]) -> dict | None:
    if key not in data:
        if required:
            raise _err(source, key, "missing required field")
        return None
    v = data[key]
    if not isinstance(v, dict):
        raise _err(source, key, f"must be a table, got {type(v).__name__}")
    for k in v:
        if k not in allowed:
            raise _err(source, f"{key}.{k}", f"unknown field (allowed: {', '.join(sorted(allowed))})")
    return v


def _box_grid(t: dict, source: str, key: str) -> dict:
    for k in ("lower", "upper", "eta"):
        if k not in t:
            raise _err(source, f"{key}.{k}", "missing required field")
    lower = _num_list(t["lower"], source, f"{key}.lower")
    upper = _num_list(t["upper"], source, f"{key}.upper", len(lower))
    eta = t["eta"]
    if isinstance(eta, (int, float)) and not isinstance(eta, bool):
        eta = [float(eta)] * len(lower)
    eta = _num_list(eta, source, f"{key}.eta", len(lower))
    if any(e <= 0 for e in eta):
        raise _err(source, f"{key}.eta", "must be positive")
    if any(u < lo for lo, u in zip(lower, upper)):
        raise _err(source, f"{key}.upper", "must be at least lower in every dimension")
    align = t.get("align", "tile")
    if align not in ("tile", "scots"):
        raise _err(source, f"{key}.align", f"must be 'tile' or 'scots', not {align!r}")
    return {"lower": lower, "upper": upper, "eta": eta, "align": align}


def load_scenario_data(data: Any, source: str = "<data>", base_dir: str | Path | None = None) -> Scenario:
    """Validate a parsed scenario record (see the module docstring); relative ``plugins``
    paths are read from ``base_dir`` (default: the directory of ``source``)."""
    if not isinstance(data, dict):
        raise _err(source, None, "the top level must be a table")
    for k in data:
        if k not in _TOP:
            raise _err(source, k, f"unknown field (allowed: {', '.join(sorted(_TOP))})")
    if data.get("format") != FORMAT_TAG:
        raise _err(source, "format", f"expected {FORMAT_TAG!r}, got {data.get('format')!r}")
    name = data.get("name", Path(source).stem if not source.startswith("<") else "scenario")
    if not isinstance(name, str) or not name:
        raise _err(source, "name", "must be a non-empty string")
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise _err(source, "description", "must be a string")
    if "plugins" in data:  # before the model is looked up: a plug-in may provide it
        from ..plugins import load_listed

        load_listed(data["plugins"], source, base_dir if base_dir is not None else
                    (Path(source).parent if not source.startswith("<") else None))
    model = _table(data, "model", source, True, {"name", "params"})
    if not isinstance(model.get("name"), str):
        raise _err(source, "model.name", "missing or not a string")
    params = model.get("params", {})
    if not isinstance(params, dict):
        raise _err(source, "model.params", "must be a table")
    try:  # the model is known now (an installed plug-in that provides it is loaded here)
        model_class(model["name"])
    except InvalidArgument as exc:
        raise _err(source, "model.name", str(exc)) from None
    states = _box_grid(_table(data, "states", source, True, {"lower", "upper", "eta", "align"}), source, "states")
    inp = _table(data, "inputs", source, True, {"lower", "upper", "eta", "align", "points"})
    if "points" in inp:
        pts = inp["points"]
        if not isinstance(pts, list) or not pts:
            raise _err(source, "inputs.points", "must be a non-empty list of input vectors")
        width = None
        for i, p in enumerate(pts):
            row = _num_list(p, source, f"inputs.points[{i}]", width)
            width = len(row)
        inputs_spec = {"points": [[float(x) for x in p] for p in pts]}
    else:
        inputs_spec = _box_grid(inp, source, "inputs")
    dist = _table(data, "disturbance", source, False, {"lower", "upper"})
    disturbance = None
    if dist is not None:
        lo = _num_list(dist.get("lower"), source, "disturbance.lower", len(states["lower"]))
        hi = _num_list(dist.get("upper"), source, "disturbance.upper", len(states["lower"]))
        if any(h < l for l, h in zip(lo, hi)):
            raise _err(source, "disturbance.upper", "must be at least lower in every dimension")
        disturbance = (lo, hi)
    ab = _table(data, "abstraction", source, False, {"measurement_error", "label_tolerance"}) or {}
    z = ab.get("measurement_error", "scots")
    if isinstance(z, list):
        z = _num_list(z, source, "abstraction.measurement_error", len(states["lower"]))
    elif not (z == "scots" or (isinstance(z, (int, float)) and not isinstance(z, bool) and z >= 0)):
        raise _err(source, "abstraction.measurement_error", f"must be a non-negative number, a list or 'scots', not {z!r}")
    tol = ab.get("label_tolerance", 1e-10)
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or tol < 0:
        raise _err(source, "abstraction.label_tolerance", "must be a non-negative number")
    regions_raw = data.get("regions", {})
    if not isinstance(regions_raw, dict):
        raise _err(source, "regions", "must be a table of regions")
    regions: dict[str, dict] = {}
    for r, spec in regions_raw.items():
        fld = f"regions.{r}"
        if not _NAME.match(r):
            raise _err(source, fld, "region names must match [a-z_][a-z0-9_]* (they become propositions)")
        if not isinstance(spec, dict):
            raise _err(source, fld, "must be a table with 'boxes' or 'polytopes'")
        for k in spec:
            if k not in ("boxes", "polytopes", "dims", "description"):
                raise _err(source, f"{fld}.{k}", "unknown field (allowed: boxes, polytopes, dims, description)")
        if ("boxes" in spec) == ("polytopes" in spec):
            raise _err(source, fld, "needs exactly one of 'boxes' and 'polytopes'")
        if "boxes" in spec:
            if not isinstance(spec["boxes"], list) or not spec["boxes"]:
                raise _err(source, f"{fld}.boxes", "must be a non-empty list of boxes")
            for i, b in enumerate(spec["boxes"]):
                vals = _num_list(b, source, f"{fld}.boxes[{i}]")
                if not vals or len(vals) % 2 or any(vals[2 * j + 1] < vals[2 * j] for j in range(len(vals) // 2)):
                    raise _err(source, f"{fld}.boxes[{i}]", "must be [lo0, hi0, lo1, hi1, ...] with lo <= hi")
        else:
            if not isinstance(spec["polytopes"], list) or not spec["polytopes"]:
                raise _err(source, f"{fld}.polytopes", "must be a non-empty list of polytopes")
            for i, poly in enumerate(spec["polytopes"]):
                if not isinstance(poly, list) or not poly:
                    raise _err(source, f"{fld}.polytopes[{i}]", "must be a non-empty list of rows [a0, ..., b]")
                w = None
                for j, row in enumerate(poly):
                    vals = _num_list(row, source, f"{fld}.polytopes[{i}][{j}]", w)
                    w = len(vals)
                    if w < 2:
                        raise _err(source, f"{fld}.polytopes[{i}][{j}]", "needs at least one coefficient and the bound")
        if "dims" in spec:
            dims = spec["dims"]
            if not isinstance(dims, list) or not all(isinstance(d, int) and not isinstance(d, bool) and 0 <= d < len(states["lower"]) for d in dims):
                raise _err(source, f"{fld}.dims", f"must be a list of dimension indices below {len(states['lower'])}")
        regions[r] = {k: v for k, v in spec.items() if k != "description"}
    spec = _table(data, "specification", source, False, {"formula", "formulas", "initial"}) or {}
    formula = spec.get("formula")
    if formula is not None and not isinstance(formula, str):
        raise _err(source, "specification.formula", "must be a string")
    formulas = spec.get("formulas", {})
    if not isinstance(formulas, dict) or not all(isinstance(v, str) for v in formulas.values()):
        raise _err(source, "specification.formulas", "must be a table of formula strings")
    from ..errors import FormulaError
    from ..logic import parse

    for fld, text in [("specification.formula", formula)] + [(f"specification.formulas.{k}", v) for k, v in formulas.items()]:
        if text is None:
            continue
        try:
            parse(text, list(regions))
        except FormulaError as exc:
            raise _err(source, fld, str(exc)) from None
    initial = []
    if "initial" in spec:
        if not isinstance(spec["initial"], list):
            raise _err(source, "specification.initial", "must be a list of points")
        for i, p in enumerate(spec["initial"]):
            initial.append(_num_list(p, source, f"specification.initial[{i}]", len(states["lower"])))
    notes = data.get("notes", {})
    if not isinstance(notes, dict):
        raise _err(source, "notes", "must be a table")
    return Scenario(source, name, desc, model["name"], dict(params), states, inputs_spec, disturbance, z,
                    float(tol), regions, formula, dict(formulas), initial, dict(notes))


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (``.toml`` or ``.json``).

    Raises
    ------
    ScenarioError
        naming the file and the field.
    """
    path = Path(path)
    data = read_data_file(path, ScenarioError)
    return load_scenario_data(data, str(path))


def resolve_scenario(name_or_path: str) -> Path:
    """A path as given, or a bare name looked up among the built-in scenarios
    (``corpus/scenarios/NAME.toml``, shipped with the package; see
    :mod:`tltcheck.resources`), from any directory."""
    from ..resources import resolve

    return resolve("scenario", name_or_path)
