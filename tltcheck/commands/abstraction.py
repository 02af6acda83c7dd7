"""``tltcheck abstract``, ``tltcheck solve-scenario``, ``tltcheck simulate``: scenarios of continuous dynamics."""

from __future__ import annotations

import argparse
import json
import time

from ..limits import peak_mib as _peak_mib
from . import with_plugins


#: ``--semantics`` values of ``solve-scenario``.
SEMANTICS = ("tltcheck", "scots")
#: ``simulate``'s choices (tltcheck.abstraction.simulation's SELECTION_RULES, DISTURBANCE_RULES and the
#: controller's UNTIL_VARIANTS; tests/test_cli_help.py checks they agree)
SIM_SELECTIONS = ("random", "first", "last")
SIM_DISTURBANCES = ("uniform", "vertices", "zero")
UNTIL = ("set", "layered")
SCENARIO_HELP = "scenario file, or a built-in scenario by name (tltcheck corpus list --kind scenario)"
THREADS_HELP = ("threads for the abstraction's fill pass and predecessor index (default: the idle cores this process "
                "may use, or $TLTCHECK_THREADS); the results are the same for every number")
NO_CACHE_HELP = "rebuild the abstraction instead of loading it from the cache (tltcheck cache info), and do not store it"


from . import UNTIL_HELP, add_rules_argument, resolve_rules


