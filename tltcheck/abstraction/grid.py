"""Uniform grids of cells and finite input sets (docs/semantics.md §7).

:class:`Grid` places cells at the multiples of ``η`` (``align="scots"``, the
rule of SCOTS v0.2's uniform grid, reproduced exactly) or tiles a box
(``align="tile"``); :class:`InputSet` is a finite sample of inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import InvalidArgument

__all__ = ["Grid", "InputSet", "scots_points"]

# ====================================================================== grids
def _llround(v: float) -> int:
    """C's ``llround``: halves away from zero (Python's ``round`` goes to even)."""
    return int(math.copysign(math.floor(abs(v) + 0.5), v))


def scots_points(lower: float, upper: float, eta: float) -> tuple[int, int]:
    """The grid points of SCOTS v0.2's uniform grid on ``[lower, upper]``:
    ``(first, count)`` such that the points are ``(first + i)·eta`` for
    ``i < count``.

    The points are the multiples of ``eta`` inside the interval, found by
    rounding ``|bound|/eta`` shifted by almost half a cell towards the
    inside (by ``0.5 - eta/1e10``, exactly SCOTS's arithmetic). Like SCOTS,
    a *positive* lower bound (or a negative upper bound) that is itself a
    multiple of ``eta`` is dropped when the division rounds up, and a bound
    of zero is kept.

    Examples
    --------
    >>> scots_points(-3.5, 3.5, 0.2), scots_points(0.0, 10.0, 0.2)
    ((-17, 35), (0, 51))
    >>> scots_points(1.15, 1.55, 2 / 4e3), scots_points(5.45, 5.85, 2 / 4e3)   # SCOTS's dcdc: 800 x 799
    ((2301, 800), (10901, 799))
    """
    delta = eta / 1e10
    sign_l = (lower > 0) - (lower < 0)
    sign_u = (upper > 0) - (upper < 0)
    no_l = _llround(abs(lower) / eta + sign_l * (0.5 - delta))
    no_u = _llround(abs(upper) / eta - sign_u * (0.5 - delta))
    return sign_l * no_l, sign_u * no_u - sign_l * no_l + 1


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
    ``align="scots"`` reproduces SCOTS v0.2's uniform grid: cell centres at
    the multiples ``n·η`` that lie inside ``[lower, upper]``
    (:func:`scots_points`), each cell ``η`` wide, so the cells cover
    ``[lower, upper]`` up to less than ``η/2`` at either end.

    Examples
    --------
    >>> g = Grid.from_bounds([0, 0, -3.5], [10, 10, 3.5], [0.2, 0.2, 0.2], align="scots")
    >>> g.shape, g.n_cells, round(float(g.faces[2][0]), 12)
    ((51, 51, 35), 91035, -3.5)
    >>> g.locate(np.array([[9.45, 0.05, 0.0], [11.0, 0.0, 0.0]])).tolist()
    [83912, -1]
    """

    faces: tuple[np.ndarray, ...]
    eta: np.ndarray
    align: str = "tile"
    requested: tuple[tuple[float, ...], tuple[float, ...]] | None = None

    @classmethod
    def from_bounds(cls, lower: Sequence[float], upper: Sequence[float], eta: Sequence[float] | float,
                    align: str = "tile") -> "Grid":
        """The grid of cells ``eta`` wide over ``[lower, upper]``; ``align`` is ``tile`` or
        ``scots`` (the class's description)."""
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
        from ..limits import check_size

        faces = []
        cells = 1
        for k in range(d):
            if align == "scots":
                nl, n = scots_points(float(lower[k]), float(upper[k]), float(eta[k]))
                if n < 1:
                    raise InvalidArgument(f"dimension {k}: no multiple of eta = {eta[k]!r} lies in "
                                          f"[{lower[k]!r}, {upper[k]!r}] (SCOTS's grid rule)")
                base = nl - 0.5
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
        """The number of dimensions."""
        return len(self.faces)


    def __repr__(self) -> str:
        box = " x ".join(f"[{f[0]:g}, {f[-1]:g}]" for f in self.faces)
        return f"Grid({'x'.join(map(str, self.shape))} cells over {box})"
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
        """Upper corner of the covered box."""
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
        """The centres of ``cells`` (one row per cell).

        >>> Grid.from_bounds([0, 0], [2, 2], 1).centers([0, 3]).tolist()
        [[0.5, 0.5], [1.5, 1.5]]
        """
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
        """The grid of a scenario's ``[states]`` table (``lower``, ``upper``, ``eta``, ``align``)."""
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
        the box is a multiple of η). ``align="scots"``: the multiples ``n·η``
        inside the box, by SCOTS v0.2's rule (:func:`scots_points`).
        """
        lower = np.asarray(lower, dtype=np.float64).ravel()
        upper = np.asarray(upper, dtype=np.float64).ravel()
        eta = np.broadcast_to(np.asarray(eta, dtype=np.float64), lower.shape)
        if upper.shape != lower.shape or np.any(eta <= 0) or np.any(upper < lower):
            raise InvalidArgument("input grid: lower, upper, eta must match, eta > 0, upper >= lower")
        axes = []
        for lo, hi, e in zip(lower, upper, eta):
            if align == "scots":
                nl, n = scots_points(float(lo), float(hi), float(e))
                if n < 1:
                    raise InvalidArgument(f"input grid: no multiple of eta = {e!r} lies in [{lo!r}, {hi!r}]")
                axes.append(np.arange(nl, nl + n) * e)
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
        """The input dimension."""
        return self.points.shape[1]

    def __repr__(self) -> str:
        lo, hi = self.points.min(axis=0), self.points.max(axis=0)
        box = " x ".join(f"[{a:g}, {b:g}]" for a, b in zip(lo, hi))
        return f"InputSet({len(self.points)} inputs in {box})"
