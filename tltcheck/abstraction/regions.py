"""Regions of the working space and the polarised reading of formulas over them (docs/semantics.md §7).

Each region ``r`` gives two propositions: ``r_in`` (the cell lies inside
``r``) and ``r_out`` (the closed cell meets ``r``, with a tolerance in the
conservative direction). :func:`polarize` rewrites a formula over region
names so that a positive literal reads ``r_in`` and a negated one ``!r_out``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .grid import Grid
from ..errors import InvalidArgument

__all__ = ["Region", "region_props", "polarize", "region_from_spec"]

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


def region_from_spec(spec: Mapping[str, Any]) -> Region:
    if "boxes" in spec:
        return Region.boxes(spec["boxes"], spec.get("dims"))
    return Region.polytopes(spec["polytopes"], spec.get("dims"))
