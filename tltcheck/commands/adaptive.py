"""``tltcheck run SCENARIO``: the adaptive closed loop on the concrete dynamics.

Writes to ``reports/<scenario>/``: ``runs.jsonl`` (one record per
realization, appended as each finishes; a run that is interrupted and
started again with the same scenario, realizations, seed and step budget keeps the
realizations already finished and runs only the others, ``--fresh`` starts
over; the directory is written by one run at a time and every record carries
the run's fingerprint, as for campaigns: docs/limits.md §4), ``run.json``
(what those records were computed from), ``summary.json`` (counts, where
regions were first sensed and manoeuvres started, the task sequence, and
with ``--verify`` the exact check of the adaptive closed loop on the
abstraction), and the figures ``trajectories.png`` (all realizations, Fig.
10), ``realization0.png`` (states and inputs with control sets, Fig. 9) and
``tasks.png``, each trajectory coloured by task phase φ₀, φ₁, … with the
key under the figure, and ``figures.html``, a page showing the three.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from . import with_plugins


from . import add_out_argument, add_rules_argument


def register(sub) -> None:
    p = sub.add_parser("run", help="simulate an adaptive case study (e.g. lane_change) and write its figures")
    p.add_argument("scenario", help="adaptive scenario file, or a built-in one by name (tltcheck corpus list --kind adaptive)")
    p.add_argument("--realizations", type=int, help="disturbance realizations (default: the scenario's, else 1)")
    p.add_argument("--seed", type=int, help="seed of the first realization (default: the scenario's, else 0)")
    p.add_argument("--steps", type=int, help="step budget per realization (default: the scenario's, else 200)")
    add_out_argument(p, "a directory: where the records and figures go (default reports/SCENARIO)",
                     old=["--out-dir"], metavar="DIR")
    p.add_argument("--verify", action="store_true",
                   help="also check the adaptive closed loop exactly on the abstraction from the start cell")
    p.add_argument("--no-figures", action="store_true", help="write the records only, no PNG figures")
    p.add_argument("--no-cache", action="store_true",
                   help="rebuild the abstraction instead of loading it from the cache (tltcheck cache info)")
    p.add_argument("--json", action="store_true", help="print the summary record (summary.json) instead of text")
    p.add_argument("--fresh", action="store_true", help="discard the realizations of an earlier, interrupted run")
    p.add_argument("--period", type=float, default=50.0, metavar="MS",
                   help="the sampling period in milliseconds (default 50, the paper's Δ): every step's controller "
                        "time (query, planner step, tree update) is reported with its maximum, p99 and median, "
                        "and the steps longer than the period as deadline misses")
    add_rules_argument(p)
    p.set_defaults(func=run)


#: What ``--fresh`` removes besides the records and run.json: the files a run writes.
RUN_OWNED = ("summary.json", "trajectories.png", "realization0.png", "tasks.png", "figures.html")


def _fingerprint(spec, n: int, seed: int, steps: int) -> str:
    # the rule set, where it is not the file's (--rules), is part of what decides the records
    """Hash of everything the realizations' records depend on: the scenario files'
    bytes, the realizations, seed and step budget, and (through
    :func:`~tltcheck.harness.runner.job_fingerprint`) tltcheck's source and Spot."""
    import hashlib

    from ..harness.runner import job_fingerprint

    files = {}
    for src in (spec.source, spec.scenario.source):
        try:
            files[str(Path(src).name)] = hashlib.sha256(Path(src).read_bytes()).hexdigest()
        except OSError:
            files[str(src)] = None
    d = {"files": files, "realizations": n, "seed": seed, "steps": steps, "run": spec.run}
    if spec.controller.get("rule_set") not in (None, "paper"):
        d["rule_set"] = spec.controller["rule_set"]
    return job_fingerprint({"run": d})


