"""Benchmarks of the automaton baseline (``tltcheck bench game``)."""

from __future__ import annotations

import os

import numpy as np

from . import benchmark
from ..exact.game import solve_game
from ..system import CTS

#: a formula whose automaton has three states and three colours
FORMULA = "(G F a & F G !b) | a U b"


def random_system(n: int, m: int = 2, k: int = 2, seed: int = 0) -> CTS:
    """``n`` states, ``m`` inputs, ``k`` random successors per pair, two random labels."""
    rng = np.random.default_rng(seed)
    src = np.repeat(np.arange(n), m * k)
    inp = np.tile(np.repeat(np.arange(m), k), n)
    dst = rng.integers(0, n, size=n * m * k)
    labels = {"a": np.flatnonzero(rng.random(n) < 0.5), "b": np.flatnonzero(rng.random(n) < 0.3)}
    return CTS.from_edges(n, m, src, inp, dst, labels, name=f"random-{n}")


def _tree_seconds(system: CTS) -> tuple[float, int]:
    """Time of the tree engine's root set on the same system and formula (Live included)."""
    import time

    from ..tlt.tree import build_tree

    t0 = time.perf_counter()
    root = build_tree(system, FORMULA).root
    return time.perf_counter() - t0, int(root.sum())


def _row(system: CTS, builder: str, reachable_only: bool = True, with_tree: bool = False) -> dict:
    r = solve_game(system, FORMULA, builder=builder, reachable_only=reachable_only)
    t = r.timings
    sz = r.sizes
    return {
        "builder": builder,
        "reachable_only": reachable_only,
        "states": system.n_states,
        "transitions": system.n_transitions,
        **{k: sz[k] for k in ("automaton_states", "letters", "vertices", "edges")},
        "seconds": {k: round(v, 4) for k, v in t.items()},
        "product_plus_solve_s": round(t["product"] + t["arena"] + t["solve"], 4),
        "vertices_per_s": round(sz["vertices"] / t["total"]) if t["total"] else None,
        "arena_us_per_edge": round(1e6 * t["arena"] / max(sz["edges"], 1), 3),
        "hoa_text_us_per_edge": round(1e6 * t["arena_text"] / max(sz["edges"], 1), 3),
        "solve_us_per_edge": round(1e6 * t["solve"] / max(sz["edges"], 1), 3),
        "winning": int(r.winning.sum()),
        **(_tree_columns(system, t["total"]) if with_tree else {}),
    }


def _tree_columns(system: CTS, game_total: float) -> dict:
    tree_s, root = _tree_seconds(system)
    return {"tree_seconds": round(tree_s, 4), "tree_root": root,
            "tree_over_automaton_time": round(tree_s / game_total, 4) if game_total else None}


@benchmark("game")
def game_scaling(quick: bool = False) -> dict:
    """Product + arena + solve time of the parity game as it grows past 10^6 vertices; tree engine as a ratio."""
    # vertices ≈ 7 per state after the cut to the reachable part (9 in the full product)
    sizes = [100, 1000] if quick else [1000, 10_000, 50_000, 160_000]
    _row(random_system(50), "hoa")  # warm-up: the first call pays scipy's and Spot's imports
    load_before = os.getloadavg()[0]
    # the tree engine on the same inputs, timed in the same process: the ratio is the figure
    rows = [_row(random_system(n), "hoa", with_tree=True) for n in sizes]
    # the two ways of handing the arena to Spot, on the same game, and the full product
    cmp_n = 300 if quick else 20_000
    cmp_sys = random_system(cmp_n)
    builders = [_row(cmp_sys, "hoa"), _row(cmp_sys, "new_edge"), _row(cmp_sys, "hoa", reachable_only=False)]
    return {
        "formula": FORMULA,
        "system": "random: 2 inputs, 2 successors per pair, labels a (p=0.5), b (p=0.3)",
        "scaling": rows,
        "builders": builders,
        "largest_vertices": rows[-1]["vertices"],
        # other processes on the machine skew the figures; the 1-minute load says how much
        "load_average": {"before": round(load_before, 2), "after": round(os.getloadavg()[0], 2)},
    }
