"""Benchmark: SCOTS's vehicle maze, abstraction plus reach-avoid winning set.

Reference (SCOTS v0.2, C++ -O3, this kind of machine): 2.19 s for the
abstraction (35.8 million transitions), 0.20 s for the game, 260 MiB peak.
"""

from __future__ import annotations

import resource
import time

from . import benchmark

SCOTS_REFERENCE = {"abstraction_seconds": 2.19, "transitions": 35_800_000, "game_seconds": 0.20, "peak_rss_mib": 260}


@benchmark("vehicle-abstraction")
def vehicle_abstraction(quick: bool = False) -> dict:
    """SCOTS vehicle maze: abstraction (time, transitions/s) + reach-avoid winning set, peak RSS."""
    from ..abstraction.transitions import Abstraction
    from ..tlt.operators import reach
    from ..abstraction.scenario import load_scenario

    from ..resources import resolve

    path = resolve("scenario", "vehicle_maze")  # the built-in scenario, from any directory
    sc = load_scenario(path)
    grid = sc.grid()
    if quick:  # a quarter of the maze's resolution in x and y, for smoke tests
        from ..abstraction.transitions import Grid

        grid = Grid.from_bounds(sc.states["lower"], sc.states["upper"], [0.4, 0.4, 0.2], align="scots")
    t0 = time.perf_counter()
    ab = Abstraction.build(sc.model(), grid, sc.inputs(), sc.disturbance, sc.measurement_error, sc.regions(),
                           sc.label_tolerance, sc.name, progress=False)
    t_abs = time.perf_counter() - t0
    t1 = time.perf_counter()
    s = ab.system
    safe = ~s.label_set("obstacle_out")
    win = reach(s, safe, s.label_set("target_in"))
    t_game = time.perf_counter() - t1
    cells = ab.n_cells
    m = len(ab.inputs)
    # the count SCOTS reports: no transitions out of obstacle cells, none for pairs that can leave
    # (from the relation's counts and flags: reading ab.indptr/ab.succ would materialise the lists)
    deg = ab.relation.post_len[: cells * m].reshape(cells, m)
    leaves = ab.relation.leaves.reshape(cells, m)
    obstacle = ~safe[:cells]
    scots_like = int(deg[~obstacle][~leaves[~obstacle]].sum())
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {
        "scenario": sc.name,
        "cells": cells,
        "inputs": m,
        "transitions": ab.n_transitions,
        "transitions_scots_comparable": scots_like,
        "abstraction_seconds": round(t_abs, 3),
        "transitions_per_second": round(ab.n_transitions / t_abs),
        "game_seconds": round(t_game, 3),
        "winning_cells": int(win.mask[:cells].sum()),
        "obstacle_cells": int(obstacle.sum()),
        "target_cells": int(s.label_set("target_in").sum()),
        "reach_depth": win.depth,
        "peak_rss_mib": round(peak, 1),
        "scots_reference": SCOTS_REFERENCE,
    }
