"""The relation of a grid abstraction stored as index boxes (docs/semantics.md §7).

``Post(cell, u)`` of a grid abstraction is always the set of cells of one
index box (its first index and size per dimension), plus the explicit
outside state when the image may leave the working space. A
:class:`GridRelation` keeps exactly that, a few bytes per (cell, input)
pair, and derives from it what the solvers read:

- :attr:`GridRelation.post_len`: the number of successors of every pair
  (box volume, plus one if the pair may leave);
- :meth:`GridRelation.push_reverse`: the predecessor CSR the fixpoints push
  over, written directly from the boxes (an in-degree count by a
  ``dim``-dimensional difference array, then the entries placed chunk by
  chunk in increasing pair order, so each cell's list is increasing). Pairs
  that may leave are listed only under the outside state: they can never
  satisfy ``Post ⊆ Y`` unless the outside state is in ``Y``
  (:attr:`tltcheck.system.CTS.push_reverse` says when that suffices);
- :meth:`GridRelation.reverse`: the full predecessor CSR (every pair under
  every successor), by the same kernel, only when a consumer asks for it;
- :meth:`GridRelation.hits_per_pair`: for a state set, how many successors
  of each pair lie in it, by inclusion–exclusion on the set's summed-area
  table (``2**dim`` lookups a pair, no transition is enumerated);
- :meth:`GridRelation.forward`: the forward CSR ``(indptr, succ)`` of
  :class:`~tltcheck.system.CTS`, materialised only when a consumer reads
  ``CTS.succ`` or ``CTS.indptr`` (it is byte for byte what the fill pass
  wrote before boxes were kept).

The boxes are stored one of two ways. Per pair (``first``, ``sizes``,
``leaves``: a few bytes a pair), whatever the model. Or, for a model that is
translation invariant along some dimensions, per class
(:class:`BoxFactors`): a box is a product of one interval per dimension, and
each interval depends only on the pair's class and input and, along an
invariant dimension, on the cell's own coordinate there, so a table per
dimension holds every box exactly (the cells at the grid's boundary are the
table's entries of their own coordinate). Every kernel reads the boxes a
chunk of pairs at a time (:meth:`GridRelation._rows`), so both ways give the
same arrays; on the factored relation the fixpoints may also generate the
predecessor lists from the tables (:meth:`GridRelation.predecessors_of`)
instead of storing the 4-byte-an-entry index
(:meth:`GridRelation.generates_predecessors` says when).

The states are the cells ``0..n_cells-1`` (C order, the last dimension
fastest) and the outside state ``n_cells``, which has no successors; pairs
are ``x * n_inputs + u``. Every array of this module is bounded by the pairs
or the states, except the results themselves (``succ``, the reverse lists);
temporaries are chunked.

Examples
--------
>>> rel = GridRelation((4,), 1, first=np.array([[0], [0], [1], [3]]), sizes=np.array([[2], [3], [3], [1]]),
...                    leaves=np.array([False, False, False, True]))
>>> rel.post(1).tolist(), rel.post(3).tolist(), rel.post_len.tolist()   # the outside state is 4
([0, 1, 2], [3, 4], [2, 3, 3, 2, 0])
>>> rindptr, rpair = rel.push_reverse()
>>> [rpair[rindptr[y]:rindptr[y + 1]].tolist() for y in range(5)]   # pair 3 may leave: only under 4
[[0, 1], [0, 1, 2], [1, 2], [2], [3]]
>>> rindptr, rpair = rel.reverse()
>>> rpair[rindptr[3]:rindptr[4]].tolist()
[2, 3]
>>> rel.hits_per_pair(np.array([False, True, True, False, True])).tolist()
[1, 2, 2, 1, 0]
"""

from __future__ import annotations

import time
from functools import cached_property
from typing import Sequence

import numpy as np

__all__ = ["GridRelation", "BoxFactors", "box_dtype", "CHUNK_TRANSITIONS"]

#: Default bound on the transitions materialised at once by the kernels (their
#: temporaries are a few arrays of this length).
CHUNK_TRANSITIONS = 1 << 21

#: Pairs read at once by the kernels that go over every pair.
CHUNK_PAIRS = 1 << 18


def box_dtype(shape: Sequence[int]) -> type:
    """The smallest unsigned type holding every first index and size (``0..shape[k]``).

    >>> box_dtype((51, 51, 35)), box_dtype((800, 799))
    (<class 'numpy.uint8'>, <class 'numpy.uint16'>)
    """
    top = max(shape) if len(shape) else 0
    return np.uint8 if top < 2**8 else np.uint16 if top < 2**16 else np.uint32


def _strides(shape: Sequence[int]) -> np.ndarray:
    s = np.ones(len(shape), dtype=np.int64)
    for k in range(len(shape) - 2, -1, -1):
        s[k] = s[k + 1] * shape[k + 1]
    return s


def _shape_groups(sizes: np.ndarray):
    """Groups of rows of ``sizes`` (int64, non-empty boxes) with the same shape:
    yields ``(rows, shape)``; a few groups per chunk on a regular grid."""
    if not len(sizes):
        return
    key = sizes[:, 0].astype(np.int64)
    for k in range(1, sizes.shape[1]):
        key *= int(sizes[:, k].max()) + 1
        key += sizes[:, k]
    # few distinct shapes: a 16-bit key sorts by radix (numpy's stable sort for 16 bits)
    order = np.argsort(key.astype(np.uint16), kind="stable") if int(key.max()) < 2**16 else np.argsort(key)
    ks = key[order]
    starts = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
    for g0, g1 in zip(starts, np.r_[starts[1:], len(ks)]):
        sel = order[g0:g1]
        yield sel, sizes[sel[0]]


def _offsets(shape: np.ndarray, strides: np.ndarray, dtype) -> np.ndarray:
    """Flat offsets of the cells of a box of ``shape`` from its first cell, in C order (increasing)."""
    offs = np.zeros(1, dtype=dtype)
    for k in range(len(shape)):  # C order: the last dimension fastest
        offs = (offs[:, None] + (np.arange(shape[k], dtype=dtype) * dtype(strides[k]))[None, :]).ravel()
    return offs


def _prod_cols(a: np.ndarray) -> np.ndarray:
    """Row products of a 2-d array, column by column (numpy's reductions along a
    short last axis are slow)."""
    out = a[:, 0].copy()
    for k in range(1, a.shape[1]):
        out *= a[:, k]
    return out


