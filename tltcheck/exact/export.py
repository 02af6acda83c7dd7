"""Standard exchange formats for what the automaton baseline solved (Spot's habit:
every object printable in a format another tool reads).

* the parity automaton in HOA (``autfilt``, ``ltlcross`` and friends read it);
* the product game in PGSolver format (PGSolver, Oink, Spot's own parser);
* the arena exactly as handed to Spot, in HOA with ``spot-state-player:``.

PGSolver puts priorities on vertices, our arena puts colours on edges (the
colour of the automaton transition a disturbance move takes). The export
splits each controller vertex ``(x, q)`` into one copy per colour of the
edges entering it, the copy carrying that colour as its priority; copies have
the same successors, so the game is the same up to this bisimulation and the
copies of one vertex have the same winner (a priority seen once does not
decide an infinite play). A controller vertex no edge enters gets one copy of
priority 0. Disturbance vertices get priority 0, which never decides a play
(every cycle also passes a controller copy, priority ≥ 0, and the largest
priority seen infinitely often decides). Deadlocks, which PGSolver tools do
not accept as dead ends, move to a ``sink`` vertex owned by the disturbance
with a priority-0 self-loop: the controller loses there, as in the arena.

Owners follow PGSolver: 1 is player Odd, our controller (Spot's player
``True``; the condition is ``parity max odd``), 0 the disturbance. Every
vertex is named ``"x=.. q=.."`` (controller) or ``"x=.. q=.. u=.."``
(disturbance), the start vertex of a state ``x0`` is the copy named
``"x=x0 q=δ(q0, L(x0))"``.

Examples
--------
>>> from tltcheck.system import CTS
>>> from tltcheck.exact.game import solve_game
>>> s = CTS.from_edges(2, 1, [0], [0], [1], {"a": [1]})
>>> print(game_pgsolver(solve_game(s, "F a", solver="spot"), s).splitlines()[0])
parity 3;
"""

from __future__ import annotations

import numpy as np

from .game import GameResult, arena_hoa
from ..system import CTS

__all__ = ["game_pgsolver", "automaton_hoa", "arena_hoa_text", "pgsolver_start_vertices"]


def automaton_hoa(result: GameResult) -> str:
    """The deterministic parity automaton the game was built from, in HOA."""
    return result.automaton.aut.to_str("hoa") + "\n"


def arena_hoa_text(result: GameResult) -> str:
    """The arena exactly as tltcheck gave it to Spot (HOA with ``spot-state-player:``)."""
    pa = result.automaton
    acc = str(pa.aut.get_acceptance()) if pa.n_colours else "f"
    return arena_hoa(_explicit(result), acc)


def _explicit(result: GameResult):
    if result.game is None:
        from ..errors import InvalidArgument

        raise InvalidArgument("exporting the arena needs a game solved with solver='spot' (it keeps the explicit arena)")
    return result.game


def _copies(result: GameResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Controller copies: sorted keys ``v * C + colour``, the copy index of each
    disturbance edge's target, and the canonical (first) copy of each controller vertex."""
    g = _explicit(result)
    C = g.n_colours
    nC = g.n_controller
    d_lo = int(g.out_ptr[nC])
    tgt, col = g.dst[d_lo:], g.colour[d_lo:]
    entered = np.zeros(nC, dtype=bool)
    entered[tgt] = True
    keys = np.unique(np.concatenate([tgt * C + col, np.flatnonzero(~entered) * C]))
    edge_copy = np.searchsorted(keys, tgt * C + col)
    first = np.searchsorted(keys, np.arange(nC) * C)  # smallest key of each vertex
    return keys, edge_copy, first


def pgsolver_start_vertices(result: GameResult, system: CTS) -> np.ndarray:
    """PGSolver vertex id of the start vertex of every state (for cross-checking)."""
    _, _, first = _copies(result)
    pa = result.automaton
    Q = pa.n_states
    start = np.arange(system.n_states) * Q + pa.delta[pa.initial, pa.letter_of_state]
    return first[result.game.controller_id[start]]


def game_pgsolver(result: GameResult, system: CTS) -> str:
    """The product game in PGSolver format (see the module notes for the encoding)."""
    g = _explicit(result)
    C, nC = g.n_colours, g.n_controller
    keys, edge_copy, _ = _copies(result)
    n_copies = len(keys)
    D = g.n_vertices - nC
    sink = n_copies + D
    vx, vq, vu = g.vertex_x.tolist(), g.vertex_q.tolist(), g.vertex_u.tolist()
    lines = [f"parity {sink};"]
    for k, key in enumerate(keys.tolist()):
        v, c = divmod(key, C)
        succ = g.dst[g.out_ptr[v] : g.out_ptr[v + 1]]
        # disturbance vertex v has PGSolver id n_copies + (v - nC)
        targets = ",".join(map(str, (succ - nC + n_copies).tolist())) if len(succ) else str(sink)
        lines.append(f'{k} {c} 1 {targets} "x={vx[v]} q={vq[v]}";')
    d_lo = int(g.out_ptr[nC])
    for j in range(D):
        v = nC + j
        lo, hi = int(g.out_ptr[v]) - d_lo, int(g.out_ptr[v + 1]) - d_lo
        targets = ",".join(map(str, edge_copy[lo:hi].tolist()))
        lines.append(f'{n_copies + j} 0 0 {targets} "x={vx[v]} q={vq[v]} u={vu[v]}";')
    lines.append(f'{sink} 0 0 {sink} "sink";')
    return "\n".join(lines) + "\n"
