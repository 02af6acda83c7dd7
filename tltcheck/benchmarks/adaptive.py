"""Benchmarks of the adaptive controller on a lane-change abstraction of >= 100,000 cells.

``adaptive-update``: the per-step control-set query (target <= 1 ms, the
paper's sampling period is 50 ms), the tree update after a new obstacle
(target <= 5 % of a full rebuild) and, for comparison, re-solving the
automaton baseline from scratch for the new task (on the small lane-change
abstraction as well, since the product game of the large one is slow).
"""

from __future__ import annotations

import time

import numpy as np

from . import benchmark


def _lane_abstraction(eta_x: float, eta_y: float, inputs_eta=(1.0, 0.5)):
    from ..abstraction.transitions import Abstraction, Grid, InputSet, Region
    from ..abstraction.dynamics import get_model

    grid = Grid.from_bounds([0.0, -5.0], [150.0, 5.0], [eta_x, eta_y])
    inputs = InputSet.from_grid([-2.0, -0.5], [2.0, 0.5], list(inputs_eta))
    regions = {"a1": Region.boxes([[0, 150, -5, 5]]), "a2": Region.boxes([[145, 150, -5, 0]]),
               "a3": Region.boxes([[40, 45, -5, 0]]), "a4": Region.boxes([[100, 105, 0, 5]])}
    return Abstraction.build(get_model("single_integrator", dim=2, tau=1.0), grid, inputs,
                             ([-0.1, -0.1], [0.1, 0.1]), regions=regions, progress=False)


def _measure(ab, with_game: bool, repeat: int = 3) -> dict:
    from ..abstraction.transitions import polarize, region_props
    from ..tlt.adaptive import AdaptiveController
    from ..exact.game import solve_game
    from ..tlt.planner import Exploration, Planner, sensing_masks
    from ..tlt.tree import TreeBuilder

    s = ab.system
    names = list(ab.regions)
    masks = sensing_masks(ab, {r: ab.regions[r] for r in ("a3", "a4")}, 15.0)
    expl = Exploration(masks, {r: region_props(r) for r in ("a3", "a4")},
                       {r: polarize(f"G !{r}", names) for r in ("a3", "a4")})
    t0 = time.perf_counter()
    ctl = AdaptiveController(s, polarize("a1 U a2", names), Planner(expl), selection="time-optimal")
    x0 = int(ab.quantize(np.array([[0.5, -2.5]]))[0])
    m0 = ctl.initial_memory(x0)
    ctl.tree_of(m0)
    t_initial = time.perf_counter() - t0
    # the planner step that senses O1 (a3) and O2 (a4), and the update of the tree
    sensing3 = int(np.flatnonzero(masks["a3"] & ~masks["a4"])[0])
    sensing4 = int(np.flatnonzero(masks["a4"] & ~masks["a3"])[0])
    upd, full, game = [], [], []
    for rep in range(repeat):
        c = AdaptiveController(s, polarize("a1 U a2", names), Planner(expl), selection="time-optimal")
        m = c.initial_memory(x0)
        c.tree_of(m)
        for sensing in (sensing3, sensing4):
            t1 = time.perf_counter()
            m = c.update(m, sensing, 0, sensing)
            tree = c.tree_of(m)
            upd.append(time.perf_counter() - t1)
            # full rebuild of the same task on the same labels, from scratch (Live included;
            # the transition-derived arrays such as the reverse CSR are shared, as in the update)
            sys_k = c._ctl(m).system
            t1 = time.perf_counter()
            ref = TreeBuilder(sys_k).tree(m.task)
            full.append(time.perf_counter() - t1)
            if rep == 0 and not np.array_equal(ref.root, tree.root):
                raise AssertionError("the incremental tree differs from the rebuilt one")
            if with_game and rep == 0:
                t1 = time.perf_counter()
                solve_game(sys_k, m.task)
                game.append(time.perf_counter() - t1)
    # per-step control-set query at states along the road, each (x, task) asked once (no cache hits)
    cells = np.flatnonzero(ctl.tree_of(m0).root[: ab.n_cells])
    rng = np.random.default_rng(0)
    sample = rng.choice(cells, size=min(2000, len(cells)), replace=False)
    q = []
    for x in sample:
        t1 = time.perf_counter()
        ctl.control(int(x), m0)
        q.append(time.perf_counter() - t1)
    q = np.asarray(q)
    upd_a, full_a = np.asarray(upd).reshape(repeat, 2), np.asarray(full).reshape(repeat, 2)
    return {
        "cells": ab.n_cells, "inputs": len(ab.inputs), "transitions": ab.n_transitions,
        "initial_tree_seconds": t_initial,
        "control_query_ms": {"median": float(np.median(q) * 1e3), "p99": float(np.quantile(q, 0.99) * 1e3),
                             "max": float(q.max() * 1e3), "queries": int(len(q))},
        "update_seconds": {"O1": float(upd_a[:, 0].min()), "O2": float(upd_a[:, 1].min())},
        "rebuild_seconds": {"O1": float(full_a[:, 0].min()), "O2": float(full_a[:, 1].min())},
        "update_over_rebuild": {"O1": float(upd_a[:, 0].min() / full_a[:, 0].min()),
                                "O2": float(upd_a[:, 1].min() / full_a[:, 1].min())},
        **({"game_seconds": {"O1": game[0], "O2": game[1]}} if game else {}),
        "repeat": f"best of {repeat}",
    }


@benchmark("adaptive-update")
def bench_adaptive_update(quick: bool = False) -> dict:
    """Control-set query and tree update after a new obstacle vs full rebuild vs automaton (lane change)."""
    small = _lane_abstraction(1.0, 0.25, (0.5, 0.25))  # the run scenario's grid (lane_change_fine)
    out = {"small": _measure(small, with_game=True)}
    if not quick:
        big = _lane_abstraction(0.15, 0.1)  # 1000 x 100 = 100,000 cells
        out["large"] = _measure(big, with_game=False)
    out["targets"] = {"control_query_ms": 1.0, "update_over_rebuild": 0.05}
    out["note"] = ("update = planner step (progress, sense, conjoin G !a_new) + relabelled builder + new subtrees; "
                   "rebuild = TreeBuilder from scratch on the same labels (Live included); "
                   "game = solve_game from scratch for the new task")
    return out