def register(sub) -> None:
    p = sub.add_parser("abstract", help="build (or load from the cache) a scenario's abstraction and print its size")
    p.add_argument("scenario", help=SCENARIO_HELP)
    p.add_argument("--no-cache", action="store_true", help=NO_CACHE_HELP)
    p.add_argument("--out", metavar="FILE",
                   help="a file: also save the abstraction to this .npz path (plus its .json sidecar)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    # the grid abstraction and the tree engine never import SciPy: the CLI does not load it
    # before the memory bound (0.3 s and 30 MiB of a run), the exact engine does
    p.add_argument("--threads", type=int, help=THREADS_HELP)
    p.set_defaults(func=run_abstract, uses_scipy=False, preload_spot=False)

    p = sub.add_parser("solve-scenario", help="winning set of a scenario's specification on its abstraction")
    p.add_argument("scenario", help=SCENARIO_HELP)
    p.add_argument("--engine", choices=("tlt", "automaton"), default="tlt",
                   help="tlt: the tree's root set; automaton: the exact parity-game winning set")
    p.add_argument("--formula", help="another formula over the scenario's regions (default: its specification)")
    p.add_argument("--semantics", choices=SEMANTICS, default="tltcheck",
                   help="tltcheck (default): tltcheck docs semantics, leaves cut to Live, so a run must be able to "
                        "continue forever; scots: as SCOTS v0.2 solves its games, no Live cut (reaching the "
                        "target ends the obligation; safety is the largest controlled invariant subset); tlt engine only")
    p.add_argument("--no-cache", action="store_true", help=NO_CACHE_HELP)
    p.add_argument("--json", action="store_true", help="print a JSON record with the winning cells")
    p.add_argument("--threads", type=int, help=THREADS_HELP)
    p.add_argument("--no-symmetry", action="store_true",
                   help="evaluate the model for every (cell, input) pair, not once per class of its translation "
                        "invariance (for comparisons with tools without it; needs --no-cache)")
    # Spot is first needed after the abstraction (the formula): loading it before the
    # bound would put 0.1-0.2 s before the first abstraction step
    p.set_defaults(func=run_solve, uses_scipy=lambda a: a.engine != "tlt", preload_spot=False)

    p = sub.add_parser("simulate", help="run the TLT controller of a formula on the true dynamics")
    p.add_argument("scenario", help=SCENARIO_HELP)
    p.add_argument("--formula", help="formula over the scenario's regions (default: its specification)")
    p.add_argument("--realizations", type=int, default=1, help="number of disturbance realizations (default 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first realization; realization i uses seed+i (default 0)")
    p.add_argument("--steps", type=int, default=200, help="step budget of each realization (default 200)")
    p.add_argument("--x0", help="start point, comma-separated (default: the scenario's first initial point)")
    p.add_argument("--selection", choices=_Selections(), default="any", action=_SelectionAction,
                   help="which inputs of the control set the controller offers, as in check and control "
                        "(default: any: all of them)")
    p.add_argument("--pick", choices=SIM_SELECTIONS, default="random",
                   help="which one of the offered inputs the simulation applies: random (seeded), first "
                        "(smallest index) or last (default: random)")
    p.add_argument("--stop-when-done", action="store_true",
                   help="end a realization as soon as its task is met or violated")
    p.add_argument("--disturbance", choices=SIM_DISTURBANCES, default="uniform",
                   help="how the disturbance is drawn from its box: uniform, its vertices, or zero (default: uniform)")
    p.add_argument("--until", choices=UNTIL, default=None, help=UNTIL_HELP)
    add_rules_argument(p)
    p.add_argument("--out", metavar="FILE",
                   help="a file: write the runs to it as JSON (default reports/simulations/SCENARIO.json)")
    p.add_argument("--no-cache", action="store_true", help=NO_CACHE_HELP)
    p.add_argument("--json", action="store_true", help="print the summary as a JSON record")
    p.add_argument("--threads", type=int, help=THREADS_HELP)
    p.set_defaults(func=run_simulate, uses_scipy=False)


class _Selections(tuple):
    """The choices of ``simulate --selection``: the controller's selections (what --help lists and
    the tests compare), and also accepting the old spelling ``--selection random|last``, which
    picked one offered input and is now ``--pick`` (a hidden alias, :class:`_SelectionAction`)."""

    def __new__(cls):
        from ..tlt.controller import SELECTIONS

        return super().__new__(cls, SELECTIONS)

    def __contains__(self, value) -> bool:
        return tuple.__contains__(self, value) or value in _OLD_PICKS


#: ``simulate --selection`` values that meant the input pick before ``--pick`` existed
#: (``first`` is a controller selection too: it offers the smallest input, the input the old pick applied)
_OLD_PICKS = ("random", "last")


class _SelectionAction(argparse.Action):
    """``--selection``; the old ``--selection random|last`` warns once and sets ``--pick``."""

    def __call__(self, parser, namespace, values, option_string=None):
        if values in _OLD_PICKS:
            import warnings

            from ..errors import TltcheckWarning

            warnings.warn(f"--selection {values} is now --pick {values} (--selection chooses the controller's "
                          "selection, as in check and control: any, time-optimal, first, lexicographic)",
                          TltcheckWarning, stacklevel=2)
            namespace.pick = values
            values = "any"
        setattr(namespace, self.dest, values)


#: ``(wall, cpu)`` seconds from the process's start to the first abstraction step
#: (set by :func:`_load`; ``solve-scenario`` reports it as its start-up)
STARTUP: dict[str, float] = {}


def _load(name: str, no_cache: bool, n_threads: int | None = None, symmetry: bool = True):
    from ..abstraction.parallel import set_threads
    from ..abstraction.scenario import load_scenario, resolve_scenario
    from ..limits import since_start

    set_threads(n_threads)

    sc = load_scenario(resolve_scenario(name))
    STARTUP["wall"], STARTUP["cpu"] = since_start()
    t0, c0 = time.perf_counter(), time.process_time()
    if not symmetry and not no_cache:
        from ..errors import InvalidArgument

        raise InvalidArgument("--no-symmetry builds the abstraction for this run only: add --no-cache")
    ab, cached = sc.abstraction(use_cache=not no_cache, symmetry=symmetry)
    return sc, ab, cached, time.perf_counter() - t0, time.process_time() - c0


def run_abstract(args) -> int:
    from pathlib import Path

    from ..errors import InvalidArgument, OutputError

    if args.out and Path(args.out).suffix not in (".npz", ""):
        # the abstraction is an .npz with a .json sidecar: another name would be silently changed
        raise InvalidArgument(f"--out must name a .npz file (its .json sidecar is written beside it), "
                              f"not {args.out!r}")
    sc, ab, cached, secs, _ = _load(args.scenario, args.no_cache, args.threads)
    if args.out:
        try:
            ab.save(args.out)
        except OSError as exc:  # name the file asked for, not the temporary one
            where = Path(args.out).with_suffix(".npz")
            raise OutputError(f"{where}: cannot write file: {exc.strerror or exc}") from None
    rec = {"scenario": sc.name, **ab.summary(), "cached": cached, "seconds": round(secs, 3),
           "peak_rss_mib": round(_peak_mib(), 1)}
    if args.json:
        print(json.dumps(with_plugins(rec)))
    else:
        src = "loaded from the cache" if cached else "built"
        print(f"{sc.name}: {rec['cells']} cells (+ outside), {rec['inputs']} inputs, {rec['transitions']} transitions "
              f"({rec['pairs_leaving']} pairs can leave); {src} in {secs:.2f} s; key {rec['key'][:12]}")
    return 0


def solve(system, formula, engine: str, semantics: str = "tltcheck"):
    """Winning mask of ``formula`` (already polarised) with the chosen engine.

    ``semantics="scots"`` (tlt engine only) builds the tree without the
    ``Live`` cut: ``p U q`` is then plain reachability of ``q`` through
    ``p`` (SCOTS's reachability game) and ``G p`` the largest controlled
    invariant subset of ``p`` (SCOTS's invariance game).
    """
    if engine == "tlt":
        from ..tlt.tree import build_tree

        return build_tree(system, formula, cut_to_live=semantics != "scots").root
    if semantics != "tltcheck":
        from ..errors import InvalidArgument

        raise InvalidArgument(f"--semantics {semantics} is only defined for --engine tlt")
    from ..exact.game import solve_game

    return solve_game(system, formula).winning


def target_mask(system, formula):
    """``⟦q⟧`` for a formula ``p U q`` or ``F q`` (the target of a reachability
    specification), else ``None``."""
    import spot

    from ..tlt.tree import state_formula_mask

    if formula.kind() in (spot.op_U, spot.op_F):
        q = formula[1] if formula.kind() == spot.op_U else formula[0]
        if q.is_boolean():
            return state_formula_mask(system, q)
    return None


def run_solve(args) -> int:
    import numpy as np

    from ..abstraction.transitions import polarize
    from ..errors import ScenarioError
    from ..records import to_jsonable

    sc, ab, cached, t_abs, c_abs = _load(args.scenario, args.no_cache, args.threads, not args.no_symmetry)
    text = args.formula or sc.formula
    if not text:
        raise ScenarioError(f"{sc.source}: field 'specification.formula': none given (use --formula)")
    f = polarize(text, sc.regions_spec)
    if args.semantics != "tltcheck" and args.engine != "tlt":
        from ..errors import InvalidArgument

        raise InvalidArgument(f"--semantics {args.semantics} is only defined for --engine tlt")
    t0, c0 = time.perf_counter(), time.process_time()
    win = np.asarray(solve(ab.system, f, args.engine, args.semantics), dtype=bool)
    t_solve, c_solve = time.perf_counter() - t0, time.process_time() - c0
    # the predecessor index is built at the first fixpoint (it may leave out pairs the
    # specification makes useless); SCOTS builds its own in the abstraction phase
    c_index = float(getattr(ab.relation, "index_cpu_seconds", 0.0))
    cells = np.flatnonzero(win[: ab.n_cells])
    init = ab.quantize(sc.initial).tolist() if sc.initial else []
    target = target_mask(ab.system, f)
    rec = {
        "scenario": sc.name, "formula": text, "polarized": str(f), "engine": args.engine,
        "semantics": args.semantics, "symmetry": not args.no_symmetry,
        "cells": ab.n_cells, "inputs": len(ab.inputs), "transitions": ab.n_transitions,
        "winning_cells": int(len(cells)),
        # reachability: how many winning cells are target cells (SCOTS does not count those)
        "target_cells": None if target is None else int(np.count_nonzero(win[: ab.n_cells] & target[: ab.n_cells])),
        "initial_cells": init,
        "initial_winning": [bool(win[c]) for c in init],
        "abstraction_seconds": round(t_abs, 3), "cached": cached, "solve_seconds": round(t_solve, 3),
        "abstraction_cpu_seconds": round(c_abs, 3), "solve_cpu_seconds": round(c_solve, 3),
        "index_cpu_seconds": round(c_index, 3),
        # from the process's start to the first abstraction step (interpreter, imports, the scenario)
        "startup_seconds": round(STARTUP["wall"], 3), "startup_cpu_seconds": round(STARTUP["cpu"], 3),
        "peak_rss_mib": round(_peak_mib(), 1), "key": ab.key,
    }
    if args.json:
        rec["winning"] = cells
        print(json.dumps(with_plugins(to_jsonable(rec))))
    else:
        tc = "" if rec["target_cells"] is None else f", {rec['target_cells']} of them target cells"
        starts = ", ".join(f"{c} {'wins' if w else 'loses'}" for c, w in zip(init, rec["initial_winning"]))
        print(f"{sc.name}: {rec['winning_cells']} of {ab.n_cells} cells win {text!r} "
              f"({args.engine}, {args.semantics} semantics{tc}); "
              f"initial cell{'' if len(init) == 1 else 's'} {starts or 'none'}; abstraction {t_abs:.2f} s"
              f"{' (cached)' if cached else ''}, solve {t_solve:.2f} s, peak {rec['peak_rss_mib']:.0f} MiB")
    return 0


def run_simulate(args) -> int:
    from pathlib import Path

    from ..abstraction.transitions import polarize
    from ..tlt.controller import TreeController
    from ..errors import InvalidArgument, ScenarioError
    from ..records import write_json_atomic
    from ..abstraction.simulation import simulate
    from ..logic import parse

    if args.realizations < 1 or args.steps < 1 or args.seed < 0:
        raise InvalidArgument("--realizations and --steps must be at least 1, --seed at least 0")
    sc, ab, cached, _, _ = _load(args.scenario, args.no_cache, args.threads)
    text = args.formula or sc.formula
    if not text:
        raise ScenarioError(f"{sc.source}: field 'specification.formula': none given (use --formula)")
    if args.x0:
        try:
            x0 = [float(v) for v in args.x0.split(",")]
        except ValueError:
            raise InvalidArgument(f"--x0 must be comma-separated numbers, not {args.x0!r}") from None
    elif sc.initial:
        x0 = sc.initial[0]
    else:
        raise ScenarioError(f"{sc.source}: field 'specification.initial': none given (use --x0)")
    f = polarize(text, sc.regions_spec)
    ctrl = TreeController(ab.system, f, selection=args.selection, rules=resolve_rules(args))
    task = parse(f, ab.system.ap)
    stop = _DoneWatch(ab.system, task) if args.stop_when_done else None
    runs = []
    for i in range(args.realizations):
        if stop is not None:
            stop.reset()
        runs.append(simulate(ab, ctrl, x0, seed=args.seed + i, steps=args.steps, selection=args.pick,
                             disturbance=args.disturbance, until=stop))
    verdicts = [task_verdict(ab.system, task, r) for r in runs]
    for r, v in zip(runs, verdicts):
        if r.stop == "goal":  # the only until given is --stop-when-done's
            r.stop = f"task {v['task']}"
    stops: dict[str, int] = {}
    for r in runs:
        stops[r.stop] = stops.get(r.stop, 0) + 1
    tasks = {k: sum(v["task"] == k for v in verdicts) for k in ("met", "violated", "open")}
    out = Path(args.out) if args.out else Path("reports") / "simulations" / f"{sc.name}.json"
    head = {
        "scenario": sc.name, "formula": text, "polarized": str(f), "x0": x0, "seed": args.seed,
        "selection": args.selection, "pick": args.pick, "disturbance": args.disturbance, "until": ctrl.until,
        "steps": args.steps, "stop_when_done": args.stop_when_done,
        **({"rules": ctrl.rule_set.describe()} if ctrl.rule_set.name != "paper" else {}),
        "in_root": bool(ctrl.root[ab.quantize([x0])[0]]), "stops": stops, "tasks": tasks,
        "verdicts": [{"seed": args.seed + i, **v} for i, v in enumerate(verdicts)],
        "abstraction_violations": sum(len(r.abstraction_violations) for r in runs),
    }
    write_json_atomic(out, {**head, "runs": [{**r.to_dict(), **v} for r, v in zip(runs, verdicts)]}, indent=None)
    if args.json:
        print(json.dumps(with_plugins({**head, "written": str(out)})))
    else:
        print(f"{sc.name}: {len(runs)} run{'s' if len(runs) != 1 else ''} of {text!r} from {x0} "
              f"(selection {args.selection}, pick {args.pick}): task met {tasks['met']}, violated "
              f"{tasks['violated']}, open {tasks['open']} within {args.steps} steps; written {out}")
        for i, (r, v) in enumerate(zip(runs[:MAX_RUN_LINES], verdicts)):
            when = f" at step {v['step']}" if v["step"] is not None else ""
            print(f"  run {i} (seed {args.seed + i}): task {v['task']}{when}; "
                  f"{len(r.inputs)} steps, stop: {r.stop}")
        if len(runs) > MAX_RUN_LINES:
            print(f"  ... and {len(runs) - MAX_RUN_LINES} more runs (--json, or the written file, lists all)")
    return 0


#: realizations the text output of ``simulate`` lists one by one
MAX_RUN_LINES = 10


def _task_steps(system, task, cells):
    """The progressed task after each cell of ``cells`` (plain LTL progression through the labels)."""
    from ..tlt.monitor import progress

    for c in cells:
        task = progress(task, system.label_of(int(c)))
        yield task


def task_verdict(system, task, run) -> dict:
    """Whether ``run`` met its task within its steps: ``{"task": "met"|"violated"|"open", "step": k}``.

    The task is progressed through the label of every cell the run visits (its
    state beyond the grid included): *met* when the progressed task becomes
    ``true`` (every continuation satisfies it), *violated* when it becomes
    ``false`` or the run ends before its step budget without a verdict (stuck:
    no input offered; or it left the working space); else *open*. ``step`` is
    the step at which the verdict was reached (None for open).
    """
    for k, t in enumerate(_task_steps(system, task, run.cells)):
        if t.is_tt():
            return {"task": "met", "step": k}
        if t.is_ff():
            return {"task": "violated", "step": k}
    if run.stop in ("stuck", "left the working space"):
        return {"task": "violated", "step": len(run.cells) - 1}
    return {"task": "open", "step": None}


class _DoneWatch:
    """``until`` of :func:`~tltcheck.abstraction.simulation.simulate` for --stop-when-done: asked
    once per visited cell in order, it progresses the task and says when it is true or false."""

    def __init__(self, system, task):
        self.system, self.task0 = system, task
        self.reset()

    def reset(self) -> None:
        self.task = self.task0

    def __call__(self, cell: int) -> bool:
        from ..tlt.monitor import progress

        self.task = progress(self.task, self.system.label_of(int(cell)))
        return self.task.is_tt() or self.task.is_ff()
