"""The :class:`Abstraction`: transitions, labels, persistence and the cache (docs/semantics.md §7).

The relation itself (the pipeline from grid, inputs, disturbance and model to
``Post(cell, u)``, the outside state and the measurement error) is described in
:mod:`tltcheck.abstraction.transitions`.

Labels come from :class:`Region` objects (unions of boxes, unions of
halfspace polytopes). Each region ``r`` gives two propositions: ``r_in``
(the cell lies inside ``r``) and ``r_out`` (the closed cell meets ``r``,
with a tolerance ``label_tolerance`` in the conservative direction, 1e-10 by
default, so cells whose floating-point bounds lie on a region's edge still
count). :func:`polarize` rewrites a formula over region names so that a
positive literal reads ``r_in`` and a negated one ``!r_out``: a cell then
satisfies a literal only if every point of it does.

An :class:`Abstraction` bundles all of it with the labelled
:class:`~tltcheck.system.CTS`. The relation is kept as index boxes
(:class:`~tltcheck.abstraction.relation.GridRelation`: a few bytes per
(cell, input) pair); the CTS reads it through its relation source, so the
forward successor lists (``indptr``, ``succ``) exist only if a consumer
asks for them. An abstraction is saved as ``.npz`` (the boxes and flags)
plus a JSON sidecar whose ``key`` is a content hash of every parameter of
the transitions, and :func:`cached_transitions` reuses a saved build with
the same key.

Examples
--------
>>> from tltcheck.abstraction.dynamics import get_model
>>> grid = Grid.from_bounds([0.0], [4.0], [1.0])
>>> inputs = InputSet(np.array([[1.0]]))
>>> model = get_model("single_integrator", dim=1)
>>> ab = Abstraction.build(model, grid, inputs, disturbance=([-0.25], [0.25]), measurement_error=0.0,
...                        regions={"goal": Region.boxes([[3.0, 4.0]])})
>>> ab.post(0, 0).tolist(), ab.post(3, 0).tolist()   # [0,1] moves to [0.75, 2.25]; [3,4] can leave: outside = state 4
([0, 1, 2], [3, 4])
>>> ab.system.ap, ab.system.label_set("goal_in").tolist()
(('goal_in', 'goal_out'), [False, False, False, True, False])
>>> str(polarize("!goal U goal", ["goal"]))
'!goal_out U goal_in'
"""

from __future__ import annotations

import json
import os
import re
import time
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .dynamics import Model, get_model
from .grid import Grid, InputSet
from .regions import Region, polarize, region_from_spec, region_props
from .relation import GridRelation
from .transitions import _as_box, _measurement_error, build_boxes
from ..errors import ScenarioError, TltcheckWarning
from ..system import CTS

__all__ = ["Abstraction", "cache_dir", "cached_transitions", "transition_params", "params_key", "cache_key",
           "code_version", "cache_entries", "CacheWarning", "FORMAT_TAG"]

FORMAT_TAG = "tltcheck.abstraction/2"  # /2: index boxes instead of the forward CSR


def _canonical(obj: Any) -> str:
    from ..records import to_jsonable

    return json.dumps(to_jsonable(obj), sort_keys=True, separators=(",", ":"))


def transition_params(model: Model, grid: Grid, inputs: InputSet, disturbance, measurement_error) -> dict:
    """Every parameter the transitions depend on, as a JSON-ready record."""
    d = grid.dim
    if disturbance is None:
        dist = [[0.0] * d, [0.0] * d]
    else:
        lo, hi = _as_box(disturbance[0], disturbance[1], d, "the disturbance box")
        dist = [lo.tolist(), hi.tolist()]
    return {
        "format": FORMAT_TAG,
        "model": model.spec(),
        "grid": grid.spec(),
        "inputs": inputs.points.tolist(),
        "disturbance": dist,
        "measurement_error": _measurement_error(measurement_error, grid).tolist(),
    }


def params_key(params: Mapping[str, Any]) -> str:
    """Content hash (SHA-256, hex) of a parameter record."""
    import hashlib  # here: OpenSSL's start-up is not needed before the first abstraction step

    return hashlib.sha256(_canonical(params).encode()).hexdigest()


