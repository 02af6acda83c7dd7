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


def _tlt_run(scenario: Path, cache_dir: str, extra: tuple[str, ...] = ()) -> dict:
    cmd = [sys.executable, "-c", "import sys; from tltcheck.cli import main; sys.exit(main(sys.argv[1:]))",
           "solve-scenario", str(scenario), "--engine", "tlt", "--semantics", "scots", "--json", "--no-cache", *extra]
    env = dict(os.environ, TLTCHECK_CACHE_DIR=cache_dir)
    r = run_measured(cmd, env=env)
    if r["returncode"] != 0:
        raise InvalidArgument(f"tltcheck solve-scenario {scenario.stem} failed: {r['stderr'][-500:]}")
    r["record"] = json.loads(r["stdout"])
    return r


def _startup_and_work(figures: dict, runs: list[dict]) -> None:
    """tltcheck's start-up (process start to the first abstraction step, as the
    solve reports it) and its work (the rest of its CPU: abstraction, index,
    synthesis, output), medians, into ``figures``; SCOTS's work is its
    abstraction + synthesis CPU."""
    recs = [r["record"] if "record" in r else r for r in runs]
    if all("startup_cpu_seconds" in x for x in recs):
        figures["startup_seconds"] = float(statistics.median(x["startup_seconds"] for x in recs))
        figures["startup_cpu"] = float(statistics.median(x["startup_cpu_seconds"] for x in recs))
        figures["work_cpu"] = float(statistics.median(r["cpu_seconds"] - x["startup_cpu_seconds"]
                                                      for r, x in zip(runs, recs)))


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
                           ("synthesis CPU s", "synthesis_cpu"), ("work CPU s (start-up excluded)", "work_cpu"),
                           ("wall s", "wall_seconds"), ("peak RSS MiB", "peak_rss_mib")):
            if key not in t:
                continue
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
def scots_bench(quick: bool = False, scots_bin: str | None = None, rounds: int | None = None,
                scots_src: str | None = None, refine: str | None = None, no_symmetry: bool = False,
                out_dir: str | Path = "reports/benchmarks") -> dict:
    """SCOTS v0.2 vs tltcheck on SCOTS's vehicle and dcdc (--scots-bin DIR or --scots-src DIR): CPU, wall, peak RSS, winning sets; --refine F1,F2,...: the scaling series."""
    rounds = rounds if rounds is not None else (1 if quick else 3)
    if rounds < 1:
        raise InvalidArgument("--rounds must be at least 1")
    if scots_bin and scots_src:
        raise InvalidArgument("give --scots-bin (built binaries) or --scots-src (SCOTS's sources), not both")
    if scots_src is not None and not Path(scots_src).is_dir():
        raise InvalidArgument(f"--scots-src {scots_src}: not a directory")
    # --no-symmetry: tltcheck evaluates its model for every pair (a record of its own)
    extra = ("--no-symmetry",) if no_symmetry else ()
    if refine is not None:
        if scots_bin:
            raise InvalidArgument("--refine builds SCOTS at every point: give --scots-src DIR, not --scots-bin")
        problems = SERIES[2:] if quick else SERIES
        return scots_series(_parse_factors(refine), Path(scots_src) if scots_src else None, rounds, Path(out_dir),
                            tlt_args=extra, problems=problems)
    if scots_src is not None:  # build SCOTS's two examples as they are, for this run
        with tempfile.TemporaryDirectory(prefix="tltcheck-scots-") as built:
            for _, b in PROBLEMS.values():
                build_scots(scots_src, b, built)
            fig = _parity(quick, built, rounds, extra)
        fig["scots_bin"] = "built from --scots-src"
        return fig
    return _parity(quick, scots_bin, rounds, extra)


