"""Benchmark ``scots``: SCOTS v0.2's binaries and tltcheck on SCOTS's two examples.

The problems are the corpus scenarios ``vehicle_maze`` (reach-avoid) and
``dcdc`` (safety), solved by ``tltcheck solve-scenario --engine tlt
--semantics scots --no-cache`` (abstraction built from scratch, SCOTS's game
semantics), and SCOTS's ``vehicle`` and ``dcdc`` examples built from its
sources with ``-O3`` (``--scots-bin DIR`` names the directory holding them).
SCOTS builds its predecessor lists in its abstraction phase, tltcheck at the
first fixpoint (``index_cpu_seconds`` of the record): the abstraction CPU of
tltcheck counts that index build and its synthesis CPU does not, so that the
two phases compare like with like (the totals do not depend on it).
Each run is its own process, so CPU (user + system), wall time and peak
RSS are the kernel's figures for that process (``os.wait4``), read by a
small launcher (:mod:`tltcheck.benchmarks.measure`) so that no run inherits
the benchmark process's own peak RSS. The runs are
interleaved (SCOTS, tltcheck, SCOTS, ... for each problem, ``rounds``
times) so that the load of the machine affects both alike; medians are
reported with the ratios tltcheck / SCOTS. The winning sets are compared
cell for cell: SCOTS writes its winning domain to ``controller.scs`` in
its own cell numbering (first dimension fastest), which is converted to
tltcheck's (last dimension fastest). SCOTS does not list the target cells of
a reachability game; tltcheck's ``target_cells`` says how many of its
winning cells are target cells.
"""

from __future__ import annotations

import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import benchmark
from .measure import run_measured
from ..errors import InvalidArgument

__all__ = ["PROBLEMS", "run_measured", "read_scots_controller", "scots_bench"]

#: problem -> (scenario file stem, SCOTS binary name)
PROBLEMS = {"vehicle": ("vehicle_maze", "vehicle"), "dcdc": ("dcdc", "dcdc")}

_CORPUS = Path(__file__).resolve().parents[2] / "corpus" / "scenarios"


def read_scots_controller(path: str | Path, shape: tuple[int, ...]) -> np.ndarray:
    """The winning cells of SCOTS's ``controller.scs`` in tltcheck's numbering.

    SCOTS numbers cells with the first dimension fastest; tltcheck in C
    order (the last fastest). In the section after ``#TYPE:WINNINGDOMAIN``,
    the lines between ``#BEGIN:rows cols`` and ``#END`` are
    ``cell input input ...``.
    """
    cells: list[int] = []
    inside = in_domain = False
    for line in Path(path).read_text().splitlines():
        if line.startswith("#TYPE:"):
            in_domain = line.strip() == "#TYPE:WINNINGDOMAIN"
            continue
        if line.startswith("#BEGIN:"):
            inside = in_domain
            continue
        if line.startswith("#END"):
            inside = False
            continue
        if inside and line.strip():
            cells.append(int(line.split()[0]))
    ids = np.asarray(cells, dtype=np.int64)
    idx = []
    for n in shape:  # SCOTS: first dimension fastest
        idx.append(ids % n)
        ids = ids // n
    return np.sort(np.ravel_multi_index(tuple(idx), shape))


_SCOTS_TIME = re.compile(r"Elapsed time is ([0-9.eE+-]+) seconds\. \(cpu ([0-9.eE+-]+) s\)")


