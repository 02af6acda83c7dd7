"""Benchmarks of the adaptive controller on lane-change abstractions of 10^5 to 10^6 cells.

``adaptive-update``: at every size of the series (:data:`SERIES`), in a fresh
child process each (its peak RSS is its own):

- a 100-step closed loop of the concrete dynamics (the lane change from
  ``(0.5, -2.5)``, nominal input ``(2, 0)``, O1 and O2 sensed on the way), each
  step's controller time — the control query, the planner step, the tree update
  — with its maximum, p99 and median, and the deadline misses against the
  period (``--period``, default 50 ms, the paper's Δ); the sensing steps
  are named. Once with the paper's plain conjunct ``G !a_new`` and once with the
  lane-change scenario's strengthened untils (``strengthen``: every until
  gains ``!a_new`` on its left);
- the initial tree (the controller, its initial memory and the tree, before the run);
- the control-set query at 2,000 states of the root set (median, p99, max);
- the tree update after sensing O1 and O2 against a rebuild from scratch on the
  same labels (best of the repeats), and on the small grid against re-solving
  the automaton baseline.

Targets (issue 26): every step ≤ 50 ms at 10^6 cells (≤ 5 ms at 10^5), the
update ≤ 5 ms or ≤ 1 % of a rebuild, query p99 ≤ 0.1 ms, the initial tree
≤ 5 s and peak RSS ≤ 4 GB at 10^6 cells.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import time

import numpy as np

from . import benchmark

#: The grids of the series: cell size along and across the road (150 m × 10 m), input grid (1, 0.5).
SERIES = {"1e5": (0.15, 0.1), "3e5": (0.1, 0.05), "1e6": (0.075, 0.02)}
#: The run scenario's grid (lane_change_fine) and its input grid: the point with the automaton baseline.
SMALL = (1.0, 0.25, (0.5, 0.25))
X0 = (0.5, -2.5)
NOMINAL = (2.0, 0.0)


def _lane_abstraction(eta_x: float, eta_y: float, inputs_eta=(1.0, 0.5)):
    from ..abstraction.transitions import Abstraction, Grid, InputSet, Region
    from ..abstraction.dynamics import get_model

    grid = Grid.from_bounds([0.0, -5.0], [150.0, 5.0], [eta_x, eta_y])
    inputs = InputSet.from_grid([-2.0, -0.5], [2.0, 0.5], list(inputs_eta))
    regions = {"a1": Region.boxes([[0, 150, -5, 5]]), "a2": Region.boxes([[145, 150, -5, 0]]),
               "a3": Region.boxes([[40, 45, -5, 0]]), "a4": Region.boxes([[100, 105, 0, 5]])}
    return Abstraction.build(get_model("single_integrator", dim=2, tau=1.0), grid, inputs,
                             ([-0.1, -0.1], [0.1, 0.1]), regions=regions, progress=False)


def _lane_controller(ab, strengthen: bool = False):
    """The bench's adaptive controller of ``a1 U a2`` with O1 (``a3``) and O2 (``a4``)
    sensed within 15 m, time-optimal; and the sensing masks."""
    from ..abstraction.transitions import polarize, region_props
    from ..tlt.adaptive import AdaptiveController
    from ..tlt.planner import Exploration, Planner, sensing_masks

    names = list(ab.regions)
    masks = sensing_masks(ab, {r: ab.regions[r] for r in ("a3", "a4")}, 15.0)
    expl = Exploration(masks, {r: region_props(r) for r in ("a3", "a4")},
                       {r: polarize(f"G !{r}", names) for r in ("a3", "a4")}, strengthen=strengthen)
    return AdaptiveController(ab.system, polarize("a1 U a2", names), Planner(expl), selection="time-optimal"), masks


def _closed_loop(ab, ctl, period_ms: float, steps: int = 100) -> dict:
    """The concrete closed loop from :data:`X0` with the controller just built: every
    step's controller time against the period, the sensing steps' own."""
    from ..abstraction.simulation import simulate
    from ..abstraction.transitions import polarize
    from ..harness.casestudy import latency_record, nearest_input
    from ..tlt.tree import state_formula_mask

    import spot

    goal = state_formula_mask(ab.system, spot.negative_normal_form(polarize("a2", list(ab.regions))))
    run = simulate(ab, ctl, list(X0), steps=steps, seed=0, selection=nearest_input(ab.inputs.points, NOMINAL),
                   until=lambda c: bool(goal[c]), record_timing=True)
    mem = ctl.trace(run.cells, run.inputs)  # answered from the update cache: the run's memories
    sensing = {}
    for k in range(len(mem) - 1):
        for r in sorted(set(ctl.planner.exploration.sensed_at) & (mem[k + 1].known - mem[k].known)):
            t = run.timings[k]
            sensing[r] = {"step": k, "step_ms": round((t["query"] + t["update"]) * 1e3, 3),
                          "tree_ms": round(t.get("tree", 0.0) * 1e3, 3), "planner_ms": round(t.get("planner", 0.0) * 1e3, 3)}
    return {"stop": run.stop, "steps": len(run.timings), "first_query_ms": round(run.timings[0]["query"] * 1e3, 4),
            "sensed": sensing, "latency": latency_record(run.timings, period_ms)}


def _measure(ab, with_game: bool, repeat: int = 3, period_ms: float = 50.0) -> dict:
    from ..exact.game import solve_game
    from ..tlt.tree import TreeBuilder

    t0 = time.perf_counter()
    ctl, masks = _lane_controller(ab)
    x0 = int(ab.quantize(np.array([X0]))[0])
    m0 = ctl.initial_memory(x0)  # builds the initial task's tree
    t_initial = time.perf_counter() - t0
    # the closed loop first, on the controller just built: its first step is the first query
    loop = _closed_loop(ab, ctl, period_ms)
    t1 = time.perf_counter()
    strong, _ = _lane_controller(ab, strengthen=True)
    strong.initial_memory(x0)
    t_initial_strong = time.perf_counter() - t1
    loop_strong = _closed_loop(ab, strong, period_ms)
    del strong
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
    del ctl
    # the planner step that senses O1 (a3) and O2 (a4), and the update of the tree
    sensing3 = int(np.flatnonzero(masks["a3"] & ~masks["a4"])[0])
    sensing4 = int(np.flatnonzero(masks["a4"] & ~masks["a3"])[0])
    upd, full, game = [], [], []
    for rep in range(repeat):
        c, _ = _lane_controller(ab)
        m = c.initial_memory(x0)
        for sensing in (sensing3, sensing4):
            t1 = time.perf_counter()
            m = c.update(m, sensing, 0, sensing)
            tree = c.tree_of(m)
            upd.append(time.perf_counter() - t1)
            # full rebuild of the same task on the same labels, from scratch (Live included;
            # the transition-derived arrays such as the predecessor index are shared, as in the update)
            sys_k = c._ctl(m).system
            t1 = time.perf_counter()
            ref = TreeBuilder(sys_k).tree(m.task)
            full.append(time.perf_counter() - t1)
            if rep == 0 and not np.array_equal(ref.root, tree.root):
                raise AssertionError("the incremental tree differs from the rebuilt one")
            del ref
            if with_game and rep == 0:
                t1 = time.perf_counter()
                solve_game(sys_k, m.task)
                game.append(time.perf_counter() - t1)
        del c, m, tree
    upd_a, full_a = np.asarray(upd).reshape(repeat, 2), np.asarray(full).reshape(repeat, 2)
    return {
        "cells": ab.n_cells, "inputs": len(ab.inputs), "transitions": ab.n_transitions,
        "initial_tree_seconds": t_initial, "initial_tree_strengthened_seconds": t_initial_strong,
        "closed_loop": loop, "closed_loop_strengthened": loop_strong,
        "control_query_ms": {"median": float(np.median(q) * 1e3), "p99": float(np.quantile(q, 0.99) * 1e3),
                             "max": float(q.max() * 1e3), "queries": int(len(q))},
        "update_seconds": {"O1": float(upd_a[:, 0].min()), "O2": float(upd_a[:, 1].min())},
        "rebuild_seconds": {"O1": float(full_a[:, 0].min()), "O2": float(full_a[:, 1].min())},
        "update_over_rebuild": {"O1": float(upd_a[:, 0].min() / full_a[:, 0].min()),
                                "O2": float(upd_a[:, 1].min() / full_a[:, 1].min())},
        **({"game_seconds": {"O1": game[0], "O2": game[1]}} if game else {}),
        "repeat": f"best of {repeat}",
    }


def _point(name: str, period_ms: float, repeat: int) -> dict:
    """One point of the series, measured in this process (the child's side)."""
    t0 = time.perf_counter()
    if name == "small":
        ab = _lane_abstraction(*SMALL[:2], SMALL[2])
    else:
        ab = _lane_abstraction(*SERIES[name])
    t_abs = time.perf_counter() - t0
    out = {"abstraction_seconds": t_abs, **_measure(ab, with_game=name == "small", repeat=repeat, period_ms=period_ms)}
    # ru_maxrss: KiB on Linux, this process's high-water mark (the launcher was small when it started it)
    out["peak_rss_mib"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    return out


def _point_main() -> None:
    """Entry of the child process: ``argv[1]`` is a JSON list ``[name, period_ms, repeat]``."""
    name, period_ms, repeat = json.loads(sys.argv[1])
    print(json.dumps(_point(name, float(period_ms), int(repeat))))


def _in_child(name: str, period_ms: float, repeat: int) -> dict:
    """:func:`_point` in a fresh interpreter, so that its peak RSS is its own: Linux keeps
    ``ru_maxrss`` across fork and exec, so the child's figure starts at this process's own
    high-water mark, which is recorded beside it (``launcher_peak_rss_mib``, small: the
    launcher builds nothing)."""
    launcher = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    load = _loadavg()
    code = "from tltcheck.benchmarks.adaptive import _point_main; _point_main()"
    proc = subprocess.run([sys.executable, "-c", code, json.dumps([name, period_ms, repeat])],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"adaptive-update point {name} failed:\n{proc.stderr[-4000:]}")
    return {**json.loads(proc.stdout.strip().splitlines()[-1]), "launcher_peak_rss_mib": launcher,
            "loadavg_before": load, "loadavg_after": _loadavg()}


def _loadavg() -> str | None:
    """``/proc/loadavg`` (the machine's 1, 5 and 15 minute load; shared with other work)."""
    try:
        with open("/proc/loadavg") as fh:
            return " ".join(fh.read().split()[:3])
    except OSError:
        return None


def _targets(point: dict, step_ms: float) -> dict:
    """Which of issue 26's targets a point meets (the 10^6 ones: initial tree, RSS)."""
    upd_ok = {k: point["update_seconds"][k] <= 0.005 or point["update_over_rebuild"][k] <= 0.01 for k in ("O1", "O2")}
    return {"every_step_ms": step_ms,
            "every_step": point["closed_loop"]["latency"]["step"]["max_ms"] <= step_ms,
            "every_step_strengthened": point["closed_loop_strengthened"]["latency"]["step"]["max_ms"] <= step_ms,
            "update_5ms_or_1pct": upd_ok, "query_p99_0.1ms": point["control_query_ms"]["p99"] <= 0.1,
            "initial_tree_5s": point["initial_tree_seconds"] <= 5.0, "peak_rss_4GB": point["peak_rss_mib"] <= 4096}


@benchmark("adaptive-update")
def bench_adaptive_update(quick: bool = False, period: float | None = None, cells: str | None = None) -> dict:
    """Closed-loop step latency (max/p99/median, deadline misses), query, update vs rebuild vs automaton, 10^5-10^6 cells."""
    from ..errors import InvalidArgument

    period_ms = 50.0 if period is None else float(period)
    if not period_ms > 0:
        raise InvalidArgument(f"--period must be a positive number of milliseconds, not {period}")
    names = ["small"] + ([] if quick else list(SERIES))
    if cells is not None:
        names = [c.strip() for c in cells.split(",") if c.strip()]
        bad = [c for c in names if c not in SERIES and c != "small"]
        if bad or not names:
            raise InvalidArgument(f"--cells takes a list of {', '.join(['small', *SERIES])}, not {cells!r}")
    out: dict = {"period_ms": period_ms}
    for name in names:
        # one repeat at 10^6 cells: each repeat builds two controllers and two rebuilds
        out[name] = _in_child(name, period_ms, repeat=1 if name == "1e6" else 3)
    out["targets"] = {name: _targets(out[name], 5.0 if name == "1e5" else 50.0) for name in names if name in SERIES}
    out["note"] = ("closed_loop: per step, query = control(x, m), planner = progress + sense + operate, "
                   "tree = derive the environment's builder + build the new task's tree; step = query + update; "
                   "deadline misses: steps > period. update = planner step + tree after sensing; rebuild = TreeBuilder "
                   "from scratch on the same labels (Live included); game = solve_game from scratch for the new task. "
                   "Every point in a fresh child process (peak_rss_mib is its own ru_maxrss)")
    return out
