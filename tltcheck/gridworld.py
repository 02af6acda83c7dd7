"""Grid worlds: small explicit systems for examples, tests and the corpus.

A robot moves on a ``width × height`` grid with the inputs ``stay, N, S, E,
W``; a move off the grid is not admissible. With ``slip`` the disturbance
may also keep the robot where it is (nondeterminism), with ``drift`` it may
push it one further cell in the direction of the move. Regions are lists of
cells ``(col, row)`` and become propositions.

Examples
--------
>>> s = grid_world(3, 2, {"goal": [(2, 1)]})
>>> s.n_states, s.n_inputs, s.state_name(5)
(6, 5, '(2,1)')
>>> s.post(cell_index(3, 0, 0), 3).tolist()   # E from (0,0)
[1]
"""

from __future__ import annotations

from typing import Iterable, Mapping

import numpy as np

from .errors import InvalidArgument
from .system import CTS

__all__ = ["grid_world", "cell_index", "MOVES"]

MOVES = {"stay": (0, 0), "N": (0, 1), "S": (0, -1), "E": (1, 0), "W": (-1, 0)}


def cell_index(width: int, col: int, row: int) -> int:
    """State index of the cell ``(col, row)``."""
    return row * width + col


def grid_world(
    width: int,
    height: int,
    regions: Mapping[str, Iterable[tuple[int, int]]],
    slip: bool = False,
    drift: bool = False,
    initial: Iterable[tuple[int, int]] | None = None,
    name: str = "grid",
) -> CTS:
    """Build a grid world (see the module docstring)."""
    if width < 1 or height < 1:
        raise InvalidArgument("a grid needs at least one row and one column")
    from .limits import check_size

    check_size("grid cells", int(width) * int(height), "max_cells")  # before the meshgrid allocates them
    cols, rows = np.meshgrid(np.arange(width), np.arange(height))
    cols, rows = cols.ravel(), rows.ravel()
    n = width * height
    src, inp, dst = [], [], []
    for u, (dc, dr) in enumerate(MOVES.values()):
        tc, tr = cols + dc, rows + dr
        ok = (tc >= 0) & (tc < width) & (tr >= 0) & (tr < height)
        here = np.flatnonzero(ok)
        target = tr[ok] * width + tc[ok]
        outs = [target]
        if slip and (dc or dr):
            outs.append(here)
        if drift and (dc or dr):
            fc, fr = cols[ok] + 2 * dc, rows[ok] + 2 * dr
            far = (fc >= 0) & (fc < width) & (fr >= 0) & (fr < height)
            # at the border the push is absorbed by the wall
            outs.append(np.where(far, fr * width + fc, target))
        for o in outs:
            src.append(here)
            inp.append(np.full(len(here), u))
            dst.append(o)
    labels = {}
    for a, cells in regions.items():
        idx = []
        for c, r in cells:
            if not (0 <= c < width and 0 <= r < height):
                raise InvalidArgument(f"region {a!r}: cell ({c}, {r}) is outside the {width}x{height} grid")
            idx.append(cell_index(width, c, r))
        labels[a] = idx
    init = None if initial is None else [cell_index(width, c, r) for c, r in initial]
    names = [f"({c},{r})" for r in range(height) for c in range(width)]
    return CTS.from_edges(n, len(MOVES), np.concatenate(src), np.concatenate(inp), np.concatenate(dst),
                          labels, list(regions), init, name, names, list(MOVES))