def run(args) -> int:
    from ..harness.casestudy import load_adaptive, resolve_adaptive
    from ..harness.runner import ResultsStore
    from ..errors import InvalidArgument
    from ..records import refuse_link

    spec = load_adaptive(resolve_adaptive(args.scenario))
    if args.rules:
        _use_rules(spec, args.rules)
    n = args.realizations if args.realizations is not None else spec.run.get("realizations", 1)
    seed = args.seed if args.seed is not None else spec.run.get("seed", 0)
    steps = args.steps if args.steps is not None else spec.run.get("steps", 200)
    if n < 1 or steps < 1 or seed < 0:
        raise InvalidArgument("--realizations and --steps must be at least 1, --seed at least 0")
    if not args.period > 0 or args.period == float("inf"):
        raise InvalidArgument(f"--period must be a positive number of milliseconds, not {args.period}")
    tag = spec.controller.get("rule_set")
    # another rule set's run goes to its own directory: the store refuses to mix them anyway
    out = Path(args.out) if args.out else Path("reports") / (
        spec.name if tag in (None, "paper") else f"{spec.name}-{tag}")
    # the same store as campaigns and comparisons (docs/limits.md §4): one writer, fingerprinted
    # records, a resume that keeps exactly the finished realizations of this very run
    store = ResultsStore(out, "run.json", _fingerprint(spec, n, seed, steps), spec.source, owned=RUN_OWNED,
                         results_name="runs.jsonl")
    with store:
        done = store.open({"format": "tltcheck.adaptive-run-progress/1", "scenario": spec.name,
                           "source": spec.source, "realizations": n, "seed": seed, "steps": steps},
                          fresh=args.fresh)
        for name in RUN_OWNED:  # before the work, not after it: no output goes through a link
            refuse_link(out / name)
        return _run_locked(args, spec, store, done, n, seed, steps, out)


def _run_locked(args, spec, store, done, n, seed, steps, out) -> int:
    import numpy as np
    from tqdm import tqdm

    from ..harness.casestudy import realization, regions_visited, verify
    from ..records import machine_info, write_json_atomic

    t0 = time.perf_counter()
    ab, ctl = spec.build(use_cache=not args.no_cache, progress=None)
    t_build = time.perf_counter() - t0
    c0 = int(ab.quantize(np.asarray([spec.x0]))[0])
    root0 = bool(ctl.env(ctl._root_env_known(), None).root[c0])
    done = {i: r for i, r in done.items() if 0 <= i < n}
    if done:  # say so: a rerun reuses the realizations already finished
        print(f"run {spec.name}: resuming: {len(done)} of {n} done" if len(done) < n else
              f"run {spec.name}: all {n} realizations already done (--fresh starts over)", file=sys.stderr)
    explored = sorted(spec.explored)
    avoid = list(explored)
    stop_when = spec.run.get("stop_when")
    summary_runs = []
    summary_timings = []
    records = []
    for i in tqdm(range(n), desc=f"run {spec.name}", unit="run", disable=None, file=sys.stderr):
        if i in done:  # finished by an earlier, interrupted run
            rec = done[i]
        else:
            rec = realization(ab, ctl, spec.x0, steps, seed + i, stop_when, spec.run.get("nominal_input"),
                              spec.run.get("disturbance", "uniform"), period_ms=args.period)
            rec["visited"] = regions_visited(ab, rec, avoid)
            store.append({"index": i, "realization": i, **rec})
        summary_timings.append(rec.get("timings"))
        summary_runs.append({k: rec[k] for k in ("seed", "stop", "steps", "reached", "visited", "deviations")}
                            | {"events": [{k: e[k] for k in e if k != "task"} for e in rec["events"]]})
        if i < 100:  # the figures draw at most 100 realizations (the paper's Fig. 10)
            records.append({k: rec[k] for k in ("states", "events", "control_sets", "synthesised_control_sets",
                                                "input_values", "tasks") if k in rec})
    stops: dict[str, int] = {}
    for r in summary_runs:
        stops[r["stop"]] = stops.get(r["stop"], 0) + 1
    first = summary_runs[0]
    task_sequence = []
    for t in records[0]["tasks"]:
        if not task_sequence or task_sequence[-1] != t:
            task_sequence.append(t)
    summary = {
        "format": "tltcheck.adaptive-run/1", "scenario": spec.name, "source": spec.source,
        "command": " ".join(["tltcheck"] + sys.argv[1:]) if sys.argv[0].endswith("tltcheck") else f"tltcheck run {args.scenario}",
        "machine": machine_info(), "x0": spec.x0, "start_cell": c0, "start_in_root": root0,
        "realizations": n, "seed": seed, "steps": steps, "stops": stops,
        "all_reached": all(r["reached"] for r in summary_runs) if stop_when else None,
        "reached": sum(bool(r["reached"]) for r in summary_runs) if stop_when else None,
        "none_visited": {r: not any(s["visited"][r] for s in summary_runs) for r in avoid},
        "abstraction": ab.summary(), "build_seconds": round(t_build, 3),
        "environments": [dict(v) for v in ctl.env_stats.values()],
        "task_sequence_realization0": task_sequence,
        "events_realization0": first["events"], "deviations_realization0": first["deviations"],
        "sensed_first": {}, "notes": spec.notes,
        "timings": _latency(summary_timings, args.period),
    }
    for r in explored:
        pts = [e["state"] for s in summary_runs for e in s["events"] if e["kind"] == "sensed" and e["region"] == r]
        if pts:
            a = np.asarray(pts)
            summary["sensed_first"][r] = {"count": len(pts), "mean": a.mean(axis=0).tolist(),
                                          "min": a.min(axis=0).tolist(), "max": a.max(axis=0).tolist()}
    if args.verify:
        t1 = time.perf_counter()
        res = verify(ctl, spec.verify_formula(), [c0])
        summary["verification"] = {"formula": spec.verify_formula(), "start_cell": c0,
                                   "certified": bool(res.certified[c0]), "stats": res.stats,
                                   "seconds": round(time.perf_counter() - t1, 3),
                                   "witness": None if res.certified[c0] else res.witness_record(c0)}
    if args.no_figures:
        write_json_atomic(out / "summary.json", summary)
    else:  # the summary and the figures are one set, replaced as a unit
        _figures(spec, ab, records, out, {out / "summary.json": json.dumps(summary, indent=1) + "\n"})
    if args.json:
        print(json.dumps(with_plugins(summary)))
        return 0
    print(format_run_summary(summary, out, figures=not args.no_figures))
    return 0


