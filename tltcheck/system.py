"""Finite controlled transition systems (docs/semantics.md §1).

A :class:`CTS` holds states ``0..n-1``, inputs ``0..m-1`` and ``Post`` as CSR
arrays over the pairs ``p = x * m + u``: the successors of pair ``p`` are
``succ[indptr[p]:indptr[p+1]]``, sorted and without repetition. Labels are a
boolean matrix (states × propositions). Derived arrays (admissible inputs,
the reverse CSR used by the fixpoint algorithms) are computed once, lazily.

A CTS may instead be backed by a *relation source* (attribute ``relation``;
a grid abstraction's :class:`~tltcheck.abstraction.relation.GridRelation`
is one): then ``indptr`` and ``succ`` are materialised from it only when
read, and what the fixpoints need (:attr:`CTS.post_len`,
:attr:`CTS.push_reverse`, the pull step's counts) comes from the source
without them. A relation source has the attributes ``n_states``,
``n_inputs``, ``n_transitions``, ``post_len`` (int array over pairs),
``outside`` (a state without successors, or None), ``materialised`` (the
forward CSR is built) and the methods ``forward() -> (indptr, succ)``,
``reverse()``, ``push_reverse()`` and ``push_reverse_of(sources) ->
(rindptr, rpair)``, ``post(p)`` and ``hits_per_pair(mask)``, optionally
``successors(pairs)`` and ``state_successors(x)`` (what the online controller
reads at one state, without the forward CSR); the meaning of every public
attribute of the CTS is the same either way.

The explicit JSON format ``tltcheck.cts/1`` is read by :func:`load_system`
and written by :meth:`CTS.to_dict`; every mistake in a file is reported with
the file and the field that holds it.

Examples
--------
>>> sys = CTS.from_dict({"format": "tltcheck.cts/1", "states": 3, "inputs": 1,
...                      "ap": ["a"], "labels": {"a": [2]},
...                      "transitions": [[0, 0, [1, 2]], [1, 0, [2]], [2, 0, [2]]]})
>>> sys.n_states, sys.n_inputs, sys.n_transitions
(3, 1, 4)
>>> sys.post(0, 0).tolist()
[1, 2]
>>> sys.deadlocks().tolist()
[]
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .errors import InvalidArgument, SystemFormatError

__all__ = ["CTS", "FORMAT_TAG", "load_system"]

FORMAT_TAG = "tltcheck.cts/1"

#: The most (state, input) pairs a system may have: the CSR's row pointer alone
#: takes 8 bytes a pair, so this is 16 GiB before any transition.
MAX_PAIRS = 2**31 - 1


def _index_dtype(bound: int) -> type:
    return np.int32 if bound < 2**31 - 1 else np.int64


@dataclass(frozen=True, eq=False)
class CTS:
    """A finite controlled transition system.

    Use the constructors (:meth:`from_edges`, :meth:`from_csr`,
    :meth:`from_dict`, :func:`load_system`, :meth:`from_networkx`) rather
    than the raw initialiser: they normalise and validate the arrays.

    Attributes
    ----------
    n_states, n_inputs : int
    indptr : ndarray of int64, shape (n_states * n_inputs + 1,)
    succ : ndarray of int, successors of each (state, input) pair, sorted, unique
    labels : ndarray of bool, shape (n_states, len(ap))
    ap : tuple of str
    initial : ndarray of int, sorted initial states
    name : str
    state_names, input_names : tuple of str or None
    relation : relation source or None
        Where ``indptr`` and ``succ`` come from when they were not given
        (see the module text); None for an explicit CTS.
    """

    n_states: int
    n_inputs: int
    indptr: np.ndarray
    succ: np.ndarray
    labels: np.ndarray
    ap: tuple[str, ...]
    initial: np.ndarray
    name: str = "system"
    state_names: tuple[str, ...] | None = None
    input_names: tuple[str, ...] | None = None
    meta: dict = field(default_factory=dict)
    relation: Any = None

    # ------------------------------------------------------------------ build
    @classmethod
    def from_edges(
        cls,
        n_states: int,
        n_inputs: int,
        src: Sequence[int] | np.ndarray,
        inp: Sequence[int] | np.ndarray,
        dst: Sequence[int] | np.ndarray,
        labels: np.ndarray | Mapping[str, Iterable[int]] | None = None,
        ap: Sequence[str] | None = None,
        initial: Iterable[int] | None = None,
        name: str = "system",
        state_names: Sequence[str] | None = None,
        input_names: Sequence[str] | None = None,
    ) -> "CTS":
        """Build from parallel arrays of transitions ``src --inp--> dst``.

        Repeated transitions are merged. ``labels`` is either a boolean
        matrix (states × ``ap``) or a mapping from proposition to states.

        Examples
        --------
        >>> s = CTS.from_edges(2, 2, [0, 0, 0], [1, 1, 0], [1, 1, 0], {"a": [1]})
        >>> s.post(0, 1).tolist(), s.ap
        ([1], ('a',))
        """
        from . import arguments as A
        from .limits import check_size

        n, m = A.count("n_states", n_states), A.count("n_inputs", n_inputs)
        check_size("states", n, "max_states")  # before anything of that size is allocated
        check_size("(state, input) pairs", n * m, "max_system_pairs")
        src = A.indices("src", src, n, "source state")
        inp = A.indices("inp", inp, m, "input")
        dst = A.indices("dst", dst, n, "successor")
        if not (len(src) == len(inp) == len(dst)):
            raise InvalidArgument("src, inp and dst must have the same length")
        P = n * m
        pair = src * m + inp
        # one key per transition; unique() both sorts (by pair, then successor) and merges repeats
        key = np.unique(pair * max(n, 1) + dst)
        pair_sorted = key // max(n, 1)
        dst_sorted = (key % max(n, 1)).astype(_index_dtype(n))
        counts = np.bincount(pair_sorted, minlength=P) if P else np.zeros(0, np.int64)
        indptr = np.zeros(P + 1, dtype=np.int64)
        np.cumsum(counts, out=indptr[1:])
        return cls._assemble(n, m, indptr, dst_sorted, labels, ap, initial, name, state_names, input_names)

    @classmethod
    def from_csr(
        cls,
        n_states: int,
        n_inputs: int,
        indptr: np.ndarray,
        succ: np.ndarray,
        labels: np.ndarray | Mapping[str, Iterable[int]] | None = None,
        ap: Sequence[str] | None = None,
        initial: Iterable[int] | None = None,
        name: str = "system",
        state_names: Sequence[str] | None = None,
        input_names: Sequence[str] | None = None,
        check: bool = True,
    ) -> "CTS":
        """Build from CSR arrays over pairs ``x * n_inputs + u``.

        With ``check`` (the default) the arrays are validated: monotone
        ``indptr``, successors in range, sorted and unique within each pair.
        """
        if succ is None:
            raise InvalidArgument("from_csr needs indptr and succ (a relation source goes to from_relation)")
        from . import arguments as A
        from .limits import check_size

        n, m = A.count("n_states", n_states), A.count("n_inputs", n_inputs)
        check_size("states", n, "max_states")  # before anything of that size is allocated
        check_size("(state, input) pairs", n * m, "max_system_pairs")
        for arg, v in (("indptr", indptr), ("succ", succ)):
            if not isinstance(v, (np.ndarray, list, tuple)) or np.asarray(v).dtype.kind not in "iu":
                raise A.type_error(arg, v, "an integer array")
        indptr = np.ascontiguousarray(indptr, dtype=np.int64)
        succ = np.ascontiguousarray(succ, dtype=_index_dtype(n))
        if check:
            if indptr.shape != (n * m + 1,) or indptr[0] != 0 or indptr[-1] != len(succ):
                raise InvalidArgument("indptr must have n_states * n_inputs + 1 entries, from 0 to len(succ)")
            if np.any(np.diff(indptr) < 0):
                raise InvalidArgument("indptr must be non-decreasing")
            if len(succ) and (succ.min() < 0 or succ.max() >= n):
                raise InvalidArgument("a successor index is out of range")
            if len(succ) > 1:
                same_pair = np.ones(len(succ) - 1, dtype=bool)
                same_pair[indptr[1:-1][(indptr[1:-1] > 0) & (indptr[1:-1] < len(succ))] - 1] = False
                if np.any(np.diff(succ.astype(np.int64))[same_pair] <= 0):
                    raise InvalidArgument("successors of each pair must be sorted and unique")
        return cls._assemble(n, m, indptr, succ, labels, ap, initial, name, state_names, input_names)

    @classmethod
    def from_relation(
        cls,
        relation: Any,
        labels: np.ndarray | Mapping[str, Iterable[int]] | None = None,
        ap: Sequence[str] | None = None,
        initial: Iterable[int] | None = None,
        name: str = "system",
    ) -> "CTS":
        """A CTS backed by a relation source (see the module text): ``indptr``
        and ``succ`` are materialised from it only if a consumer reads them.
        The source is trusted (it builds sorted, unique successor lists)."""
        n, m = int(relation.n_states), int(relation.n_inputs)
        from .limits import check_size

        check_size("states", n, "max_states")
        return cls._assemble(n, m, None, None, labels, ap, initial, name, None, None, relation)

    @classmethod
    def _assemble(cls, n, m, indptr, succ, labels, ap, initial, name, state_names, input_names,
                  relation=None) -> "CTS":
        from . import arguments as A

        if labels is None:
            labels = {}
        if isinstance(labels, Mapping):
            names = A.names("ap", ap, what="proposition") if ap is not None else A.names(
                "labels", tuple(labels), what="proposition")
            mat = np.zeros((n, len(names)), dtype=bool)
            pos = {a: i for i, a in enumerate(names)}
            for a, states in labels.items():
                if a not in pos:
                    raise InvalidArgument(f"label {a!r} is not among the propositions {names}")
                mat[A.indices(f"labels[{a!r}]", states, n), pos[a]] = True
        else:
            if not isinstance(labels, (np.ndarray, list, tuple)):
                raise A.type_error("labels", labels, "a boolean matrix (states x propositions) or a mapping")
            mat = np.asarray(labels)
            if mat.dtype.kind not in "bui" or mat.ndim != 2:
                raise InvalidArgument(f"labels must be a boolean matrix of shape (states, propositions), not of "
                                      f"dtype {mat.dtype} and shape {mat.shape}")
            mat = mat.astype(bool)
            names = A.names("ap", ap, what="proposition") if ap is not None else tuple(
                f"p{i}" for i in range(mat.shape[1]))
            if mat.shape != (n, len(names)):
                raise InvalidArgument(f"labels must have shape ({n}, {len(names)}), not {mat.shape}")
        if state_names is not None:
            state_names = A.names("state_names", state_names, n, "state name")
        if input_names is not None:
            input_names = A.names("input_names", input_names, m, "input name")
        if not isinstance(name, str):
            raise A.type_error("name", name, "a string")
        A.check_printable("name", name, "system name")
        if initial is None:
            init = np.arange(n, dtype=np.int64)
        else:
            init = A.indices("initial", initial, n)
            if len(init) > 1 and not np.all(init[1:] > init[:-1]):  # already sorted and unique: no sort
                init = np.unique(init)
        return cls(
            n_states=n,
            n_inputs=m,
            indptr=indptr,
            succ=succ,
            labels=np.ascontiguousarray(mat),
            ap=names,
            initial=init,
            name=str(name),
            state_names=tuple(state_names) if state_names is not None else None,
            input_names=tuple(input_names) if input_names is not None else None,
            relation=relation,
        )

    # -------------------------------------------------------------- queries
    @property
    def n_pairs(self) -> int:
        """Number of (state, input) pairs, ``n_states * n_inputs``."""
        return self.n_states * self.n_inputs

    @property
    def n_transitions(self) -> int:
        """Number of triples ``(x, u, x')`` of the transition relation."""
        if self._lazy:
            return int(self.relation.n_transitions)
        return int(len(self.succ))

    @property
    def _lazy(self) -> bool:
        """Backed by a relation source whose forward CSR is not built yet."""
        return self.relation is not None and self.__dict__.get("_succ") is None \
            and not getattr(self.relation, "materialised", False)

    def post(self, x: int, u: int) -> np.ndarray:
        """Successors of state ``x`` under input ``u`` (sorted)."""
        p = int(x) * self.n_inputs + int(u)
        if self._lazy:
            return self.relation.post(p)
        return self.succ[self.indptr[p] : self.indptr[p + 1]]

    @property
    def post_len(self) -> np.ndarray:
        """``|Post(x, u)|`` of every pair (int32 below 2**31 successors a pair, else int64),
        without materialising ``succ`` for a relation source; a new array at every call
        (the caller may modify it).

        Examples
        --------
        >>> CTS.from_edges(2, 1, [0, 0], [0, 0], [0, 1]).post_len.tolist()
        [2, 0]
        """
        if self._lazy:
            return self.relation.post_len
        d = np.diff(self.indptr)
        return d.astype(np.int32) if not len(d) or int(d.max()) < 2**31 else d

    def successors_of(self, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(lens, succ)``: ``|Post(p)|`` of each pair of ``pairs`` and their successors,
        concatenated in that order (each pair's sorted); does not materialise ``succ``
        for a relation source that lists the successors of given pairs.

        Examples
        --------
        >>> s = CTS.from_edges(2, 2, [0, 0, 1], [0, 1, 0], [1, 0, 0])
        >>> [a.tolist() for a in s.successors_of(np.array([2, 0, 1]))]
        [[1, 1, 1], [0, 1, 0]]
        """
        if self._lazy and callable(getattr(self.relation, "successors", None)):
            return self.relation.successors(pairs)
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1)
        lo = self.indptr[pairs]
        lens = self.indptr[pairs + 1] - lo
        total = int(lens.sum())
        pos = np.repeat(lo - (np.cumsum(lens) - lens), lens) + np.arange(total, dtype=np.int64)
        return lens, self.succ[pos]

    def state_successors(self, x: int) -> tuple[np.ndarray, np.ndarray]:
        """``(inputs, succ)``: the transitions of state ``x``, ``succ[i]`` reached under ``inputs[i]``
        (in input order, successors sorted); does not materialise ``succ`` for a relation source.

        Examples
        --------
        >>> s = CTS.from_edges(1, 2, [0, 0, 0], [0, 1, 1], [0, 0, 0])
        >>> [a.tolist() for a in s.state_successors(0)]
        [[0, 1], [0, 0]]
        """
        m = self.n_inputs
        if self._lazy and callable(getattr(self.relation, "state_successors", None)):
            return self.relation.state_successors(int(x))
        if self._lazy:
            posts = [self.relation.post(int(x) * m + u) for u in range(m)]
            lens = [len(p) for p in posts]
            return np.repeat(np.arange(m), lens), (np.concatenate(posts) if posts else np.zeros(0, np.int64))
        lo, hi, inputs = self.edges_of_state(int(x))
        return inputs, self.succ[lo:hi]

    @cached_property
    def pair_of_edge(self) -> np.ndarray:
        """The pair index of every entry of :attr:`succ`."""
        counts = np.diff(self.indptr)
        return np.repeat(np.arange(self.n_pairs, dtype=_index_dtype(self.n_pairs + 1)), counts)

    def edges_of_state(self, x: int) -> tuple[int, int, np.ndarray]:
        """``(lo, hi, inputs)``: the transitions of state ``x`` are
        ``succ[lo:hi]``, and ``inputs[i]`` is the input of ``succ[lo + i]``.

        Cheap for one state: it never builds :attr:`pair_of_edge`.

        Examples
        --------
        >>> s = CTS.from_edges(1, 2, [0, 0, 0], [0, 1, 1], [0, 0, 0])
        >>> lo, hi, inp = s.edges_of_state(0); (lo, hi, inp.tolist())
        (0, 2, [0, 1])
        """
        m = self.n_inputs
        bounds = self.indptr[x * m : x * m + m + 1]
        return int(bounds[0]), int(bounds[-1]), np.repeat(np.arange(m), np.diff(bounds))

    @cached_property
    def pair_nonempty(self) -> np.ndarray:
        """Boolean array over pairs: ``Post(x, u) != ∅``."""
        return self.post_len > 0

    @cached_property
    def label_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """``(rows, row_of_state)``: the distinct rows of :attr:`labels` in lexicographic
        order and the index of each state's row, as ``np.unique(labels, axis=0,
        return_inverse=True)`` gives them, by one integer key per state when there are
        at most 62 propositions (``np.unique`` on rows sorts a structured view: slow
        on large systems); computed once.

        Examples
        --------
        >>> s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [0, 1, 2], {"a": [0, 2], "b": [0]})
        >>> rows, inv = s.label_rows
        >>> rows.astype(int).tolist(), inv.tolist()
        ([[0, 0], [1, 0], [1, 1]], [2, 0, 1])
        """
        labels = self.labels
        k = labels.shape[1]
        if not self.n_states or not 0 < k <= 62:
            rows, inv = np.unique(labels, axis=0, return_inverse=True)
            return rows, np.asarray(inv).reshape(-1).astype(np.int64)
        # the first proposition the most significant bit: the keys sort as the rows do
        key = np.zeros(self.n_states, dtype=np.int64)
        for j in range(k):
            key <<= 1
            key |= labels[:, j]
        vals, inv = np.unique(key, return_inverse=True)
        rows = ((vals[:, None] >> np.arange(k - 1, -1, -1, dtype=np.int64)[None, :]) & 1).astype(bool)
        return rows, np.asarray(inv).reshape(-1).astype(np.int64)

    @cached_property
    def admissible(self) -> np.ndarray:
        """Boolean matrix (states × inputs): ``u ∈ U(x)``."""
        return self.pair_nonempty.reshape(self.n_states, self.n_inputs)

    def admissible_inputs(self, x: int) -> np.ndarray:
        """``U(x)`` as a sorted array of input indices."""
        return np.flatnonzero(self.admissible[int(x)])

    def deadlocks(self) -> np.ndarray:
        """States with no admissible input (docs/semantics.md §1: they satisfy no formula)."""
        return np.flatnonzero(~self.admissible.any(axis=1))

    @cached_property
    def reverse(self) -> tuple[np.ndarray, np.ndarray]:
        """Reverse CSR: ``(rindptr, rpair)``; the pairs with successor ``y`` are
        ``rpair[rindptr[y]:rindptr[y+1]]`` (in increasing order)."""
        if self.relation is not None:
            return self.relation.reverse()
        from scipy.sparse import csr_matrix

        # SciPy's CSR -> CSC conversion is a counting sort in C: linear, where argsort is not
        mat = csr_matrix((np.ones(len(self.succ), dtype=bool), self.succ, self.indptr),
                         shape=(self.n_pairs, self.n_states))
        csc = mat.tocsc()
        return csc.indptr.astype(np.int64, copy=False), csc.indices

    def generates_predecessors(self) -> bool:
        """Whether :meth:`predecessors` generates the lists from a relation source
        (a factored grid relation past its size switch) instead of reading :attr:`reverse`."""
        rel = self.relation
        return (rel is not None and "reverse" not in self.__dict__
                and callable(getattr(rel, "generates_predecessors", None)) and rel.generates_predecessors())

    @cached_property
    def in_degree(self) -> np.ndarray:
        """The length of every state's list in :attr:`reverse` (int64), without building it
        where the relation generates its predecessors.

        >>> CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1]).in_degree.tolist()
        [0, 2]
        """
        if self.generates_predecessors():
            return self.relation.indegree(True)
        return np.diff(self.reverse[0])

    def predecessors(self, states: np.ndarray) -> np.ndarray:
        """The lists of ``states`` in :attr:`reverse`, concatenated in that order (int64):
        generated from the relation where it can (:meth:`generates_predecessors`), else read.

        >>> CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1]).predecessors(np.array([1, 0, 1])).tolist()
        [0, 1, 0, 1]
        """
        states = np.asarray(states, dtype=np.int64).reshape(-1)
        if self.generates_predecessors():
            return self.relation.predecessors_of(states, True, ordered=True)
        rptr, rpair = self.reverse
        starts = rptr[states]
        lens = rptr[states + 1] - starts
        total = int(lens.sum())
        if not total:
            return np.zeros(0, dtype=np.int64)
        pos = np.repeat(starts - (np.cumsum(lens) - lens), lens)
        pos += np.arange(total, dtype=np.int64)
        return rpair[pos].astype(np.int64)

    @cached_property
    def push_reverse(self) -> tuple[np.ndarray, np.ndarray]:
        """The reverse CSR the fixpoints push over: :attr:`reverse`, except that
        a pair with the sink :attr:`push_sink` among its successors may be
        listed under the sink only.

        Such a pair has ``Post(x, u) ⊆ Y`` only if the sink is in ``Y``; since
        the sink has no successors, it joins a least fixpoint only at its
        start and leaves a greatest one in its first round. So a fixpoint may
        push over this index whenever the sink is not in its initial target
        set (reachability) or is removed in the first round with its whole
        list (invariance); :func:`~tltcheck.tlt.operators.reach` falls back to
        :attr:`reverse` otherwise. Without a relation source it is
        :attr:`reverse` itself (the sink is None).
        """
        if self.relation is not None:
            return self.relation.push_reverse()
        return self.reverse

    def push_reverse_of(self, sources: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:attr:`push_reverse`, possibly without the pairs of the states outside
        ``sources`` (a boolean mask over the states), for a fixpoint in which
        only the pairs of ``sources`` can count. A relation source may build a
        smaller index for the call (not kept); otherwise this is :attr:`push_reverse`.

        Examples
        --------
        >>> s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1])
        >>> [a.tolist() for a in s.push_reverse_of(np.array([True, False]))]   # an explicit CTS: push_reverse
        [[0, 0, 2], [0, 1]]
        """
        if self.relation is not None and "push_reverse" not in self.__dict__:
            return self.relation.push_reverse_of(sources)
        return self.push_reverse

    @property
    def push_sink(self) -> int | None:
        """The state whose predecessors :attr:`push_reverse` may list under it only (or None)."""
        return None if self.relation is None else self.relation.outside

    def ap_index(self, name: str) -> int:
        """Column of proposition ``name`` in :attr:`labels`."""
        try:
            return self.ap.index(name)
        except ValueError:
            raise InvalidArgument(f"unknown atomic proposition {name!r}") from None

    def label_set(self, name: str) -> np.ndarray:
        """``L⁻¹(name)`` as a boolean mask over states."""
        return self.labels[:, self.ap_index(name)].copy()

    def label_of(self, x: int) -> frozenset[str]:
        """``L(x)`` as a set of proposition names."""
        return frozenset(a for a, v in zip(self.ap, self.labels[int(x)]) if v)

    def state_name(self, x: int) -> str:
        """The name of state ``x`` (its index as text when states have no names)."""
        x = _index_arg("x", x, self.n_states, "state")
        return self.state_names[x] if self.state_names else str(x)

    def input_name(self, u: int) -> str:
        """The name of input ``u`` (its index as text when inputs have no names)."""
        u = _index_arg("u", u, self.n_inputs, "input")
        return self.input_names[u] if self.input_names else str(u)

    def state_index(self, ref: int | str) -> int:
        """The index of a state given by index or by name (``"3"`` is index 3 unless a state is named so).

        Examples
        --------
        >>> s = CTS.from_dict({"format": "tltcheck.cts/1", "states": ["start", "goal"], "inputs": 1,
        ...                    "transitions": [["start", 0, ["goal"]], ["goal", 0, ["goal"]]]})
        >>> s.state_index("goal"), s.state_index(0), s.post(0, 0).tolist()
        (1, 0, [1])
        >>> s.state_index("nowhere")
        Traceback (most recent call last):
        ...
        tltcheck.errors.InvalidArgument: no state 'nowhere' (states: 'start', 'goal')
        """
        return _lookup(ref, self.state_names, self.n_states, "state")

    def input_index(self, ref: int | str) -> int:
        """The index of an input given by index or by name."""
        return _lookup(ref, self.input_names, self.n_inputs, "input")

    def name_record(self, x: int, u: int | None = None) -> dict:
        """``{"state_name": ..., "input_name": ...}`` for a step record, only for the kinds
        that have names (empty for a system without names)."""
        out: dict[str, str] = {}
        if self.state_names:
            out["state_name"] = self.state_names[int(x)]
        if self.input_names and u is not None:
            out["input_name"] = self.input_names[int(u)]
        return out

    def state_names_of(self, states: Iterable[int]) -> list[str]:
        """Names (or indices as text) of the given states, in order.

        Raises
        ------
        InvalidArgument
            for an index out of range (a negative one never wraps around), or a non-integer.
        """
        from . import arguments as A

        idx = A.indices("states", states, self.n_states).tolist()
        return [self.state_names[x] for x in idx] if self.state_names else [str(x) for x in idx]

    def with_labels(self, labels: np.ndarray, ap: Sequence[str]) -> "CTS":
        """The same transitions with another labelling (used when the environment changes).

        The derived transition arrays (reverse CSR, pair index) already
        computed are shared, not rebuilt.

        Examples
        --------
        >>> s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1]})
        >>> t = s.with_labels(np.array([[True, False], [True, True]]), ["a", "o"])
        >>> t.ap, t.same_transitions(s)
        (('a', 'o'), True)
        """
        labels = np.ascontiguousarray(labels, dtype=bool)
        ap = tuple(ap)
        if labels.shape != (self.n_states, len(ap)):
            raise InvalidArgument(f"labels must have shape ({self.n_states}, {len(ap)}), not {labels.shape}")
        if len(set(ap)) != len(ap):
            raise InvalidArgument("proposition names must be distinct")
        # everything but the labels is already validated: no need to assemble again
        out = CTS(self.n_states, self.n_inputs, self.__dict__.get("_indptr"), self.__dict__.get("_succ"), labels, ap,
                  self.initial, self.name, self.state_names, self.input_names, dict(self.meta), self.relation)
        for key in ("pair_of_edge", "pair_nonempty", "admissible", "reverse", "push_reverse"):
            if key in self.__dict__:
                out.__dict__[key] = self.__dict__[key]
        return out

    def same_transitions(self, other: "CTS") -> bool:
        """True when ``other`` has exactly these states, inputs and transitions."""
        if (self.n_states, self.n_inputs) != (other.n_states, other.n_inputs):
            return False
        if self.relation is not None and self.relation is other.relation:
            return True
        if self.indptr is other.indptr and self.succ is other.succ:
            return True
        return np.array_equal(self.indptr, other.indptr) and np.array_equal(self.succ, other.succ)

    def deadlock_warning(self) -> str | None:
        """One line saying how many states are deadlocks, or None when there are none.

        Examples
        --------
        >>> CTS.from_edges(3, 1, [0], [0], [1]).deadlock_warning()
        '2 of 3 states have no admissible input (deadlocks: 1, 2): no infinite run starts there, so they satisfy no formula'
        """
        dead = self.deadlocks()
        if not len(dead):
            return None
        shown = ", ".join(self.state_names_of(dead[:10])) + (", ..." if len(dead) > 10 else "")
        return (f"{len(dead)} of {self.n_states} states have no admissible input (deadlocks: {shown}): "
                "no infinite run starts there, so they satisfy no formula")

    # ------------------------------------------------------------- display
    def __repr__(self) -> str:
        """A short description; the arrays are not printed.

        Examples
        --------
        >>> CTS.from_edges(3, 2, [0, 1], [0, 1], [1, 2], {"a": [2]}, name="demo")
        CTS('demo': 3 states, 2 inputs, 2 transitions, ap=['a'], 1 deadlock)
        """
        dead = len(self.deadlocks())
        extra = f", {dead} deadlock{'s' if dead != 1 else ''}" if dead else ""
        if len(self.initial) != self.n_states:
            extra += f", {len(self.initial)} initial"
        return (f"CTS({self.name!r}: {self.n_states} states, {self.n_inputs} inputs, {self.n_transitions} transitions, "
                f"ap={list(self.ap)}{extra})")

    def to_dot(self, max_states: int = 200) -> str:
        """Graphviz DOT of the system: one node per state (name and label), one edge per
        (state, input, successor) labelled with the input; initial states doubly circled,
        deadlocks drawn grey.

        Examples
        --------
        >>> print(CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1]}, initial=[0]).to_dot())
        digraph "system" {
          rankdir=LR; node [shape=circle, fontname="Helvetica"]; edge [fontname="Helvetica", fontsize=10];
          0 [label="0\\n{}", shape=doublecircle];
          1 [label="1\\n{a}"];
          0 -> 1 [label="0"];
          1 -> 1 [label="0"];
        }
        """
        if self.n_states > max_states:
            raise InvalidArgument(f"{self.n_states} states are too many to draw (at most {max_states})")
        from .drawing import dot_quote

        init = set(self.initial.tolist())
        dead = set(self.deadlocks().tolist())
        lines = [f"digraph {dot_quote(self.name)} {{",
                 '  rankdir=LR; node [shape=circle, fontname="Helvetica"]; edge [fontname="Helvetica", fontsize=10];']
        for x in range(self.n_states):
            lab = "{" + ", ".join(sorted(self.label_of(x))) + "}"
            attrs = [f"label={dot_quote(self.state_name(x) + chr(10) + lab)}"]
            if x in init and len(init) != self.n_states:
                attrs.append("shape=doublecircle")
            if x in dead:
                attrs.append('style=filled, fillcolor="#dddddd"')
            lines.append(f"  {x} [{', '.join(attrs)}];")
        src = (self.pair_of_edge // max(self.n_inputs, 1)).tolist()
        inp = (self.pair_of_edge % max(self.n_inputs, 1)).tolist()
        for s, u, d in zip(src, inp, self.succ.tolist()):
            lines.append(f"  {s} -> {d} [label={dot_quote(self.input_name(u))}];")
        lines.append("}")
        return "\n".join(lines)

    def _repr_svg_(self) -> str | None:
        """Jupyter's picture of a small system (Graphviz ``dot`` if installed, else a
        plain circular drawing); None (the text repr) above 60 states."""
        if self.n_states > 60:
            return None
        from .drawing import svg

        src = (self.pair_of_edge // max(self.n_inputs, 1)).tolist()
        inp = (self.pair_of_edge % max(self.n_inputs, 1)).tolist()
        nodes = [(self.state_name(x), "{" + ",".join(sorted(self.label_of(x))) + "}") for x in range(self.n_states)]
        edges = [(s, d, self.input_name(u)) for s, u, d in zip(src, inp, self.succ.tolist())]
        return svg(self.to_dot(), nodes, edges, layout="circle")

    def summary(self) -> dict:
        """Sizes as a JSON-ready record."""
        return {
            "name": self.name,
            "states": self.n_states,
            "inputs": self.n_inputs,
            "transitions": self.n_transitions,
            "ap": list(self.ap),
            "deadlocks": int(len(self.deadlocks())),
            "initial": int(len(self.initial)),
        }

    # ------------------------------------------------------------- JSON I/O
    def to_dict(self) -> dict:
        """The ``tltcheck.cts/1`` record of this system."""
        trans = []
        for p in np.flatnonzero(self.pair_nonempty):
            x, u = divmod(int(p), self.n_inputs)
            trans.append([x, u, self.succ[self.indptr[p] : self.indptr[p + 1]].tolist()])
        out: dict[str, Any] = {
            "format": FORMAT_TAG,
            "name": self.name,
            "states": list(self.state_names) if self.state_names else self.n_states,
            "inputs": list(self.input_names) if self.input_names else self.n_inputs,
            "ap": list(self.ap),
            "labels": {a: np.flatnonzero(self.labels[:, i]).tolist() for i, a in enumerate(self.ap)},
            "transitions": trans,
        }
        if len(self.initial) != self.n_states:
            out["initial"] = self.initial.tolist()
        return out

    def save(self, path: str | Path) -> None:
        """Write the system as ``tltcheck.cts/1`` JSON (atomically)."""
        from .records import write_json_atomic

        write_json_atomic(path, self.to_dict())

    @classmethod
    def from_dict(cls, data: Any, source: str = "<dict>") -> "CTS":
        """Validate and build from a ``tltcheck.cts/1`` record.

        Raises
        ------
        SystemFormatError
            naming ``source`` and the offending field.
        """
        from .system_format import parse_system

        return parse_system(data, source)

    # ------------------------------------------------------------- networkx
    def to_networkx(self):
        """A ``networkx.MultiDiGraph``: nodes ``0..n-1`` with attributes ``labels``
        (a sorted list of names), ``initial`` and, where the system names its
        states, ``name``; one edge per transition with attribute ``input`` (the
        input's index) and, where the system names its inputs, ``input_name``
        (the graph's ``input_names`` lists them). :meth:`from_networkx` reads it
        back with its names.

        Examples
        --------
        >>> s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1]})
        >>> g = s.to_networkx(); CTS.from_networkx(g).post(0, 0).tolist()
        [1]
        >>> rooms = load_system("rooms")
        >>> back = CTS.from_networkx(rooms.to_networkx())
        >>> back.state_names == rooms.state_names and back.input_names == rooms.input_names
        True
        """
        import networkx as nx

        g = nx.MultiDiGraph(name=self.name, ap=list(self.ap), inputs=self.n_inputs)
        if self.input_names:
            g.graph["input_names"] = list(self.input_names)
        init = set(self.initial.tolist())
        for x in range(self.n_states):
            g.add_node(x, labels=sorted(self.label_of(x)), initial=x in init,
                       **({"name": self.state_names[x]} if self.state_names else {}))
        src = (self.pair_of_edge // max(self.n_inputs, 1)).tolist()
        inp = (self.pair_of_edge % max(self.n_inputs, 1)).tolist()
        names = self.input_names
        g.add_edges_from((s, d, {"input": u, **({"input_name": names[u]} if names else {})})
                         for s, u, d in zip(src, inp, self.succ.tolist()))
        return g

    @classmethod
    def from_networkx(cls, g, ap: Sequence[str] | None = None, n_inputs: int | None = None) -> "CTS":
        """Build from a ``networkx.MultiDiGraph`` (or any graph whose edges have an
        ``input`` attribute; node attribute ``labels``, optional ``initial``).

        States are numbered in ``g.nodes`` order unless the nodes are exactly
        ``0..n-1``. A state's name is its node attribute ``name`` when every node
        has one, else the node itself when the nodes are not ``0..n-1``. An
        edge's ``input`` is an input index (an integer) or an input name (a
        string; the graph attribute ``input_names`` fixes their order, else the
        order in which they first occur).

        Raises
        ------
        SystemFormatError
            naming the node or edge that is malformed (source ``networkx graph``).
        """
        src_name = "networkx graph"

        def bad(msg: str) -> SystemFormatError:
            return SystemFormatError(msg, source=src_name)

        nodes = list(g.nodes)
        int_nodes = all(_is_int(v) for v in nodes) and set(nodes) == set(range(len(nodes)))
        index = {v: (int(v) if int_nodes else i) for i, v in enumerate(nodes)}
        given = [d.get("name") for _, d in g.nodes(data=True)]
        if all(isinstance(nm, str) for nm in given) and given:
            names: list[str] | None = [""] * len(nodes)
            for v, nm in zip(nodes, given):
                names[index[v]] = nm
        elif any(nm is not None for nm in given):
            v = next(v for v, nm in zip(nodes, given) if not isinstance(nm, str))
            raise bad(f"node {v!r}: attribute 'name' must be a string on every node, got {g.nodes[v].get('name')!r}")
        else:
            names = None if int_nodes else [str(v) for v in nodes]
        input_names = g.graph.get("input_names")
        if input_names is not None and (not isinstance(input_names, (list, tuple))
                                        or not all(isinstance(u, str) for u in input_names)):
            raise bad(f"graph attribute 'input_names' must be a list of strings, got {input_names!r}")
        named_inputs = {u: i for i, u in enumerate(input_names)} if input_names is not None else {}
        fixed_names = input_names is not None
        src, inp, dst, ends = [], [], [], []
        kinds = set()
        for s, d, data in g.edges(data=True):
            where = f"edge {s!r} -> {d!r}"
            if "input" not in data:
                raise bad(f"{where} has no 'input' attribute")
            u = data["input"]
            if isinstance(u, str):
                if u not in named_inputs:
                    if fixed_names:
                        raise bad(f"{where}: input {u!r} is not in the graph's input_names {list(input_names)}")
                    named_inputs[u] = len(named_inputs)
                kinds.add("name")
                u = named_inputs[u]
            elif _is_int(u) and u >= 0:
                kinds.add("index")
                u = int(u)
            else:
                raise bad(f"{where}: 'input' must be an input index (an integer at least 0) or an input name "
                          f"(a string), got {u!r}")
            if kinds == {"name", "index"} and not fixed_names:
                raise bad(f"{where}: inputs are given both as names and as indices; give the graph "
                          "an 'input_names' list to say which index each name has")
            src.append(index[s]); inp.append(u); dst.append(index[d]); ends.append((s, d))
        ap_names = list(ap if ap is not None else g.graph.get("ap", []))
        labels: dict[str, list[int]] = {a: [] for a in ap_names}
        for v, data in g.nodes(data=True):
            labs = data.get("labels", ())
            if isinstance(labs, str) or not all(isinstance(a, str) for a in labs):
                raise bad(f"node {v!r}: attribute 'labels' must be a list of proposition names, got {labs!r}")
            for a in labs:
                if a not in labels:
                    if ap is not None or "ap" in g.graph:
                        raise bad(f"node {v!r} has label {a!r}, not a known proposition")
                    labels[a] = []
                labels[a].append(index[v])
        m_names = len(input_names) if fixed_names else len(named_inputs)
        m = n_inputs if n_inputs is not None else g.graph.get("inputs", max([m_names, *(u + 1 for u in inp)]))
        if not _is_int(m) or m < 0:
            raise bad(f"graph attribute 'inputs' must be a whole number, got {m!r}")
        for (s, d), u in zip(ends, inp):
            if u >= m:
                raise bad(f"edge {s!r} -> {d!r}: input {u} is not below the number of inputs {m}")
        if named_inputs and m != len(named_inputs):
            raise bad(f"the graph has {m} inputs but names {len(named_inputs)} of them")
        init = [index[v] for v, d in g.nodes(data=True) if d.get("initial")] or None
        try:
            return cls.from_edges(len(nodes), m, src, inp, dst, labels, list(labels), init,
                                  g.graph.get("name", "system"), names,
                                  list(named_inputs) if named_inputs else None)
        except SystemFormatError:
            raise
        except InvalidArgument as exc:
            raise bad(str(exc)) from None


def _forward_attr(name: str, index: int) -> property:
    """``indptr`` / ``succ``: the array given at construction, else the relation
    source's forward CSR, built on first read (dataclass fields, so the
    constructor and the frozen instance behave as before)."""
    slot = "_" + name

    def get(self):
        v = self.__dict__.get(slot)
        if v is None and self.__dict__.get("relation") is not None:
            v = self.__dict__["relation"].forward()[index]
            self.__dict__[slot] = v
        return v

    def set(self, value):  # only the dataclass constructor sets it (object.__setattr__)
        self.__dict__[slot] = value

    return property(get, set, doc=f"The forward CSR's ``{name}`` (see the class text).")


CTS.indptr = _forward_attr("indptr", 0)  # type: ignore[assignment]
CTS.succ = _forward_attr("succ", 1)  # type: ignore[assignment]


# ---------------------------------------------------------------- validation
def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _index_arg(arg: str, x: Any, bound: int, what: str) -> int:
    """An index in ``[0, bound)``: an integer (never a float, never wrapping around)."""
    if not _is_int(x):
        from .arguments import type_error

        raise type_error(arg, x, f"a {what} index (an integer)")
    if not 0 <= x < bound:
        raise InvalidArgument(f"{what} {int(x)} is out of range [0, {bound})")
    return int(x)


def _lookup(ref: Any, names: tuple[str, ...] | None, bound: int, what: str) -> int:
    """Index of ``ref`` (an index, a name, or an index written as text) among ``bound`` items."""
    plural = "states" if what == "state" else "inputs"
    if isinstance(ref, str):
        if names and ref in names:
            return names.index(ref)
        if ref.strip().lstrip("-").isdigit():
            ref = int(ref)
        else:
            known = ", ".join(map(repr, (names or ())[:8])) + (", ..." if names and len(names) > 8 else "")
            raise InvalidArgument(f"no {what} {ref!r} ({plural}: {known})" if names else
                                  f"no {what} {ref!r}: the {plural} have no names, give an index in [0, {bound})")
    if not _is_int(ref):
        raise InvalidArgument(f"a {what} is an index or a name, not {ref!r}")
    if not 0 <= int(ref) < bound:
        raise InvalidArgument(f"{what} {int(ref)} is out of range (the system has {bound} {plural})")
    return int(ref)


def load_system(path: str | Path) -> CTS:
    """Read a ``tltcheck.cts/1`` JSON file, or a built-in system by name (``example``).

    The format and its validation live in :mod:`tltcheck.system_format`.

    Raises
    ------
    SystemFormatError
        if the file cannot be read, is not JSON, or any field is wrong; the
        message names the file and the field.
    """
    from .arguments import path as path_arg
    from .system_format import read_system

    return read_system(path_arg(path))
