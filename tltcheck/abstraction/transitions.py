"""Sound finite abstraction of continuous dynamics (docs/semantics.md §7).

The pipeline: a :class:`Grid` of cells over a box working space, a finite
:class:`InputSet`, a disturbance box, and a :class:`~tltcheck.abstraction.dynamics.Model`
give :func:`build_transitions`, the CSR relation ``Post(cell, u)``:

- every cell some point of ``cell`` reaches under ``u`` and some disturbance
  is in ``Post(cell, u)`` (the model's :meth:`~tltcheck.abstraction.dynamics.Model.image_box`
  over-approximates the image; every grid cell whose *closed* box meets it
  is a successor);
- if the image box is not inside the working space (the union of the
  cells), the explicit *outside* state (index ``n_cells``, the last one) is
  a successor too; it has no successors itself, so leaving the working space
  loses every specification;
- the SCOTS measurement error ``z`` (default ``η·1e-10`` per dimension,
  parameter ``measurement_error``) inflates the cell by ``z`` before the
  image and the image by ``z`` after it, as SCOTS v0.2 does; it also absorbs
  floating-point rounding of the image computation.

Labels come from :class:`Region` objects (unions of boxes, unions of
halfspace polytopes). Each region ``r`` gives two propositions: ``r_in``
(the cell lies inside ``r``) and ``r_out`` (the closed cell meets ``r``,
with a tolerance ``label_tolerance`` in the conservative direction, 1e-10 by
default, so cells whose floating-point bounds lie on a region's edge still
count). :func:`polarize` rewrites a formula over region names so that a
positive literal reads ``r_in`` and a negated one ``!r_out``: a cell then
satisfies a literal only if every point of it does.

An :class:`Abstraction` bundles all of it with the labelled
:class:`~tltcheck.system.CTS`; it is saved as ``.npz`` plus a JSON sidecar
whose ``key`` is a content hash of every parameter of the transitions, and
:func:`cached_transitions` reuses a saved build with the same key.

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

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .dynamics import Model, get_model
from ..errors import InvalidArgument, ScenarioError
from ..system import CTS

__all__ = [
    "Grid",
    "InputSet",
    "Region",
    "Abstraction",
    "build_transitions",
    "polarize",
    "region_props",
    "cache_dir",
    "cached_transitions",
    "FORMAT_TAG",
]

FORMAT_TAG = "tltcheck.abstraction/1"

#: Default bound on the transitions materialised at once while filling the
#: CSR (temporaries are a few int64 arrays of this length).
CHUNK_TRANSITIONS = 1 << 21


# ====================================================================== grids
def _lround(v: np.ndarray) -> np.ndarray:
    """C's ``lround``: halves away from zero (Python's ``round`` goes to even)."""
    return np.sign(v) * np.floor(np.abs(v) + 0.5)


@dataclass(frozen=True, eq=False)
class Grid:
    """A uniform grid of closed cells over a box.

    Cell ``i`` along dimension ``k`` is ``[faces[k][i], faces[k][i+1]]``;
    neighbouring cells share the face value exactly (the faces are computed
    once, as ``(base_k + i)·η_k`` when the grid is aligned to multiples of
    ``η/2``, which rounds once). Cells are numbered in C order (the last
    dimension varies fastest).

    Build with :meth:`from_bounds`: ``align="tile"`` makes the cells tile
    ``[lower, upper]`` exactly (``(upper - lower)/η`` must be an integer);
    ``align="scots"`` reproduces SCOTS's ``UniformGrid``: cell centres at the
    multiples ``n·η`` for ``n`` from ``lround(lower/η)`` to ``lround(upper/η)``,
    so the cells cover ``[lower - η/2, upper + η/2]`` (about).

    Examples
    --------
    >>> g = Grid.from_bounds([0, 0, -3.5], [10, 10, 3.5], [0.2, 0.2, 0.2], align="scots")
    >>> g.shape, g.n_cells, float(g.faces[2][0])
    ((51, 51, 37), 96237, -3.7)
    >>> g.locate(np.array([[9.45, 0.05, 0.0], [11.0, 0.0, 0.0]])).tolist()
    [88707, -1]
    """

    faces: tuple[np.ndarray, ...]
    eta: np.ndarray
    align: str = "tile"
    requested: tuple[tuple[float, ...], tuple[float, ...]] | None = None

    @classmethod
    def from_bounds(cls, lower: Sequence[float], upper: Sequence[float], eta: Sequence[float] | float,
                    align: str = "tile") -> "Grid":
        lower = np.asarray(lower, dtype=np.float64).ravel()
        upper = np.asarray(upper, dtype=np.float64).ravel()
        d = len(lower)
        eta = np.broadcast_to(np.asarray(eta, dtype=np.float64), (d,)).copy() if np.ndim(eta) == 0 else np.asarray(eta, dtype=np.float64).ravel()
        if len(upper) != d or len(eta) != d or d == 0:
            raise InvalidArgument("lower, upper and eta must have the same (positive) length")
        if not np.all(np.isfinite(lower) & np.isfinite(upper) & np.isfinite(eta)):
            raise InvalidArgument("grid bounds and cell sizes must be finite")
        if np.any(eta <= 0):
            raise InvalidArgument("cell sizes eta must be positive")
        if np.any(upper < lower):
            raise InvalidArgument("every upper bound must be at least the lower bound")
        from ...limits import check_size

        faces = []
        cells = 1
        for k in range(d):
            if align == "scots":
                nl, nu = int(_lround(lower[k] / eta[k])), int(_lround(upper[k] / eta[k]))
                base, n = nl - 0.5, nu - nl + 1
            elif align == "tile":
                q = (upper[k] - lower[k]) / eta[k]
                n = int(round(q))
                if n < 1 or abs(q - n) > 1e-9 * max(1.0, q):
                    raise InvalidArgument(
                        f"dimension {k}: (upper - lower)/eta = {q!r} is not a positive integer; "
                        "change eta or use align='scots'")
                base = lower[k] / eta[k]
                if abs(base * 2 - round(base * 2)) > 1e-9 * max(1.0, abs(base)):
                    base = None  # not aligned to multiples of eta/2: offset by lower
            else:
                raise InvalidArgument(f"align must be 'tile' or 'scots', not {align!r}")
            cells *= max(n, 1)
            check_size("grid cells", cells, "max_cells")  # before the faces (and everything per cell) exist
            i = np.arange(n + 1, dtype=np.float64)
            if base is None:
                f = lower[k] + i * eta[k]
                f[-1] = upper[k]
            else:
                f = (round(base * 2) / 2 + i) * eta[k]
            faces.append(f)
            faces[-1].setflags(write=False)
        return cls(tuple(faces), eta, align, (tuple(lower.tolist()), tuple(upper.tolist())))

    # ------------------------------------------------------------ geometry
    @property
    def dim(self) -> int:
        return len(self.faces)

    @cached_property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(f) - 1 for f in self.faces)

    @cached_property
    def n_cells(self) -> int:
        return int(np.prod(self.shape))

    @cached_property
    def strides(self) -> np.ndarray:
        s = np.ones(self.dim, dtype=np.int64)
        for k in range(self.dim - 2, -1, -1):
            s[k] = s[k + 1] * self.shape[k + 1]
        return s

    @property
    def lower(self) -> np.ndarray:
        """Lower corner of the covered box (the working space of the abstraction)."""
        return np.array([f[0] for f in self.faces])

    @property
    def upper(self) -> np.ndarray:
        return np.array([f[-1] for f in self.faces])

    def multi_index(self, cells: np.ndarray | int) -> np.ndarray:
        """Per-dimension indices, shape ``(len(cells), dim)``."""
        c = np.atleast_1d(np.asarray(cells, dtype=np.int64))
        return np.column_stack([(c // self.strides[k]) % self.shape[k] for k in range(self.dim)])

    def cell_box(self, cells: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners of the cells, each of shape ``(len(cells), dim)``."""
        idx = self.multi_index(cells)
        lo = np.column_stack([self.faces[k][idx[:, k]] for k in range(self.dim)])
        hi = np.column_stack([self.faces[k][idx[:, k] + 1] for k in range(self.dim)])
        return lo, hi

    def centers(self, cells: np.ndarray | int) -> np.ndarray:
        lo, hi = self.cell_box(cells)
        return 0.5 * (lo + hi)

    def locate(self, points: np.ndarray) -> np.ndarray:
        """The cell holding each point (rows), ``-1`` outside the covered box.

        A point on a face between two cells goes to the upper one (on the
        upper face of the grid, to the last cell); :func:`build_transitions`
        lists both, so either choice is covered.
        """
        p = np.atleast_2d(np.asarray(points, dtype=np.float64))
        if p.shape[1] != self.dim:
            raise InvalidArgument(f"points must have {self.dim} columns, got shape {p.shape}")
        out = np.zeros(len(p), dtype=np.int64)
        bad = np.zeros(len(p), dtype=bool)
        for k, f in enumerate(self.faces):
            i = np.searchsorted(f, p[:, k], side="right") - 1
            bad |= ~((p[:, k] >= f[0]) & (p[:, k] <= f[-1]))  # also catches NaN
            i = np.clip(i, 0, len(f) - 2)
            out += i * self.strides[k]
        out[bad] = -1
        return out

    def index_range(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For boxes ``[lo, hi]`` (rows): the per-dimension index ranges
        ``[first, last]`` of the closed cells meeting them (possibly empty,
        ``first > last``), and whether each box leaves the covered box."""
        first = np.empty(lo.shape, dtype=np.int64)
        last = np.empty(lo.shape, dtype=np.int64)
        leaves = np.zeros(len(lo), dtype=bool)
        for k, f in enumerate(self.faces):
            # smallest i with upper face f[i+1] >= lo; largest i with lower face f[i] <= hi
            first[:, k] = np.searchsorted(f[1:], lo[:, k], side="left")
            last[:, k] = np.searchsorted(f[:-1], hi[:, k], side="right") - 1
            leaves |= (lo[:, k] < f[0]) | (hi[:, k] > f[-1])
        return first, last, leaves

    def spec(self) -> dict:
        """JSON-ready description (exact: faces are regenerated from it)."""
        lower, upper = self.requested if self.requested else (self.lower.tolist(), self.upper.tolist())
        return {"lower": list(lower), "upper": list(upper), "eta": self.eta.tolist(), "align": self.align,
                "shape": list(self.shape)}

    @classmethod
    def from_spec(cls, spec: Mapping[str, Any]) -> "Grid":
        return cls.from_bounds(spec["lower"], spec["upper"], spec["eta"], spec.get("align", "tile"))


@dataclass(frozen=True, eq=False)
class InputSet:
    """A finite sample of inputs: the rows of ``points`` (input ``u`` is row ``u``).

    Examples
    --------
    >>> InputSet.from_grid([-1, -1], [1, 1], [0.3, 0.3], align="scots").points.shape
    (49, 2)
    >>> InputSet.from_grid([-2], [2], [1.0]).points.ravel().tolist()
    [-2.0, -1.0, 0.0, 1.0, 2.0]
    """

    points: np.ndarray

    def __post_init__(self):
        p = np.atleast_2d(np.asarray(self.points, dtype=np.float64))
        if p.ndim != 2 or len(p) == 0 or not np.all(np.isfinite(p)):
            raise InvalidArgument("inputs must be a non-empty finite matrix (inputs × input dimension)")
        object.__setattr__(self, "points", p)

    @classmethod
    def from_grid(cls, lower: Sequence[float], upper: Sequence[float], eta: Sequence[float] | float,
                  align: str = "tile") -> "InputSet":
        """Grid points over the input box, last component fastest.

        ``align="tile"``: ``lower + k·η`` up to ``upper`` (both ends when
        the box is a multiple of η). ``align="scots"``: ``n·η`` for ``n`` from
        ``lround(lower/η)`` to ``lround(upper/η)`` (SCOTS's ``UniformGrid``).
        """
        lower = np.asarray(lower, dtype=np.float64).ravel()
        upper = np.asarray(upper, dtype=np.float64).ravel()
        eta = np.broadcast_to(np.asarray(eta, dtype=np.float64), lower.shape)
        if upper.shape != lower.shape or np.any(eta <= 0) or np.any(upper < lower):
            raise InvalidArgument("input grid: lower, upper, eta must match, eta > 0, upper >= lower")
        axes = []
        for lo, hi, e in zip(lower, upper, eta):
            if align == "scots":
                nl, nu = int(_lround(lo / e)), int(_lround(hi / e))
                axes.append(np.arange(nl, nu + 1) * e)
            elif align == "tile":
                n = int(math.floor((hi - lo) / e + 1e-9))
                axes.append(lo + np.arange(n + 1) * e)
            else:
                raise InvalidArgument(f"align must be 'tile' or 'scots', not {align!r}")
        mesh = np.meshgrid(*axes, indexing="ij")
        return cls(np.column_stack([m.ravel() for m in mesh]))

    def __len__(self) -> int:
        return len(self.points)

    @property
    def dim(self) -> int:
        return self.points.shape[1]


# ==================================================================== regions
@dataclass(frozen=True, eq=False)
class Region:
    """A region of the working space: a union of boxes or of halfspace polytopes.

    Boxes are given as ``[lo0, hi0, lo1, hi1, ...]`` (SCOTS's layout) over
    the dimensions ``dims`` (default: the first ones); a polytope as rows
    ``[a0, a1, ..., b]`` meaning ``a·x ≤ b``. Dimensions not named are
    unconstrained ("for any θ").

    :meth:`inner` is exact for a single box or polytope; for a union it
    asks the cell to lie in one member (sound: it may miss a cell covered
    only by several members together). :meth:`outer` is exact for boxes and
    an over-approximation for polytopes (each halfspace met separately).

    Examples
    --------
    >>> g = Grid.from_bounds([0, 0], [3, 1], [1, 1])
    >>> r = Region.boxes([[1, 2, 0, 1]])
    >>> r.inner(g).tolist(), r.outer(g).tolist()
    ([False, True, False], [True, True, True])
    >>> Region.polytope([[1, 1, 1.5]]).inner(g).tolist()   # x + y <= 1.5
    [False, False, False]
    """

    kind: str
    members: tuple[np.ndarray, ...]
    dims: tuple[int, ...] | None = None

    @classmethod
    def boxes(cls, boxes: Iterable[Sequence[float]], dims: Sequence[int] | None = None) -> "Region":
        members = []
        for i, b in enumerate(boxes):
            a = np.asarray(b, dtype=np.float64).ravel()
            if len(a) == 0 or len(a) % 2 or not np.all(np.isfinite(a)):
                raise InvalidArgument(f"box {i} must be [lo0, hi0, lo1, hi1, ...] with finite numbers")
            a = a.reshape(-1, 2)
            if np.any(a[:, 1] < a[:, 0]):
                raise InvalidArgument(f"box {i} has an upper bound below its lower bound")
            members.append(a)
        if not members:
            raise InvalidArgument("a region needs at least one box")
        return cls("boxes", tuple(members), tuple(dims) if dims is not None else None)

    @classmethod
    def polytope(cls, halfspaces: Iterable[Sequence[float]], dims: Sequence[int] | None = None) -> "Region":
        return cls.polytopes([halfspaces], dims)

    @classmethod
    def polytopes(cls, polys: Iterable[Iterable[Sequence[float]]], dims: Sequence[int] | None = None) -> "Region":
        members = []
        for i, hs in enumerate(polys):
            a = np.asarray([list(h) for h in hs], dtype=np.float64)
            if a.ndim != 2 or a.shape[1] < 2 or len(a) == 0 or not np.all(np.isfinite(a)):
                raise InvalidArgument(f"polytope {i} must be a non-empty list of rows [a0, ..., b] (a·x <= b)")
            members.append(a)
        if not members:
            raise InvalidArgument("a region needs at least one polytope")
        return cls("polytopes", tuple(members), tuple(dims) if dims is not None else None)

    def _dims(self, grid: Grid, width: int) -> tuple[int, ...]:
        dims = self.dims if self.dims is not None else tuple(range(width))
        if len(dims) != width or any(not (0 <= d < grid.dim) for d in dims) or len(set(dims)) != len(dims):
            raise InvalidArgument(f"region over dimensions {dims} does not fit a {grid.dim}-dimensional grid "
                                  f"(it constrains {width} dimensions)")
        return dims

    def _box_masks(self, grid: Grid, tol: float, inner: bool) -> np.ndarray:
        out = np.zeros(grid.shape, dtype=bool)
        for b in self.members:
            dims = self._dims(grid, len(b))
            per_dim = []
            for k in range(grid.dim):
                f = grid.faces[k]
                if k in dims:
                    lo, hi = b[dims.index(k)]
                    m = (f[:-1] >= lo) & (f[1:] <= hi) if inner else (f[:-1] <= hi + tol) & (f[1:] >= lo - tol)
                else:
                    m = np.ones(len(f) - 1, dtype=bool)
                per_dim.append(m)
            acc = np.ones(grid.shape, dtype=bool)
            for k, mk in enumerate(per_dim):  # outer product of the per-dimension masks
                acc &= mk.reshape([-1 if j == k else 1 for j in range(grid.dim)])
            out |= acc
        return out.ravel()

    def _poly_masks(self, grid: Grid, tol: float, inner: bool) -> np.ndarray:
        out = np.zeros(grid.n_cells, dtype=bool)
        cells = np.arange(grid.n_cells)
        step = max(1, (1 << 20) // grid.dim)
        for a in self.members:
            dims = self._dims(grid, a.shape[1] - 1)
            A, bvec = a[:, :-1], a[:, -1]
            for s in range(0, grid.n_cells, step):
                lo, hi = grid.cell_box(cells[s:s + step])
                lo, hi = lo[:, dims], hi[:, dims]
                # max (inner) or min (outer) of a·x over the box, per halfspace
                pick = np.maximum if inner else np.minimum
                ext = pick(lo[:, None, :] * A[None], hi[:, None, :] * A[None]).sum(axis=2)
                slack = 0.0 if inner else tol * np.abs(A).sum(axis=1)
                out[s:s + step] |= np.all(ext <= bvec + slack, axis=1)
        return out

    def inner(self, grid: Grid) -> np.ndarray:
        """Cells lying inside the region (every point of the closed cell)."""
        return self._box_masks(grid, 0.0, True) if self.kind == "boxes" else self._poly_masks(grid, 0.0, True)

    def outer(self, grid: Grid, tol: float = 1e-10) -> np.ndarray:
        """Cells whose closed box meets the region (dilated by ``tol``)."""
        return self._box_masks(grid, tol, False) if self.kind == "boxes" else self._poly_masks(grid, tol, False)

    def spec(self) -> dict:
        key = "boxes" if self.kind == "boxes" else "polytopes"
        vals = [m.ravel().tolist() if self.kind == "boxes" else m.tolist() for m in self.members]
        out: dict[str, Any] = {key: vals}
        if self.dims is not None:
            out["dims"] = list(self.dims)
        return out


def region_props(name: str) -> tuple[str, str]:
    """The (inner, outer) proposition names of region ``name``."""
    return f"{name}_in", f"{name}_out"


def polarize(formula, regions: Iterable[str]):
    """Read a formula over region names by polarity (docs/semantics.md §7).

    In negation normal form a positive literal ``r`` becomes ``r_in`` and a
    negative one ``!r`` becomes ``!r_out``.

    Examples
    --------
    >>> str(polarize("G(a5 -> X !a5)", ["a5"]))
    'G(!a5_out | X!a5_out)'
    >>> str(polarize("F a5 & G !a5", ["a5"]))
    'Fa5_in & G!a5_out'
    """
    from ..logic import parse, rename_literals

    names = list(regions)
    f = parse(formula, names)
    return rename_literals(f, {r: region_props(r)[0] for r in names}, {r: region_props(r)[1] for r in names})


# ================================================================ transitions
def _as_box(lo, hi, d: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    lo = np.asarray(lo, dtype=np.float64).ravel()
    hi = np.asarray(hi, dtype=np.float64).ravel()
    if lo.shape != (d,) or hi.shape != (d,):
        raise InvalidArgument(f"{what} must have {d} components")
    if np.any(hi < lo) or not np.all(np.isfinite(lo) & np.isfinite(hi)):
        raise InvalidArgument(f"{what} must be a finite box with lower <= upper")
    return lo, hi


def _measurement_error(z, grid: Grid) -> np.ndarray:
    if isinstance(z, str):
        if z != "scots":
            raise InvalidArgument(f"measurement_error must be a number, a list or 'scots', not {z!r}")
        return grid.eta / 1e10
    z = np.broadcast_to(np.asarray(z, dtype=np.float64), (grid.dim,)).copy()
    if np.any(z < 0) or not np.all(np.isfinite(z)):
        raise InvalidArgument("measurement_error must be finite and non-negative")
    return z


class _Imager:
    """Image boxes of (cell, input) pairs, via representative cells.

    Along the model's translation-invariant dimensions every cell is the
    representative (index 0 there) shifted, so the image bound is computed
    once per class (index tuple over the other dimensions) and input, stored
    as a displacement of the cell's faces, and shifted per pair.
    """

    def __init__(self, model: Model, grid: Grid, inputs: InputSet, w_lo, w_hi, z, table_limit=1 << 22):
        self.model, self.grid, self.inputs = model, grid, inputs
        self.w_lo, self.w_hi, self.z = w_lo, w_hi, z
        inv = [k for k in model.invariant_dims if 0 <= k < grid.dim]
        self.inv = np.array(sorted(inv), dtype=np.int64)
        self.var = np.array([k for k in range(grid.dim) if k not in inv], dtype=np.int64)
        self.var_shape = tuple(grid.shape[k] for k in self.var)
        n_classes = int(np.prod(self.var_shape)) if len(self.var) else 1
        m = len(inputs)
        self.table = None
        if n_classes * m <= table_limit:
            rows = np.arange(n_classes * m, dtype=np.int64)
            cls_idx = np.array(np.unravel_index(rows // m, self.var_shape)).T if len(self.var) else np.zeros((len(rows), 0), np.int64)
            rep = np.zeros((len(rows), grid.dim), dtype=np.int64)
            rep[:, self.var] = cls_idx
            lo, hi, a, b = self._direct(rep, rows % m)
            disp_lo, disp_hi = a.copy(), b.copy()
            disp_lo[:, self.inv] -= lo[:, self.inv]
            disp_hi[:, self.inv] -= hi[:, self.inv]
            self.table = (disp_lo, disp_hi)
            self.n_model_rows = len(rows)
        else:
            self.n_model_rows = 0

    def _faces(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = self.grid
        lo = np.column_stack([g.faces[k][idx[:, k]] for k in range(g.dim)])
        hi = np.column_stack([g.faces[k][idx[:, k] + 1] for k in range(g.dim)])
        return lo, hi

    def _direct(self, idx: np.ndarray, u: np.ndarray):
        lo, hi = self._faces(idx)
        a, b = self.model.image_box(lo - self.z, hi + self.z, self.inputs.points[u], self.w_lo, self.w_hi)
        return lo, hi, a - self.z, b + self.z

    def images(self, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = len(self.inputs)
        cells, u = pairs // m, pairs % m
        idx = self.grid.multi_index(cells)
        if self.table is None:
            self.n_model_rows += len(pairs)
            _, _, a, b = self._direct(idx, u)
            return a, b
        cls = np.ravel_multi_index(tuple(idx[:, self.var].T), self.var_shape) if len(self.var) else np.zeros(len(pairs), np.int64)
        row = cls * m + u
        a = self.table[0][row]
        b = self.table[1][row]
        if len(self.inv):
            lo, hi = self._faces(idx)
            a[:, self.inv] += lo[:, self.inv]
            b[:, self.inv] += hi[:, self.inv]
        return a, b


def _ranges(imager: _Imager, pairs: np.ndarray):
    a, b = imager.images(pairs)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        bad = int(pairs[~(np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1))][0])
        m = len(imager.inputs)
        raise InvalidArgument(f"the model's image bound is not finite for cell {bad // m}, input {bad % m}; "
                              "it cannot be over-approximated there")
    first, last, leaves = imager.grid.index_range(a, b)
    first = np.maximum(first, 0)
    last = np.minimum(last, np.asarray(imager.grid.shape) - 1)
    sizes = np.maximum(last - first + 1, 0)
    inside = np.prod(sizes, axis=1)
    return first, sizes, inside, leaves


def _progress(total: int, desc: str, enabled: bool | None):
    if enabled is None:
        enabled = total >= 1_000_000
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="pair", unit_scale=True, leave=False)


def build_transitions(model: Model, grid: Grid, inputs: InputSet, disturbance=None,
                      measurement_error: Any = "scots", chunk_pairs: int = 1 << 18,
                      chunk_transitions: int = CHUNK_TRANSITIONS, progress: bool | None = None,
                      ) -> tuple[np.ndarray, np.ndarray, dict]:
    """The CSR relation of the abstraction.

    Two passes over the (cell, input) pairs in chunks: the first evaluates
    the model and counts the successors of every pair (the cells of the
    image's index box, plus the outside state if the image leaves the
    working space), keeping each index box; the second fills them in, sorted (C-order enumeration of an index box is increasing, and
    the outside state, ``grid.n_cells``, comes last). Memory beyond the
    result is the kept index boxes (``4·dim + 1`` bytes per pair on grids
    under 32768 cells a side) plus what the chunk sizes bound.

    Parameters
    ----------
    model : Model
    grid : Grid
    inputs : InputSet
    disturbance : (lower, upper), optional
        The disturbance box (default: no disturbance).
    measurement_error : float, sequence or "scots"
        SCOTS's ``z``: the cell is inflated by ``z`` before the image and the
        image by ``z`` after it. ``"scots"`` is ``η/1e10`` per dimension.
    chunk_pairs, chunk_transitions : int
        Pairs per chunk of the counting pass; transitions per chunk of the
        filling pass.
    progress : bool, optional
        Show a progress bar (default: for a million pairs or more).

    Returns
    -------
    indptr : ndarray of int64, shape (n_pairs + 1,)
        Over the states ``0..n_cells`` (the outside state has no successors).
    succ : ndarray of int32 (int64 for huge grids)
    info : dict
        ``pairs_leaving``, ``model_evaluations`` (rows given to the model).
    """
    if model.state_dim != grid.dim:
        raise InvalidArgument(f"model {model.name!r} has {model.state_dim} state dimensions, the grid {grid.dim}")
    if model.input_dim != inputs.dim:
        raise InvalidArgument(f"model {model.name!r} has {model.input_dim} input dimensions, the inputs {inputs.dim}")
    d = grid.dim
    if disturbance is None:
        w_lo = w_hi = np.zeros(d)
    else:
        w_lo, w_hi = _as_box(disturbance[0], disturbance[1], d, "the disturbance box")
    z = _measurement_error(measurement_error, grid)
    n, m = grid.n_cells, len(inputs)
    n_pairs = n * m
    imager = _Imager(model, grid, inputs, w_lo, w_hi, z)
    outside = n
    total_pairs = (n + 1) * m
    counts = np.zeros(total_pairs, dtype=np.int64)  # the outside state's pairs stay empty
    leaving = 0
    bar = _progress(2 * n_pairs, "abstraction", progress)
    # the index boxes of the first pass are kept (small ints: a few bytes per pair)
    # so that the second pass does not evaluate the model again
    idtype = np.int16 if max(grid.shape) < 2**15 else np.int32
    box_first = np.empty((n_pairs, d), dtype=idtype)
    box_sizes = np.empty((n_pairs, d), dtype=idtype)
    box_leaves = np.empty(n_pairs, dtype=bool)
    for s in range(0, n_pairs, chunk_pairs):
        pairs = np.arange(s, min(n_pairs, s + chunk_pairs), dtype=np.int64)
        first, sizes, inside, leaves = _ranges(imager, pairs)
        box_first[s:s + len(pairs)] = first
        box_sizes[s:s + len(pairs)] = sizes
        box_leaves[s:s + len(pairs)] = leaves
        counts[s:s + len(pairs)] = inside + leaves
        leaving += int(leaves.sum())
        if bar is not None:
            bar.update(len(pairs))
    indptr = np.zeros(total_pairs + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    del counts
    T = int(indptr[-1])
    sdtype = np.int32 if n + 1 < 2**31 - 1 else np.int64
    succ = np.empty(T, dtype=sdtype)
    strides = grid.strides
    s = 0
    while s < n_pairs:
        # as many pairs as fit in chunk_transitions (at least one)
        e = int(np.searchsorted(indptr, indptr[s] + chunk_transitions, side="right")) - 1
        e = min(max(e, s + 1), s + chunk_pairs, n_pairs)
        pairs = np.arange(s, e, dtype=np.int64)
        first = box_first[s:e].astype(np.int64)
        sizes = box_sizes[s:e].astype(np.int64)
        leaves = box_leaves[s:e]
        inside = np.prod(sizes, axis=1)
        base = indptr[s:e] - indptr[s]
        tot_in = int(inside.sum())
        chunk = np.empty(int(indptr[e] - indptr[s]), dtype=sdtype)
        out_pos = (base + inside)[leaves]
        if tot_in:
            # Per-pair values are expanded with np.repeat (a sequential pass)
            # rather than gathered per transition; t is each transition's index
            # inside its pair's box, decomposed in C order (last dimension fastest).
            t = np.arange(tot_in, dtype=sdtype) - np.repeat((np.cumsum(inside) - inside).astype(sdtype), inside)
            cell = np.repeat((first * np.asarray(strides)).sum(axis=1).astype(sdtype), inside)
            for k in range(d - 1, 0, -1):
                q, r = np.divmod(t, np.repeat(sizes[:, k].astype(sdtype), inside))
                cell += r * sdtype(strides[k])
                t = q
            cell += t * sdtype(strides[0])
            if len(out_pos):
                # the inside cells fill every slot but the outside ones, in order
                keep = np.ones(len(chunk), dtype=bool)
                keep[out_pos] = False
                chunk[keep] = cell
            else:
                chunk[:] = cell
        chunk[out_pos] = outside
        succ[indptr[s]:indptr[e]] = chunk
        if bar is not None:
            bar.update(len(pairs))
        s = e
    if bar is not None:
        bar.close()
    return indptr, succ, {"pairs_leaving": leaving, "model_evaluations": int(imager.n_model_rows)}


# ================================================================ persistence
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
    return hashlib.sha256(_canonical(params).encode()).hexdigest()


def cache_dir() -> Path:
    """Where built abstractions are cached: ``$TLTCHECK_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/tltcheck/abstractions`` (``~/.cache/...``)."""
    env = os.environ.get("TLTCHECK_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "tltcheck" / "abstractions"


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
    indptr: np.ndarray
    succ: np.ndarray
    regions: dict[str, Region] = field(default_factory=dict)
    label_tolerance: float = 1e-10
    name: str = "abstraction"
    info: dict = field(default_factory=dict)

    @classmethod
    def build(cls, model: Model, grid: Grid, inputs: InputSet, disturbance=None,
              measurement_error: Any = "scots", regions: Mapping[str, Region] | None = None,
              label_tolerance: float = 1e-10, name: str = "abstraction", progress: bool | None = None,
              **kw) -> "Abstraction":
        """Compute the transitions (:func:`build_transitions`) and wrap them."""
        t0 = time.perf_counter()
        indptr, succ, info = build_transitions(model, grid, inputs, disturbance, measurement_error,
                                               progress=progress, **kw)
        info["build_seconds"] = time.perf_counter() - t0
        return cls(model, grid, inputs, disturbance, measurement_error, indptr, succ, dict(regions or {}),
                   float(label_tolerance), name, info)

    # ------------------------------------------------------------ queries
    @property
    def n_cells(self) -> int:
        return self.grid.n_cells

    @property
    def outside(self) -> int:
        """Index of the outside state."""
        return self.grid.n_cells

    @property
    def n_transitions(self) -> int:
        return int(len(self.succ))

    def post(self, cell: int, u: int) -> np.ndarray:
        p = int(cell) * len(self.inputs) + int(u)
        return self.succ[self.indptr[p]:self.indptr[p + 1]]

    def params(self) -> dict:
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
        cts = CTS.from_csr(self.n_cells + 1, len(self.inputs), self.indptr, self.succ, mat, names,
                           initial=np.arange(self.n_cells), name=self.name, check=False)
        cts.meta.update({"abstraction": self.key, "outside": self.outside})
        return cts

    def with_regions(self, regions: Mapping[str, Region]) -> "Abstraction":
        """The same transitions with other regions (for instance after sensing)."""
        return Abstraction(self.model, self.grid, self.inputs, self.disturbance, self.measurement_error,
                           self.indptr, self.succ, dict(regions), self.label_tolerance, self.name, dict(self.info))

    def quantize(self, points: np.ndarray) -> np.ndarray:
        """Cell of each point; the outside state for points outside the grid."""
        c = self.grid.locate(points)
        c[c < 0] = self.outside
        return c

    def summary(self) -> dict:
        """Sizes and parameters as a JSON-ready record."""
        deg = np.diff(self.indptr[: self.n_cells * len(self.inputs) + 1])
        return {
            "name": self.name,
            "model": self.model.spec(),
            "cells": self.n_cells,
            "states": self.n_cells + 1,
            "grid_shape": list(self.grid.shape),
            "inputs": len(self.inputs),
            "transitions": self.n_transitions,
            "transitions_inside": int(self.n_transitions - int(np.count_nonzero(self.succ == self.outside))),
            "pairs_leaving": int(self.info.get("pairs_leaving", -1)),
            "max_successors": int(deg.max()) if len(deg) else 0,
            "regions": sorted(self.regions),
            "key": self.key,
            **({"build_seconds": round(self.info["build_seconds"], 4)} if "build_seconds" in self.info else {}),
        }

    # ------------------------------------------------------------ save/load
    def save(self, path: str | Path) -> Path:
        """Write ``path`` (``.npz``: the CSR arrays) and ``path`` with suffix
        ``.json`` (format tag, parameters, key, checksum, regions, sizes).
        Both are written through a temporary file and a rename."""
        from ..records import write_json_atomic

        path = Path(path).with_suffix(".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
        np.savez(tmp, indptr=self.indptr, succ=self.succ)
        os.replace(tmp, path)
        meta = {
            "format": FORMAT_TAG,
            "tltcheck": _version(),
            "key": self.key,
            "params": self.params(),
            "checksum": _checksum(self.indptr, self.succ),
            "name": self.name,
            "regions": {r: reg.spec() for r, reg in sorted(self.regions.items())},
            "label_tolerance": self.label_tolerance,
            "summary": {"cells": self.n_cells, "inputs": len(self.inputs), "transitions": self.n_transitions},
            "info": self.info,
        }
        write_json_atomic(path.with_suffix(".json"), meta)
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
        except (OSError, json.JSONDecodeError) as exc:
            raise ScenarioError(f"{mpath}: cannot read abstraction metadata: {exc}") from None
        if not isinstance(meta, dict) or meta.get("format") != FORMAT_TAG:
            raise ScenarioError(f"{mpath}: field 'format': expected {FORMAT_TAG!r}")
        params = meta.get("params", {})
        if params_key(params) != meta.get("key"):
            raise ScenarioError(f"{mpath}: field 'key' does not match the parameters")
        if expect_key is not None and meta["key"] != expect_key:
            raise ScenarioError(f"{mpath}: abstraction key {meta['key'][:12]} differs from the expected {expect_key[:12]}")
        try:
            with np.load(path) as z:
                indptr, succ = z["indptr"], z["succ"]
        except (OSError, KeyError, ValueError) as exc:
            raise ScenarioError(f"{path}: cannot read abstraction arrays: {exc}") from None
        if verify and _checksum(indptr, succ) != meta.get("checksum"):
            raise ScenarioError(f"{path}: the arrays do not match the checksum in {mpath.name}")
        model = get_model(params["model"]["name"], **params["model"]["params"])
        grid = Grid.from_spec(params["grid"])
        inputs = InputSet(np.asarray(params["inputs"], dtype=np.float64))
        dist = params["disturbance"]
        dist = None if not np.any(dist) else (np.asarray(dist[0]), np.asarray(dist[1]))
        regions = {r: _region_from_spec(s) for r, s in meta.get("regions", {}).items()}
        ab = cls(model, grid, inputs, dist, np.asarray(params["measurement_error"]), indptr, succ, regions,
                 float(meta.get("label_tolerance", 1e-10)), meta.get("name", "abstraction"), dict(meta.get("info", {})))
        if ab.key != meta["key"]:  # the rebuilt objects must describe the same transitions
            raise ScenarioError(f"{mpath}: parameters do not round-trip (key mismatch)")
        return ab


def _region_from_spec(spec: Mapping[str, Any]) -> Region:
    if "boxes" in spec:
        return Region.boxes(spec["boxes"], spec.get("dims"))
    return Region.polytopes(spec["polytopes"], spec.get("dims"))


def _checksum(indptr: np.ndarray, succ: np.ndarray) -> str:
    h = hashlib.sha256()
    h.update(str(indptr.dtype).encode() + str(succ.dtype).encode())
    h.update(np.ascontiguousarray(indptr).view(np.uint8))
    h.update(np.ascontiguousarray(succ).view(np.uint8))
    return h.hexdigest()


def _version() -> str:
    from .. import __version__

    return __version__


def cached_transitions(model: Model, grid: Grid, inputs: InputSet, disturbance=None,
                       measurement_error: Any = "scots", regions: Mapping[str, Region] | None = None,
                       label_tolerance: float = 1e-10, name: str = "abstraction",
                       directory: str | Path | None = None, use_cache: bool = True,
                       progress: bool | None = None) -> tuple[Abstraction, bool]:
    """Load the abstraction with these parameters from the cache, or build
    and store it. Returns ``(abstraction, loaded_from_cache)``.

    The cache is keyed by the content hash of the transition parameters
    only; regions are recomputed on every load (they are cheap), so changing
    a label never rebuilds the transitions.
    """
    key = params_key(transition_params(model, grid, inputs, disturbance, measurement_error))
    directory = Path(directory) if directory is not None else cache_dir()
    path = directory / f"{key[:24]}.npz"
    if use_cache and path.exists() and path.with_suffix(".json").exists():
        try:
            ab = Abstraction.load(path, expect_key=key)
        except ScenarioError:
            ab = None  # a corrupt or foreign entry: rebuild and overwrite it
        if ab is not None:
            ab = ab.with_regions(regions or {})
            ab.label_tolerance = float(label_tolerance)
            ab.name = name
            return ab, True
    ab = Abstraction.build(model, grid, inputs, disturbance, measurement_error, regions, label_tolerance,
                           name, progress=progress)
    if use_cache:
        ab.save(path)
    return ab, False
