"""The automaton baseline: the exact winning set as a parity game (docs/semantics.md §3).

The formula is translated by Spot into a deterministic, complete, coloured
parity automaton (``parity max odd``). The product *game* with the system
has

* controller vertices ``(x, q)`` for every state ``x`` and automaton state ``q``;
* disturbance vertices ``(x, q, u)`` for every admissible input ``u ∈ U(x)``;
* edges ``(x, q) → (x, q, u)`` with colour 0, and
  ``(x, q, u) → (x', δ(q, L(x')))`` for ``x' ∈ Post(x, u)`` carrying the
  colour of that automaton transition.

Colour 0 on the controller's edges never decides a play: every cycle of the
arena also crosses a disturbance edge, whose colour is ≥ 0, and the
condition reads the *largest* colour seen infinitely often. A deadlock ``x``
gives controller vertices without successors, which Spot's solver counts as
lost by their owner — the controller — as docs/semantics.md §1 requires.

A start state ``x0`` is the vertex ``(x0, δ(q0, L(x0)))``: the automaton has
already read the first letter, the label of ``x0``. The exact winning set W
holds the ``x0`` whose start vertex the controller wins. By default the arena
is cut to the vertices reachable from the start vertices of all states
(``reachable_only``); W is the same either way.

The product is built with numpy: the automaton's transition is evaluated once
per *distinct* label vector of the system (its edge guards are evaluated on
all letters at once by walking their BDDs), then every arena edge is a gather
in that table. The arena reaches Spot as HOA text written with fixed-width
records by numpy (no Python loop over edges), which Spot parses faster than
``new_edge`` calls from Python can build it (see ``docs/game.md``).

Examples
--------
>>> from tltcheck.system import CTS
>>> from tltcheck.logic import parse
>>> s = CTS.from_edges(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [1, 2, 1, 2], {"a": [1]})
>>> r = solve_game(s, parse("F G a", s.ap))
>>> r.winning.tolist()
[True, True, False]
>>> c = r.strategy(); q = c.initial_memory(0); c.control(0, q).tolist()
[0]
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import spot  # spot before buddy: spottl ships buddy inside the spot package
import buddy

from ..logic import canonical_text
from ..logic import translate as translate_safely
from ..system import CTS

__all__ = [
    "ParityAutomaton",
    "GameArena",
    "GameResult",
    "AutomatonStrategy",
    "translate",
    "build_game",
    "solve_game",
    "arena_hoa",
]


# --------------------------------------------------------------- automaton
@dataclass(frozen=True, eq=False)
class ParityAutomaton:
    """A deterministic complete parity automaton as dense tables over letters.

    Attributes
    ----------
    aut : spot.twa_graph
        The automaton Spot produced (``parity max odd``, coloured, complete).
    ap : tuple of str
        The propositions the automaton reads (a subset of the formula's).
    n_states, n_colours, initial : int
    letters : ndarray of bool, shape (n_letters, len(ap))
        The distinct label vectors of the system, projected on ``ap``.
    letter_of_state : ndarray of int, shape (n_system_states,)
        Index into ``letters`` of ``L(x)``.
    delta, colour : ndarray of int, shape (n_states, n_letters)
        ``δ(q, ℓ)`` and the colour of that transition.
    """

    aut: Any
    ap: tuple[str, ...]
    n_states: int
    n_colours: int
    initial: int
    letters: np.ndarray
    letter_of_state: np.ndarray
    delta: np.ndarray
    colour: np.ndarray

    def step(self, q: int, x: int) -> int:
        """``δ(q, L(x))``."""
        return int(self.delta[q, self.letter_of_state[x]])


def _parity_automaton(f: spot.formula) -> Any:
    """Spot's deterministic complete coloured ``parity max odd`` automaton for ``f``."""
    aut = translate_safely(f, "parity max odd", "deterministic", "colored", "complete")
    ok, is_max, is_odd = aut.acc().is_parity()
    coloured = all(len(list(e.acc.sets())) == 1 for e in aut.edges())
    if not (ok and is_max and is_odd) or aut.num_sets() == 0 or not coloured:
        # Spot 2.13 may ignore "colored" (e.g. for GFa M FX(a R Xb) it returns
        # "Fin(0) | Inf(1)" with an uncoloured transient edge): normalise here
        aut = spot.change_parity(aut, spot.parity_kind_max, spot.parity_style_odd)
        aut = spot.colorize_parity(aut, True)
    if not spot.is_deterministic(aut) or not spot.is_complete(aut):
        raise AssertionError(f"Spot returned a non-deterministic or incomplete automaton for {f}")
    return aut


def _eval_bdd(cond: Any, letters: np.ndarray, column_of_var: dict[int, int], memo: dict[int, np.ndarray]) -> np.ndarray:
    """Boolean mask over ``letters``: which letters satisfy the BDD ``cond``.

    Walks the BDD once; each node costs one ``np.where`` over all letters,
    so a guard is evaluated on every letter at the price of its node count.
    """
    key = cond.id()
    hit = memo.get(key)
    if hit is not None:
        return hit
    if cond == buddy.bddtrue:
        out = np.ones(len(letters), dtype=bool)
    elif cond == buddy.bddfalse:
        out = np.zeros(len(letters), dtype=bool)
    else:
        col = letters[:, column_of_var[buddy.bdd_var(cond)]]
        hi = _eval_bdd(buddy.bdd_high(cond), letters, column_of_var, memo)
        lo = _eval_bdd(buddy.bdd_low(cond), letters, column_of_var, memo)
        out = np.where(col, hi, lo)
    memo[key] = out
    return out


def translate(system: CTS, formula: spot.formula) -> ParityAutomaton:
    """Translate ``formula`` and tabulate its transitions on the system's letters.

    Examples
    --------
    >>> from tltcheck.system import CTS
    >>> s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1], "b": []})
    >>> pa = translate(s, spot.formula("F a"))
    >>> pa.ap, pa.letters.tolist(), pa.letter_of_state.tolist()
    (('a',), [[False], [True]], [0, 1])
    """
    aut = _parity_automaton(formula)
    ap = tuple(a.ap_name() for a in aut.ap())  # bare names: str() quotes names like "a b"
    cols = [system.ap_index(a) for a in ap]
    projected = system.labels[:, cols] if cols else np.zeros((system.n_states, 0), dtype=bool)
    if system.n_states:
        letters, letter_of_state = np.unique(projected, axis=0, return_inverse=True)
        letter_of_state = letter_of_state.reshape(-1)
    else:
        letters, letter_of_state = np.zeros((0, len(ap)), dtype=bool), np.zeros(0, dtype=np.int64)
    bdict = aut.get_dict()
    column_of_var = {bdict.varnum(a): i for i, a in enumerate(aut.ap())}
    Q, nl = aut.num_states(), len(letters)
    delta = np.full((Q, nl), -1, dtype=np.int64)
    colour = np.full((Q, nl), -1, dtype=np.int64)
    memo: dict[int, np.ndarray] = {}
    for e in aut.edges():
        mask = _eval_bdd(e.cond, letters, column_of_var, memo)
        sets = list(e.acc.sets())
        if len(sets) != 1:
            raise AssertionError(f"edge {e.src}->{e.dst} has colours {sets}; expected exactly one")
        if np.any(delta[e.src, mask] >= 0):
            raise AssertionError("the automaton is not deterministic on the system's letters")
        delta[e.src, mask] = e.dst
        colour[e.src, mask] = sets[0]
    if np.any(delta < 0):
        raise AssertionError("the automaton is not complete on the system's letters")
    return ParityAutomaton(aut, ap, Q, int(aut.num_sets()), int(aut.get_init_state_number()),
                           letters, letter_of_state.astype(np.int64), delta, colour)


# ----------------------------------------------------------------- product
@dataclass(frozen=True, eq=False)
class GameArena:
    """The product game as arrays (edges sorted by source vertex).

    Controller vertices come first (``0 .. n_controller-1``), then the
    disturbance vertices. Before pruning, vertex ``x * Q + q`` is ``(x, q)``
    and vertex ``n * Q + a * Q + q`` is ``(x, q, u)`` for the ``a``-th
    admissible pair ``(x, u)``; pruning keeps that order and renumbers.

    Attributes
    ----------
    n_controller, n_vertices, n_colours : int
    out_ptr : ndarray of int64, shape (n_vertices + 1,)
        CSR offsets of each vertex's edges in ``dst`` / ``colour``.
    dst, colour : ndarray of int64
    vertex_x, vertex_q, vertex_u : ndarray of int64
        What each vertex is: ``(x, q)`` with ``u = -1``, or ``(x, q, u)``.
    controller_id : ndarray of int64, shape (n_states * Q,)
        The vertex of ``(x, q)`` at index ``x * Q + q``, -1 if pruned.
    """

    n_controller: int
    n_vertices: int
    out_ptr: np.ndarray
    dst: np.ndarray
    colour: np.ndarray
    vertex_x: np.ndarray
    vertex_q: np.ndarray
    vertex_u: np.ndarray
    controller_id: np.ndarray
    n_colours: int

    @property
    def n_edges(self) -> int:
        return int(len(self.dst))

    def owner(self) -> np.ndarray:
        """Boolean per vertex: True for the controller (Spot's player ``True``)."""
        out = np.zeros(self.n_vertices, dtype=bool)
        out[: self.n_controller] = True
        return out

    def edge_source(self) -> np.ndarray:
        """The source vertex of every edge."""
        return np.repeat(np.arange(self.n_vertices, dtype=np.int64), np.diff(self.out_ptr))


def _ranges(starts: np.ndarray, lens: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For rows with ``lens`` entries starting at ``starts``: the row of every
    entry and its absolute position ``starts[row] + offset``."""
    total = int(lens.sum())
    row = np.repeat(np.arange(len(lens), dtype=np.int64), lens)
    first = np.zeros(len(lens), dtype=np.int64)
    if len(lens):
        np.cumsum(lens[:-1], out=first[1:])
    pos = np.arange(total, dtype=np.int64) - first[row] + starts[row]
    return row, pos


def build_game(system: CTS, pa: ParityAutomaton, reachable_only: bool = False) -> GameArena:
    """The product game of docs/semantics.md §3 as arrays, without any Python loop over edges.

    With ``reachable_only``, only the vertices reachable from the start
    vertices ``(x0, δ(q0, L(x0)))`` of all states are kept: W and the
    strategy from W only ever visit those.

    Examples
    --------
    >>> from tltcheck.system import CTS
    >>> s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1]})
    >>> pa = translate(s, spot.formula("F a"))
    >>> g = build_game(s, pa)
    >>> g.n_controller, g.n_vertices, g.n_edges
    (4, 8, 8)
    >>> g = build_game(s, pa, reachable_only=True)
    >>> g.n_controller, g.n_vertices, g.n_edges
    (2, 4, 4)
    """
    n, m, Q = system.n_states, system.n_inputs, pa.n_states
    nC = n * Q
    pairs = np.flatnonzero(system.pair_nonempty).astype(np.int64)
    A = len(pairs)
    # controller vertices: (x, q) -> (x, q, u) for the admissible pairs of x
    n_adm = system.admissible.sum(axis=1).astype(np.int64) if n else np.zeros(0, np.int64)
    first_pair = np.zeros(n, dtype=np.int64)
    if n:
        np.cumsum(n_adm[:-1], out=first_pair[1:])
    cdeg = np.repeat(n_adm, Q)
    cv, cpos = _ranges(np.repeat(first_pair, Q), cdeg)  # cpos = admissible-pair index a
    c_dst = nC + cpos * Q + cv % Q
    # disturbance vertices: (a, q) -> (x', δ(q, L(x'))) for x' in Post(pair a)
    plen = (system.indptr[pairs + 1] - system.indptr[pairs]) if A else np.zeros(0, np.int64)
    dv, dpos = _ranges(np.repeat(system.indptr[pairs], Q) if A else np.zeros(0, np.int64), np.repeat(plen, Q))
    xp = system.succ[dpos].astype(np.int64)
    q = dv % Q
    lx = pa.letter_of_state[xp]
    d_dst = xp * Q + pa.delta[q, lx]
    d_col = pa.colour[q, lx]
    deg = np.concatenate([cdeg, np.repeat(plen, Q)])
    dst = np.concatenate([c_dst, d_dst])
    colour = np.concatenate([np.zeros(len(c_dst), np.int64), d_col])
    mm = max(m, 1)
    qs = np.arange(Q, dtype=np.int64)
    vertex_x = np.concatenate([np.repeat(np.arange(n, dtype=np.int64), Q), np.repeat(pairs // mm, Q)])
    vertex_q = np.concatenate([np.tile(qs, n), np.tile(qs, A)])
    vertex_u = np.concatenate([np.full(nC, -1, np.int64), np.repeat(pairs % mm, Q)])
    V = nC + A * Q
    keep = None
    if reachable_only and V:
        starts = np.arange(n, dtype=np.int64) * Q + pa.delta[pa.initial, pa.letter_of_state]
        keep = _reachable(V, deg, dst, starts)
    if keep is not None:
        new_id = np.cumsum(keep) - 1
        edge_keep = np.repeat(keep, deg)
        deg, dst, colour = deg[keep], new_id[dst[edge_keep]], colour[edge_keep]
        vertex_x, vertex_q, vertex_u = vertex_x[keep], vertex_q[keep], vertex_u[keep]
        controller_id = np.where(keep[:nC], new_id[:nC], -1)
        nC, V = int(keep[:nC].sum()), int(keep.sum())
    else:
        controller_id = np.arange(nC, dtype=np.int64)
    out_ptr = np.zeros(V + 1, dtype=np.int64)
    np.cumsum(deg, out=out_ptr[1:])
    return GameArena(nC, V, out_ptr, dst, colour, vertex_x, vertex_q, vertex_u, controller_id, max(pa.n_colours, 1))


def _reachable(V: int, deg: np.ndarray, dst: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Boolean mask of the vertices reachable from ``starts``.

    One breadth-first search in scipy's C code from an extra source vertex
    with an edge to every start (a numpy frontier loop was ten times slower
    on random graphs of 10^6 vertices).
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import breadth_first_order

    indptr = np.zeros(V + 2, dtype=np.int64)
    np.cumsum(deg, out=indptr[1 : V + 1])
    indptr[V + 1] = indptr[V] + len(starts)
    indices = np.concatenate([dst, starts]).astype(np.int64)
    graph = csr_matrix((np.ones(len(indices), dtype=np.int8), indices, indptr), shape=(V + 1, V + 1))
    order = breadth_first_order(graph, V, directed=True, return_predecessors=False)
    seen = np.zeros(V + 1, dtype=bool)
    seen[order] = True
    return seen[:V]


def _digits(values: np.ndarray, width: int) -> np.ndarray:
    """ASCII digits of ``values`` right-aligned in ``width`` columns, blank-padded
    (HOA numbers may not have leading zeros, but blanks are free).

    >>> _digits(np.array([0, 7, 105]), 4).tobytes()
    b'   0   7 105'
    """
    # one integer division per column, in 32 bits where the values fit (several times faster)
    v = values.astype(np.int32 if width < 10 else np.int64)
    out = np.empty((len(v), width), dtype=np.uint8)
    for k in range(width - 1, -1, -1):
        q = v // 10
        out[:, k] = (v - q * 10).astype(np.uint8) + ord("0")
        if k < width - 1:
            out[v == 0, k] = ord(" ")  # nothing left: a leading position
        v = q
    return out


def arena_hoa(game: GameArena, acceptance: str) -> str:
    """The arena as HOA text with the ``spot-state-player:`` header.

    HOA is whitespace-insensitive, so every state header and edge is a
    fixed-width record of blank-padded numbers; numpy writes them all at
    once. Edges appear in ``game.dst`` order, so Spot numbers them 1, 2, …
    in that order.

    Examples
    --------
    >>> from tltcheck.system import CTS
    >>> s = CTS.from_edges(1, 1, [0], [0], [0], {"a": [0]})
    >>> g = build_game(s, translate(s, spot.formula("G a")), reachable_only=True)
    >>> print(" ".join(arena_hoa(g, "Inf(1) | Fin(0)").split()))  # doctest: +ELLIPSIS
    HOA: v1 States: 2 Start: 0 AP: 0 acc-name: parity max odd 2 ... --BODY-- State: 0 [t] 1 {0} State: 1 [t] 0 {1} --END--
    """
    V, E = game.n_vertices, game.n_edges
    wi = len(str(max(V - 1, 0)))
    wc = len(str(max(game.n_colours - 1, 0)))
    R = wi + wc + 8  # "[t] " + id + " {" + c + "}" + "\n"
    # vertex v's header is at row v + out_ptr[v]; its k-th edge (global index) at row k + v + 1
    header_row = np.arange(V, dtype=np.int64) + game.out_ptr[:-1]
    edge_row = np.arange(E, dtype=np.int64) + np.repeat(np.arange(1, V + 1, dtype=np.int64), np.diff(game.out_ptr))
    buf = np.empty((V + E, R), dtype=np.uint8)
    h = np.full((V, R), ord(" "), dtype=np.uint8)
    h[:, -1] = ord("\n")
    h[:, :7] = np.frombuffer(b"State: ", dtype=np.uint8)
    h[:, 7 : 7 + wi] = _digits(np.arange(V), wi)
    buf[header_row] = h
    del h
    e = np.full((E, R), ord(" "), dtype=np.uint8)
    e[:, -1] = ord("\n")
    e[:, :4] = np.frombuffer(b"[t] ", dtype=np.uint8)
    e[:, 4 : 4 + wi] = _digits(game.dst, wi)
    e[:, 5 + wi] = ord("{")
    e[:, 6 + wi : 6 + wi + wc] = _digits(game.colour, wc)
    e[:, 6 + wi + wc] = ord("}")
    buf[edge_row] = e
    del e
    players = "1 " * game.n_controller + "0 " * (V - game.n_controller)
    head = (
        f"HOA: v1\nStates: {V}\nStart: 0\nAP: 0\n"
        f"acc-name: parity max odd {game.n_colours}\nAcceptance: {game.n_colours} {acceptance}\n"
        f"properties: trans-labels explicit-labels trans-acc\n"
        f"spot-state-player: {players}\n--BODY--\n"
    )
    return head + buf.tobytes().decode("ascii") + "--END--\n"


def _arena_by_new_edge(game: GameArena, acceptance: str) -> Any:
    """The same arena built edge by edge from Python (kept to measure against HOA)."""
    arena = spot.make_twa_graph(spot.make_bdd_dict())
    arena.set_acceptance(game.n_colours, spot.acc_code(acceptance))
    arena.new_states(game.n_vertices)
    src = game.edge_source().tolist()
    for s, d, c in zip(src, game.dst.tolist(), game.colour.tolist()):
        arena.new_edge(s, d, buddy.bddtrue, [c])
    spot.set_state_players(arena, game.owner().tolist())
    return arena


# ------------------------------------------------------------------ result
class AutomatonStrategy:
    """The baseline's winning strategy as a finite-memory controller.

    The memory is the automaton state ``q`` after reading the labels so far:
    ``initial_memory(x0) = δ(q0, L(x0))`` and ``update(q, x, u, x') =
    δ(q, L(x'))``. At ``(x, q)`` it offers the single input Spot's positional
    strategy picks; at a vertex the controller loses it offers nothing (the
    strategy never leads there from a winning vertex). Offering every input
    that leads to a winning vertex instead would not be winning for parity
    objectives (the controller could postpone the good colour forever).

    Examples
    --------
    >>> from tltcheck.system import CTS
    >>> from tltcheck.logic import parse
    >>> s = CTS.from_edges(2, 2, [0, 0, 1], [0, 1, 0], [0, 1, 1], {"a": [1]})
    >>> c = solve_game(s, parse("F a", s.ap)).strategy()
    >>> m = c.initial_memory(0); c.control(0, m).tolist()
    [1]
    """

    def __init__(self, pa: ParityAutomaton, choice: np.ndarray, n_inputs: int):
        self._pa = pa
        self._choice = choice  # input per controller vertex x*Q+q, -1 where it loses
        self._Q = pa.n_states
        self._empty = np.zeros(0, dtype=np.int64)
        self._m = n_inputs

    def initial_memory(self, x0: int) -> int:
        return self._pa.step(self._pa.initial, int(x0))

    def control(self, x: int, memory: int) -> np.ndarray:
        u = int(self._choice[int(x) * self._Q + int(memory)])
        return self._empty if u < 0 else np.array([u], dtype=np.int64)

    def update(self, memory: int, x: int, u: int, x_next: int) -> int:
        return self._pa.step(int(memory), int(x_next))


@dataclass(eq=False)
class GameResult:
    """The solved game: the exact winning set W, sizes, timings and the strategy.

    Attributes
    ----------
    formula : str
    winning : ndarray of bool
        W over the system's states (docs/semantics.md §3).
    vertex_winning : ndarray of bool
        The winner of every arena vertex (True: the controller).
    automaton : ParityAutomaton
    game : GameArena
    timings : dict of str to float
        Seconds per stage: ``translate``, ``product``, ``arena`` (handing
        the arena to Spot; ``arena_text`` of it writes the HOA text, the rest
        is Spot's parser), ``solve``, ``total``.
    """

    formula: str
    winning: np.ndarray
    vertex_winning: np.ndarray
    automaton: ParityAutomaton
    game: GameArena
    choice: np.ndarray
    n_inputs: int
    timings: dict = field(default_factory=dict)
    arena: Any = None

    @property
    def sizes(self) -> dict:
        return {
            "automaton_states": self.automaton.n_states,
            "automaton_edges": int(self.automaton.aut.num_edges()),
            "colours": self.automaton.n_colours,
            "letters": int(len(self.automaton.letters)),
            "controller_vertices": self.game.n_controller,
            "vertices": self.game.n_vertices,
            "edges": self.game.n_edges,
        }

    def __repr__(self) -> str:
        s = self.sizes
        return (f"GameResult({self.formula!r}: W = {int(self.winning.sum())} of {len(self.winning)} states; "
                f"{s['automaton_states']} automaton states, {s['vertices']} vertices, {s['edges']} edges)")

    def strategy(self) -> AutomatonStrategy:
        """A finite-memory controller winning from every state of W."""
        return AutomatonStrategy(self.automaton, self.choice, self.n_inputs)

    def hoa(self) -> str:
        """The parity automaton in HOA (what Spot's command-line tools read)."""
        return self.automaton.aut.to_str("hoa")

    def to_dict(self) -> dict:
        """JSON-ready record: ``engine``, ``formula``, ``states``, ``winning``
        (sorted state indices), ``sizes``, ``timings``."""
        return {
            "engine": "automaton",
            "formula": self.formula,
            "states": int(len(self.winning)),
            "winning": np.flatnonzero(self.winning).tolist(),
            "sizes": self.sizes,
            "timings": {k: float(v) for k, v in self.timings.items()},
        }


def solve_game(
    system: CTS,
    formula: spot.formula | str,
    builder: str = "hoa",
    reachable_only: bool = True,
    keep_arena: bool = False,
) -> GameResult:
    """Solve the product game of ``system`` and ``formula`` on every vertex.

    Parameters
    ----------
    system : CTS
    formula : spot.formula or str
        An LTL formula over the system's propositions (a string is parsed
        with :func:`tltcheck.logic.parse`).
    builder : {"hoa", "new_edge"}
        How the arena reaches Spot: HOA text written by numpy (fast), or one
        ``new_edge`` call per edge (kept for measurement).
    reachable_only : bool
        Build only the vertices reachable from the start vertices of all
        states (the default; W and the strategy are the same, the arena is
        smaller). ``False`` builds every ``(x, q)``.
    keep_arena : bool
        Keep the solved Spot arena on the result (``.arena``).

    Returns
    -------
    GameResult

    Raises
    ------
    InvalidArgument
        for an unknown ``builder``.
    FormulaError, UnknownPropositionError
        for a formula that does not parse or names an unknown proposition.
    """
    from ..errors import InvalidArgument
    from ..logic import parse

    if builder not in ("hoa", "new_edge"):
        raise InvalidArgument(f"unknown arena builder {builder!r}; expected 'hoa' or 'new_edge'")
    f = parse(formula, system.ap)
    t0 = time.perf_counter()
    pa = translate(system, f)
    t1 = time.perf_counter()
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
    return GameResult(canonical_text(f), winning, vwin, pa, game, choice, system.n_inputs, timings, arena if keep_arena else None)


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
