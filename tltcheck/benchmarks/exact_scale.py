"""The exact side at the size of real abstractions (``tltcheck bench exact-scale``).

For each scenario and formula: the tree engine's root set, the automaton
baseline with our solver and with Spot's (where Spot's explicit arena fits
under the memory limit), and the exact closed-loop check of a tree
controller — the bulk build, and, as the *before* figure, the
per-configuration build the checker used before the bulk interface (with a
time limit). Every stage runs in a fresh process that loads the abstraction
from the cache first, so each stage's peak RSS is its own (it includes the
abstraction, as the tree engine's does); each stage's time includes the
predecessor index it builds; times and peaks are reported as ratios to the
tree engine measured in the same run.

A stage process prints one JSON line; it is ``python -m
tltcheck.benchmarks.exact_scale STAGE SCENARIO FORMULA UNTIL SELECTION``.
"""

from __future__ import annotations

import json
import os
import sys
import time

from . import benchmark
from .measure import run_measured
from ..limits import peak_mib as _peak_mib

#: (scenario, formula, check variant (until, selection)); a scenario ``NAME@eta=E`` is
#: the corpus scenario with its state grid at η = E (written for the run, as
#: ``bench scots --refine`` does)
CASES = [
    ("vehicle_maze", "!obstacle U target", ("layered", "time-optimal")),
    ("vehicle_maze@eta=0.15", "!obstacle U target", ("layered", "time-optimal")),
    ("lane_change_fine", "G !a3 & F a2", ("set", "any")),
    ("dcdc", "G safe", ("layered", "time-optimal")),
    ("dcdc", "G F safe", ("layered", "time-optimal")),
]
QUICK_CASES = [("lane_change", "G !a3 & F a2", ("set", "any")), ("lane_change", "a1 U a2", ("layered", "time-optimal"))]
STAGES = ("tree", "ours", "spot", "check", "check_per_configuration")
#: Stages left out of a refined case: the *before* engines, which at η 0.2
#: already took 105 s and 4.6 GiB (per-configuration check) or were refused (Spot)
REFINED_STAGES = ("tree", "ours", "check")
#: Seconds a *before* stage (per-configuration check) may take.
BEFORE_LIMIT_S = 300



def _stage(stage: str, scenario: str, formula: str, until: str, selection: str) -> dict:
    """Run one stage in this process (see the module notes)."""
    import numpy as np

    from ..abstraction.scenario import load_scenario, resolve_scenario
    from ..abstraction.transitions import polarize
    from ..logic import canonical_text, parse

    sc = load_scenario(resolve_scenario(scenario))
    ab, cached = sc.abstraction(use_cache=True, progress=False)
    s = ab.system
    f = parse(polarize(formula, sc.regions_spec), s.ap)
    # nothing derived is built before the clock: each engine builds the index it
    # reads (the tree a push index restricted to its sources, the oracle the full
    # reverse CSR), so the times compare whole computations from the loaded boxes
    out = {"stage": stage, "cells": ab.n_cells, "states": s.n_states, "inputs": s.n_inputs,
           "transitions": s.n_transitions, "formula": canonical_text(f), "cached": cached,
           "rss_after_load_mib": _peak_mib()}
    if stage == "warm":
        return out
    t0 = time.perf_counter()
    if stage == "tree":
        from ..tlt.tree import build_tree

        mask = np.asarray(build_tree(s, f).root, dtype=bool)
        out["n"] = int(mask.sum())
    elif stage in ("ours", "spot"):
        from ..errors import SizeLimitError
        from ..exact.game import solve_game

        try:
            r = solve_game(s, f, solver=stage)
        except SizeLimitError as exc:
            return {**out, "refused": str(exc)}
        mask = np.asarray(r.winning, dtype=bool)
        out.update(n=int(mask.sum()), sizes=r.sizes, timings={k: round(v, 3) for k, v in r.timings.items()})
    else:
        from ..exact.checker import check_closed_loop
        from ..tlt.controller import TreeController

        ctl = TreeController(s, f, until=until, selection=selection)
        root = np.asarray(ctl.root, dtype=bool)
        build = "bulk" if stage == "check" else "per-configuration"
        res = check_closed_loop(s, f, ctl, witness_starts=root, closed_loop=build)
        mask = np.asarray(res.certified, dtype=bool)
        out.update(n=int(mask.sum()), until=until, selection=selection, violations=len(res.witnesses),
                   stats={k: (round(v, 3) if isinstance(v, float) else v) for k, v in res.stats.items()})
    out["seconds"] = round(time.perf_counter() - t0, 3)
    out["peak_rss_mib"] = _peak_mib()
    out["set"] = np.flatnonzero(mask).tolist()
    return out


