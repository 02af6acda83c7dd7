"""Model checking without control: the inputs become nondeterminism.

Forgetting the inputs leaves a nondeterministic transition system with
``x → x'`` whenever ``x' ∈ Post(x, u)`` for some ``u``. Three sets of states
are computed on it:

``all_paths_set``
    the exact answer, by Spot: the states ``x`` from which every *maximal*
    path is infinite and satisfies φ. A path that ends in a deadlock counts
    as a violation (docs/semantics.md §1: a deadlock satisfies no formula), so ``x``
    must not reach a deadlock at all. Computed as the complement of the
    states from which the product of the system with Spot's automaton for
    ``!φ`` reaches an accepting SCC, or from which a deadlock is reachable.

``universal_set``
    the root set of the *universal* TLT of Gao et al. (TAC 2022): the tree
    of docs/semantics.md §4 with ``Pre`` replaced by ``∀Pre(Y) = {x : x has a successor
    and all its successors lie in Y}`` (every input, every successor) and the
    leaves cut to ``Live∀ = νZ. ∀Pre(Z)``. It under-approximates the
    all-paths set: ``∧``, ``X``, ``U``, ``G`` are exact for "all paths", and
    only ``∨`` loses (each path may pick its own disjunct).

``existential_set``
    the root set of the *existential* TLT: ``∃Pre(Y) = {x : some successor
    lies in Y}`` (some input, some successor), leaves cut to
    ``Live∃ = νZ. ∃Pre(Z)``. It over-approximates "some infinite path
    satisfies φ" (only ``∧`` gains: two paths may witness the conjuncts),
    and every state of the all-paths set has such a path.

Hence ``universal ⊆ all-paths ⊆ existential`` for every system and formula,
which ``tests/test_modelcheck.py`` checks on random systems and formulas.
The fixpoints are plain Kleene iterations over numpy masks: each step costs
one pass over the transitions, and they are written independently of
:mod:`tltcheck.tlt.operators` so that the two can be compared.

Examples
--------
>>> from tltcheck.system import CTS
>>> s = CTS.from_edges(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [1, 2, 1, 2], {"a": [1]})
>>> all_paths_set(s, "F a").tolist()      # 0 may go to 2 and stay there
[False, True, False]
>>> existential_set(s, "F a").tolist(), universal_set(s, "F a").tolist()
([True, True, False], [False, True, False])
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np
import spot

from ..logic import atoms, parse, to_tree_form, translate
from ..system import CTS

__all__ = ["all_paths_set", "universal_set", "existential_set", "model_check", "forall_pre", "exists_pre"]


# ------------------------------------------------------------ the graph
def _graph(system: CTS) -> tuple[np.ndarray, np.ndarray]:
    """Distinct edges ``x → x'`` of the input-free graph, as (src, dst)."""
    m = max(system.n_inputs, 1)
    src = (system.pair_of_edge // m).astype(np.int64)
    dst = system.succ.astype(np.int64)
    if len(src) == 0:
        return src, dst
    key = np.unique(src * system.n_states + dst)
    return key // system.n_states, key % system.n_states


def forall_pre(system: CTS, Y: np.ndarray, graph: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """``∀Pre(Y)``: states with a successor, all of whose successors (under any input) lie in ``Y``."""
    src, dst = graph if graph is not None else _graph(system)
    n = system.n_states
    has = np.bincount(src, minlength=n) > 0
    out = np.bincount(src[~Y[dst]], minlength=n) > 0
    return has & ~out


def exists_pre(system: CTS, Y: np.ndarray, graph: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """``∃Pre(Y)``: states with some successor (under some input) in ``Y``."""
    src, dst = graph if graph is not None else _graph(system)
    return np.bincount(src[Y[dst]], minlength=system.n_states) > 0


def _lfp(step: Callable[[np.ndarray], np.ndarray], n: int) -> np.ndarray:
    Z = np.zeros(n, dtype=bool)
    while True:
        Z2 = step(Z)
        if np.array_equal(Z2, Z):
            return Z
        Z = Z2


def _gfp(step: Callable[[np.ndarray], np.ndarray], top: np.ndarray) -> np.ndarray:
    Z = top.copy()
    while True:
        Z2 = step(Z)
        if np.array_equal(Z2, Z):
            return Z
        Z = Z2


# ------------------------------------------------ universal / existential TLT
def _tlt_set(system: CTS, formula, pre_name: str) -> np.ndarray:
    f = to_tree_form(parse(formula, system.ap))
    graph = _graph(system)
    n = system.n_states
    pre_fn = forall_pre if pre_name == "forall" else exists_pre

    def pre(Y: np.ndarray) -> np.ndarray:
        return pre_fn(system, Y, graph)

    live = _gfp(pre, np.ones(n, dtype=bool))
    memo: dict = {}

    def go(g: spot.formula) -> np.ndarray:
        if g in memo:
            return memo[g]
        k = g.kind()
        if k == spot.op_tt:
            out = live.copy()
        elif k == spot.op_ff:
            out = np.zeros(n, dtype=bool)
        elif k == spot.op_ap:
            out = system.label_set(g.ap_name()) & live
        elif k == spot.op_Not:
            out = ~system.label_set(g[0].ap_name()) & live
        elif k == spot.op_And:
            out = np.logical_and.reduce([go(c) for c in g])
        elif k == spot.op_Or:
            out = np.logical_or.reduce([go(c) for c in g])
        elif k == spot.op_X:
            out = pre(go(g[0]))
        elif k == spot.op_F:
            yq = go(g[0])
            out = _lfp(lambda Z: yq | (live & pre(Z)), n)
        elif k == spot.op_U:
            yp, yq = go(g[0]), go(g[1])
            out = _lfp(lambda Z: yq | (yp & pre(Z)), n)
        elif k == spot.op_G:
            yp = go(g[0])
            out = _gfp(lambda Z: yp & pre(Z), yp)
        else:  # pragma: no cover - to_tree_form leaves no other operator
            raise AssertionError(f"unexpected operator {g.kindstr()} in tree form")
        memo[g] = out
        return out

    return go(f)


def universal_set(system: CTS, formula) -> np.ndarray:
    """Root set of the universal TLT (all inputs, all successors); ⊆ :func:`all_paths_set`.

    Examples
    --------
    >>> from tltcheck.system import CTS
    >>> s = CTS.from_edges(2, 1, [0, 0, 1], [0, 0, 0], [0, 1, 1], {"a": [0], "b": [1]})
    >>> universal_set(s, "G a | F b").tolist(), all_paths_set(s, "G a | F b").tolist()
    ([False, True], [True, True])
    """
    return _tlt_set(system, formula, "forall")


def existential_set(system: CTS, formula) -> np.ndarray:
    """Root set of the existential TLT (some input, some successor); ⊇ :func:`all_paths_set`."""
    return _tlt_set(system, formula, "exists")


# --------------------------------------------------------------- Spot check
def _letter_labels(system: CTS, names: list[str]) -> list[str]:
    """HOA label of ``L(x)`` over ``names`` for each state (a full minterm)."""
    if not names:
        return ["t"] * system.n_states
    cols = system.labels[:, [system.ap_index(a) for a in names]]
    return ["&".join(str(i) if v else f"!{i}" for i, v in enumerate(row)) for row in cols.tolist()]


def _reaches(n: int, src: np.ndarray, dst: np.ndarray, target: np.ndarray) -> np.ndarray:
    """States with a path (of length ≥ 0) to ``target``."""
    Z = target.copy()
    while True:
        Z2 = Z | (np.bincount(src[Z[dst]], minlength=n) > 0)
        if np.array_equal(Z2, Z):
            return Z
        Z = Z2


def all_paths_set(system: CTS, formula) -> np.ndarray:
    """States from which every maximal path is infinite and satisfies φ (Spot).

    The system becomes an automaton whose edge into ``x'`` reads ``L(x')``,
    with an extra initial state reading ``L(x0)`` into each ``x0`` (so the
    first letter is the label of the start state); its product with Spot's
    automaton for ``!φ`` has an accepting run from ``x0`` exactly when some
    infinite path from ``x0`` violates φ.
    """
    f = parse(formula, system.ap)
    n = system.n_states
    if n == 0:
        return np.zeros(0, dtype=bool)
    src, dst = _graph(system)
    deadlock = np.bincount(src, minlength=n) == 0
    bad = _reaches(n, src, dst, deadlock)
    names = atoms(f)
    lab = _letter_labels(system, names)
    body = [f"State: {n}"] + [f"[{lab[x]}] {x}" for x in range(n)]
    order = np.argsort(src, kind="stable")
    ptr = np.searchsorted(src[order], np.arange(n + 1))
    ds = dst[order].tolist()
    for x in range(n):
        body.append(f"State: {x}")
        body.extend(f"[{lab[y]}] {y}" for y in ds[ptr[x] : ptr[x + 1]])
    ap_decl = " ".join(f'"{a}"' for a in names)
    text = (f"HOA: v1\nStates: {n + 1}\nStart: {n}\nAP: {len(names)} {ap_decl}\n"
            f"acc-name: all\nAcceptance: 0 t\n--BODY--\n" + "\n".join(body) + "\n--END--\n")
    sys_aut = spot.automaton(text)
    neg = translate(spot.formula.Not(f))  # logic.translate: Spot 2.13 rewrites its argument in place
    prod = spot.product(sys_aut, neg)
    pairs = prod.get_product_states()
    si = spot.scc_info(prod)
    si.determine_unknown_acceptance()
    # scc_info numbers SCCs so that successors come first: one pass propagates "reaches an accepting SCC"
    bad_scc = np.zeros(si.scc_count(), dtype=bool)
    for k in range(si.scc_count()):
        bad_scc[k] = si.is_accepting_scc(k) or any(bad_scc[j] for j in si.succ(k))
    init = prod.get_init_state_number()
    for e in prod.out(init):
        x = pairs[e.dst][0]
        if bad_scc[si.scc_of(e.dst)]:
            bad[x] = True
    return ~bad


def model_check(system: CTS, formula) -> dict:
    """The three sets and their timings, as a JSON-ready record."""
    out: dict = {"formula": str(parse(formula, system.ap)), "states": system.n_states, "timings": {}}
    for name, fn in (("universal", universal_set), ("all_paths", all_paths_set), ("existential", existential_set)):
        t0 = time.perf_counter()
        mask = fn(system, formula)
        out["timings"][name] = time.perf_counter() - t0
        out[name] = np.flatnonzero(mask).tolist()
    return out