def _scots_run(binary: Path) -> dict:
    with tempfile.TemporaryDirectory(prefix="scots-") as d:
        r = run_measured([str(binary)], cwd=d)
        times = _SCOTS_TIME.findall(r["stdout"])
        m_t = re.search(r"Number of transitions: (\d+)", r["stdout"])
        m_w = re.search(r"Winning domain size: (\d+)", r["stdout"])
        if len(times) < 2 or not m_t or not m_w or not (Path(d) / "controller.scs").exists():
            raise InvalidArgument(f"{binary}: unexpected output (is it SCOTS v0.2's example?): {r['stdout'][-300:]!r}")
        r["abstraction_cpu"], r["synthesis_cpu"] = float(times[0][1]), float(times[1][1])
        r["abstraction_wall"], r["synthesis_wall"] = float(times[0][0]), float(times[1][0])
        r["transitions"], r["winning_size"] = int(m_t.group(1)), int(m_w.group(1))
        r["controller"] = (Path(d) / "controller.scs").read_text()
    return r


def _tlt_run(scenario: Path, cache_dir: str) -> dict:
    cmd = [sys.executable, "-c", "import sys; from tltcheck.cli import main; sys.exit(main(sys.argv[1:]))",
           "solve-scenario", str(scenario), "--engine", "tlt", "--semantics", "scots", "--json", "--no-cache"]
    env = dict(os.environ, TLTCHECK_CACHE_DIR=cache_dir)
    r = run_measured(cmd, env=env)
    if r["returncode"] != 0:
        raise InvalidArgument(f"tltcheck solve-scenario {scenario.stem} failed: {r['stderr'][-500:]}")
    r["record"] = json.loads(r["stdout"])
    return r


def _load_average() -> float:
    """The 1-minute load average (recorded with every figure: the machine is shared)."""
    return round(os.getloadavg()[0], 2)


def _median(runs: list[dict], key: str) -> float:
    return float(statistics.median(r[key] for r in runs))


def _compare(tlt_rec: dict, scots_text: str, shape: tuple[int, ...]) -> dict:
    with tempfile.NamedTemporaryFile("w", suffix=".scs", delete=False) as f:
        f.write(scots_text)
    try:
        scots_cells = read_scots_controller(f.name, shape)
    finally:
        os.unlink(f.name)
    ours = np.asarray(tlt_rec["winning"], dtype=np.int64)
    only_ours = np.setdiff1d(ours, scots_cells)
    only_scots = np.setdiff1d(scots_cells, ours)
    return {"tltcheck_winning": int(len(ours)), "tltcheck_target_cells": tlt_rec.get("target_cells"),
            "scots_winning": int(len(scots_cells)), "only_tltcheck": int(len(only_ours)),
            "only_scots": int(len(only_scots)),
            # SCOTS leaves the target cells out of its winning domain: the rest must agree exactly
            "same_up_to_target_cells": bool(len(only_scots) == 0
                                            and len(only_ours) == (tlt_rec.get("target_cells") or 0))}


def _table(fig: dict) -> str:
    rows = ["| problem | measure | SCOTS v0.2 | tltcheck | ratio |", "|---|---|---|---|---|"]
    for prob, p in fig["problems"].items():
        t, s = p["tltcheck"], p.get("scots")
        for label, key in (("total CPU s", "cpu_seconds"), ("abstraction CPU s", "abstraction_cpu"),
                           ("synthesis CPU s", "synthesis_cpu"), ("wall s", "wall_seconds"), ("peak RSS MiB", "peak_rss_mib")):
            sv = f"{s[key]:.3f}" if s else "–"
            ratio = f"{t[key] / s[key]:.2f}×" if s and s[key] > 0 else "–"
            rows.append(f"| {prob} | {label} | {sv} | {t[key]:.3f} | {ratio} |")
        cmp_ = p.get("winning")
        if cmp_:
            rows.append(f"| {prob} | winning cells | {cmp_['scots_winning']} | {cmp_['tltcheck_winning']} "
                        f"({cmp_['tltcheck_target_cells']} target) | same up to target cells: {cmp_['same_up_to_target_cells']} |")
        else:
            rows.append(f"| {prob} | winning cells | – | {p['winning_cells']} ({p['target_cells']} target) | – |")
    return "\n".join(rows)


