"""Strategies and seeded generators for LTL formulas."""

from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

import spot
from hypothesis import strategies as st

from ...errors import InvalidArgument
from ...logic import canonical_text, formula_size
from .sources import _check_ap, _check_range, _from_draw, _Source

__all__ = ["OPERATORS", "DEFAULT_WEIGHTS", "EXACT_SHAPES", "formulas", "randltl_formulas", "exact_formulas",
           "exact_combinations", "state_formulas", "draw_formula", "draw_randltl", "draw_exact_formula",
           "draw_exact_combination", "draw_state_formula", "FORMULA_GENERATORS", "formula_text"]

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


# ----------------------------------------------------------------- printing
#: Spot syntax that does not depend on the process's history (Spot orders the
#: operands of ``& | <-> xor`` by creation); campaign records use it so that
#: they are identical case for case. One implementation: ``logic.canonical_text``.
formula_text = canonical_text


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
        # Spot tokenises the priorities string in place (it writes NULs into
        # the buffer of the Python str it is handed): give it a fresh copy, or
        # the caller's string is corrupted and the next draw fails to parse
        kwargs["ltl_priorities"] = priorities.encode().decode()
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


def draw_exact_combination(src: _Source, *, ap: Sequence[str] = ("a", "b"), max_state_size: int = 3,
                           max_depth: int = 3) -> spot.formula:
    """Draw an exact combination (behind :func:`exact_combinations`).

    One formula ``t`` of :func:`draw_exact_formula`, then up to ``max_depth``
    times either ``s & f`` / ``s | f`` with a state formula ``s``, or the
    case split ``(s & f) | (s' & t)`` (``t`` repeated).
    """
    _check_range("max_state_size", max_state_size, "max_state_size", max_state_size, 1)
    if max_depth < 0:
        raise InvalidArgument(f"max_depth must be non-negative, got {max_depth}")
    t = draw_exact_formula(src, ap=ap, max_state_size=max_state_size)
    f = t
    for _ in range(src.integer(0, int(max_depth))):
        s = draw_state_formula(src, ap=ap, max_size=max_state_size)
        how = src.pick([1.0, 1.0, 1.0])
        if how == 0:
            f = _F.And([s, f])
        elif how == 1:
            f = _F.Or([s, f])
        else:
            f = _F.Or([_F.And([s, f]), _F.And([draw_state_formula(src, ap=ap, max_size=max_state_size), t])])
    return f


def exact_combinations(ap: Sequence[str] = ("a", "b"), *, max_state_size: int = 3,
                       max_depth: int = 3) -> st.SearchStrategy[spot.formula]:
    """Strategy for ``&``/``|`` combinations of state formulas and one formula of
    :func:`exact_formulas`: where ``certified = root = W`` is a theorem
    (:func:`tltcheck.harness.properties.exact_combination`, docs/testing.md).

    Examples
    --------
    >>> from hypothesis import find
    >>> f = find(exact_combinations(["a", "b"]), lambda f: f.kind() == spot.op_Or and not f.is_boolean())
    >>> f.kind() == spot.op_Or   # typically a | F a
    True
    """
    ap = _check_ap(ap)
    if max_depth < 0:
        raise InvalidArgument(f"max_depth must be non-negative, got {max_depth}")

    return _from_draw(draw_exact_combination, ap=ap, max_state_size=max_state_size, max_depth=max_depth)


#: Formula generators by the name a campaign configuration uses.
FORMULA_GENERATORS: dict[str, Callable[..., spot.formula]] = {
    "formulas": draw_formula,
    "randltl": draw_randltl,
    "exact": draw_exact_formula,
    "exact-combination": draw_exact_combination,
    "state": draw_state_formula,
}