def code_version(model: Model | None = None) -> str:
    """Hash of the code that computes a cached entry: the source of
    :mod:`tltcheck.abstraction` (grid, dynamics, the fill pass, the relation,
    this format), and the source file of ``model``'s class when it is defined
    elsewhere (a user's model). Any change to that code changes every cache key.

    Examples
    --------
    >>> code_version() == code_version(get_model("single_integrator", dim=1))
    True
    """
    from ..provenance import PACKAGE_DIR, files_hash, source_hash

    own = source_hash("abstraction")
    src = None
    if model is not None:
        import inspect

        try:
            src = Path(inspect.getsourcefile(type(model)) or "").resolve()
        except (TypeError, OSError):
            src = None
    if src is None or not src.is_file() or src.is_relative_to(PACKAGE_DIR / "abstraction"):
        return own
    return f"{own}+{files_hash(src.parent, [src])}"


def cache_key(params: Mapping[str, Any], code: str) -> str:
    """Key of a cache entry: the parameters' :func:`params_key` and the :func:`code_version`."""
    import hashlib

    return hashlib.sha256(f"{params_key(params)}/{code}".encode()).hexdigest()


class CacheWarning(TltcheckWarning):
    """The abstraction cache could not be used (a damaged entry, an unwritable directory);
    the command goes on without it. The message names the file or directory."""


def _cache_warn(msg: str) -> None:
    import warnings

    warnings.warn(msg, CacheWarning, stacklevel=3)


def cache_dir() -> Path:
    """Where built abstractions are cached: ``$TLTCHECK_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/tltcheck/abstractions`` (``~/.cache/...``).

    Raises
    ------
    InvalidArgument
        if ``TLTCHECK_CACHE_DIR`` is set to blanks (an empty value means unset).
    """
    from ..errors import InvalidArgument

    env = os.environ.get("TLTCHECK_CACHE_DIR")
    if env is not None and env != "" and not env.strip():
        raise InvalidArgument(f"TLTCHECK_CACHE_DIR={env!r} is blank: set it to the cache's directory, or unset it "
                              "(or pass --no-cache)")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "tltcheck" / "abstractions"


_ENTRY = re.compile(r"[0-9a-f]{24}")
_TEMP = re.compile(r"\.([0-9a-f]{24})\.[0-9]+\.tmp\.npz")
_ARRAYS = {"first.npy", "sizes.npy", "leaves.npy"}


def _npz_of_cache(path: Path) -> bool:
    """Whether ``path`` is a zip holding exactly the arrays of an entry (read from its directory only)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
    except (OSError, zipfile.BadZipFile, ValueError):
        return False
    d = (len(names) - 1) // 3
    return names == _ARRAYS or names == _factor_names(d)


def _factor_names(d: int) -> set[str]:
    """The members of an entry whose relation is stored per class (:class:`~tltcheck.abstraction.relation.BoxFactors`)."""
    return {"invariant.npy"} | {f"{a}{k}.npy" for a in ("first", "sizes", "leaves") for k in range(d)}


def _relation_arrays(rel: GridRelation) -> dict[str, np.ndarray]:
    """What the cache file holds: the boxes per pair, or the per-class tables."""
    f = rel.factors
    if f is None:
        return {"first": rel.first, "sizes": rel.sizes, "leaves": rel.leaves}
    out = {"invariant": np.asarray(f.invariant, dtype=np.int64)}
    for a in ("first", "sizes", "leaves"):
        for k in range(f.dim):
            out[f"{a}{k}"] = getattr(f, a)[k]
    return out


def _relation_of(arrays: dict[str, np.ndarray], grid: Grid, inputs: InputSet, where: Path) -> GridRelation:
    """The relation of a cache file's arrays (:func:`_relation_arrays`), or a ScenarioError naming the file."""
    n_pairs = grid.n_cells * len(inputs)
    if "first" in arrays:
        first, sizes, leaves = arrays["first"], arrays["sizes"], arrays["leaves"]
        if first.shape != (n_pairs, grid.dim) or sizes.shape != first.shape or leaves.shape != (n_pairs,):
            raise ScenarioError(f"{where}: the arrays do not have the shape of {n_pairs} pairs of {grid.dim} dimensions")
        return GridRelation(grid.shape, len(inputs), first, sizes, leaves)
    from .relation import BoxFactors

    try:
        tables = [[arrays[f"{a}{k}"] for k in range(grid.dim)] for a in ("first", "sizes", "leaves")]
        inv = [int(k) for k in arrays["invariant"]]
        if sorted(set(inv)) != inv or any(not 0 <= k < grid.dim for k in inv):
            raise ValueError("the invariant dimensions are not distinct dimensions of the grid")
        factors = BoxFactors(grid.shape, len(inputs), inv, *tables)
    except (KeyError, ValueError) as exc:
        raise ScenarioError(f"{where}: the per-class tables do not fit the grid: {exc}") from None
    return GridRelation(grid.shape, len(inputs), factors=factors)


