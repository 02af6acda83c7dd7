"""Hypothesis strategies for systems, formulas, words and cases (public).

Every strategy here is a plain Hypothesis strategy and can be used in any
test suite. The same generators also run outside Hypothesis, driven by a
seeded numpy generator: that is how a campaign (:mod:`tltcheck.harness.campaign`)
draws case ``i`` of seed ``s`` identically on every machine and every run.
Both paths call one function per kind of object, written against a small
*source* of choices (:class:`RandomSource` or Hypothesis's ``draw``), so the
knobs mean the same thing in a test and in a campaign.

Choices are arranged so that Hypothesis shrinks towards small, plain
objects: the number of states is drawn first and shrinks to the minimum;
an optional feature (an extra successor, a label, a deadlock) is "absent"
at the shrunk end; in a formula the first alternative of every choice is a
leaf, so formulas shrink towards atoms.

Strategies
----------
:func:`systems`
    controlled transition systems (:class:`~tltcheck.system.CTS`) with knobs
    for states, inputs, nondeterminism, deadlock rate, label density and an
    optional grid structure.
:func:`formulas`
    LTL formulas over all operators, with operator weights and a size bound.
:func:`randltl_formulas`
    formulas from Spot's ``randltl`` with a drawn seed.
:func:`exact_formulas`
    the fragment on which the tree is exact (``p U q``, ``F p``, ``G p``,
    ``X p`` with state formulas ``p``, ``q``; docs/semantics.md §6).
:func:`state_formulas`
    formulas without temporal operators.
:func:`lasso_words`
    ultimately periodic words ``u v^ω`` (:class:`LassoWord`).
:func:`cases`
    a system and a formula over its propositions (:class:`Case`).

Examples
--------
In a user's own test file::

    from hypothesis import given
    from tltcheck import strategies as tst
    from tltcheck.tlt.tree import build_tree

    @given(tst.cases(systems=tst.systems(max_states=6, deadlock_rate=0.1),
                     formulas=lambda ap: tst.formulas(ap, max_size=8)))
    def test_root_is_a_state_set(case):
        root = build_tree(case.system, case.formula).root
        assert root.shape == (case.system.n_states,)

The generators can be driven without Hypothesis, deterministically:

>>> src = RandomSource.for_case(seed=7, index=3)
>>> s = draw_system(src, min_states=2, max_states=4, ap=("a",))
>>> 2 <= s.n_states <= 4 and s.ap == ("a",)
True
>>> f = draw_formula(RandomSource.for_case(7, 3), ap=("a", "b"), max_size=6)
>>> from tltcheck.logic import formula_size
>>> formula_size(f) <= 6
True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Protocol, Sequence

import numpy as np
import spot
from hypothesis import strategies as st

from ..errors import InvalidArgument
from ..logic import canonical_text, formula_size
from ..system import CTS

__all__ = [
    "Case",
    "LassoWord",
    "RandomSource",
    "OPERATORS",
    "DEFAULT_WEIGHTS",
    "systems",
    "formulas",
    "randltl_formulas",
    "exact_formulas",
    "state_formulas",
    "lasso_words",
    "cases",
    "draw_system",
    "draw_formula",
    "draw_randltl",
    "draw_exact_formula",
    "draw_state_formula",
    "draw_lasso",
    "SYSTEM_GENERATORS",
    "FORMULA_GENERATORS",
    "formula_text",
]

_F = spot.formula

#: Operator name → (arity, constructor). ``!`` is on any subformula, so the
#: generated formulas are not in negation normal form (the front end's job).
OPERATORS: dict[str, tuple[int, Callable[..., spot.formula]]] = {
    "!": (1, _F.Not),
    "X": (1, _F.X),
    "F": (1, _F.F),
    "G": (1, _F.G),
    "&": (2, lambda a, b: _F.And([a, b])),
    "|": (2, lambda a, b: _F.Or([a, b])),
    "->": (2, _F.Implies),
    "<->": (2, _F.Equiv),
    "xor": (2, _F.Xor),
    "U": (2, _F.U),
    "W": (2, _F.W),
    "R": (2, _F.R),
    "M": (2, _F.M),
}

#: Default relative weights. ``leaf`` is the weight of stopping at an atom
#: (or constant) at a position whose size budget would allow an operator
#: (a budget of 1 is always a leaf); ``const`` that of ``true``/``false``
#: among the leaves, relative to one proposition.
DEFAULT_WEIGHTS: dict[str, float] = {"leaf": 0.5, "const": 0.1, **{op: 1.0 for op in OPERATORS}}

#: Grid moves, in the order inputs are numbered on a grid system.
_GRID_MOVES = ((1, 0), (-1, 0), (0, 1), (0, -1), (0, 0))


# ----------------------------------------------------------------- printing
#: Spot syntax that does not depend on the process's history (Spot orders the
#: operands of ``& | <-> xor`` by creation); campaign records use it so that
#: they are identical case for case. One implementation: ``logic.canonical_text``.
formula_text = canonical_text


# ------------------------------------------------------------------ sources
class _Source(Protocol):
    def integer(self, lo: int, hi: int) -> int: ...

    def chance(self, p: float) -> bool: ...

    def pick(self, weights: Sequence[float]) -> int: ...


def _units(weights: Sequence[float]) -> list[int]:
    # weights as integer units, so both sources choose with the same odds and
    # a zero weight can never be chosen
    units = [int(round(w * 1000)) if w > 0 else 0 for w in weights]
    if sum(units) == 0:
        raise InvalidArgument("at least one weight must be positive")
    return units


def _select(units: list[int], r: int) -> int:
    for i, w in enumerate(units):
        if r < w:
            return i
        r -= w
    raise AssertionError("unreachable: r is below the sum of the units")


class RandomSource:
    """Choices from a seeded numpy generator (campaigns, benchmarks).

    Parameters
    ----------
    rng : numpy.random.Generator

    Examples
    --------
    >>> a = RandomSource.for_case(1, 5); b = RandomSource.for_case(1, 5)
    >>> [a.integer(0, 9) for _ in range(4)] == [b.integer(0, 9) for _ in range(4)]
    True
    """

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    @classmethod
    def for_case(cls, seed: int, index: int, stream: int = 0) -> "RandomSource":
        """The source of case ``index`` of a campaign with ``seed``.

        Seeded through :class:`numpy.random.SeedSequence` with the entropy
        ``(seed, index, stream)``, so cases are independent of each other
        and of the order in which they are run.
        """
        return cls(np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), int(index), int(stream)]))))

    def integer(self, lo: int, hi: int) -> int:
        return int(self.rng.integers(lo, hi + 1))

    def chance(self, p: float) -> bool:
        return bool(p > 0 and self.rng.random() < p)

    def pick(self, weights: Sequence[float]) -> int:
        units = _units(weights)
        return _select(units, int(self.rng.integers(0, sum(units))))


class _HypothesisSource:
    """Choices drawn through Hypothesis, arranged to shrink to the first/least option."""

    def __init__(self, draw: Callable[[st.SearchStrategy], Any]):
        self.draw = draw

    def integer(self, lo: int, hi: int) -> int:
        return lo if hi <= lo else self.draw(st.integers(lo, hi))

    def chance(self, p: float) -> bool:
        if p <= 0:
            return False
        if p >= 1:
            return True
        # 0 (where Hypothesis shrinks to) means "no"
        return self.draw(st.integers(0, 9999)) >= 10000 - int(round(p * 10000))

    def pick(self, weights: Sequence[float]) -> int:
        units = _units(weights)
        return _select(units, self.draw(st.integers(0, sum(units) - 1)))


# ------------------------------------------------------------------ systems
def _check_range(name_lo: str, lo: int, name_hi: str, hi: int, least: int) -> None:
    if int(lo) != lo or int(hi) != hi:
        raise InvalidArgument(f"{name_lo} and {name_hi} must be integers")
    if lo < least:
        raise InvalidArgument(f"{name_lo} must be at least {least}, got {lo}")
    if hi < lo:
        raise InvalidArgument(f"{name_hi}={hi} is below {name_lo}={lo}")


def _check_rate(name: str, p: float) -> None:
    if not (0.0 <= float(p) <= 1.0):
        raise InvalidArgument(f"{name} must lie in [0, 1], got {p}")


def _validate_system_knobs(min_states, max_states, min_inputs, max_inputs, max_successors,
                           nondeterminism, deadlock_rate, input_rate, label_density, ap, grid) -> tuple[str, ...]:
    _check_range("min_states", min_states, "max_states", max_states, 1)
    _check_range("min_inputs", min_inputs, "max_inputs", max_inputs, 1)
    if max_successors < 1:
        raise InvalidArgument(f"max_successors must be at least 1, got {max_successors}")
    for name, p in (("nondeterminism", nondeterminism), ("deadlock_rate", deadlock_rate),
                    ("input_rate", input_rate), ("label_density", label_density)):
        _check_rate(name, p)
    ap = tuple(ap)
    if not ap or not all(isinstance(a, str) and a for a in ap) or len(set(ap)) != len(ap):
        raise InvalidArgument(f"ap must be a non-empty sequence of distinct names, got {ap!r}")
    if grid and min_inputs > len(_GRID_MOVES):
        raise InvalidArgument(f"a grid system has at most {len(_GRID_MOVES)} inputs, min_inputs={min_inputs}")
    return ap


def draw_system(
    src: _Source,
    *,
    min_states: int = 1,
    max_states: int = 6,
    min_inputs: int = 1,
    max_inputs: int = 3,
    max_successors: int = 3,
    nondeterminism: float = 0.3,
    deadlock_rate: float = 0.05,
    input_rate: float = 0.6,
    label_density: float = 0.4,
    ap: Sequence[str] = ("a", "b"),
    grid: bool = False,
    name: str = "random",
) -> CTS:
    """Draw one system from ``src`` (the generator behind :func:`systems`).

    See :func:`systems` for the parameters.
    """
    ap = _validate_system_knobs(min_states, max_states, min_inputs, max_inputs, max_successors,
                                nondeterminism, deadlock_rate, input_rate, label_density, ap, grid)
    if grid:
        return _draw_grid(src, min_states, max_states, min_inputs, min(max_inputs, len(_GRID_MOVES)),
                          max_successors, nondeterminism, deadlock_rate, input_rate, label_density, ap, name)
    n = src.integer(min_states, max_states)
    m = src.integer(min_inputs, max_inputs)
    src_l: list[int] = []
    inp_l: list[int] = []
    dst_l: list[int] = []
    for x in range(n):
        if src.chance(deadlock_rate):
            continue
        for u in range(m):
            # input 0 is always admissible at a non-deadlock state, so the
            # deadlock rate alone decides how many states block
            if u > 0 and not src.chance(input_rate):
                continue
            k = 1
            while k < max_successors and src.chance(nondeterminism):
                k += 1
            for _ in range(k):
                src_l.append(x)
                inp_l.append(u)
                dst_l.append(src.integer(0, n - 1))
    labels = np.zeros((n, len(ap)), dtype=bool)
    for x in range(n):
        for j in range(len(ap)):
            labels[x, j] = src.chance(label_density)
    return CTS.from_edges(n, m, src_l, inp_l, dst_l, labels, ap, None, name)


def _draw_grid(src, min_states, max_states, min_inputs, max_inputs, max_successors,
               nondeterminism, deadlock_rate, input_rate, label_density, ap, name) -> CTS:
    # a width first, then a height that keeps the cell count within bounds
    width = src.integer(1, max_states)
    lo_h = max(1, -(-min_states // width))
    hi_h = max(lo_h, max_states // width)
    height = src.integer(lo_h, hi_h)
    n = width * height
    m = src.integer(min_inputs, max_inputs)
    src_l: list[int] = []
    inp_l: list[int] = []
    dst_l: list[int] = []

    def cell(c: int, r: int) -> int | None:
        return r * width + c if 0 <= c < width and 0 <= r < height else None

    for x in range(n):
        if src.chance(deadlock_rate):
            continue  # an obstacle: no input is admissible
        c, r = x % width, x // width
        first = True
        for u in range(m):
            dc, dr = _GRID_MOVES[u]
            target = cell(c + dc, r + dr)
            if target is None:
                continue  # the move would leave the grid: not admissible
            # the first move that stays on the grid is always admissible, so
            # the deadlock rate alone decides which cells block
            if not first and not src.chance(input_rate):
                continue
            first = False
            src_l.append(x); inp_l.append(u); dst_l.append(target)
            # the disturbance pushes to a neighbour of the intended cell
            k = 1
            while k < max_successors and src.chance(nondeterminism):
                k += 1
                dc2, dr2 = _GRID_MOVES[src.integer(0, 3)]
                other = cell(target % width + dc2, target // width + dr2)
                if other is not None:
                    src_l.append(x); inp_l.append(u); dst_l.append(other)
    labels = np.zeros((n, len(ap)), dtype=bool)
    for x in range(n):
        for j in range(len(ap)):
            labels[x, j] = src.chance(label_density)
    return CTS.from_edges(n, m, src_l, inp_l, dst_l, labels, ap, None, name)


def _from_draw(draw_fn: Callable[..., Any], **knobs: Any) -> st.SearchStrategy:
    """The Hypothesis strategy of a ``draw_*`` generator: one generator serves
    both Hypothesis (which then shrinks it) and the seeded campaign source."""

    @st.composite
    def _strategy(draw):
        return draw_fn(_HypothesisSource(draw), **knobs)

    return _strategy()


def systems(
    *,
    min_states: int = 1,
    max_states: int = 6,
    min_inputs: int = 1,
    max_inputs: int = 3,
    max_successors: int = 3,
    nondeterminism: float = 0.3,
    deadlock_rate: float = 0.05,
    input_rate: float = 0.6,
    label_density: float = 0.4,
    ap: Sequence[str] = ("a", "b"),
    grid: bool = False,
) -> st.SearchStrategy[CTS]:
    """Strategy for finite controlled transition systems.

    The number of states is drawn first, then the number of inputs, then
    each state's transitions, then the labels; every state is initial.

    Parameters
    ----------
    min_states, max_states : int
        Bounds on the number of states (on a grid: on width × height).
    min_inputs, max_inputs : int
        Bounds on the number of inputs (at most 5 on a grid).
    max_successors : int
        Largest ``|Post(x, u)|``.
    nondeterminism : float
        Chance of each further successor of a pair, up to ``max_successors``.
    deadlock_rate : float
        Chance that a state has no admissible input (docs/semantics.md §1).
    input_rate : float
        Chance that an input other than 0 is admissible at a live state.
    label_density : float
        Chance that a state carries each proposition.
    ap : sequence of str
        Proposition names.
    grid : bool
        States are the cells of a width × height grid, inputs are the moves
        E, W, N, S, stay (a move off the grid is not admissible), and the
        disturbance adds neighbours of the intended cell. A cell from which
        none of the ``n_inputs`` moves stays on the grid (a border cell when
        the only input is E) blocks.

    Returns
    -------
    SearchStrategy of CTS

    Raises
    ------
    InvalidArgument
        at once, for bounds out of order, rates outside [0, 1] or bad names.

    Examples
    --------
    Hypothesis shrinks towards few states and few transitions:

    >>> from hypothesis import find
    >>> s = find(systems(max_states=4, ap=("p",)), lambda s: s.n_states >= 2 and len(s.deadlocks()) > 0)
    >>> s.n_states >= 2 and len(s.deadlocks()) > 0   # typically (2 states, 1 transition, 1 deadlock)
    True
    >>> systems(min_states=4, max_states=2)
    Traceback (most recent call last):
    ...
    tltcheck.errors.InvalidArgument: max_states=2 is below min_states=4
    """
    knobs = dict(min_states=min_states, max_states=max_states, min_inputs=min_inputs, max_inputs=max_inputs,
                 max_successors=max_successors, nondeterminism=nondeterminism, deadlock_rate=deadlock_rate,
                 input_rate=input_rate, label_density=label_density, ap=tuple(ap), grid=grid)
    _validate_system_knobs(**knobs)

    return _from_draw(draw_system, **knobs)


# ----------------------------------------------------------------- formulas
def _weights(weights: Mapping[str, float] | None) -> dict[str, float]:
    w = dict(DEFAULT_WEIGHTS)
    if weights:
        for k, v in weights.items():
            if k not in w:
                raise InvalidArgument(f"unknown operator weight {k!r}; known: {', '.join(w)}")
            if not (float(v) >= 0):
                raise InvalidArgument(f"the weight of {k!r} must be non-negative, got {v}")
            w[k] = float(v)
    return w


def _check_ap(ap: Sequence[str]) -> tuple[str, ...]:
    ap = tuple(ap)
    if not ap or not all(isinstance(a, str) and a for a in ap):
        raise InvalidArgument(f"ap must be a non-empty sequence of names, got {ap!r}")
    return ap


def _leaf(src: _Source, ap: tuple[str, ...], w_const: float) -> spot.formula:
    i = src.pick([1.0] * len(ap) + [w_const, w_const] if w_const > 0 else [1.0] * len(ap))
    if i < len(ap):
        return _F.ap(ap[i])
    return _F.tt() if i == len(ap) else _F.ff()


def _formula(src: _Source, ap: tuple[str, ...], budget: int, w: dict[str, float], ops: list[str]) -> spot.formula:
    # the leaf is alternative 0: Hypothesis shrinks every position to an atom
    alts = ["leaf"] + [op for op in ops if OPERATORS[op][0] < budget]
    i = src.pick([w["leaf"]] + [w[op] for op in alts[1:]]) if len(alts) > 1 else 0
    if i == 0:
        return _leaf(src, ap, w["const"])
    op = alts[i]
    arity, make = OPERATORS[op]
    if arity == 1:
        return make(_formula(src, ap, budget - 1, w, ops))
    left = _formula(src, ap, src.integer(1, budget - 2), w, ops)
    right = _formula(src, ap, max(1, budget - 1 - formula_size(left)), w, ops)
    return make(left, right)


def draw_formula(src: _Source, *, ap: Sequence[str] = ("a", "b"), max_size: int = 10, min_size: int = 1,
                 weights: Mapping[str, float] | None = None) -> spot.formula:
    """Draw one formula from ``src`` (the generator behind :func:`formulas`)."""
    ap = _check_ap(ap)
    _check_range("min_size", min_size, "max_size", max_size, 1)
    w = _weights(weights)
    ops = [op for op in OPERATORS if w[op] > 0]
    # the size target comes first, so it shrinks towards min_size
    return _formula(src, ap, src.integer(int(min_size), int(max_size)), w, ops)


def formulas(ap: Sequence[str] = ("a", "b"), *, max_size: int = 10, min_size: int = 1,
             weights: Mapping[str, float] | None = None) -> st.SearchStrategy[spot.formula]:
    """Strategy for LTL formulas over every operator of docs/semantics.md §2.

    A size target ``min_size..max_size`` is drawn first; each position is
    then a leaf or an operator, chosen with ``weights``, with the leaf first
    so that formulas shrink to atoms; the target is split between the
    operands of a binary operator. Spot's constructors apply their trivial
    simplifications (``a & a = a``), so the result may be smaller than the
    target, never larger.

    Parameters
    ----------
    ap : sequence of str
        Propositions the formula may use.
    max_size : int
        Bound on :func:`tltcheck.logic.formula_size`.
    min_size : int
        Smallest size target (Spot's simplifications may still go below it).
    weights : mapping, optional
        Relative weights overriding :data:`DEFAULT_WEIGHTS` (keys: the
        operators of :data:`OPERATORS`, ``leaf`` and ``const``); weight 0
        excludes an operator.

    Returns
    -------
    SearchStrategy of spot.formula

    Examples
    --------
    >>> from hypothesis import find
    >>> f = find(formulas(["p", "q"], max_size=4), lambda f: f.kind() == spot.op_U)
    >>> f.kind() == spot.op_U and formula_size(f) <= 4   # shrinks to an until of literals
    True
    >>> formulas(["p"], weights={"until": 1})
    Traceback (most recent call last):
    ...
    tltcheck.errors.InvalidArgument: unknown operator weight 'until'; known: leaf, const, !, X, F, G, &, |, ->, <->, xor, U, W, R, M
    """
    ap = _check_ap(ap)
    _check_range("min_size", min_size, "max_size", max_size, 1)
    _weights(weights)

    return _from_draw(draw_formula, ap=ap, max_size=max_size, min_size=min_size, weights=weights)


def draw_randltl(src: _Source, *, ap: Sequence[str] = ("a", "b"), max_size: int = 15,
                 priorities: str | None = None, max_seed: int = 2**31 - 1) -> spot.formula:
    """Draw one formula with ``spot.randltl`` seeded from ``src``.

    Spot's generator simplifies after drawing a tree of the requested size;
    the first formula within ``max_size`` among a few is returned (the
    first proposition if none is).
    """
    ap = _check_ap(ap)
    seed = src.integer(0, max_seed)
    kwargs: dict[str, Any] = {"seed": seed, "tree_size": (1, int(max_size))}
    if priorities:
        kwargs["ltl_priorities"] = priorities
    gen = spot.randltl(list(ap), n=8, **kwargs)
    for f in gen:
        if formula_size(f) <= max_size:
            return f
    return _F.ap(ap[0])


def randltl_formulas(ap: Sequence[str] = ("a", "b"), *, max_size: int = 15,
                     priorities: str | None = None) -> st.SearchStrategy[spot.formula]:
    """Strategy for formulas drawn from ``spot.randltl`` with a drawn seed.

    Parameters
    ----------
    ap : sequence of str
    max_size : int
        Tree size handed to ``randltl`` and bound on the result's size.
    priorities : str, optional
        Spot's ``ltl_priorities`` string, e.g. ``"U=3,G=1,xor=0"``.

    Examples
    --------
    >>> from hypothesis import find
    >>> f = find(randltl_formulas(["a", "b"], max_size=8), lambda f: not f.is_boolean())
    >>> formula_size(f) <= 8
    True
    """
    ap = _check_ap(ap)

    return _from_draw(draw_randltl, ap=ap, max_size=max_size, priorities=priorities)


_STATE_OPS = ["!", "&", "|"]


def draw_state_formula(src: _Source, *, ap: Sequence[str] = ("a", "b"), max_size: int = 4) -> spot.formula:
    """Draw a formula without temporal operators (behind :func:`state_formulas`)."""
    ap = _check_ap(ap)
    w = _weights({op: (1.0 if op in _STATE_OPS else 0.0) for op in OPERATORS})
    return _formula(src, ap, src.integer(1, max(1, int(max_size))), w, _STATE_OPS)


def state_formulas(ap: Sequence[str] = ("a", "b"), *, max_size: int = 4) -> st.SearchStrategy[spot.formula]:
    """Strategy for state formulas (``! & |`` over atoms and constants).

    Examples
    --------
    >>> from hypothesis import find
    >>> f = find(state_formulas(["a", "b"]), lambda f: f.kind() == spot.op_Or)
    >>> f.is_boolean() and formula_size(f) <= 4   # typically a | b
    True
    """
    ap = _check_ap(ap)

    return _from_draw(draw_state_formula, ap=ap, max_size=max_size)


#: The shapes of the exact fragment, in shrinking order.
EXACT_SHAPES = ("F", "G", "X", "U")


def draw_exact_formula(src: _Source, *, ap: Sequence[str] = ("a", "b"), max_state_size: int = 3) -> spot.formula:
    """Draw ``F p``, ``G p``, ``X p`` or ``p U q`` with state formulas ``p``, ``q``."""
    shape = EXACT_SHAPES[src.pick([1.0] * len(EXACT_SHAPES))]
    p = draw_state_formula(src, ap=ap, max_size=max_state_size)
    if shape == "U":
        return _F.U(p, draw_state_formula(src, ap=ap, max_size=max_state_size))
    return OPERATORS[shape][1](p)


def exact_formulas(ap: Sequence[str] = ("a", "b"), *, max_state_size: int = 3) -> st.SearchStrategy[spot.formula]:
    """Strategy for the fragment where the tree is exact (docs/semantics.md §6).

    Spot may fold a constant operand (``F true`` is ``true``), so a drawn
    formula can also be a plain state formula, on which the tree is exact too.

    Examples
    --------
    >>> from hypothesis import find
    >>> f = find(exact_formulas(["a", "b"]), lambda f: f.kind() == spot.op_U)
    >>> all(g.is_boolean() for g in f)   # typically a U b
    True
    """
    ap = _check_ap(ap)

    return _from_draw(draw_exact_formula, ap=ap, max_state_size=max_state_size)


#: Formula generators by the name a campaign configuration uses.
FORMULA_GENERATORS: dict[str, Callable[..., spot.formula]] = {
    "formulas": draw_formula,
    "randltl": draw_randltl,
    "exact": draw_exact_formula,
    "state": draw_state_formula,
}

#: System generators by the name a campaign configuration uses.
SYSTEM_GENERATORS: dict[str, Callable[..., CTS]] = {"systems": draw_system}


# -------------------------------------------------------------------- words
@dataclass(frozen=True)
class LassoWord:
    """An ultimately periodic word ``prefix · cycle^ω`` over sets of propositions.

    Examples
    --------
    >>> w = LassoWord((frozenset({"a"}),), (frozenset(), frozenset({"b"})), ("a", "b"))
    >>> w.to_spot()
    'a & !b; cycle{!a & !b; !a & b}'
    >>> w.satisfies("a & X G F b"), w.satisfies("G a")
    (True, False)
    """

    prefix: tuple[frozenset, ...]
    cycle: tuple[frozenset, ...]
    ap: tuple[str, ...]

    def __post_init__(self) -> None:
        if not self.cycle:
            raise InvalidArgument("the cycle of a lasso word must not be empty")

    def letter(self, i: int) -> frozenset:
        """The ``i``-th letter (0-based)."""
        if i < len(self.prefix):
            return self.prefix[i]
        return self.cycle[(i - len(self.prefix)) % len(self.cycle)]

    def _letter_text(self, s: frozenset) -> str:
        return " & ".join(a if a in s else f"!{a}" for a in self.ap) or "1"

    def to_spot(self) -> str:
        """The word in Spot's syntax (``spot.parse_word``)."""
        pre = "".join(self._letter_text(s) + "; " for s in self.prefix)
        return pre + "cycle{" + "; ".join(self._letter_text(s) for s in self.cycle) + "}"

    def satisfies(self, formula: str | spot.formula) -> bool:
        """Whether the word satisfies ``formula``, decided by Spot."""
        f = spot.formula(formula) if isinstance(formula, str) else formula
        d = spot.make_bdd_dict()
        aut = spot.parse_word(self.to_spot(), d).as_automaton()
        neg = spot.translate(spot.formula.Not(f), dict=d)
        return not aut.intersects(neg)

    def to_dict(self) -> dict:
        return {"prefix": [sorted(s) for s in self.prefix], "cycle": [sorted(s) for s in self.cycle], "ap": list(self.ap)}


def draw_lasso(src: _Source, *, ap: Sequence[str] = ("a", "b"), max_prefix: int = 3, max_cycle: int = 3,
               density: float = 0.5) -> LassoWord:
    """Draw one lasso word (behind :func:`lasso_words`)."""
    ap = _check_ap(ap)
    if max_prefix < 0 or max_cycle < 1:
        raise InvalidArgument("max_prefix must be >= 0 and max_cycle >= 1")
    n_pre = src.integer(0, max_prefix)
    n_cyc = src.integer(1, max_cycle)

    def letter() -> frozenset:
        return frozenset(a for a in ap if src.chance(density))

    prefix = tuple(letter() for _ in range(n_pre))
    return LassoWord(prefix, tuple(letter() for _ in range(n_cyc)), ap)


def lasso_words(ap: Sequence[str] = ("a", "b"), *, max_prefix: int = 3, max_cycle: int = 3,
                density: float = 0.5) -> st.SearchStrategy[LassoWord]:
    """Strategy for lasso words; shrinks to an empty prefix and a one-letter, empty-set cycle.

    Examples
    --------
    >>> from hypothesis import find
    >>> w = find(lasso_words(["a"]), lambda w: len(w.cycle) > 1)
    >>> w.to_spot().startswith("cycle{") or w.to_spot().endswith("}")   # typically cycle{!a; !a}
    True
    """
    ap = _check_ap(ap)
    _check_rate("density", density)
    if max_prefix < 0 or max_cycle < 1:
        raise InvalidArgument("max_prefix must be >= 0 and max_cycle >= 1")

    return _from_draw(draw_lasso, ap=ap, max_prefix=max_prefix, max_cycle=max_cycle, density=density)


# -------------------------------------------------------------------- cases
@dataclass(eq=False)
class Case:
    """A system and a formula over its propositions.

    Attributes
    ----------
    system : CTS
    formula : spot.formula
    meta : dict
        Where the case came from (campaign, seed, index), JSON-ready.
    """

    system: CTS
    formula: spot.formula
    meta: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready record (the system in ``tltcheck.cts/1``)."""
        return {"formula": formula_text(self.formula), "system": self.system.to_dict(), "meta": dict(self.meta)}

    @classmethod
    def from_dict(cls, data: Mapping, source: str = "<dict>") -> "Case":
        from ..logic import parse

        system = CTS.from_dict(data["system"], source)
        return cls(system, parse(data["formula"], system.ap), dict(data.get("meta", {})))

    def __repr__(self) -> str:
        s = self.system
        return f"Case({s.n_states} states, {s.n_inputs} inputs, {s.n_transitions} transitions, {str(self.formula)!r})"


def cases(systems: st.SearchStrategy[CTS] | None = None,
          formulas: Callable[[tuple[str, ...]], st.SearchStrategy[spot.formula]] | st.SearchStrategy[spot.formula] | None = None,
          ) -> st.SearchStrategy[Case]:
    """Strategy for (system, formula) cases: the system first, then a
    formula over the system's propositions.

    Parameters
    ----------
    systems : SearchStrategy of CTS, optional
        Default :func:`systems` with its defaults.
    formulas : callable or SearchStrategy, optional
        A function from the system's propositions to a formula strategy, or
        a fixed formula strategy. Default ``lambda ap: formulas(ap)``.

    Examples
    --------
    >>> from hypothesis import find
    >>> c = find(cases(systems(max_states=3), lambda ap: exact_formulas(ap)), lambda c: c.system.n_states > 1)
    >>> c.system.n_states > 1, formula_size(c.formula) <= 8   # typically 2 states and Fa
    (True, True)
    """
    sys_st = globals()["systems"]() if systems is None else systems
    if formulas is None:
        formulas = globals()["formulas"]
    fml = formulas

    @st.composite
    def _cases(draw):
        system = draw(sys_st)
        f = draw(fml if isinstance(fml, st.SearchStrategy) else fml(system.ap))
        return Case(system, f)

    return _cases()