def _run_stage(stage: str, scenario: str, formula: str, until: str, selection: str, limit: float) -> dict:
    # through the launcher: a stage forked from this process would report this
    # process's peak RSS (the sets of the earlier stages) as its own floor
    cmd = [sys.executable, "-m", "tltcheck.benchmarks.exact_scale", stage, scenario, formula, until, selection]
    proc = run_measured(cmd, env={**os.environ}, timeout=limit)
    if proc["returncode"] == -9:
        return {"stage": stage, "timed_out_after_s": limit}
    if proc["returncode"] != 0:
        return {"stage": stage, "failed": proc["stderr"].strip().splitlines()[-1:] or [f"exit {proc['returncode']}"],
                "wall_s": round(proc["wall_seconds"], 1)}
    return json.loads(proc["stdout"].strip().splitlines()[-1])


@benchmark("exact-scale")
def exact_scale(quick: bool = False) -> dict:
    """Tree, baseline (our solver, Spot's) and closed-loop check on the vehicle maze, lane_change_fine and dcdc."""
    import tempfile

    cases = QUICK_CASES if quick else CASES
    rows = []
    load = [os.getloadavg()[0]]
    tmp = tempfile.TemporaryDirectory(prefix="tltcheck-exact-scale-")
    for case, formula, (until, selection) in cases:
        scenario = _refined_scenario(case, tmp.name) if "@" in case else case
        stages = {}
        # the abstraction built (and cached) first, so that no stage's peak is a build's
        _run_stage("warm", scenario, formula, until, selection, 3600)
        for stage in (REFINED_STAGES if "@" in case else STAGES):
            limit = BEFORE_LIMIT_S if stage == "check_per_configuration" else 3600
            if quick and stage == "check_per_configuration":
                limit = 120
            stages[stage] = _run_stage(stage, scenario, formula, until, selection, limit)
        load.append(os.getloadavg()[0])
        tree = stages["tree"]
        sets = {k: v.pop("set", None) for k, v in stages.items()}
        row = {"scenario": case, "formula": formula, "check_variant": f"{until}/{selection}", "stages": stages}
        for k, v in stages.items():
            if k != "tree" and "seconds" in v and tree.get("seconds"):
                v["time_over_tree"] = round(v["seconds"] / tree["seconds"], 2)
                v["peak_rss_over_tree"] = round(v["peak_rss_mib"] / tree["peak_rss_mib"], 2)
        row["w_ours_equals_spot"] = (sets["ours"] == sets.get("spot")) if sets["ours"] is not None and sets.get("spot") is not None else None
        row["w_ours_equals_tree_root"] = sets["ours"] == sets["tree"] if sets["ours"] is not None else None
        row["certified_subset_root"] = (set(sets["check"]) <= set(sets["tree"])) if sets["check"] is not None else None
        if sets["check"] is not None and sets.get("check_per_configuration") is not None:
            row["bulk_equals_per_configuration"] = sets["check"] == sets["check_per_configuration"]
        rows.append(row)
    tmp.cleanup()
    return {
        "cases": rows,
        "note": ("each stage in its own process after loading the cached abstraction; peak RSS includes the "
                 "abstraction; 'spot' and 'check_per_configuration' are the engines before this change (kept as "
                 "--solver spot and closed_loop='per-configuration'); ratios are to the tree engine in the same run"),
        "load_average_1min": [round(v, 2) for v in load],
    }


def _refined_scenario(case: str, directory: str) -> str:
    """``NAME@eta=E``: the corpus scenario NAME with its state grid at η = E, as a
    JSON scenario in ``directory`` (its path)."""
    import tomllib
    from pathlib import Path

    from ..errors import InvalidArgument
    from ..abstraction.scenario import resolve_scenario

    name, _, opt = case.partition("@")
    key, _, value = opt.partition("=")
    if key != "eta":
        raise InvalidArgument(f"exact-scale case {case!r}: expected NAME@eta=E")
    spec = tomllib.loads(Path(resolve_scenario(name)).read_text())
    spec["states"]["eta"] = [float(value)] * len(spec["states"]["eta"])
    spec["name"] = f"{spec['name']}_eta{value}"
    path = Path(directory) / f"{spec['name']}.json"
    path.write_text(json.dumps(spec))
    return str(path)


if __name__ == "__main__":
    print(json.dumps(_stage(*sys.argv[1:6])))