def _json_of_cache(path: Path) -> bool:
    """Whether ``path`` is an entry's metadata: the format tag and a key that its name starts."""
    try:
        if path.stat().st_size > 50_000_000:
            return False
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return False
    return (isinstance(meta, dict) and str(meta.get("format", "")).startswith("tltcheck.abstraction/")
            and str(meta.get("cache_key", meta.get("key", ""))).startswith(path.stem))


def cache_entries(directory: str | Path | None = None) -> dict[str, list[Path]]:
    """The files of the cache that are the cache's own, by their own content:
    ``entries`` (``KEY.npz`` whose zip holds an entry's arrays, and ``KEY.json``
    with the format tag and a key starting ``KEY``), ``temporary`` (an
    interrupted save, ``.KEY.PID.tmp.npz``, also checked to be such a zip,
    or empty), and ``other`` (everything else, never touched).

    Examples
    --------
    >>> import tempfile
    >>> d = Path(tempfile.mkdtemp()); _ = (d / "notes.json").write_text("{}")
    >>> _ = (d / ("ab" * 12 + ".json")).write_text('{"format": "mine"}')
    >>> {k: [p.name for p in v] for k, v in cache_entries(d).items()}
    {'entries': [], 'temporary': [], 'other': ['abababababababababababab.json', 'notes.json']}
    """
    d = Path(directory) if directory is not None else cache_dir()
    out: dict[str, list[Path]] = {"entries": [], "temporary": [], "other": []}
    if not d.is_dir():
        return out
    for p in sorted(d.iterdir()):
        kind = "other"
        if p.is_file() and not p.is_symlink():
            if _ENTRY.fullmatch(p.stem) and ((p.suffix == ".npz" and _npz_of_cache(p))
                                             or (p.suffix == ".json" and _json_of_cache(p))):
                kind = "entries"
            elif _TEMP.fullmatch(p.name) and (p.stat().st_size == 0 or _npz_of_cache(p)):
                kind = "temporary"
        out[kind].append(p)
    return out