def _dot_cols(a: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``a @ w`` for an int array ``a`` (rows) and weights ``w``, column by column."""
    out = a[:, 0] * w[0]
    for k in range(1, a.shape[1]):
        out += a[:, k] * w[k]
    return out


def _corner_indices(f: np.ndarray, sz: np.ndarray, ext: tuple[int, ...], upper_sign: bool):
    """For boxes ``[f, f + sz)`` (rows of small ints), the flat index in the
    table of shape ``ext`` (the grid's shape + 1) of each of the ``2**dim`` corners, with the corner's
    sign: yields ``(indices, negative)``. ``upper_sign``: negative when the
    corner takes an odd number of upper faces (a difference array); else when
    it takes an odd number of lower faces (a summed-area query)."""
    d = f.shape[1]
    ext_strides = _strides(ext)
    dt = np.int32 if int(np.prod(ext)) < 2**31 else np.int64  # f + sz <= shape: every index is below prod(ext)
    lo, hi = [], []
    for k in range(d):  # column by column: numpy's reductions along a short last axis are slow
        fk = f[:, k].astype(dt)
        lo.append(fk * dt(ext_strides[k]))
        fk += sz[:, k]
        fk *= dt(ext_strides[k])
        hi.append(fk)
    # depth-first over the dimensions: 2 + 4 + ... + 2^d additions in all
    stack = [(None, 0, 0)]
    while stack:
        acc, k, uppers = stack.pop()
        if k == d:
            odd = (uppers if upper_sign else d - uppers) % 2 == 1
            yield acc, odd
            continue
        stack.append((hi[k] if acc is None else acc + hi[k], k + 1, uppers + 1))
        stack.append((lo[k] if acc is None else acc + lo[k], k + 1, uppers))


def _expand(starts: np.ndarray, lens: np.ndarray) -> np.ndarray:
    """The positions ``starts[i], ..., starts[i] + lens[i] - 1`` for every ``i``, concatenated."""
    total = int(lens.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    ends = np.cumsum(lens)
    pos = np.repeat(starts.astype(np.int64) - (ends - lens), lens)
    pos += np.arange(total, dtype=np.int64)
    return pos


def _csr(keys: np.ndarray, values: np.ndarray, n_keys: int, dtype) -> tuple[np.ndarray, np.ndarray]:
    """``(ptr, vals)``: ``values`` grouped by ``keys`` (``0..n_keys-1``), in their order within a key."""
    order = np.argsort(keys, kind="stable")
    ptr = np.zeros(n_keys + 1, dtype=np.int64)
    np.cumsum(np.bincount(keys, minlength=n_keys), out=ptr[1:])
    return ptr, values[order].astype(dtype)


class BoxFactors:
    """The boxes of a relation that is translation invariant along some dimensions,
    stored per class: the symmetry kept in the relation, not only in the fill pass.

    A pair ``(x, u)`` belongs to the row ``r = class(x) * n_inputs + u``, ``class(x)``
    the C-order index of ``x``'s coordinates along the *variant* dimensions (all of
    them when none is invariant: one class). Its box is a product of one interval
    per dimension, and each interval depends on the row and, along an invariant
    dimension ``k``, on ``x_k`` alone (the image bound shifted by the cell's faces,
    then cut by the grid's faces: :func:`~tltcheck.abstraction.transitions.build_boxes`).
    So per dimension ``k`` the table of first index, size and leave flag has shape
    ``(rows, shape[k])`` along an invariant dimension, ``(rows,)`` along a variant
    one; a pair's box is one gather a dimension, and it may leave when it does
    along some dimension. The cells next to the grid's boundary, where the cut
    clips the interval or raises the flag, are the entries of their own ``x_k``:
    nothing is approximated, each box is the one the per-pair fill computes.

    Parameters
    ----------
    shape : sequence of int
    n_inputs : int
    invariant : sequence of int
        The invariant dimensions.
    first, sizes, leaves : list of ndarray
        Per dimension, the tables above.

    Examples
    --------
    >>> f = BoxFactors((4,), 1, [0], [np.array([[0, 0, 1, 3]])], [np.array([[2, 3, 3, 1]])],
    ...                [np.array([[False, False, False, True]])])
    >>> first, sizes, leaves = f.boxes(np.arange(4))
    >>> first.ravel().tolist(), sizes.ravel().tolist(), leaves.tolist()
    ([0, 0, 1, 3], [2, 3, 3, 1], [False, False, False, True])
    """

    def __init__(self, shape: Sequence[int], n_inputs: int, invariant: Sequence[int], first: list, sizes: list,
                 leaves: list):
        self.shape = tuple(int(v) for v in shape)
        self.dim = len(self.shape)
        self.n_inputs = int(n_inputs)
        self.invariant = tuple(sorted(int(k) for k in invariant))
        self.variant = tuple(k for k in range(self.dim) if k not in self.invariant)
        self.var_shape = tuple(self.shape[k] for k in self.variant)
        self.n_classes = int(np.prod(self.var_shape)) if self.variant else 1
        self.n_rows = self.n_classes * self.n_inputs
        self.strides = _strides(self.shape)
        self.var_strides = _strides(self.var_shape)
        dt = box_dtype(self.shape)
        self.first, self.sizes, self.leaves = [], [], []
        for k in range(self.dim):
            want = (self.n_rows, self.shape[k]) if k in self.invariant else (self.n_rows,)
            f, sz, lv = (np.asarray(a[k]) for a in (first, sizes, leaves))
            if f.shape != want or sz.shape != want or lv.shape != want:
                raise ValueError(f"the factor tables of dimension {k} must have shape {want}")
            self.first.append(np.ascontiguousarray(f, dtype=dt))
            self.sizes.append(np.ascontiguousarray(sz, dtype=dt))
            self.leaves.append(np.ascontiguousarray(lv, dtype=bool))
        self._inverse: dict[bool, tuple] = {}

    def nbytes(self) -> int:
        total = sum(a.nbytes for t in (self.first, self.sizes, self.leaves) for a in t)
        for var_part, inv_parts in self._inverse.values():
            total += sum(a.nbytes for part in (var_part, *inv_parts) for a in part if a is not None)
        return total

    def _coords(self, pairs: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """The row of every pair and its cell's index per dimension."""
        m = self.n_inputs
        cells = pairs // m
        row = pairs - cells * m  # the input, then the class is added in
        idx = [(cells // self.strides[k]) % self.shape[k] for k in range(self.dim)]
        if self.variant:
            cls = idx[self.variant[0]] * self.var_strides[0]
            for j, k in enumerate(self.variant[1:], 1):
                cls += idx[k] * self.var_strides[j]
            row += cls * m
        return row, idx

    def boxes_range(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`boxes` of the pairs ``a..b-1``: the cells' coordinates computed once
        a cell (not once a pair), then one gather a dimension and table."""
        m = self.n_inputs
        if b <= a:
            return self.boxes(np.zeros(0, dtype=np.int64))
        c0, c1 = a // m, (b - 1) // m + 1
        cells = np.arange(c0, c1, dtype=np.int64)
        idx = [(cells // self.strides[k]) % self.shape[k] for k in range(self.dim)]
        cls = np.zeros(len(cells), dtype=np.int64)
        for j, k in enumerate(self.variant):
            cls += idx[k] * self.var_strides[j]
        cut = slice(a - c0 * m, b - c0 * m)
        row = (cls[:, None] * m + np.arange(m, dtype=np.int64)[None, :]).reshape(-1)[cut]
        dt = box_dtype(self.shape)
        first = np.empty((b - a, self.dim), dtype=dt)
        sizes = np.empty((b - a, self.dim), dtype=dt)
        leaves = np.zeros(b - a, dtype=bool)
        for k in range(self.dim):
            if k in self.invariant:
                at = row * self.shape[k]
                at += np.repeat(idx[k], m)[cut]
            else:
                at = row
            first[:, k] = np.take(self.first[k].reshape(-1), at)
            sizes[:, k] = np.take(self.sizes[k].reshape(-1), at)
            leaves |= np.take(self.leaves[k].reshape(-1), at)
        return first, sizes, leaves

    def boxes(self, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(first, sizes, leaves)`` of the given cell pairs (int64 pair indices)."""
        row, idx = self._coords(pairs)
        dt = box_dtype(self.shape)
        first = np.empty((len(pairs), self.dim), dtype=dt)
        sizes = np.empty((len(pairs), self.dim), dtype=dt)
        leaves = np.zeros(len(pairs), dtype=bool)
        for k in range(self.dim):
            at = row * self.shape[k] + idx[k] if k in self.invariant else row
            first[:, k] = self.first[k].reshape(-1)[at]
            sizes[:, k] = self.sizes[k].reshape(-1)[at]
            leaves |= self.leaves[k].reshape(-1)[at]
        return first, sizes, leaves

    # ------------------------------------------------------------ predecessors
    def inverse(self, with_leaving: bool) -> tuple:
        """The predecessor tables, per part of the box (built once per flag, kept):
        ``(vptr, vrow)``: for every variant coordinate tuple ``y`` (C order), the rows whose
        variant intervals all hold ``y``; and per invariant dimension ``k``, ``(ptr, xs)``:
        for every ``(row, y_k)`` (key ``row * shape[k] + y_k``), the ``x_k`` whose interval
        holds ``y_k``, increasing. Without ``with_leaving`` the entries of a leaving
        interval are left out (a pair that may leave is listed under the outside state
        only), and so are empty intervals always."""
        got = self._inverse.get(with_leaving)
        if got is not None:
            return got
        rows = np.arange(self.n_rows, dtype=np.int64)
        ok = np.ones(self.n_rows, dtype=bool)
        for k in self.variant:
            ok &= self.sizes[k] > 0
            if not with_leaving:
                ok &= ~self.leaves[k]
        # the variant part: each kept row under every cell of its variant box
        keys = np.zeros(int(ok.sum()), dtype=np.int64)
        vals = rows[ok]
        for j, k in enumerate(self.variant):
            f = self.first[k][vals].astype(np.int64)
            sz = self.sizes[k][vals].astype(np.int64)
            rep = np.repeat(np.arange(len(vals)), sz)
            inner = np.arange(len(rep), dtype=np.int64) - np.repeat(np.cumsum(sz) - sz, sz)
            keys = keys[rep] + (f[rep] + inner) * self.var_strides[j]
            vals = vals[rep]
        pair_dt = np.int32 if self.n_rows < 2**31 else np.int64
        var_part = _csr(keys, vals, self.n_classes, pair_dt)
        inv_parts = []
        for k in self.invariant:
            n = self.shape[k]
            sz = self.sizes[k].astype(np.int64)
            keep = sz > 0
            if not with_leaving:
                keep &= ~self.leaves[k]
            r, x = np.nonzero(keep)  # row-major: x increasing within a row
            f = self.first[k][r, x].astype(np.int64)
            lens = sz[r, x]
            rep = np.repeat(np.arange(len(r)), lens)
            inner = np.arange(len(rep), dtype=np.int64) - np.repeat(np.cumsum(lens) - lens, lens)
            key = r[rep] * n + f[rep] + inner
            ptr, xs = _csr(key, x[rep], self.n_rows * n, np.int32)
            # a translation's lists are runs of consecutive x_k (the interval's ends move with x_k):
            # then each is kept as its first x_k, and generated without reading xs
            same_key = np.ones(max(len(xs) - 1, 0), dtype=bool)
            same_key[ptr[1:-1][(ptr[1:-1] > 0) & (ptr[1:-1] < len(xs))] - 1] = False
            runs = bool(np.all(np.diff(xs.astype(np.int64))[same_key] == 1))
            x0 = xs[np.minimum(ptr[:-1], max(len(xs) - 1, 0))].astype(np.int64) if runs and len(xs) else None
            inv_parts.append((ptr, xs, x0 if runs else None))
        got = self._inverse[with_leaving] = (var_part, tuple(inv_parts))
        return got

    def predecessors(self, cells: np.ndarray, with_leaving: bool, with_item: bool = False):
        """The pairs with a successor in each of ``cells`` (cell indices; a cell's
        predecessors once per cell, so a pair appears as often as its box meets
        ``cells``), in no particular order, as int64: the predecessor lists, generated
        from the tables instead of read from a stored index. With ``with_item``, also the
        position in ``cells`` of the cell each entry is listed under: ``(pairs, items)``."""
        cells = np.asarray(cells, dtype=np.int64).reshape(-1)
        m = self.n_inputs
        idx = [(cells // self.strides[k]) % self.shape[k] for k in range(self.dim)]
        (vptr, vrow), inv_parts = self.inverse(with_leaving)
        yv = np.zeros(len(cells), dtype=np.int64)
        for j, k in enumerate(self.variant):
            yv += idx[k] * self.var_strides[j]
        lens = vptr[yv + 1] - vptr[yv]
        item = np.repeat(np.arange(len(cells), dtype=np.int64), lens)
        row = vrow[_expand(vptr[yv], lens)].astype(np.int64)
        del yv, lens
        # the source pair so far: its input and its cell's variant coordinates (its class's)
        pair = self.row_pair[row]
        last = len(self.invariant) - 1
        for i, (k, (ptr, xs, x0)) in enumerate(zip(self.invariant, inv_parts)):
            key = row * self.shape[k]
            key += idx[k][item]
            starts = ptr[key]
            lens = ptr[key + 1]
            lens -= starts
            step = np.int64(self.strides[k] * m)
            if x0 is not None:  # runs: entry j of item i is base_i + (x0_i + j - start_i) * step
                total = int(lens.sum())
                base = x0[key]
                base -= np.cumsum(lens) - lens
                base *= step
                base += pair
                del key, starts
                pair = np.arange(total, dtype=np.int64)
                pair *= step
                pair += np.repeat(base, lens)
                del base
                if i < last or with_item:
                    rep = np.repeat(np.arange(len(row), dtype=np.int64), lens)
                    item = item[rep]
                    if i < last:
                        row = row[rep]
                    del rep
                continue
            del key
            pos = _expand(starts, lens)
            rep = np.repeat(np.arange(len(row), dtype=np.int64), lens)
            del starts, lens
            pair = pair[rep]
            if i < last or with_item:
                item = item[rep]
            if i < last:
                row = row[rep]
            del rep
            shift = xs[pos].astype(np.int64)
            shift *= step
            pair += shift
            del pos, shift
        return (pair, item) if with_item else pair

    def counts(self) -> tuple[int, int]:
        """``(transitions, leaving pairs)`` of the whole relation, from the tables: a row's
        pairs are its class's cells times the invariant coordinates, and both the box volume
        and "leaves along no dimension" are products over the dimensions, so their sums over
        a row's pairs are products of per-dimension sums."""
        vol = np.ones(self.n_rows, dtype=np.int64)
        stays = np.ones(self.n_rows, dtype=np.int64)  # the row's pairs that leave along no dimension
        for k in range(self.dim):
            sz = self.sizes[k].astype(np.int64)
            if k in self.invariant:
                vol *= sz.sum(axis=1)
                stays *= np.count_nonzero(~self.leaves[k], axis=1)
            else:
                vol *= sz
                stays *= ~self.leaves[k]
        per_row = int(np.prod([self.shape[k] for k in self.invariant])) if self.invariant else 1
        leaving = self.n_rows * per_row - int(stays.sum())
        return int(vol.sum()) + leaving, leaving

    def clipped_subgrid(self, src_lo: np.ndarray, src_hi: np.ndarray, lo: np.ndarray, hi: np.ndarray
                        ) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]] | None:
        """The boxes of every pair of the sub-grid ``[src_lo, src_hi]`` (its cells in C
        order, each cell's inputs in order) clipped to the box ``[lo, hi]``, when every
        dimension is invariant (else ``None``): ``(ok, a, b)``, ``ok`` whether the clip is
        non-empty and per dimension its first and last index relative to ``lo``.

        With no variant dimension a pair's interval along ``k`` depends on its input and
        ``x_k`` only, so each dimension's clip is computed on its table's slice (inputs ×
        the sub-grid's side) and broadcast over the others: no per-pair gather, no
        per-pair division (what :meth:`GridRelation.pairs_hitting` reads, issue 26).

        Examples
        --------
        >>> f = BoxFactors((4,), 1, [0], [np.array([[0, 0, 1, 3]])], [np.array([[2, 3, 3, 1]])],
        ...                [np.array([[False, False, False, True]])])
        >>> ok, a, b = f.clipped_subgrid(np.array([0]), np.array([3]), np.array([2]), np.array([2]))
        >>> ok.tolist(), a[0][ok].tolist(), b[0][ok].tolist()
        ([False, True, True, False], [0, 0], [0, 0])
        """
        if self.variant:
            return None
        d, m = self.dim, self.n_inputs
        full = tuple(int(src_hi[k] - src_lo[k] + 1) for k in range(d)) + (m,)
        ok = np.ones(full, dtype=bool)
        a, b = [], []
        for k in range(d):
            cut = slice(int(src_lo[k]), int(src_hi[k]) + 1)
            f = self.first[k][:, cut].astype(np.int32).T  # (side, inputs)
            last = f + self.sizes[k][:, cut].astype(np.int32).T - 1  # an empty box: last < first
            ak = np.maximum(f, np.int32(lo[k])) - np.int32(lo[k])
            bk = np.minimum(last, np.int32(hi[k])) - np.int32(lo[k])
            view = [1] * d + [m]
            view[k] = full[k]
            ok &= (bk >= ak).reshape(view)
            a.append(np.broadcast_to(ak.reshape(view), full).reshape(-1))
            b.append(np.broadcast_to(bk.reshape(view), full).reshape(-1))
        return ok.reshape(-1), a, b

    @cached_property
    def row_pair(self) -> np.ndarray:
        """For every row, the pair of the class's cell with index 0 along the invariant
        dimensions (a row's pairs are it shifted along them)."""
        m = self.n_inputs
        rows = np.arange(self.n_rows, dtype=np.int64)
        cls = rows // m
        cell = np.zeros(self.n_rows, dtype=np.int64)
        for j, k in enumerate(self.variant):
            cell += (cls // self.var_strides[j]) % self.var_shape[j] * self.strides[k]
        return cell * m + rows % m

    def indegree(self, with_leaving: bool, max_classes: int = 1 << 12) -> np.ndarray | None:
        """Every cell's number of predecessor entries (:meth:`predecessors` of it alone),
        from the tables: per variant coordinate tuple, the sum over its rows of the product
        of the per-dimension counts (an ``einsum``). None when there are more than
        ``max_classes`` classes (a loop step a class would cost more than a pass over the pairs)."""
        if self.n_classes > max_classes:
            return None
        (vptr, vrow), inv_parts = self.inverse(with_leaving)
        counts = [np.diff(ptr).reshape(self.n_rows, self.shape[k]) for k, (ptr, _, _) in zip(self.invariant, inv_parts)]
        inv_shape = tuple(self.shape[k] for k in self.invariant)
        out = np.zeros((self.n_classes,) + inv_shape, dtype=np.int64)
        letters = "abcdefghijklmnopqrstuvwxy"[:len(self.invariant)]
        spec = ",".join("z" + c for c in letters) + "->" + letters
        for c in range(self.n_classes):
            rows = vrow[vptr[c]:vptr[c + 1]]
            if not len(rows):
                continue
            if not self.invariant:
                out[c] = len(rows)
            else:
                out[c] = np.einsum(spec, *[cnt[rows] for cnt in counts])
        # (class = variant coordinates, invariant coordinates) -> the grid's C order
        full = out.reshape(self.var_shape + inv_shape)
        order = list(self.variant) + list(self.invariant)
        return np.ascontiguousarray(np.transpose(full, np.argsort(order))).reshape(-1)


class GridRelation:
    """``Post`` of a grid abstraction as one index box per (cell, input) pair.

    Parameters
    ----------
    shape : sequence of int
        Cells per dimension; states are the cells (C order) and the outside state.
    n_inputs : int
    first, sizes : ndarray, shape (n_cells * n_inputs, dim)
        First index and size per dimension of each pair's index box (sizes
        may be 0: no inside successor); stored as :func:`box_dtype`.
    leaves : ndarray of bool, shape (n_cells * n_inputs,)
        The pair may leave the working space: the outside state is a successor.

    Attributes
    ----------
    shape, n_inputs, n_cells, n_states, n_pairs, outside
        ``n_pairs`` counts the outside state's pairs too (they are empty), as
        :class:`~tltcheck.system.CTS` does.
    """

    def __init__(self, shape: Sequence[int], n_inputs: int, first: np.ndarray | None = None,
                 sizes: np.ndarray | None = None, leaves: np.ndarray | None = None,
                 factors: "BoxFactors | None" = None):
        self.shape = tuple(int(v) for v in shape)
        self.dim = len(self.shape)
        self.n_inputs = int(n_inputs)
        self.n_cells = int(np.prod(self.shape)) if self.shape else 1
        self.n_states = self.n_cells + 1
        self.n_pairs = self.n_states * self.n_inputs
        self.outside = self.n_cells
        self.strides = _strides(self.shape)
        dt = box_dtype(self.shape)
        cell_pairs = self.n_cells * self.n_inputs
        #: the per-class tables (:class:`BoxFactors`) when the relation is stored that way
        self.factors = factors
        if factors is None:
            if first is None or sizes is None or leaves is None:
                raise ValueError("a GridRelation needs its boxes (first, sizes, leaves) or their factors")
            self._first = np.ascontiguousarray(first, dtype=dt).reshape(cell_pairs, self.dim)
            self._sizes = np.ascontiguousarray(sizes, dtype=dt).reshape(cell_pairs, self.dim)
            self._leaves = np.ascontiguousarray(leaves, dtype=bool).reshape(cell_pairs)
        else:
            if factors.shape != self.shape or factors.n_inputs != self.n_inputs:
                raise ValueError("the factors are of another grid or input set")
            self._first = self._sizes = self._leaves = None
        self._reverse: dict[bool, tuple[np.ndarray, np.ndarray]] = {}
        self._forward: tuple[np.ndarray, np.ndarray] | None = None
        self._last_state: tuple | None = None  # state_successors of the last state asked
        self._bounding_cache: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
        #: CPU seconds spent building predecessor indices so far (SCOTS builds its
        #: predecessor lists in its abstraction phase; ``solve-scenario`` reports this)
        self.index_cpu_seconds = 0.0
        #: predecessor entries generated so far (:meth:`predecessors_of`)
        self.generated_entries = 0

    # ------------------------------------------------------------ the boxes
    def _rows(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(first, sizes, leaves)`` of the pairs ``a..b-1`` (cell pairs only): views of
        the stored boxes, or derived from the factors for the call."""
        if self.factors is None:
            return self._first[a:b], self._sizes[a:b], self._leaves[a:b]
        return self.factors.boxes_range(a, b)

    def _at(self, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(first, sizes, leaves)`` of the given cell pairs (any order)."""
        if self.factors is None:
            return self._first[pairs], self._sizes[pairs], self._leaves[pairs]
        return self.factors.boxes(np.asarray(pairs, dtype=np.int64).reshape(-1))

    def _whole(self, i: int) -> np.ndarray:
        if self.factors is None:
            return (self._first, self._sizes, self._leaves)[i]
        got = self.__dict__.get("_materialised")
        if got is None:  # every pair's box at once: for consumers of the arrays (the cache file, tests)
            got = self.__dict__["_materialised"] = self._rows(0, self.n_cells * self.n_inputs)
        return got[i]

    @property
    def first(self) -> np.ndarray:
        """First index per dimension of every cell pair's box, shape ``(n_cells * n_inputs, dim)``
        (materialised from the factors on first use when the relation is factored: the
        kernels of this class never read it whole)."""
        return self._whole(0)

    @property
    def sizes(self) -> np.ndarray:
        """Size per dimension of every cell pair's box (as :attr:`first`)."""
        return self._whole(1)

    @property
    def leaves(self) -> np.ndarray:
        """Whether each cell pair may leave the working space (as :attr:`first`)."""
        return self._whole(2)

    @cached_property
    def leaving_pairs(self) -> np.ndarray:
        """The pairs that may leave (the outside state's predecessors), increasing."""
        if self.factors is None:
            return np.flatnonzero(self._leaves).astype(self.pair_dtype)
        P = self.n_cells * self.n_inputs
        parts = [np.flatnonzero(self._rows(a, min(P, a + CHUNK_PAIRS))[2]) + a for a in range(0, P, CHUNK_PAIRS)]
        return (np.concatenate(parts) if parts else np.zeros(0, np.int64)).astype(self.pair_dtype)

    # ------------------------------------------------------------ sizes
    @property
    def post_len(self) -> np.ndarray:
        """``|Post(p)|`` for every pair (the outside state's pairs: 0), int32; a new
        array at every call (computed from the sizes: not worth 4 bytes a pair)."""
        out = np.zeros(self.n_pairs, dtype=np.int32)
        P = self.n_cells * self.n_inputs
        for a in range(0, P, CHUNK_PAIRS):
            b = min(P, a + CHUNK_PAIRS)
            o = out[a:b]
            _, sizes, leaves = self._rows(a, b)
            np.copyto(o, sizes[:, 0])
            for k in range(1, self.dim):  # column by column (a reduction along a short axis is slow)
                o *= sizes[:, k]
            o += leaves
        return out

    @cached_property
    def n_leaving(self) -> int:
        """How many pairs may leave."""
        if self.factors is not None:
            return self.factors.counts()[1]
        return int(np.count_nonzero(self._leaves))

    @cached_property
    def n_transitions(self) -> int:
        if self.factors is not None:
            return self.factors.counts()[0]
        P = self.n_cells * self.n_inputs
        return sum(int(_prod_cols(self._rows(a, min(P, a + CHUNK_PAIRS))[1].astype(np.int64)).sum())
                   for a in range(0, P, CHUNK_PAIRS)) + len(self.leaving_pairs)

    @property
    def materialised(self) -> bool:
        """Whether the forward CSR has been built."""
        return self._forward is not None

    @property
    def succ_dtype(self) -> type:
        return np.int32 if self.n_states < 2**31 - 1 else np.int64

    @property
    def pair_dtype(self) -> type:
        return np.int32 if self.n_pairs < 2**31 - 1 else np.int64

    def nbytes(self) -> int:
        """Bytes held: the boxes, the flags, and whatever derived array was built."""
        if self.factors is None:
            total = self._first.nbytes + self._sizes.nbytes + self._leaves.nbytes
        else:
            total = self.factors.nbytes() + sum(a.nbytes for a in self.__dict__.get("_materialised", ()))
        if "leaving_pairs" in self.__dict__ and self.factors is not None:
            total += self.leaving_pairs.nbytes
        for r in self._reverse.values():
            total += r[0].nbytes + r[1].nbytes
        if self._forward is not None:
            total += self._forward[0].nbytes + self._forward[1].nbytes
        return total

    # ------------------------------------------------------------ one pair
    def post(self, p: int) -> np.ndarray:
        """The successors of pair ``p``, sorted (the outside state last)."""
        p = int(p)
        dt = self.succ_dtype
        if p >= self.n_cells * self.n_inputs:
            return np.zeros(0, dtype=dt)
        f, sz, lv = self._at(np.array([p]))
        f, sz = f[0].astype(np.int64), sz[0].astype(np.int64)
        cells = (f * self.strides).sum() + _offsets(sz, self.strides, np.int64) if sz.all() else np.zeros(0, np.int64)
        if lv[0]:
            cells = np.append(cells, self.outside)
        return cells.astype(dt)

    def successors(self, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(lens, succ)``: the successors of each pair of ``pairs`` (in that order),
        concatenated, each pair's sorted as in :meth:`post`; from the boxes, without
        building the forward CSR (a caller reading a block of pairs at a time keeps
        no transition-sized list)."""
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1)
        dt = self.succ_dtype
        cell = np.flatnonzero(pairs < self.n_cells * self.n_inputs)  # the outside state's pairs are empty
        pc = pairs[cell]
        firsts, sizes, leaves = self._at(pc)
        sizes = sizes.astype(np.int64)
        inside = np.prod(sizes, axis=1)
        lens = np.zeros(len(pairs), dtype=np.int64)
        lens[cell] = inside + leaves
        base = (np.cumsum(lens) - lens)[cell]
        out = np.empty(int(lens.sum()), dtype=dt)
        nz = np.flatnonzero(inside)
        if len(nz):
            base_cell = (firsts[nz].astype(np.int64) * self.strides).sum(axis=1).astype(dt)
            for sel, shape in _shape_groups(sizes[nz]):
                offs = _offsets(shape, self.strides, dt)
                pos = base[nz[sel], None] + np.arange(len(offs), dtype=np.int64)[None, :]
                out[pos] = base_cell[sel, None] + offs[None, :]
        out[(base + inside)[leaves]] = self.outside
        return lens, out

    def state_successors(self, x: int) -> tuple[np.ndarray, np.ndarray]:
        """``(inputs, succ)``: every transition of state ``x``, ``succ[i]`` reached under
        ``inputs[i]`` (in input order, each pair's successors sorted, the outside state
        last), as :meth:`tltcheck.system.CTS.state_successors` gives them; from the
        boxes, in a fixed number of array operations (the online controller asks this
        at every step: it must neither build the forward CSR nor loop over the inputs).

        Every pair's box is cut out of the smallest box holding all of them: the
        cells of the bounding shape in C order, masked by the pair's size, stay
        in increasing order.

        Examples
        --------
        >>> rel = GridRelation((3, 3), 2, first=np.array([[0, 0], [1, 1]] * 9), sizes=np.array([[1, 2], [2, 1]] * 9),
        ...                    leaves=np.array([False, True] * 9))
        >>> [a.tolist() for a in rel.state_successors(4)]
        [[0, 0, 1, 1, 1], [0, 1, 4, 7, 9]]
        """
        x = int(x)
        last = self._last_state
        if last is not None and last[0] == x:  # one query reads it for several nodes of the tree
            return last[1]
        m = self.n_inputs
        if x >= self.n_cells:  # the outside state has no successors
            out = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=self.succ_dtype)
        else:
            firsts, sizes, leaves = self._rows(x * m, x * m + m)
            grids, offs = self._bounding(tuple(sizes.max(axis=0).tolist()))
            keep = np.empty((m, offs.size), dtype=bool)
            keep[:, -1] = leaves  # the last column: the outside state, after every cell of its row
            inner = keep[:, :-1]
            inner[:] = True
            for k in range(self.dim):
                inner &= grids[k][None, :] < sizes[:, k, None]
            cells = (firsts.astype(np.int64) @ self.strides)[:, None] + offs[None, :]
            cells[:, -1] = self.outside
            rows = np.broadcast_to(np.arange(m, dtype=np.int64)[:, None], keep.shape)
            out = rows[keep], cells[keep].astype(self.succ_dtype)
        for a in out:
            a.flags.writeable = False  # cached: shared by the callers
        self._last_state = (x, out)
        return out

    def _bounding(self, top: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """For a box shape: the index of every cell per dimension (C order) and its flat
        offset, with one more column for the outside state (few shapes per grid: kept)."""
        got = self._bounding_cache.get(top)
        if got is None:
            grids = np.indices(top, dtype=np.int64).reshape(self.dim, -1)
            offs = np.append(self.strides @ grids, 0)
            got = self._bounding_cache[top] = (grids, offs)
        return got

    # ------------------------------------------------------------ predecessors of a region
    @cached_property
    def box_reach(self) -> tuple[np.ndarray, np.ndarray]:
        """``(below, above)`` per dimension: every pair's box lies within
        ``[x_k - below_k, x_k + above_k]`` of its cell ``x`` (over the non-empty boxes;
        computed once, over every pair, and kept: two small vectors)."""
        below = np.full(self.dim, np.iinfo(np.int64).min, dtype=np.int64)
        above = np.full(self.dim, np.iinfo(np.int64).min, dtype=np.int64)
        P = self.n_cells * self.n_inputs
        for a in range(0, P, CHUNK_PAIRS):
            b = min(P, a + CHUNK_PAIRS)
            firsts, sizes, _ = self._rows(a, b)
            sizes = sizes.astype(np.int64)
            nz = np.flatnonzero(_prod_cols(sizes))
            if not len(nz):
                continue
            cells = (a + nz) // self.n_inputs
            first = firsts[nz].astype(np.int64)
            for k in range(self.dim):
                xk = (cells // self.strides[k]) % self.shape[k]
                below[k] = max(below[k], int((xk - first[:, k]).max()))
                above[k] = max(above[k], int((first[:, k] + sizes[nz, k] - 1 - xk).max()))
        return below, above

    #: :meth:`pairs_hitting` declines (returns None) when the cells whose boxes can reach
    #: the region are more than this fraction of the grid: the caller's predecessor index is then as good.
    HITTING_FRACTION = 0.25

    def pairs_hitting(self, states: np.ndarray) -> np.ndarray | None:
        """The pairs with a successor in ``states`` (state indices), increasing: from the
        boxes, in work proportional to the region's neighbourhood, not to the in-degree of
        its states (a grid abstraction's cell has hundreds of predecessor pairs, and most
        of them are listed under many cells of the region).

        Only the cells within :attr:`box_reach` of the region's bounding box can have a
        box meeting it; each of their boxes is counted against the region's summed-area
        table over that bounding box. ``None`` when those cells are more than
        :attr:`HITTING_FRACTION` of the grid (the caller then reads its predecessor index).

        Examples
        --------
        >>> rel = GridRelation((4,), 1, first=np.array([[0], [0], [1], [3]]), sizes=np.array([[2], [3], [3], [1]]),
        ...                    leaves=np.array([False, False, False, True]))
        >>> rel.HITTING_FRACTION = 1.0
        >>> rel.pairs_hitting(np.array([3])).tolist(), rel.pairs_hitting(np.array([0, 4])).tolist()
        ([2, 3], [0, 1, 3])
        """
        states = np.asarray(states, dtype=np.int64).reshape(-1)
        m, d = self.n_inputs, self.dim
        cells = states[states < self.n_cells]
        parts = []
        if len(cells):
            below, above = self.box_reach
            if below[0] == np.iinfo(np.int64).min:  # no pair has a cell successor
                cells = cells[:0]
        if len(cells):
            idx = [(cells // self.strides[k]) % self.shape[k] for k in range(d)]
            lo = np.array([int(v.min()) for v in idx], dtype=np.int64)
            hi = np.array([int(v.max()) for v in idx], dtype=np.int64)
            shape = np.asarray(self.shape, dtype=np.int64)
            src_lo = np.maximum(lo - above, 0)
            src_hi = np.minimum(hi + below, shape - 1)
            if np.any(src_hi < src_lo):
                src_count = 0
            else:
                src_count = int(np.prod(src_hi - src_lo + 1))
            if src_count > self.HITTING_FRACTION * self.n_cells:
                return None
            if src_count:
                # the candidate source cells: a sub-box of the grid, in C order; their pairs
                src = np.zeros(1, dtype=np.int64)
                for k in range(d):
                    src = (src[:, None] + np.arange(src_lo[k], src_hi[k] + 1, dtype=np.int64)[None, :]
                           * self.strides[k]).ravel()
                pairs = (src[:, None] * m + np.arange(m, dtype=np.int64)[None, :]).ravel()
                # each box clipped to the region's bounding box, in its coordinates, column by column
                # (32 bits: every coordinate is below the grid's shape); an empty clip: no hit
                got = self.factors.clipped_subgrid(src_lo, src_hi, lo, hi) if self.factors is not None else None
                if got is not None:  # per class: each dimension's clip on its table, broadcast
                    ok, a, b = got
                else:
                    a, b = [], []
                    ok = np.ones(len(pairs), dtype=bool)
                    pf, ps, _ = self._at(pairs)
                    for k in range(d):
                        f = pf[:, k].astype(np.int32)
                        last = f + ps[:, k].astype(np.int32) - 1  # an empty box: last < first
                        ak = np.maximum(f, np.int32(lo[k])) - np.int32(lo[k])
                        bk = np.minimum(last, np.int32(hi[k])) - np.int32(lo[k])
                        ok &= bk >= ak
                        a.append(ak)
                        b.append(bk)
                distinct = len(cells) if np.all(cells[1:] > cells[:-1]) else len(np.unique(cells))
                if distinct == int(np.prod(hi - lo + 1)):
                    parts.append(pairs[ok])  # the region fills its bounding box: meeting it is a hit
                else:
                    parts.append(self._hits_in_box(pairs, ok, a, b, idx, lo, hi))
        if np.any(states == self.outside):
            parts.append(self.leaving_pairs.astype(np.int64))
        if not parts:
            return np.zeros(0, dtype=np.int64)
        return np.unique(np.concatenate(parts)) if len(parts) > 1 else parts[0]

    def _hits_in_box(self, pairs, ok, a, b, idx, lo, hi) -> np.ndarray:
        """The pairs of ``pairs[ok]`` whose clipped box ``[a, b]`` holds a cell of the region
        (cells ``idx`` per dimension, bounding box ``[lo, hi]``), by inclusion–exclusion on
        the region's summed-area table over its bounding box."""
        d = self.dim
        ext = tuple(int(v) + 1 for v in hi - lo + 1)  # one more row/column of zeros
        table = np.zeros(ext, dtype=np.int32)
        table[tuple(idx[k] - lo[k] + 1 for k in range(d))] = 1
        for k in range(d):
            np.cumsum(table, axis=k, out=table)
        table = table.ravel()
        ext_strides = _strides(ext)
        a = [v[ok].astype(np.int64) for v in a]
        b = [v[ok].astype(np.int64) for v in b]
        pairs = pairs[ok]
        hits = np.zeros(len(pairs), dtype=np.int64)
        for corner in range(1 << d):  # inclusion-exclusion over the 2**d corners
            flat = np.zeros(len(pairs), dtype=np.int64)
            lower = 0
            for k in range(d):
                if corner >> k & 1:
                    flat += (b[k] + 1) * ext_strides[k]
                else:
                    flat += a[k] * ext_strides[k]
                    lower += 1
            if lower % 2:
                hits -= table[flat]
            else:
                hits += table[flat]
        return pairs[hits > 0]

    # ------------------------------------------------------------ forward CSR
    def forward(self, chunk_transitions: int = CHUNK_TRANSITIONS, chunk_pairs: int = CHUNK_PAIRS
                ) -> tuple[np.ndarray, np.ndarray]:
        """The forward CSR ``(indptr, succ)`` over all pairs (built once, kept).

        Each pair's successors are its box's cells in C order (increasing)
        then the outside state if it may leave: sorted, without repetition.
        Pairs whose boxes have the same shape share the offsets of their
        cells from the box's first cell, so each shape of a chunk costs one
        broadcast add and one scatter.
        """
        if self._forward is not None:
            return self._forward
        indptr = np.zeros(self.n_pairs + 1, dtype=np.int64)
        np.cumsum(self.post_len, out=indptr[1:])
        sdtype = self.succ_dtype
        succ = np.empty(int(indptr[-1]), dtype=sdtype)
        strides = self.strides
        n_cell_pairs = self.n_cells * self.n_inputs
        s = 0
        while s < n_cell_pairs:
            # as many pairs as fit in chunk_transitions (at least one)
            e = int(np.searchsorted(indptr, indptr[s] + chunk_transitions, side="right")) - 1
            e = min(max(e, s + 1), s + chunk_pairs, n_cell_pairs)
            first, sizes, leaves = self._rows(s, e)
            first, sizes = first.astype(np.int64), sizes.astype(np.int64)
            inside = np.prod(sizes, axis=1)
            base = indptr[s:e] - indptr[s]
            chunk = succ[indptr[s]:indptr[e]]  # a view: written in place
            nz = np.flatnonzero(inside)
            if len(nz):
                base_cell = (first[nz] * strides).sum(axis=1).astype(sdtype)
                for sel, shape in _shape_groups(sizes[nz]):
                    offs = _offsets(shape, strides, sdtype)
                    pos = base[nz[sel], None] + np.arange(len(offs), dtype=np.int64)[None, :]
                    chunk[pos] = base_cell[sel, None] + offs[None, :]
            chunk[(base + inside)[leaves]] = self.outside
            s = e
        self._forward = (indptr, succ)
        return self._forward

    # ------------------------------------------------------------ predecessors on the fly
    #: :meth:`generates_predecessors` holds from this many transitions on: below it the
    #: stored index is small and, read by several fixpoints, cheaper (docs/abstraction.md).
    GENERATE_MIN_TRANSITIONS = 1 << 24

    #: ... and until the entries generated so far exceed this many times the transitions:
    #: a specification whose fixpoints read the lists again and again (nested ones) then
    #: builds the index once and reads it (docs/abstraction.md, the measurements).
    GENERATE_BUDGET = 4.0

    def generates_predecessors(self) -> bool:
        """Whether a fixpoint starting now should generate predecessors from the factors
        (:meth:`predecessors_of`) instead of reading a stored index: the relation is
        factored, holds at least :attr:`GENERATE_MIN_TRANSITIONS` transitions, no index
        has been built (one that exists is read), and the entries generated so far are at
        most :attr:`GENERATE_BUDGET` times the transitions."""
        return (self.factors is not None and not self._reverse
                and self.n_transitions >= self.GENERATE_MIN_TRANSITIONS
                and self.generated_entries <= self.GENERATE_BUDGET * self.n_transitions)

    def keep_generating(self) -> None:
        """From now on, for this relation's life, fixpoints generate the predecessor lists
        however many they have generated (no index is built later: a caller whose every
        fixpoint must stay within a step's time, the adaptive controller's sensing steps)."""
        self.GENERATE_BUDGET = float("inf")

    def indegree(self, with_leaving: bool) -> np.ndarray:
        """The length of every state's list in :meth:`reverse` (``with_leaving``) or
        :meth:`push_reverse`, without building either (int64; kept: one number a state)."""
        got = self.__dict__.setdefault("_indegree", {}).get(with_leaving)
        if got is not None:
            return got
        from .parallel import run_blocks, split_range, threads

        t0 = time.process_time()
        out = np.empty(self.n_states, dtype=np.int64)
        cells = None if self.factors is None else self.factors.indegree(with_leaving)
        if cells is not None:
            out[:self.n_cells] = cells
        else:  # a difference array over every pair's box
            P = self.n_cells * self.n_inputs
            blocks = split_range(0, P, threads(), align=self.BLOCK_ALIGN) or [(0, 0)]
            parts = run_blocks(lambda a, b: self._block_indegree(a, b, with_leaving, None), blocks)
            out[:self.n_cells] = parts[0]
            for d in parts[1:]:
                out[:self.n_cells] += d
        out[self.n_cells] = self.n_leaving
        self.index_cpu_seconds += time.process_time() - t0
        self._indegree[with_leaving] = out
        return out

    def predecessors_of(self, states: np.ndarray, with_leaving: bool, ordered: bool = False) -> np.ndarray:
        """The entries of ``states``' lists in :meth:`reverse` (``with_leaving``) or
        :meth:`push_reverse`, concatenated (int64): generated from the factors, nothing
        stored (a factored relation only). In no particular order, or with ``ordered``
        in the index's: state by state as given, each state's pairs increasing (one
        sort more, for consumers whose choices follow the order)."""
        if self.factors is None:
            raise ValueError("predecessors are generated from a factored relation only")
        states = np.asarray(states, dtype=np.int64).reshape(-1)
        if ordered:
            out = self._ordered_predecessors(states, with_leaving)
        else:
            inside = states < self.n_cells
            out = self.factors.predecessors(states[inside] if not inside.all() else states, with_leaving)
            n_out = len(states) - int(np.count_nonzero(inside))
            if n_out:  # the outside state's list: the pairs that may leave
                out = np.concatenate([out] + [self.leaving_pairs.astype(np.int64)] * n_out)
        self.generated_entries += len(out)
        return out

    def _ordered_predecessors(self, states: np.ndarray, with_leaving: bool) -> np.ndarray:
        # one key a entry: the state's position in ``states`` above, the pair below
        P = np.int64(self.n_pairs)
        inside = np.flatnonzero(states < self.n_cells)
        pair, item = self.factors.predecessors(states[inside], with_leaving, with_item=True)
        key = inside[item] * P
        key += pair
        del pair, item
        outside = np.flatnonzero(states >= self.n_cells)
        if len(outside):
            lv = self.leaving_pairs.astype(np.int64)
            key = np.concatenate([key] + [lv + np.int64(o) * P for o in outside.tolist()])
        key.sort()
        key %= P
        return key

    # ------------------------------------------------------------ reverse CSR
    def push_reverse(self) -> tuple[np.ndarray, np.ndarray]:
        """Predecessor CSR ``(rindptr, rpair)`` in which the pairs that may
        leave are listed under the outside state only (see the module text);
        built once, kept."""
        return self._reverse_csr(False)

    #: The index build's blocks (one a thread) start at multiples of this many pairs.
    BLOCK_ALIGN = CHUNK_PAIRS

    #: :meth:`push_reverse_of` builds an index of its own (not kept) only when its
    #: sources hold at most this fraction of the states; otherwise it is :meth:`push_reverse`.
    RESTRICT_FRACTION = 0.9

    def push_reverse_of(self, sources: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`push_reverse` without the pairs of the states outside
        ``sources`` (a boolean mask over the states), for a fixpoint in which
        only those pairs can count (e.g. reachability through ``Ω1``: a state
        outside ``Ω1`` never joins). Built for the call and not kept, unless
        :meth:`push_reverse` is already built or ``sources`` holds more than
        :attr:`RESTRICT_FRACTION` of the states: then that is returned (a
        superset of the lists, which the fixpoints filter anyway)."""
        sources = np.asarray(sources, dtype=bool)
        if False in self._reverse or np.count_nonzero(sources) > self.RESTRICT_FRACTION * self.n_states:
            return self.push_reverse()
        return self._reverse_csr(False, sources=sources)

    def reverse(self) -> tuple[np.ndarray, np.ndarray]:
        """The full predecessor CSR: pair ``p`` is listed under every ``y ∈ Post(p)``."""
        if False in self._reverse and not self.n_leaving:
            return self._reverse[False]  # nothing leaves: the two are the same
        return self._reverse_csr(True)

    def _reverse_csr(self, with_leaving: bool, chunk_transitions: int = 1 << 18, sources: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        got = self._reverse.get(with_leaving) if sources is None else None
        if got is not None:
            return got
        t0 = time.process_time()
        try:
            out = self._build_reverse(with_leaving, chunk_transitions, sources)
        finally:
            self.index_cpu_seconds += time.process_time() - t0
        if sources is None:
            self._reverse[with_leaving] = out
        return out

    def _build_reverse(self, with_leaving: bool, chunk_transitions: int, sources: np.ndarray | None
                       ) -> tuple[np.ndarray, np.ndarray]:
        # The pairs are cut into one contiguous block per thread. Each block counts
        # the in-degree its own pairs give every cell; a cell's list then holds the
        # entries of block 0, then of block 1, ..., each block placing its own from
        # where the blocks before it end: the lists are those of one thread, whatever
        # the number of threads.
        from .parallel import run_blocks, split_range, threads

        # the pairs whose state is not a source are left out (kept: every pair of a cell)
        keep_pair = None if sources is None else np.repeat(sources[:self.n_cells], self.n_inputs)
        n = self.n_cells
        P = n * self.n_inputs
        blocks = split_range(0, P, threads(), align=self.BLOCK_ALIGN) or [(0, 0)]
        indegs = run_blocks(lambda a, b: self._block_indegree(a, b, with_leaving, keep_pair), blocks)
        leaving = self.leaving_pairs if keep_pair is None else self.leaving_pairs[keep_pair[self.leaving_pairs]]
        del keep_pair
        rindptr = np.zeros(self.n_states + 1, dtype=np.int64)
        total = indegs[0].copy() if len(indegs) > 1 else indegs[0]
        for d in indegs[1:]:
            total += d
        np.cumsum(total, out=rindptr[1:n + 1])
        del total
        rindptr[n + 1] = rindptr[n] + len(leaving)
        rpair = np.empty(int(rindptr[-1]), dtype=self.pair_dtype)
        rpair[rindptr[n]:] = leaving  # the outside state's predecessors: the pairs that may leave
        fills = []
        fill = rindptr[:n].copy()  # next free position of each cell's list, for the first block
        for d in indegs:
            fills.append(fill)
            fill = fill + d
        del indegs, fill
        entries = int(rindptr[n])
        run_blocks(lambda a, b: self._place_block(a, b, fills[blocks.index((a, b))], rpair, entries, with_leaving,
                                                  sources, chunk_transitions), blocks)
        return rindptr, rpair

    def _block_indegree(self, a0: int, a1: int, with_leaving: bool, keep_pair: np.ndarray | None) -> np.ndarray:
        """How many entries the pairs ``a0..a1-1`` give each cell (int64, one per cell)."""
        d = self.dim
        ext = tuple(v + 1 for v in self.shape)
        # +-1 at the 2^d corners of each box in a (shape+1)-sized difference array,
        # then a prefix sum along every axis; an excluded pair gets size 0, so that
        # its corners cancel
        diff = np.zeros(int(np.prod(ext)), dtype=np.int64)
        for a in range(a0, a1, CHUNK_PAIRS):
            b = min(a1, a + CHUNK_PAIRS)
            f, sz, lv = self._rows(a, b)
            sz = sz.copy()
            drop = None if with_leaving else lv
            if keep_pair is not None:
                drop = ~keep_pair[a:b] if drop is None else drop | ~keep_pair[a:b]
            if drop is not None:
                sz[:, 0] *= ~drop  # an empty box: its corners cancel
            corners = {False: [], True: []}
            for idx, neg in _corner_indices(f, sz, ext, upper_sign=True):
                corners[neg].append(idx)
            diff += np.bincount(np.concatenate(corners[False]), minlength=len(diff))
            diff -= np.bincount(np.concatenate(corners[True]), minlength=len(diff))
            del corners
        indeg = diff.reshape(ext)
        for k in range(d):
            np.cumsum(indeg, axis=k, out=indeg)
        return indeg[tuple(slice(0, v) for v in self.shape)].ravel()

    def _place_block(self, a0: int, a1: int, fill: np.ndarray, rpair: np.ndarray, entries: int, with_leaving: bool,
                     sources: np.ndarray | None, chunk_transitions: int) -> None:
        """Write the entries of pairs ``a0..a1-1`` into ``rpair``, each cell's from
        ``fill`` on (updated), in increasing pair order."""
        n = self.n_cells
        P = n * self.n_inputs
        # One sort per chunk of pairs puts its entries in (cell, pair) order; chunks
        # come in increasing pair order, so every list is increasing. A 32-bit key
        # (cell above, the pair's offset in its chunk below) sorts fastest.
        cell_bits = max(1, int(n - 1).bit_length())
        wide = cell_bits > 18  # then a 32-bit key leaves chunks of under 16384 pairs: Python's overhead wins
        kdtype = np.uint64 if wide else np.uint32
        off_bits = 32 if wide else 32 - cell_bits
        shift = kdtype(off_bits)
        low = kdtype((1 << off_bits) - 1)
        span = 1 << min(off_bits, 30)
        # pairs a chunk of about chunk_transitions entries spans, on average (the
        # chunk is cut at chunk_transitions anyway: this only saves reading boxes twice)
        span = min(span, CHUNK_PAIRS, max(1024, int(chunk_transitions * P / max(entries, 1))))
        strides = self.strides
        a = a0
        while a < a1:
            b = min(a1, a + span)
            rows, f, sz = self._chunk_boxes(a, b, with_leaving, sources)
            vol = _prod_cols(sz)
            # no more than chunk_transitions entries (at least one pair)
            cs = np.cumsum(vol, dtype=np.int64)
            if len(cs) and int(cs[-1]) > chunk_transitions:
                cut = max(int(np.searchsorted(cs, chunk_transitions, side="right")), 1)
                if cut < len(rows):
                    b = a + int(rows[cut])
                    rows, f, sz, cs = rows[:cut], f[:cut], sz[:cut], cs[:cut]
            total = int(cs[-1]) if len(cs) else 0
            if total:
                key = np.empty(total, dtype=kdtype)
                base_cell = _dot_cols(f, strides).astype(kdtype) << shift
                base_cell |= rows.astype(kdtype)
                at = 0
                for sel, shape in _shape_groups(sz):
                    offs = _offsets(shape, strides, kdtype) << shift
                    k = len(sel) * len(offs)
                    np.add(base_cell[sel, None], offs[None, :], out=key[at:at + k].reshape(len(sel), len(offs)))
                    at += k
                key.sort()
                cell = key >> shift
                pair = (key & low).astype(self.pair_dtype)
                pair += self.pair_dtype(a)
                del key
                brk = cell[1:] != cell[:-1]
                starts = np.flatnonzero(brk)
                starts += 1
                starts = np.r_[0, starts]
                run = np.diff(np.r_[starts, len(cell)])
                ucell = cell[starts].astype(np.int64)
                pos = np.repeat(fill[ucell] - starts, run)
                pos += np.arange(len(cell), dtype=np.int64)
                rpair[pos] = pair
                fill[ucell] += run
            a = b

    def _chunk_boxes(self, a: int, b: int, with_leaving: bool, sources: np.ndarray | None = None):
        """Rows (offsets from ``a``), first indices and sizes (int64, one
        column a dimension) of the non-empty boxes of pairs ``a..b-1``
        (without the pairs that may leave unless ``with_leaving``, and
        without the pairs of states outside ``sources`` if given)."""
        firsts, sz, lv = self._rows(a, b)
        keep = sz[:, 0] > 0
        for k in range(1, self.dim):
            keep &= sz[:, k] > 0
        if not with_leaving:
            keep &= ~lv
        if sources is not None:
            m = self.n_inputs
            x0, x1 = a // m, (b - 1) // m + 1
            keep &= np.repeat(sources[x0:x1], m)[a - x0 * m:b - x0 * m]
        rows = np.flatnonzero(keep)
        return rows, firsts[rows].astype(self._idx_dtype), sz[rows].astype(self._idx_dtype)

    @cached_property
    def _idx_dtype(self) -> type:
        """Index arithmetic in 32 bits when every flat cell index fits (half the memory traffic)."""
        return np.int32 if self.n_states < 2**31 - 1 else np.int64

    # ------------------------------------------------------------ pull
    def hits_per_pair(self, mask: np.ndarray) -> np.ndarray:
        """For every pair, how many of its successors lie in ``mask`` (a
        boolean mask over the states): the box's count by inclusion–exclusion
        on the summed-area table of the mask, plus the outside state."""
        mask = np.asarray(mask, dtype=bool)
        n, d = self.n_cells, self.dim
        ext = tuple(v + 1 for v in self.shape)
        table = np.zeros(ext, dtype=np.int32)
        table[tuple(slice(1, None) for _ in range(d))] = mask[:n].reshape(self.shape)
        for k in range(d):
            np.cumsum(table, axis=k, out=table)
        table = table.ravel()
        out = np.zeros(self.n_pairs, dtype=np.int32)
        P = n * self.n_inputs
        for a in range(0, P, CHUNK_PAIRS):
            b = min(P, a + CHUNK_PAIRS)
            acc = out[a:b]
            firsts, sizes, leaves = self._rows(a, b)
            for idx, neg in _corner_indices(firsts, sizes, ext, upper_sign=False):
                if neg:
                    acc -= table[idx]
                else:
                    acc += table[idx]
            if mask[self.outside]:
                acc += leaves
        return out
