"""The automaton baseline: the exact winning set as a parity game (docs/semantics.md §3).

The formula is translated by Spot into a deterministic, complete, coloured
parity automaton (``parity max odd``, :mod:`tltcheck.exact.automaton`) and
the product game with the system is solved on every vertex. Two solvers:

``ours`` (the default)
    the implicit product of :mod:`tltcheck.exact.product` — no edge stored,
    moves from the system's CSR and the automaton's table — solved by
    Zielonka's algorithm with attractors on arrays
    (:mod:`tltcheck.exact.parity`);
``spot``
    the explicit arena of :mod:`tltcheck.exact.arena` handed to Spot as HOA
    text and solved by ``spot.solve_parity_game``.

Each is the other's cross-check (the tests and ``tltcheck bench
exact-scale`` compare their W). A start state ``x0`` wins when the
controller wins the game from ``x0`` with the automaton in its initial state
(it has already read the first letter, the label of ``x0``, once the
controller moves). The exact winning set W holds those ``x0``.

Before anything is allocated the solver's peak memory is estimated, and a
game above ``memory_limit`` is refused with a :class:`~tltcheck.errors.SizeLimitError`
naming the sizes, instead of swapping or crashing.

Examples
--------
>>> from tltcheck.system import CTS
>>> from tltcheck.logic import parse
>>> s = CTS.from_edges(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [1, 2, 1, 2], {"a": [1]})
>>> r = solve_game(s, parse("F G a", s.ap))
>>> r.winning.tolist(), solve_game(s, "F G a", solver="spot").winning.tolist()
([True, True, False], [True, True, False])
>>> c = r.strategy(); q = c.initial_memory(0); c.control(0, q).tolist()
[0]
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import spot  # spot before buddy: spottl ships buddy inside the spot package

from .. import arguments as A
from ..errors import EnvironmentSettingError, InvalidArgument, SizeLimitError
from ..logic import canonical_text, parse
from ..system import CTS
from .arena import GameArena, arena_bytes_estimate, arena_hoa, build_game, _arena_by_new_edge
from .automaton import ParityAutomaton, translate
from .layered import solve_by_components
from .parity import solve_parity
from .product import ProductArena, product_bytes_estimate

__all__ = [
    "ParityAutomaton",
    "GameArena",
    "GameResult",
    "AutomatonStrategy",
    "SOLVERS",
    "translate",
    "build_game",
    "solve_game",
    "arena_hoa",
    "memory_limit_bytes",
]

SOLVERS = ("ours", "spot")

#: Default ceiling on a solver's estimated peak memory (``TLTCHECK_MEMORY_LIMIT_GB`` overrides it).
DEFAULT_MEMORY_LIMIT_GB = 8.0


#: The largest ceiling accepted (a petabyte): beyond it a value is a typo, and ``1e400`` overflows to inf.
MAX_MEMORY_LIMIT_GB = 1e6


def memory_limit_bytes(limit_gb: float | None = None) -> int:
    """The memory ceiling in bytes: ``limit_gb``, else ``$TLTCHECK_MEMORY_LIMIT_GB``, else 8 GB.

    Raises
    ------
    EnvironmentSettingError
        if the variable is not a positive, finite number of gigabytes up to
        :data:`MAX_MEMORY_LIMIT_GB` (``nan``, ``inf``, ``1e400``, ``-1``, ``0``).

    Examples
    --------
    >>> memory_limit_bytes(2.5)
    2500000000
    """
    if limit_gb is None:
        env = os.environ.get("TLTCHECK_MEMORY_LIMIT_GB")
        if not env:
            return int(DEFAULT_MEMORY_LIMIT_GB * 1e9)
        try:
            limit_gb = float(env)
        except ValueError:
            limit_gb = math.nan
        if not 0 < limit_gb <= MAX_MEMORY_LIMIT_GB:  # also refuses nan
            raise EnvironmentSettingError(f"TLTCHECK_MEMORY_LIMIT_GB={env!r}: must be a positive number of "
                                          f"gigabytes, at most {MAX_MEMORY_LIMIT_GB:g}")
    return int(limit_gb * 1e9)


def _refuse_if_too_large(what: str, system: CTS, pa: ParityAutomaton, need: int, limit: int) -> None:
    if need > limit:
        raise SizeLimitError(
            f"{what} for {system.n_states} states x {system.n_inputs} inputs ({system.n_transitions} transitions) "
            f"x {pa.n_states} automaton states needs about {need / 1e9:.1f} GB, above the limit of {limit / 1e9:.1f} GB "
            f"(set TLTCHECK_MEMORY_LIMIT_GB to change it)")


# ------------------------------------------------------------------ result
class AutomatonStrategy:
    """The baseline's winning strategy as a finite-memory controller.

    The memory is an automaton state. For ``solver="ours"`` it is the state
    *before* reading the current label (the product's controller vertex
    ``(x, p)``): ``initial_memory(x0) = q0`` and ``update(p, x, u, x') =
    δ(p, L(x))``. For ``solver="spot"`` it is the state *after* reading it:
    ``initial_memory(x0) = δ(q0, L(x0))`` and ``update(q, x, u, x') =
    δ(q, L(x'))``. Either way the strategy is the solver's positional one
    on its own vertices; the two cannot be merged, since two vertices
    ``(x, p1)``, ``(x, p2)`` with the same ``δ(p, L(x))`` may need different
    moves (one has just seen the good colour, the other has not).

    At a vertex it offers the single input the positional strategy picks;
    at a vertex the controller loses it offers nothing (the strategy never
    leads there from a winning vertex). Offering every input that leads to
    a winning vertex instead would not be winning for parity objectives
    (the controller could postpone the good colour forever).

    It implements the bulk interface of :class:`tltcheck.protocol.BulkController`.

    Examples
    --------
    >>> from tltcheck.system import CTS
    >>> from tltcheck.logic import parse
    >>> s = CTS.from_edges(2, 2, [0, 0, 1], [0, 1, 0], [0, 1, 1], {"a": [1]})
    >>> c = solve_game(s, parse("F a", s.ap)).strategy()
    >>> m = c.initial_memory(0); c.control(0, m).tolist()
    [1]
    >>> c.offered_mask(m)[0].tolist()
    [False, True]
    """

    def __init__(self, pa: ParityAutomaton, choice: np.ndarray, n_inputs: int, pre_read: bool = False,
                 solver: str = "spot"):
        self._pa = pa
        self._choice = choice  # input per controller vertex x*Q+q, -1 where it loses
        self._Q = pa.n_states
        self._empty = np.zeros(0, dtype=np.int64)
        self._m = n_inputs
        self.pre_read = pre_read
        self.solver = solver
        self._n = len(pa.letter_of_state)

    def initial_memory(self, x0: int) -> int:
        return int(self._pa.initial) if self.pre_read else self._pa.step(self._pa.initial, int(x0))

    def control(self, x: int, memory: int) -> np.ndarray:
        u = int(self._choice[int(x) * self._Q + int(memory)])
        return self._empty if u < 0 else np.array([u], dtype=np.int64)

    def update(self, memory: int, x: int, u: int, x_next: int) -> int:
        return self._pa.step(int(memory), int(x if self.pre_read else x_next))

    # ---------------------------------------------------------------- bulk
    def offered_mask(self, memory: int) -> np.ndarray:
        """The offered inputs of every state at ``memory`` (states × inputs)."""
        u = self._choice.reshape(self._n, self._Q)[:, int(memory)] if self._n else self._empty
        out = np.zeros((self._n, self._m), dtype=bool)
        ok = np.flatnonzero(u >= 0)
        out[ok, u[ok]] = True
        return out

    def update_classes(self, memory: int) -> tuple[np.ndarray, np.ndarray]:
        """The next memory depends on the letter of the state left (ours) or entered (Spot's)."""
        letters, none = self._pa.letter_of_state, np.zeros(self._n, dtype=np.int64)
        return (letters, none) if self.pre_read else (none, letters)

    def describe(self) -> dict:
        """How replay rebuilds it: re-solve the game with the same solver."""
        return {"kind": "game", "options": {"solver": self.solver}}


@dataclass(eq=False)
class GameResult:
    """The solved game: the exact winning set W, sizes, timings and the strategy.

    Attributes
    ----------
    formula : str
    winning : ndarray of bool
        W over the system's states (docs/semantics.md §3).
    vertex_winning : ndarray of bool
        The winner of every controller vertex (True: the controller): of the
        implicit product's ``x·Q + p`` for ``solver="ours"``, of the explicit
        arena's vertices for ``solver="spot"``.
    automaton : ParityAutomaton
    game : GameArena or None
        The explicit arena (``solver="spot"`` only).
    solver : {"ours", "spot"}
    timings : dict of str to float
        Seconds per stage: ``translate``, ``product`` (the arena: reachable
        vertices for ours, the explicit edges for Spot's), ``arena`` (Spot
        only: handing the arena to Spot; ``arena_text`` of it writes the HOA
        text), ``solve``, ``total``.
    """

    formula: str
    winning: np.ndarray
    vertex_winning: np.ndarray
    automaton: ParityAutomaton
    game: GameArena | None
    choice: np.ndarray
    n_inputs: int
    timings: dict = field(default_factory=dict)
    arena: Any = None
    solver: str = "ours"
    counts: dict = field(default_factory=dict)
    #: the system's state names (empty when it has none), for :attr:`winning_states`
    state_names: tuple = ()

    @property
    def winning_states(self) -> list[str] | list[int]:
        """The states of W, by name where the system names its states, else by index."""
        xs = np.flatnonzero(self.winning).tolist()
        return [self.state_names[x] for x in xs] if self.state_names else xs

    @property
    def sizes(self) -> dict:
        """``automaton_states``, ``automaton_edges``, ``colours``, ``letters``, and the
        arena's ``controller_vertices``, ``vertices`` and ``edges``."""
        out = {
            "automaton_states": self.automaton.n_states,
            "automaton_edges": int(self.automaton.aut.num_edges()),
            "colours": self.automaton.n_colours,
            "letters": int(len(self.automaton.letters)),
        }
        if self.game is not None:
            out.update(controller_vertices=self.game.n_controller, vertices=self.game.n_vertices,
                       edges=self.game.n_edges)
        else:
            out.update(self.counts)
        return out

    def __repr__(self) -> str:
        s = self.sizes
        return (f"GameResult({self.formula!r}: W = {int(self.winning.sum())} of {len(self.winning)} states; "
                f"{s['automaton_states']} automaton states, {s['vertices']} vertices, {s['edges']} edges)")

    def _repr_html_(self) -> str:
        from ..drawing import html_card, shown_states

        s = self.sizes
        return html_card("GameResult", [
            ("formula", self.formula),
            ("W", f"{int(self.winning.sum())} of {len(self.winning)} states: " + shown_states(self.winning_states)),
            ("game", f"{s['automaton_states']} automaton states, {s['vertices']} vertices, {s['edges']} edges "
                     f"(solver {self.solver})"),
        ])

    def strategy(self) -> AutomatonStrategy:
        """A finite-memory controller winning from every state of W."""
        return AutomatonStrategy(self.automaton, self.choice, self.n_inputs, pre_read=self.solver == "ours",
                                 solver=self.solver)

    def hoa(self) -> str:
        """The parity automaton in HOA (what Spot's command-line tools read)."""
        return self.automaton.aut.to_str("hoa")

    def to_dict(self) -> dict:
        """JSON-ready record: ``engine``, ``solver``, ``formula``, ``states``,
        ``winning`` (sorted state indices), ``sizes``, ``timings``."""
        return {
            "engine": "automaton",
            "solver": self.solver,
            "formula": self.formula,
            "states": int(len(self.winning)),
            "winning": np.flatnonzero(self.winning).tolist(),
            "sizes": self.sizes,
            "timings": {k: float(v) for k, v in self.timings.items()},
        }


def solve_game(
    system: CTS,
    formula: spot.formula | str,
    builder: str | None = None,
    reachable_only: bool | None = None,
    keep_arena: bool = False,
    *,
    solver: str | None = None,
    memory_limit_gb: float | None = None,
) -> GameResult:
    """Solve the product game of ``system`` and ``formula`` on every vertex.

    Parameters
    ----------
    system : CTS
    formula : spot.formula or str
        An LTL formula over the system's propositions (a string is parsed
        with :func:`tltcheck.logic.parse`).
    builder : {"hoa", "new_edge"}, optional
        Spot's solver only: how the arena reaches Spot — HOA text written by
        numpy (fast, the default), or one ``new_edge`` call per edge (kept
        for measurement). Giving it selects ``solver="spot"``.
    reachable_only : bool, optional
        Solve only the vertices reachable from the start vertices of all
        states (W and the strategy are the same, the game may be smaller).
        Default: True for Spot's solver (its arena is then smaller to write
        and parse), False for ours (on abstractions nearly every vertex is
        reachable, and finding them costs a pass over every transition).
    keep_arena : bool
        Keep the solved Spot arena on the result (``.arena``); selects
        ``solver="spot"``.
    solver : {"ours", "spot"}, optional
        Zielonka on the implicit product (default), or Spot's
        ``solve_parity_game`` on the explicit arena.
    memory_limit_gb : float, optional
        Refuse games whose estimated peak memory is above it (default:
        :func:`memory_limit_bytes`).

    Returns
    -------
    GameResult

    Raises
    ------
    InvalidArgument
        for an unknown ``builder`` or ``solver``.
    SizeLimitError
        when the estimated memory is above the limit (nothing was allocated).
    FormulaError, UnknownPropositionError
        for a formula that does not parse or names an unknown proposition.
    """
    A.system(system)
    A.formula(formula)
    keep_arena = A.flag("keep_arena", keep_arena)
    if reachable_only is not None:
        reachable_only = A.flag("reachable_only", reachable_only)
    if memory_limit_gb is not None and (isinstance(memory_limit_gb, bool)
                                        or not isinstance(memory_limit_gb, (int, float, np.integer, np.floating))):
        raise A.type_error("memory_limit_gb", memory_limit_gb, "a number of gigabytes")
    if memory_limit_gb is not None and not 0 < memory_limit_gb <= MAX_MEMORY_LIMIT_GB:
        raise InvalidArgument(f"memory_limit_gb must be a positive number of gigabytes, at most "
                              f"{MAX_MEMORY_LIMIT_GB:g}, not {memory_limit_gb!r}")
    if solver is not None:
        A.choice("solver", solver, SOLVERS)
    if builder is not None:
        A.choice("builder", builder, ("hoa", "new_edge"))
    if solver is None:
        solver = "spot" if (builder is not None or keep_arena) else "ours"
    if solver not in SOLVERS:
        raise InvalidArgument(f"unknown solver {solver!r}; expected one of {SOLVERS}")
    if builder is None:
        builder = "hoa"
    if builder not in ("hoa", "new_edge"):
        raise InvalidArgument(f"unknown arena builder {builder!r}; expected 'hoa' or 'new_edge'")
    if solver == "ours" and keep_arena:
        raise InvalidArgument("keep_arena needs solver='spot' (our solver builds no Spot arena)")
    f = parse(formula, system.ap)
    limit = memory_limit_bytes(memory_limit_gb)
    t0 = time.perf_counter()
    pa = translate(system, f)
    t1 = time.perf_counter()
    if reachable_only is None:
        reachable_only = solver == "spot"
    if solver == "ours":
        _refuse_if_too_large("the product game", system, pa, product_bytes_estimate(system, pa), limit)
        return _solve_ours(system, f, pa, reachable_only, t0, t1)
    _refuse_if_too_large("Spot's explicit arena", system, pa, arena_bytes_estimate(system, pa), limit)
    return _solve_spot(system, f, pa, builder, reachable_only, keep_arena, t0, t1)


def _solve_ours(system: CTS, f: spot.formula, pa: ParityAutomaton, reachable_only: bool, t0: float, t1: float) -> GameResult:
    g = ProductArena(system, pa)
    n, Q = system.n_states, pa.n_states
    if reachable_only:
        Gc, Gd = g.reachable()
    else:
        Gc = np.ones(g.nc, dtype=bool)
        Gd = np.repeat(system.pair_nonempty, Q)
    t2 = time.perf_counter()
    # the whole game: component by component; a reachable subgame: Zielonka on it
    won, move = solve_parity(g, Gc, Gd) if reachable_only else solve_by_components(g)
    t3 = time.perf_counter()
    # the strategy's memory is the product's own p (before reading L(x)), see AutomatonStrategy
    choice = np.full(n * Q, -1, dtype=np.int64)
    wc = np.flatnonzero(won.controller)
    choice[wc] = g.input_of(move[wc])
    winning = won.controller[g.start_vertices()] if n else np.zeros(0, dtype=bool)
    counts = {"controller_vertices": int(Gc.sum()), "vertices": int(Gc.sum() + Gd.sum()), "edges": g.n_edges(Gc, Gd)}
    timings = {"translate": t1 - t0, "product": t2 - t1, "solve": t3 - t2, "total": t3 - t0}
    return GameResult(canonical_text(f), winning, won.controller, pa, None, choice, system.n_inputs, timings,
                      solver="ours", counts=counts,
                      state_names=tuple(system.state_names or ()))


def _solve_spot(system: CTS, f: spot.formula, pa: ParityAutomaton, builder: str, reachable_only: bool,
                keep_arena: bool, t0: float, t1: float) -> GameResult:
    game = build_game(system, pa, reachable_only=reachable_only)
    t2 = time.perf_counter()
    acceptance = str(pa.aut.get_acceptance()) if pa.n_colours else "f"
    n, Q = system.n_states, pa.n_states
    arena = None
    t_text = 0.0
    choice = np.full(n * Q, -1, dtype=np.int64)
    if game.n_edges == 0:
        # no admissible input anywhere (or no state): every controller vertex is a dead end
        vwin = np.zeros(game.n_vertices, dtype=bool)
        t3 = t4 = time.perf_counter()
    else:
        if builder == "hoa":
            text = arena_hoa(game, acceptance)
            t_text = time.perf_counter() - t2
            arena = spot.automaton(text)
            del text
        else:
            arena = _arena_by_new_edge(game, acceptance)
        t3 = time.perf_counter()
        spot.solve_parity_game(arena, True)  # True: solve every vertex, not only the reachable part
        vwin = np.fromiter(spot.get_state_winners(arena), dtype=bool, count=game.n_vertices)
        strat = np.fromiter(spot.get_strategy(arena), dtype=np.int64, count=game.n_vertices)
        t4 = time.perf_counter()
        src = _check_edge_numbering(arena, game)
        won, u = _controller_choice(game, vwin, strat, src)
        choice[game.vertex_x[won] * Q + game.vertex_q[won]] = u
    start = np.arange(n, dtype=np.int64) * Q + pa.delta[pa.initial, pa.letter_of_state] if n else np.zeros(0, np.int64)
    sid = game.controller_id[start]
    if np.any(sid < 0):
        raise AssertionError("a start vertex is missing from the arena")
    winning = vwin[sid] if n else np.zeros(0, dtype=bool)
    timings = {"translate": t1 - t0, "product": t2 - t1, "arena": t3 - t2, "arena_text": t_text,
               "solve": t4 - t3, "total": t4 - t0}
    return GameResult(canonical_text(f), winning, vwin, pa, game, choice, system.n_inputs, timings,
                      arena if keep_arena else None, solver="spot",
                      state_names=tuple(system.state_names or ()))


def _check_edge_numbering(arena: Any, game: GameArena) -> np.ndarray:
    """The strategy is read through our own edge order: check that Spot kept it
    (on a sample of edges). Returns the source vertex of every edge."""
    E = game.n_edges
    if arena.num_edges() != E:
        raise AssertionError(f"Spot's arena has {arena.num_edges()} edges, expected {E}")
    probe = np.unique(np.concatenate([[1, E], np.linspace(1, E, num=min(E, 16)).astype(np.int64)]))
    src = game.edge_source()
    for k in probe.tolist():
        es = arena.edge_storage(int(k))
        if es.src != src[k - 1] or es.dst != game.dst[k - 1]:
            raise AssertionError("Spot renumbered the arena's edges; the strategy cannot be read")
    return src


def _controller_choice(game: GameArena, vwin: np.ndarray, strat: np.ndarray, src: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The controller vertices the controller wins and the input Spot's strategy picks at each.

    Spot's strategy holds garbage at vertices lost by their owner (see
    ``docs/game.md``), so only won controller vertices are read, and each
    entry is checked to be an edge leaving its vertex.
    """
    E = game.n_edges
    won = np.flatnonzero(vwin[: game.n_controller])
    e = strat[won]
    if np.any((e < 1) | (e > E)) or np.any(src[np.clip(e, 1, max(E, 1)) - 1] != won):
        raise AssertionError("Spot's strategy has no edge out of a vertex the controller wins")
    return won, game.vertex_u[game.dst[e - 1]]