def _latency(timings: list, period_ms: float) -> dict:
    """The worst case over every timed step of the realizations (a realization resumed
    from an earlier run keeps the timings it was measured with, if any), and realization
    0's own: the first, which builds what the others find cached."""
    from ..harness.casestudy import LATENCY_PARTS, latency_record

    per = [[{k: t[f"{k}_ms"][j] / 1e3 for k in LATENCY_PARTS} for j in range(len(t["step_ms"]))] if t else None
           for t in timings]
    out = {"latency": latency_record([s for p in per if p for s in p], period_ms),
           "not_timed": sum(1 for p in per if p is None)}
    if per and per[0] is not None:
        out["latency_realization0"] = latency_record(per[0], period_ms)
    return out


def _region_descriptions(source: str) -> dict[str, str]:
    """The regions' descriptions of a scenario file (the validated scenario keeps only their geometry)."""
    from ..errors import ScenarioError
    from ..records import read_data_file

    try:
        regs = read_data_file(source, ScenarioError).get("regions", {})
    except (ScenarioError, OSError, AttributeError):
        return {}
    return {r: str(v.get("description", "")) for r, v in regs.items() if isinstance(v, dict)}


def format_run_summary(summary: dict, out: Path, figures: bool = True) -> str:
    """The text ``tltcheck run`` prints: how the realizations ended, in words."""
    n = summary["realizations"]
    lines = [f"{summary['scenario']}: {n} realization{'s' if n != 1 else ''} from {summary['x0']} "
             f"(start cell {summary['start_cell']}, {'in' if summary['start_in_root'] else 'NOT in'} the root set)"]
    lines.append("  stopped: " + ", ".join(f"{k} {v}" for k, v in sorted(summary["stops"].items())))
    if summary["all_reached"] is None:
        lines.append("  target: no stop condition (each run ends at its step budget)")
    else:
        lines.append(f"  target: reached by {summary['reached']} of {n} realizations"
                     + ("" if summary["all_reached"] else " (NOT all)"))
    if summary["none_visited"]:
        lines.append("  avoided: " + ", ".join(f"{r} {'yes' if ok else 'NO'}" for r, ok in summary["none_visited"].items()))
    if "verification" in summary:
        v = summary["verification"]
        lines.append(f"  verified on the abstraction: {'certified' if v['certified'] else 'NOT certified'} "
                     f"({v['formula']}, {v['seconds']} s)")
    lat = (summary.get("timings") or {}).get("latency")
    if lat and lat["steps"]:
        parts = ", ".join(f"{k} {lat[k]['max_ms']:.3g}/{lat[k]['p99_ms']:.3g}/{lat[k]['median_ms']:.3g}"
                          for k in ("query", "planner", "tree", "step"))
        lines.append(f"  step latency in ms, max/p99/median over {lat['steps']} steps: {parts}; "
                     f"{lat['deadline_misses']} deadline miss{'es' if lat['deadline_misses'] != 1 else ''} "
                     f"of the {lat['period_ms']:g} ms period" + (f" ({summary['timings']['not_timed']} resumed "
                     f"realization(s) not timed)" if summary["timings"].get("not_timed") else ""))
    lines.append(f"  written {out}/ (summary.json, runs.jsonl{', figures' if figures else ''})")
    return "\n".join(lines)