@benchmark("scots")
def scots_bench(quick: bool = False, scots_bin: str | None = None, rounds: int | None = None) -> dict:
    """SCOTS v0.2 vs tltcheck on SCOTS's vehicle and dcdc (--scots-bin DIR): CPU, wall, peak RSS, winning sets."""
    rounds = rounds if rounds is not None else (1 if quick else 3)
    if rounds < 1:
        raise InvalidArgument("--rounds must be at least 1")
    bindir = Path(scots_bin) if scots_bin else None
    if bindir is not None:
        for _, b in PROBLEMS.values():
            if not (bindir / b).is_file():
                raise InvalidArgument(f"--scots-bin {bindir}: no SCOTS binary {b!r} there (build it with SCOTS's build.sh)")
    problems = {"dcdc": PROBLEMS["dcdc"]} if quick else PROBLEMS
    runs: dict[str, dict[str, list]] = {p: {"scots": [], "tltcheck": []} for p in problems}
    load = [_load_average()]
    with tempfile.TemporaryDirectory(prefix="tltcheck-cache-") as cache:
        for r in range(rounds):
            for prob, (stem, binary) in problems.items():
                order = ("scots", "tltcheck") if r % 2 == 0 else ("tltcheck", "scots")
                for tool in order:
                    if tool == "scots" and bindir is not None:
                        runs[prob]["scots"].append(_scots_run(bindir / binary))
                    elif tool == "tltcheck":
                        runs[prob]["tltcheck"].append(_tlt_run(_CORPUS / f"{stem}.toml", cache))
            load.append(_load_average())
    fig: dict = {"rounds": rounds, "scots_bin": str(bindir) if bindir else None,
                 "load_average_1min": load,
                 "rss_measurement": "each run through a fresh launcher (tltcheck.benchmarks.measure): "
                                    "no run inherits the benchmark process's peak RSS",
                 "note": ("SCOTS binaries and tltcheck interleaved; medians; ratios tltcheck / SCOTS" if bindir else
                          "no --scots-bin: tltcheck alone, no SCOTS figures and no ratios"),
                 "problems": {}}
    for prob, rr in runs.items():
        t = rr["tltcheck"]
        rec = t[-1]["record"]
        tl = {k: _median(t, k) for k in ("cpu_seconds", "wall_seconds", "peak_rss_mib")}
        # SCOTS builds its predecessor lists in its abstraction phase; tltcheck at the first
        # fixpoint (index_cpu_seconds of the solve): counted with the abstraction for both
        idx = [x["record"].get("index_cpu_seconds", 0.0) for x in t]
        tl["abstraction_cpu"] = float(statistics.median(x["record"]["abstraction_cpu_seconds"] + i
                                                        for x, i in zip(t, idx)))
        tl["synthesis_cpu"] = float(statistics.median(x["record"]["solve_cpu_seconds"] - i for x, i in zip(t, idx)))
        tl["index_cpu"] = float(statistics.median(idx))
        p = {"cells": rec["cells"], "inputs": rec["inputs"], "winning_cells": rec["winning_cells"],
             "target_cells": rec["target_cells"], "tltcheck": tl}
        if rr["scots"]:
            s = rr["scots"]
            sc = {k: _median(s, k) for k in ("cpu_seconds", "wall_seconds", "peak_rss_mib", "abstraction_cpu", "synthesis_cpu")}
            sc["transitions"] = s[-1]["transitions"]
            sc["winning_size"] = s[-1]["winning_size"]
            p["scots"] = sc
            p["ratios"] = {k: round(tl[k] / sc[k], 3) if sc.get(k, 0) > 0 else None for k in tl if k in sc}
            from ..abstraction.scenario import load_scenario

            shape = load_scenario(_CORPUS / f"{PROBLEMS[prob][0]}.toml").grid().shape
            p["winning"] = _compare(rec, s[-1]["controller"], shape)
        fig["problems"][prob] = p
    fig["table"] = _table(fig)
    print(fig["note"])
    print(fig["table"])
    return fig