@dataclass(eq=False)
class Abstraction:
    """A finite abstraction with its labels; :attr:`system` is the CTS.

    States ``0..n_cells-1`` are the grid cells, state ``n_cells`` is the
    outside state (no successors, no label). Inputs are the rows of
    ``inputs.points``. Build with :meth:`build`, or load with :meth:`load`.
    """

    model: Model
    grid: Grid
    inputs: InputSet
    disturbance: tuple[np.ndarray, np.ndarray] | None
    measurement_error: Any
    relation: GridRelation
    regions: dict[str, Region] = field(default_factory=dict)
    label_tolerance: float = 1e-10
    name: str = "abstraction"
    info: dict = field(default_factory=dict)

    @classmethod
    def build(cls, model: Model, grid: Grid, inputs: InputSet, disturbance=None,
              measurement_error: Any = "scots", regions: Mapping[str, Region] | None = None,
              label_tolerance: float = 1e-10, name: str = "abstraction", progress: bool | None = None,
              **kw) -> "Abstraction":
        """Compute the transitions (:func:`~tltcheck.abstraction.transitions.build_boxes`) and wrap them."""
        t0 = time.perf_counter()
        rel, info = build_boxes(model, grid, inputs, disturbance, measurement_error, progress=progress, **kw)
        info["build_seconds"] = time.perf_counter() - t0
        return cls(model, grid, inputs, disturbance, measurement_error, rel, dict(regions or {}),
                   float(label_tolerance), name, info)

    # ------------------------------------------------------------ queries
    def __repr__(self) -> str:
        shape = "x".join(map(str, self.grid.shape))
        return (f"Abstraction({self.name!r}: {self.n_cells} cells ({shape} grid) + outside, {len(self.inputs)} inputs, "
                f"{self.n_transitions} transitions, regions {sorted(self.regions)})")

    @property
    def n_cells(self) -> int:
        """The number of grid cells (states ``0..n_cells-1``; state ``n_cells`` is outside)."""
        return self.grid.n_cells

    @property
    def outside(self) -> int:
        """Index of the outside state."""
        return self.grid.n_cells

    @property
    def n_transitions(self) -> int:
        """The number of (cell, input, successor) transitions."""
        return self.relation.n_transitions

    @property
    def indptr(self) -> np.ndarray:
        """The forward CSR's row pointer (materialised on first use, see :attr:`succ`)."""
        return self.relation.forward()[0]

    @property
    def succ(self) -> np.ndarray:
        """The forward successor lists (materialised on first use: 4 bytes a transition)."""
        return self.relation.forward()[1]

    def post(self, cell: int, u: int) -> np.ndarray:
        """``Post(cell, u)``: the successor states (sorted indices; the outside state when the
        image leaves the grid)."""
        return self.relation.post(int(cell) * len(self.inputs) + int(u))

    def params(self) -> dict:
        """What the transitions depend on (model, grid, inputs, disturbance, measurement error):
        the content the cache key hashes."""
        return transition_params(self.model, self.grid, self.inputs, self.disturbance, self.measurement_error)

    @property
    def key(self) -> str:
        """Content hash of the transition parameters."""
        return params_key(self.params())

    def labels(self) -> tuple[np.ndarray, list[str]]:
        """The label matrix (states × propositions) and proposition names:
        ``r_in`` and ``r_out`` for every region, in name order."""
        names: list[str] = []
        cols = []
        for r in sorted(self.regions):
            reg = self.regions[r]
            inner, outer = reg.inner(self.grid), reg.outer(self.grid, self.label_tolerance)
            cols += [np.append(inner, False), np.append(outer, False)]
            names += list(region_props(r))
        mat = np.column_stack(cols) if cols else np.zeros((self.n_cells + 1, 0), dtype=bool)
        return mat, names

    @cached_property
    def system(self) -> CTS:
        """The labelled CTS (states: cells then the outside state)."""
        mat, names = self.labels()
        cts = CTS.from_relation(self.relation, mat, names, initial=np.arange(self.n_cells), name=self.name)
        cts.meta.update({"abstraction": self.key, "outside": self.outside})
        return cts

    def with_regions(self, regions: Mapping[str, Region]) -> "Abstraction":
        """The same transitions with other regions (for instance after sensing)."""
        return Abstraction(self.model, self.grid, self.inputs, self.disturbance, self.measurement_error,
                           self.relation, dict(regions), self.label_tolerance, self.name, dict(self.info))

    def quantize(self, points: np.ndarray) -> np.ndarray:
        """Cell of each point; the outside state for points outside the grid."""
        c = self.grid.locate(points)
        c[c < 0] = self.outside
        return c

    def summary(self) -> dict:
        """Sizes and parameters as a JSON-ready record."""
        rel = self.relation
        deg = rel.post_len
        leaving = rel.n_leaving
        return {
            "name": self.name,
            "model": self.model.spec(),
            "cells": self.n_cells,
            "states": self.n_cells + 1,
            "grid_shape": list(self.grid.shape),
            "inputs": len(self.inputs),
            "transitions": self.n_transitions,
            "transitions_inside": int(self.n_transitions - leaving),
            "pairs_leaving": leaving,
            "max_successors": int(deg.max()) if len(deg) else 0,
            "regions": sorted(self.regions),
            "key": self.key,
            **({"build_seconds": round(self.info["build_seconds"], 4)} if "build_seconds" in self.info else {}),
        }

    # ------------------------------------------------------------ save/load
    def save(self, path: str | Path, cache_key: str | None = None) -> Path:
        """Write ``path`` (``.npz``: the boxes and flags) and ``path`` with suffix
        ``.json`` (format tag, parameters, key, code version, checksum, regions,
        sizes). Both are written through a temporary file and a rename.

        Raises
        ------
        OutputError
            naming ``path`` (not the temporary file, which is removed) when
            it cannot be written, e.g. on a full disk, or is a symbolic link.
        """
        from ..records import make_dir, refuse_link, write_json_atomic

        path = Path(path).with_suffix(".npz")
        make_dir(path.parent)
        refuse_link(path)
        refuse_link(path.with_suffix(".json"))
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
        rel = self.relation
        arrays = _relation_arrays(rel)
        try:
            with open(tmp, "xb") as fh:
                np.savez(fh, **arrays)
                fh.flush()
            os.replace(tmp, path)
        except BaseException as exc:
            tmp.unlink(missing_ok=True)
            if isinstance(exc, OSError):
                from ..errors import OutputError

                raise OutputError(f"{path}: cannot write file: {exc.strerror or exc}") from None
            raise
        meta = {
            "format": FORMAT_TAG,
            "tltcheck": _version(),
            "code": code_version(self.model),
            **({"cache_key": cache_key} if cache_key else {}),
            "key": self.key,
            "params": self.params(),
            "checksum": _checksum_of(arrays),
            "name": self.name,
            "regions": {r: reg.spec() for r, reg in sorted(self.regions.items())},
            "label_tolerance": self.label_tolerance,
            "summary": {"cells": self.n_cells, "inputs": len(self.inputs), "transitions": self.n_transitions},
            "info": self.info,
        }
        try:
            write_json_atomic(path.with_suffix(".json"), meta)
        except BaseException:
            path.unlink(missing_ok=True)  # arrays without their sidecar are no entry
            raise
        return path

    @classmethod
    def load(cls, path: str | Path, expect_key: str | None = None, verify: bool = True) -> "Abstraction":
        """Read an abstraction written by :meth:`save`.

        Raises
        ------
        ScenarioError
            if a file is missing or malformed, its key differs from
            ``expect_key``, or (with ``verify``) the arrays do not match the
            checksum.
        """
        path = Path(path).with_suffix(".npz")
        mpath = path.with_suffix(".json")
        try:
            meta = json.loads(mpath.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError) as exc:  # ValueError: not UTF-8, not JSON
            raise ScenarioError(f"{mpath}: cannot read abstraction metadata: {type(exc).__name__}: {exc}") from None
        if not isinstance(meta, dict) or meta.get("format") != FORMAT_TAG:
            raise ScenarioError(f"{mpath}: field 'format': expected {FORMAT_TAG!r}")
        params = meta.get("params", {})
        if params_key(params) != meta.get("key"):
            raise ScenarioError(f"{mpath}: field 'key' does not match the parameters")
        if expect_key is not None and meta["key"] != expect_key:
            raise ScenarioError(f"{mpath}: abstraction key {meta['key'][:12]} differs from the expected {expect_key[:12]}")
        import zipfile
        import zlib

        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {name: z[name] for name in z.files}
            if "first" in arrays:
                arrays = {name: arrays[name] for name in ("first", "sizes", "leaves")}
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
            # a truncated, empty or bit-flipped file (zipfile raises BadZipFile or EOFError)
            raise ScenarioError(f"{path}: cannot read abstraction arrays: {type(exc).__name__}: {exc}") from None
        if verify and _checksum_of(arrays) != meta.get("checksum"):
            raise ScenarioError(f"{path}: the arrays do not match the checksum in {mpath.name}")
        model = get_model(params["model"]["name"], **params["model"]["params"])
        grid = Grid.from_spec(params["grid"])
        inputs = InputSet(np.asarray(params["inputs"], dtype=np.float64))
        rel = _relation_of(arrays, grid, inputs, path)
        dist = params["disturbance"]
        dist = None if not np.any(dist) else (np.asarray(dist[0]), np.asarray(dist[1]))
        regions = {r: region_from_spec(s) for r, s in meta.get("regions", {}).items()}
        ab = cls(model, grid, inputs, dist, np.asarray(params["measurement_error"]), rel, regions,
                 float(meta.get("label_tolerance", 1e-10)), meta.get("name", "abstraction"), dict(meta.get("info", {})))
        if ab.key != meta["key"]:  # the rebuilt objects must describe the same transitions
            raise ScenarioError(f"{mpath}: parameters do not round-trip (key mismatch)")
        return ab