def _parity(quick: bool, scots_bin: str | None, rounds: int, extra: tuple[str, ...] = ()) -> dict:
    """SCOTS's two examples as they are, against tltcheck (see the module text)."""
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
                        runs[prob]["tltcheck"].append(_tlt_run(_CORPUS / f"{stem}.toml", cache, extra))
            load.append(_load_average())
    fig: dict = {"rounds": rounds, "scots_bin": str(bindir) if bindir else None, "tltcheck_options": list(extra),
                 **({"record_name": "scots-no-symmetry"} if extra else {}),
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
        _startup_and_work(tl, t)
        p = {"cells": rec["cells"], "inputs": rec["inputs"], "winning_cells": rec["winning_cells"],
             "target_cells": rec["target_cells"], "tltcheck": tl}
        if rr["scots"]:
            s = rr["scots"]
            sc = {k: _median(s, k) for k in ("cpu_seconds", "wall_seconds", "peak_rss_mib", "abstraction_cpu", "synthesis_cpu")}
            sc["transitions"] = s[-1]["transitions"]
            sc["winning_size"] = s[-1]["winning_size"]
            sc["work_cpu"] = float(statistics.median(x["abstraction_cpu"] + x["synthesis_cpu"] for x in s))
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


# ====================================================================== the scaling series
#: SCOTS v0.2's example sources: the line that sets each grid's η, as a pattern
#: (group 1: the declaration up to ``{{``), per (example, grid).
_ETA_LINES = {
    ("vehicle", "states"): re.compile(r"(state_type\s+s_eta\s*=\s*\{\{)[^}]*\}\}"),
    ("vehicle", "inputs"): re.compile(r"(input_type\s+i_eta\s*=\s*\{\{)[^}]*\}\}"),
    ("dcdc", "states"): re.compile(r"(state_type\s+eta\s*=\s*\{\{)[^}]*\}\}"),
}

#: The series' problems: (name, SCOTS example, scenario stem, the grid refined).
SERIES = (("vehicle_states", "vehicle", "vehicle_maze", "states"),
          ("vehicle_inputs", "vehicle", "vehicle_maze", "inputs"),
          ("dcdc_states", "dcdc", "dcdc", "states"))


def _refined_eta(eta: list[float], factor: float) -> list[float]:
    """``η·F``, rounded to 12 significant digits (0.2·0.75 is 0.15, not
    0.15000000000000002), the same double written into both tools' inputs.

    >>> _refined_eta([0.2, 0.2, 0.2], 0.75), _refined_eta([0.0005], 0.5)
    ([0.15, 0.15, 0.15], [0.00025])
    """
    return [float(f"{v * factor:.12g}") for v in eta]


def patch_scots_source(text: str, example: str, grid: str, eta: list[float]) -> str:
    """SCOTS's example source ``text`` with the η of ``grid`` (``states`` or
    ``inputs``) set to ``eta`` (the literals are the shortest ``repr`` of each
    double, so SCOTS reads exactly tltcheck's numbers).

    >>> patch_scots_source("  state_type s_eta={{.2,.2,.2}};", "vehicle", "states", [0.15] * 3)
    '  state_type s_eta={{0.15,0.15,0.15}};'
    """
    pat = _ETA_LINES[(example, grid)]
    new, n = pat.subn(lambda m: m.group(1) + ",".join(repr(float(v)) for v in eta) + "}}", text)
    if n != 1:
        raise InvalidArgument(f"SCOTS's {example}.cc: expected one {grid} η declaration, found {n} "
                              "(is it SCOTS v0.2's example?)")
    return new


def build_scots(src: str | Path, example: str, out_dir: str | Path,
                etas: dict[str, list[float]] | None = None) -> Path:
    """Compile SCOTS v0.2's ``example`` from its source tree ``src`` (``src/``,
    ``utils/``, ``examples/EXAMPLE/EXAMPLE.cc``, and ``shim/`` if present, whose
    ``TicToc.hh`` prints the CPU time beside the wall time) with ``g++ -O3``,
    with the grids' η replaced as ``etas`` says; returns the binary in ``out_dir``.
    Nothing is written outside ``out_dir``."""
    src = Path(src)
    cc = src / "examples" / example / f"{example}.cc"
    if not cc.is_file():
        raise InvalidArgument(f"--scots-src {src}: no {cc.relative_to(src)} there (SCOTS v0.2's source tree)")
    text = cc.read_text()
    for grid, eta in (etas or {}).items():
        text = patch_scots_source(text, example, grid, eta)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tag = "-".join(f"{g}{'_'.join(repr(v) for v in e)}" for g, e in sorted((etas or {}).items()))
    source = out_dir / f"{example}{'-' + tag if tag else ''}.cc"
    source.write_text(text)
    binary = source.with_suffix("")
    # -include limits: GCC 12 needs <limits>, which SCOTS's UniformGrid.hh does not include
    cmd = ["g++", "-O3", "-std=c++11", "-include", "limits"]
    if (src / "shim").is_dir():
        cmd += ["-I", str(src / "shim")]
    cmd += ["-I", str(src / "src"), "-I", str(src / "utils"), str(source), "-o", str(binary)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
    except FileNotFoundError:
        raise InvalidArgument("--scots-src needs g++ to build SCOTS's examples (apt-get install g++)") from None
    if proc.returncode != 0:
        raise InvalidArgument(f"building SCOTS's {example} failed: {proc.stderr.strip()[-500:]}")
    return binary


def _parse_factors(refine: str) -> list[float]:
    try:
        factors = [float(v) for v in str(refine).split(",") if v.strip()]
    except ValueError:
        raise InvalidArgument(f"--refine must be comma-separated numbers in (0, 1], not {refine!r}") from None
    if not factors or any(not 0 < f <= 1 for f in factors):
        raise InvalidArgument(f"--refine must be comma-separated numbers in (0, 1], not {refine!r}")
    return sorted(set(factors), reverse=True)


def _series_points(factors: list[float], problems) -> list[dict]:
    """One point per (problem, factor); the vehicle's inputs at F = 1 are its states' point."""
    import tomllib

    points = []
    for name, example, stem, grid in problems:
        spec = tomllib.loads((_CORPUS / f"{stem}.toml").read_text())
        for f in factors:
            if grid == "inputs" and f == 1.0:
                continue
            eta = _refined_eta(spec[grid]["eta"], f)
            points.append({"problem": name, "example": example, "scenario": stem, "grid": grid, "factor": f,
                           "eta": eta, "spec": spec})
    return points


def _point_scenario(point: dict, directory: Path) -> Path:
    """The corpus scenario with the point's η, written as JSON into ``directory``."""
    spec = json.loads(json.dumps(point["spec"]))
    spec[point["grid"]]["eta"] = point["eta"]
    spec["name"] = f"{spec['name']}_{point['grid']}_{point['factor']:g}"
    path = directory / f"{spec['name']}.json"
    path.write_text(json.dumps(spec))
    return path


def _plot_series(points: list[dict], path: Path) -> None:
    """Log-log plot of CPU time and peak RSS against transitions, both tools."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams["svg.hashsalt"] = "tltcheck"  # the same figure gives the same file
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    markers = {"vehicle_states": "o", "vehicle_inputs": "s", "dcdc_states": "^"}
    for ax, key, label in ((axes[0], "cpu_seconds", "CPU s (user + system)"),
                           (axes[1], "peak_rss_mib", "peak RSS MiB")):
        for prob, mk in markers.items():
            pts = sorted((p for p in points if p["problem"] == prob), key=lambda p: p["transitions"])
            if not pts:
                continue
            x = [p["transitions"] for p in pts]
            for tool, colour in (("scots", "tab:red"), ("tltcheck", "tab:blue")):
                if all(tool in p for p in pts):
                    ax.plot(x, [p[tool][key] for p in pts], marker=mk, color=colour,
                            label=f"{'SCOTS v0.2' if tool == 'scots' else 'tltcheck'}, {prob.replace('_', ' ')}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("transitions (SCOTS's count)")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("SCOTS v0.2 and tltcheck on finer grids (medians of interleaved rounds)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, metadata={"Date": None})
    plt.close(fig)


def _series_table(points: list[dict]) -> str:
    rows = ["| problem | F | η | cells | inputs | transitions | SCOTS CPU / wall / RSS | tltcheck CPU / wall / RSS "
            "| ratio CPU / wall / RSS | winning |", "|---|---|---|---|---|---|---|---|---|---|"]
    for p in points:
        t, s = p["tltcheck"], p.get("scots")
        sv = f"{s['cpu_seconds']:.2f} s / {s['wall_seconds']:.2f} s / {s['peak_rss_mib']:.0f} MiB" if s else "–"
        tv = f"{t['cpu_seconds']:.2f} s / {t['wall_seconds']:.2f} s / {t['peak_rss_mib']:.0f} MiB"
        r = p.get("ratios")
        rv = f"{r['cpu_seconds']:.2f}× / {r['wall_seconds']:.2f}× / {r['peak_rss_mib']:.2f}×" if r else "–"
        w = p.get("winning")
        wv = (f"SCOTS's {w['scots_winning']} + {w['tltcheck_target_cells'] or 0} targets: "
              f"{'same' if w['same_up_to_target_cells'] else 'DIFFERENT'}") if w else f"{p['winning_cells']}"
        rows.append(f"| {p['problem']} | {p['factor']:g} | {p['eta'][0]:g} | {p['cells']} | {p['inputs']} | "
                    f"{p['transitions']} | {sv} | {tv} | {rv} | {wv} |")
    return "\n".join(rows)


def scots_series(factors: list[float], scots_src: Path | None, rounds: int, out_dir: Path,
                 tlt_args: tuple[str, ...] = (), problems=SERIES) -> dict:
    """The scaling series (``bench scots --refine``): see the module text and docs/abstraction.md."""
    points = _series_points(factors, problems)
    load = [_load_average()]
    with tempfile.TemporaryDirectory(prefix="tltcheck-series-") as tmp:
        tmp = Path(tmp)
        for p in points:
            p["scenario_path"] = _point_scenario(p, tmp)
            if scots_src is not None:
                p["binary"] = build_scots(scots_src, p["example"], tmp / "scots", {p["grid"]: p["eta"]})
            p["runs"] = {"scots": [], "tltcheck": []}
        for r in range(rounds):
            for i, p in enumerate(points):
                order = ("scots", "tltcheck") if (r + i) % 2 == 0 else ("tltcheck", "scots")
                for tool in order:
                    if tool == "scots" and scots_src is not None:
                        run = _scots_run(p["binary"])
                        p["scots_controller"] = run.pop("controller")  # only the last is kept
                        p["runs"]["scots"].append(run)
                    elif tool == "tltcheck":
                        run = _tlt_run(p["scenario_path"], str(tmp / "cache"), tlt_args)
                        p["tlt_record"] = run.pop("record")  # only the last is kept, with its start-up
                        for k in ("startup_seconds", "startup_cpu_seconds"):
                            if k in p["tlt_record"]:
                                run[k] = p["tlt_record"][k]
                        p["runs"]["tltcheck"].append(run)
                    load.append(_load_average())
                if r == rounds - 1:  # compare now and drop the sets: the parent stays small
                    _finish_point(p)
    out = []
    for p in points:
        out.append({k: v for k, v in p.items() if k not in ("spec", "runs", "scenario_path", "binary")})
    name = "scots-refine" + ("-no-symmetry" if "--no-symmetry" in tlt_args else "")
    plot = out_dir / f"{name}.svg"
    out_dir.mkdir(parents=True, exist_ok=True)
    _plot_series(out, plot)
    fig = {"record_name": name, "factors": factors, "rounds": rounds,
           "scots_src": "given (--scots-src)" if scots_src is not None else None,
           "tltcheck_options": list(tlt_args),
           "note": ("each point: SCOTS v0.2's example built with the point's η and tltcheck's scenario with the "
                    "same η, interleaved rounds, medians; ratios tltcheck / SCOTS; peak RSS through a fresh launcher"
                    if scots_src is not None else "no --scots-src: tltcheck alone, no SCOTS figures and no ratios"),
           "load_average_1min": load, "plot": plot.name, "points": out}
    fig["table"] = _series_table(out)
    print(fig["note"])
    print(fig["table"])
    return fig


def _finish_point(p: dict) -> None:
    t = p["runs"]["tltcheck"]
    rec = p.pop("tlt_record")
    p.update(cells=rec["cells"], inputs=rec["inputs"], winning_cells=rec["winning_cells"],
             target_cells=rec["target_cells"], tltcheck_transitions=rec["transitions"])
    p["tltcheck"] = {k: _median(t, k) for k in ("cpu_seconds", "wall_seconds", "peak_rss_mib")}
    p["tltcheck"]["runs"] = [{k: round(x[k], 3) for k in ("cpu_seconds", "wall_seconds", "peak_rss_mib")} for x in t]
    _startup_and_work(p["tltcheck"], t)
    p["transitions"] = rec["transitions"]
    s = p["runs"]["scots"]
    if s:
        p["scots"] = {k: _median(s, k) for k in ("cpu_seconds", "wall_seconds", "peak_rss_mib", "abstraction_cpu",
                                                  "synthesis_cpu")}
        p["scots"]["runs"] = [{k: round(x[k], 3) for k in ("cpu_seconds", "wall_seconds", "peak_rss_mib")} for x in s]
        p["scots"]["work_cpu"] = float(statistics.median(x["abstraction_cpu"] + x["synthesis_cpu"] for x in s))
        p["transitions"] = s[-1]["transitions"]
        p["ratios"] = {k: round(p["tltcheck"][k] / p["scots"][k], 3)
                       for k in ("cpu_seconds", "wall_seconds", "peak_rss_mib", "work_cpu")
                       if k in p["tltcheck"] and p["scots"][k] > 0}
        from ..abstraction.scenario import load_scenario

        shape = load_scenario(p["scenario_path"]).grid().shape
        p["winning"] = _compare(rec, p.pop("scots_controller"), shape)
