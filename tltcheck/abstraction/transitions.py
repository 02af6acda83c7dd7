"""The abstract transition relation of a grid abstraction (docs/semantics.md §7).

The pipeline: a :class:`~tltcheck.abstraction.grid.Grid` of cells over a box
working space, a finite :class:`~tltcheck.abstraction.grid.InputSet`, a
disturbance box, and a :class:`~tltcheck.abstraction.dynamics.Model` give
:func:`build_transitions`, the CSR relation ``Post(cell, u)``:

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

The model is evaluated in chunks of pairs, so temporaries stay bounded
whatever the grid; a model that is translation invariant along some
dimensions is evaluated once per class of cells (see :class:`_Imager`).

Every ``Post(cell, u)`` is the set of cells of one index box (plus the
outside state): :func:`build_boxes` keeps exactly that, a few bytes a pair,
as a :class:`~tltcheck.abstraction.relation.GridRelation`, which derives
what the solvers read (counts, predecessor index, pull counts, the forward
lists on demand). :func:`build_transitions` returns the forward CSR, byte
for byte the lists the fill pass wrote when they were the stored form.

This module also re-exports the names that used to live here
(:class:`Grid`, :class:`Region`, :class:`~tltcheck.abstraction.store.Abstraction`, ...).

Examples
--------
>>> from tltcheck.abstraction.dynamics import get_model
>>> grid = Grid.from_bounds([0.0], [4.0], [1.0])
>>> indptr, succ, info = build_transitions(get_model("single_integrator", dim=1), grid,
...     InputSet(np.array([[1.0]])), disturbance=([-0.25], [0.25]), measurement_error=0.0)
>>> succ[indptr[0]:indptr[1]].tolist(), succ[indptr[3]:indptr[4]].tolist()   # [3,4] can leave: outside = 4
([0, 1, 2], [3, 4])
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from .dynamics import Model
from .grid import Grid, InputSet, scots_points
from .regions import Region, polarize, region_props
from .relation import CHUNK_TRANSITIONS, BoxFactors, GridRelation, box_dtype
from ..errors import InvalidArgument

__all__ = [
    "Grid",
    "InputSet",
    "Region",
    "Abstraction",
    "build_transitions",
    "build_boxes",
    "GridRelation",
    "polarize",
    "region_props",
    "cache_dir",
    "cached_transitions",
    "scots_points",
    "FORMAT_TAG",
]

_STORE_NAMES = {"Abstraction", "cache_dir", "cached_transitions", "FORMAT_TAG", "transition_params", "params_key"}


def __getattr__(name: str):
    # the Abstraction lives in .store, which imports this module: resolve lazily
    if name in _STORE_NAMES:
        from . import store

        return getattr(store, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
    as a displacement of the cell's faces, and shifted per pair. A model
    with no invariant dimension (or too many classes) is evaluated directly,
    chunk by chunk, as :meth:`images` is called.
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
        # without an invariant dimension every class is one cell: a table would only
        # evaluate every pair at once (unbounded temporaries), so go chunk by chunk
        if len(self.inv) and n_classes * m <= table_limit:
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
        cells = pairs // m
        u = pairs - cells * m
        if self.table is None:
            _, _, a, b = self._direct(self.grid.multi_index(cells), u)
            return a, b
        # what depends on the cell only (class, faces) is computed once per cell of
        # the chunk's span and gathered per pair: the same numbers, m times fewer ops
        c0 = int(cells.min()) if len(cells) else 0
        span = int(cells.max()) - c0 + 1 if len(cells) else 0
        if span <= len(pairs):
            idx = self.grid.multi_index(np.arange(c0, c0 + span, dtype=np.int64))
            at = cells - c0
        else:  # scattered pairs: per pair
            idx = self.grid.multi_index(cells)
            at = np.arange(len(pairs))
        cls = np.ravel_multi_index(tuple(idx[:, self.var].T), self.var_shape) if len(self.var) else np.zeros(len(idx), np.int64)
        row = cls[at] * m + u
        a = self.table[0][row]
        b = self.table[1][row]
        g = self.grid
        for k in self.inv:
            f = g.faces[k]
            ik = idx[:, k]
            a[:, k] += f[ik][at]
            b[:, k] += f[ik + 1][at]
        return a, b


def _boxes_into(imager: _Imager, pairs: np.ndarray, first_out: np.ndarray, sizes_out: np.ndarray,
                leaves_out: np.ndarray) -> None:
    """The index boxes of ``pairs`` (a range), written into the given rows.

    Per dimension, the cells whose closed box meets ``[a, b]`` are
    ``first = #{faces f[1:] < a}`` to ``#{faces f[:-1] <= b} - 1`` (what
    :meth:`Grid.index_range <tltcheck.abstraction.grid.Grid.index_range>`
    computes; both counts lie in ``0..shape``, so no clipping is needed),
    and the box leaves when ``a < f[0]`` or ``b > f[-1]``. Column by column,
    straight into the small-int storage: no pair-by-dimension int64 temporary.
    """
    a, b = imager.images(pairs)
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        bad = int(pairs[~(np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1))][0])
        m = len(imager.inputs)
        raise InvalidArgument(f"the model's image bound is not finite for cell {bad // m}, input {bad % m}; "
                              "it cannot be over-approximated there")
    leaves_out[:] = False
    a, b = a.T.copy(), b.T.copy()  # contiguous columns: what searchsorted and the comparisons read fastest
    for k, f in enumerate(imager.grid.faces):
        lo, hi = a[k], b[k]
        first = np.searchsorted(f[1:], lo, side="left")
        end = np.searchsorted(f[:-1], hi, side="right")  # one past the last cell met
        leaves_out |= lo < f[0]
        leaves_out |= hi > f[-1]
        first_out[:, k] = first
        end -= first
        np.maximum(end, 0, out=end)
        sizes_out[:, k] = end


def _factor_tables(imager: _Imager) -> BoxFactors | None:
    """The boxes of every pair as per-class tables (:class:`~tltcheck.abstraction.relation.BoxFactors`),
    from the imager's table, or None when it has none or a bound is not finite (then the
    per-pair fill reports the pair).

    Along an invariant dimension ``k`` the pair's bound is the table's displacement plus
    the faces of its cell's index ``x_k``: computed here for every ``(row, x_k)`` with the
    very additions :meth:`_Imager.images` makes for each pair, then cut by the faces as
    :func:`_boxes_into` cuts it. Each pair's box is a product of these intervals, so the
    tables give, pair for pair, the boxes of the per-pair fill."""
    if imager.table is None:
        return None
    disp_lo, disp_hi = imager.table
    if not (np.isfinite(disp_lo).all() and np.isfinite(disp_hi).all()):
        return None
    g = imager.grid
    inv = set(int(k) for k in imager.inv)
    dt = box_dtype(g.shape)
    firsts, sizes, leaves = [], [], []
    for k, f in enumerate(g.faces):
        if k in inv:
            lo = disp_lo[:, k][:, None] + f[None, :-1]
            hi = disp_hi[:, k][:, None] + f[None, 1:]
        else:
            lo, hi = disp_lo[:, k].copy(), disp_hi[:, k].copy()
        if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            return None
        first = np.searchsorted(f[1:], lo, side="left")
        end = np.searchsorted(f[:-1], hi, side="right")
        end -= first
        np.maximum(end, 0, out=end)
        firsts.append(first.astype(dt))
        sizes.append(end.astype(dt))
        leaves.append((lo < f[0]) | (hi > f[-1]))
    return BoxFactors(g.shape, len(imager.inputs), sorted(inv), firsts, sizes, leaves)


def _progress(total: int, desc: str, enabled: bool | None):
    if enabled is None:
        enabled = total >= 1_000_000
    # tqdm shows no bar off a terminal: then it is not even imported (0.1 s of start-up)
    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="pair", unit_scale=True, leave=False, disable=None)  # no bar off a terminal


def build_boxes(model: Model, grid: Grid, inputs: InputSet, disturbance=None,
                measurement_error: Any = "scots", chunk_pairs: int = 1 << 18,
                progress: bool | None = None, symmetry: bool = True, factored: bool = True
                ) -> tuple[GridRelation, dict]:
    """The relation of the abstraction as index boxes (the fill pass).

    One pass over the (cell, input) pairs in chunks evaluates the model and
    keeps each pair's index box (first index and size per dimension,
    :func:`~tltcheck.abstraction.relation.box_dtype`: 1 byte each on grids
    under 256 cells a side) and whether its image may leave the working
    space. Everything the solvers read (successor counts, the predecessor
    lists, the forward CSR when asked for) is derived from them by
    :class:`~tltcheck.abstraction.relation.GridRelation`.

    Parameters
    ----------
    model, grid, inputs, disturbance, measurement_error, progress
        As :func:`build_transitions`.
    chunk_pairs : int
        Pairs given to the model at once.
    symmetry : bool
        Use the model's translation invariance (one evaluation per class and
        input, shifted per pair); ``False`` evaluates the model for every
        pair, as a tool without the symmetry does (for comparisons).
    factored : bool
        With the symmetry, store the relation as its per-class tables
        (:class:`~tltcheck.abstraction.relation.BoxFactors`: a few hundred KiB
        for SCOTS's vehicle, whatever the grid's extent along the invariant
        dimensions) instead of a box per pair; ``False`` keeps a box per pair
        (the same boxes). A model without the symmetry is stored per pair.

    Returns
    -------
    relation : GridRelation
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
    imager = _Imager(model, grid, inputs, w_lo, w_hi, z, **({} if symmetry else {"table_limit": 0}))
    factors = _factor_tables(imager) if factored else None
    if factors is not None:
        rel = GridRelation(grid.shape, m, factors=factors)
        return rel, {"pairs_leaving": rel.n_leaving, "model_evaluations": int(imager.n_model_rows)}
    bar = _progress(n_pairs, "abstraction", progress)
    idtype = box_dtype(grid.shape)
    box_first = np.empty((n_pairs, d), dtype=idtype)
    box_sizes = np.empty((n_pairs, d), dtype=idtype)
    box_leaves = np.empty(n_pairs, dtype=bool)
    from .parallel import run_blocks, threads

    def fill(s: int, e: int) -> None:
        # a chunk's rows are its own, computed as one thread computes them:
        # the boxes do not depend on the number of threads
        _boxes_into(imager, np.arange(s, e, dtype=np.int64), box_first[s:e], box_sizes[s:e], box_leaves[s:e])
        if bar is not None:
            bar.update(e - s)

    chunks = [(s, min(n_pairs, s + chunk_pairs)) for s in range(0, n_pairs, chunk_pairs)]
    n_threads = threads() if getattr(model, "thread_safe", False) else 1
    # the chunks in rounds of one per thread, so that the bar moves and a failing
    # chunk (a non-finite image) is reported before the later ones are computed
    for r in range(0, len(chunks), max(1, n_threads) * 4):
        run_blocks(fill, chunks[r:r + max(1, n_threads) * 4], n_threads)
    if imager.table is None:
        imager.n_model_rows = n_pairs  # every pair evaluated once (counted here: the chunks run on threads)
    if bar is not None:
        bar.close()
    rel = GridRelation(grid.shape, m, box_first, box_sizes, box_leaves)
    return rel, {"pairs_leaving": int(np.count_nonzero(box_leaves)), "model_evaluations": int(imager.n_model_rows)}


def build_transitions(model: Model, grid: Grid, inputs: InputSet, disturbance=None,
                      measurement_error: Any = "scots", chunk_pairs: int = 1 << 18,
                      chunk_transitions: int = CHUNK_TRANSITIONS, progress: bool | None = None,
                      ) -> tuple[np.ndarray, np.ndarray, dict]:
    """The forward CSR relation of the abstraction: :func:`build_boxes`,
    then :meth:`GridRelation.forward <tltcheck.abstraction.relation.GridRelation.forward>`.

    Every grid cell whose closed box meets the pair's image box is a
    successor, in increasing order (C-order enumeration of an index box), and
    the outside state, ``grid.n_cells``, comes last when the image may leave.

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
        Pairs per chunk of the model pass; transitions per chunk of the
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
    rel, info = build_boxes(model, grid, inputs, disturbance, measurement_error, chunk_pairs, progress)
    indptr, succ = rel.forward(chunk_transitions=chunk_transitions, chunk_pairs=chunk_pairs)
    return indptr, succ, info