def _checksum_of(arrays: dict[str, np.ndarray]) -> str:
    """The checksum of a cache file's arrays: the boxes in their order, the tables by name."""
    names = ("first", "sizes", "leaves") if "first" in arrays else sorted(arrays)
    return _checksum(*(arrays[k] for k in names))


def _checksum(*arrays: np.ndarray) -> str:
    import hashlib

    h = hashlib.sha256()
    h.update("".join(f"{a.dtype}{a.shape}" for a in arrays).encode())
    for a in arrays:
        h.update(np.ascontiguousarray(a).view(np.uint8))
    return h.hexdigest()


def _version() -> str:
    from .. import __version__

    return __version__


def cached_transitions(model: Model, grid: Grid, inputs: InputSet, disturbance=None,
                       measurement_error: Any = "scots", regions: Mapping[str, Region] | None = None,
                       label_tolerance: float = 1e-10, name: str = "abstraction",
                       directory: str | Path | None = None, use_cache: bool = True,
                       progress: bool | None = None, symmetry: bool = True) -> tuple[Abstraction, bool]:
    """Load the abstraction with these parameters from the cache, or build
    and store it. Returns ``(abstraction, loaded_from_cache)``.

    The cache is keyed by the content hash of the transition parameters and
    of the code that computes them (:func:`cache_key`, :func:`code_version`);
    regions are recomputed on every load (they are cheap), so changing a
    label never rebuilds the transitions. A damaged entry is rebuilt, and a
    cache that cannot be read or written is skipped, each with a
    :class:`CacheWarning` naming the file or directory.
    """
    from ..errors import InvalidArgument, OutputError

    if not symmetry and use_cache:  # the cache holds (and its key names) the build with the symmetry
        raise InvalidArgument("an abstraction without the symmetry is built for the run only: use it without the cache")
    path = None
    if use_cache:  # without the cache no key is needed (hashing the code is start-up time)
        params = transition_params(model, grid, inputs, disturbance, measurement_error)
        key = params_key(params)
        code = code_version(model)
        ckey = cache_key(params, code)
        directory = Path(directory) if directory is not None else cache_dir()
        path = directory / f"{ckey[:24]}.npz"
    try:
        present = path is not None and (path.exists() or path.with_suffix(".json").exists())
    except OSError as exc:  # e.g. a cache directory that cannot be searched
        _cache_warn(f"cannot read the cache {directory} ({exc.strerror or exc}); going on without it "
                    "(set TLTCHECK_CACHE_DIR to a usable directory, or pass --no-cache)")
        present, path = False, None
    if present:
        ab = None
        try:
            ab = Abstraction.load(path, expect_key=key)
            got = json.loads(path.with_suffix(".json").read_text(encoding="utf-8")).get("code")
            if got != code:
                raise ScenarioError(f"{path.with_suffix('.json')}: built by other code ({got}, now {code})")
        except ScenarioError as exc:
            ab = None
            _cache_warn(f"{exc}: a damaged cache entry; the abstraction is rebuilt and the entry replaced")
        if ab is not None:
            ab = ab.with_regions(regions or {})
            ab.label_tolerance = float(label_tolerance)
            ab.name = name
            return ab, True
    ab = Abstraction.build(model, grid, inputs, disturbance, measurement_error, regions, label_tolerance,
                           name, progress=progress, **({} if symmetry else {"symmetry": False}))
    if path is not None:
        try:
            ab.save(path, cache_key=ckey)
        except OutputError as exc:
            _cache_warn(f"cannot store the abstraction in the cache {directory} ({exc}); going on without it "
                        "(set TLTCHECK_CACHE_DIR to a writable directory, or pass --no-cache)")
    return ab, False