def _figures(spec, ab, records, out, also: dict | None = None) -> None:
    """trajectories.png (Fig. 10), realization0.png (Fig. 9), tasks.png and figures.html
    (see docs/adaptive.md), with the files ``also`` (path -> text), written as one set:
    each rendered in memory first, so that a failure (a full disk) leaves the old set whole."""
    import matplotlib.pyplot as plt
    import numpy as np

    from ..report import figures as F
    from ..report.fmt import phi_key

    regions = ab.regions
    g = ab.grid
    dims = (0, 1)
    fs = spec.figures
    desc = _region_descriptions(spec.scenario.source)
    skip = [r for r in regions if np.all(regions[r].inner(g))]  # the whole working space
    stretch = float(fs.get("y_stretch", 1.0))
    ws = dict(descriptions=desc, skip=skip, labels=fs.get("region_labels"), dividers=fs.get("lane_dividers", ()),
              aspect=stretch)
    xlabel, ylabel = fs.get("xlabel", "x0"), fs.get("ylabel", "x1")
    note = f"; y drawn {stretch:g}× stretched" if stretch != 1 else ""
    phases = F.task_order(records)
    span = (g.upper[0] - g.lower[0], (g.upper[1] - g.lower[1]) * stretch)
    width = 13.0
    ws_height = max(2.0, min(7.5, width * 0.72 * span[1] / span[0])) + 1.0  # + title and x label

    def workspace(ax, runs, title):
        F.plot_workspace(regions, g.lower, g.upper, dims, ax=ax, **ws)
        F.plot_trajectories(runs, dims, ax=ax, phases=phases, labels=fs.get("region_labels"))
        ax.set_title(title, fontsize=11)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)

    sensed = any(e.get("kind") == "sensed" for r in records for e in r.get("events", []))
    fig, ax = plt.subplots(figsize=(width, ws_height), layout="constrained")
    workspace(ax, records, f"{spec.name}: state trajectories of {len(records)} realizations, coloured by task"
              + ("; stars: where realization 0 sensed a region" if sensed else "") + note)
    F.task_key(fig, phases)
    pngs = {"trajectories": F.png_bytes(fig)}
    r0 = records[0]
    k = ab.inputs.points.shape[1]
    fig, axes = plt.subplots(1 + k, 1, figsize=(width, ws_height + 2.4 * k), layout="constrained",
                             gridspec_kw={"height_ratios": [ws_height] + [2.2] * k})
    workspace(axes[0], [r0], f"(a) {spec.name}: realization 0, coloured by task"
              + ("; stars: regions sensed" if any(e.get("kind") == "sensed" for e in r0.get("events", [])) else "") + note)
    labels = fs.get("input_labels", [f"u{i}" for i in range(k)])
    lo, hi = ab.inputs.points.min(axis=0), ab.inputs.points.max(axis=0)
    for i in range(k):
        lab = labels[i] if i < len(labels) else f"u{i}"
        F.plot_inputs(r0, ab.inputs.points, i, lo[i], hi[i], ax=axes[1 + i], label=lab)
        axes[1 + i].set_title(f"({chr(ord('b') + i)}) input {lab} of realization 0", fontsize=11)
    F.task_key(fig, phases)
    pngs["realization0"] = F.png_bytes(fig)
    fig, ax = plt.subplots(figsize=(width, 1.2 + 0.45 * len(phases)), layout="constrained")
    F.plot_tasks(r0, ax=ax, phases=phases)
    ax.set_title(f"{spec.name}: the task φ_k along realization 0 ({', '.join(phi_key(i) for i in range(len(phases)))})",
                 fontsize=11)
    F.task_key(fig, phases)
    pngs["tasks"] = F.png_bytes(fig)
    from ..records import write_files_atomic

    page = F.case_study_page(f"tltcheck run {spec.name}", out, [spec.description] if spec.description else [], pngs)
    write_files_atomic({**(also or {}), **{out / f"{k}.png": v for k, v in pngs.items()}, out / "figures.html": page})


def _use_rules(spec, name: str) -> None:
    """``--rules NAME`` on a case study: the rule set replaces the file's; an until variant
    the rule set does not have gives way to the rule set's own (said on stderr)."""
    from ..errors import InvalidArgument
    from ..tlt.rules import rule_set

    try:
        rs = rule_set(name)
    except InvalidArgument as exc:
        raise InvalidArgument(f"--rules: {exc}") from None
    c = dict(spec.controller)
    c["rule_set"] = name
    allowed = rs.PARAMS.get("until")
    if c.get("until") is not None and (not allowed or c["until"] not in allowed):
        own = allowed[0] if allowed else None
        print(f"tltcheck: note: rule set {name!r} has no until variant {c['until']!r}; it uses {own!r}",
              file=sys.stderr)
        c.pop("until")
    if c.get("rules") and rs.own_update:
        print(f"tltcheck: note: rule set {name!r} updates the task itself; the file's monitor rules "
              f"{c['rules']} do not apply (its until rule commits as commit-fg does)", file=sys.stderr)
        c.pop("rules")
    spec.controller = c
