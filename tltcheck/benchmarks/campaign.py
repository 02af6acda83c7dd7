"""``tltcheck bench campaign``: campaign throughput on small cases.

Cases as in a campaign (systems of at most 10 states, formulas of size at
most 15), each run through the tree, the exact game and the closed-loop
check of the TLT controller (until ``set``, selection ``any``). Reported:
cases per second in one process, and with one worker process per core
(the way ``tltcheck campaign`` runs them, without the isolation overhead
of the runner's pipes and timers).
"""

from __future__ import annotations

import os
import time

from . import benchmark


def _work(args: tuple[int, int, int]) -> int:
    seed, lo, hi = args
    from ..exact.checker import check_closed_loop
    from ..tlt.controller import TreeController
    from ..exact.game import solve_game
    from ..harness.strategies import RandomSource, draw_formula, draw_system
    from ..tlt.tree import build_tree
    import spot

    for i in range(lo, hi):
        s = draw_system(RandomSource.for_case(seed, i, 0), max_states=10, max_inputs=3, max_successors=2)
        f = draw_formula(RandomSource.for_case(seed, i, 1), ap=s.ap, max_size=15)
        build_tree(s, spot.formula(str(f))).root
        solve_game(s, spot.formula(str(f))).winning
        check_closed_loop(s, spot.formula(str(f)), TreeController(s, spot.formula(str(f))))
    return hi - lo


@benchmark("campaign")
def campaign_throughput(quick: bool = False) -> dict:
    """Cases/s for tree + exact game + closed-loop check (≤10 states, formulas ≤15)."""
    import multiprocessing as mp

    n = 200 if quick else 2000
    seed = 99
    _work((seed, 0, 20))  # warm-up: imports and Spot's first translation
    t0 = time.perf_counter()
    _work((seed, 0, n // 4))
    single = (n // 4) / (time.perf_counter() - t0)
    cores = os.cpu_count() or 1
    chunks = [(seed, lo, min(n, lo + 50)) for lo in range(0, n, 50)]
    ctx = mp.get_context("fork")
    with ctx.Pool(cores) as pool:
        pool.map(_work, [(seed, 0, 5)] * cores)  # warm the workers
        t0 = time.perf_counter()
        done = sum(pool.map(_work, chunks))
        elapsed = time.perf_counter() - t0
    return {"cases": done, "workers": cores, "cases_per_s": round(done / elapsed, 1),
            "cases_per_s_one_process": round(single, 1), "seconds": round(elapsed, 2),
            "max_states": 10, "max_formula_size": 15, "target_cases_per_s": 100}
