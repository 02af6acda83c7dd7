"""Strategies and seeded generators for controlled transition systems."""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np
from hypothesis import strategies as st

from ...errors import InvalidArgument
from ...system import CTS
from .sources import _check_range, _check_rate, _from_draw, _Source

__all__ = ["systems", "draw_system", "SYSTEM_GENERATORS"]

#: Grid moves, in the order inputs are numbered on a grid system.
_GRID_MOVES = ((1, 0), (-1, 0), (0, 1), (0, -1), (0, 0))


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


#: System generators by the name a campaign configuration uses.
SYSTEM_GENERATORS: dict[str, Callable[..., CTS]] = {"systems": draw_system}
