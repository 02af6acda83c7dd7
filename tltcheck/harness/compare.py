"""Differential comparison of the TLT method with the automaton baseline (``tltcheck compare``).

For every (system, formula) pair of a corpus (:mod:`tltcheck.harness.corpus`) the
comparison computes

* the exact winning set ``W`` (:func:`~tltcheck.exact.game.solve_game`);
* the tree's root set ``root`` (:func:`~tltcheck.tlt.tree.build_tree`): what the
  method claims;
* for every until variant × selection, the set ``certified`` the closed loop
  of the TLT controller delivers (:func:`~tltcheck.exact.checker.check_closed_loop`);

and records the sizes, the ratios ``|certified|/|W|`` and ``|root|/|W|``,
the time of each stage, the worker's peak memory and, per variant, a
*verdict*:

==============  ==========================================================
``violated``    ``certified ⊄ root ∩ W`` — an invariant of the testbed
                broke (a bug in the controller, the checker or the game)
``over-claims`` ``root ⊄ W``: the tree claims a state no controller wins
``stuck``       ``root ⊆ W`` but ``certified ⊊ root``: from a claimed
                state the controller gets stuck or runs a violating path
``sound``       ``certified = root ⊆ W``
==============  ==========================================================

An over-claim is never taken on the game's word alone. For the smallest
over-claimed state ``x`` the record carries (1) the game's verdict, (2) a
*refutation* checked independently: the environment's strategy read from
the solved arena, unfolded into the finite graph of every play it allows
from ``x`` (each edge checked against ``Post`` of the system), and that
graph model-checked with Spot's Büchi translation of ``φ`` — not the parity
automaton the game used — so that no play satisfies ``φ``
(:func:`refute_winning`); and (3) the TLT controller's own closed-loop
witness from ``x`` (a lasso or a stuck path, replayable).

Runs are jobs of the runner (:mod:`tltcheck.harness.runner`): every pair
runs in a process of its own, forked from a clean worker, with a time
and memory limit; records are appended to
``<output>/compare/<corpus>/results.jsonl`` as pairs finish, and a killed
run resumes where it stopped. Every pair starts from the same Spot state,
so its record (automaton sizes, witnesses, refutations) is the same on
every run.

Examples
--------
>>> from tltcheck.system import CTS
>>> s = CTS.from_edges(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [1, 2, 1, 2], {"a": [1]})
>>> rec = compare_pair(s, "F G a", until=["set"], selection=["any"])
>>> rec["exact"]["winning"], rec["tree"]["root"], rec["runs"][0]["verdict"]
([0, 1], [0, 1], 'sound')
"""

from __future__ import annotations

import hashlib
import sys
import time
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import spot

from .corpus import Corpus, load_corpus
from .patterns import formula_class
from .runner import ResultsStore, job_fingerprint, read_results, run_and_record
from ..errors import ScenarioError
from ..logic import canonical_text, formula_size, parse
from ..records import machine_info, mask_to_list
from ..system import CTS
from ..tlt.rules import rule_set
from ..limits import peak_mib as _peak_mib

__all__ = [
    "VERDICTS",
    "RESULT_FORMAT",
    "compare_pair",
    "refute_winning",
    "verdict",
    "CompareJob",
    "run_compare",
    "read_compare_results",
]

#: Verdicts, worst first.
VERDICTS = ("violated", "over-claims", "stuck", "sound")
#: Format tag of a comparison run's metadata file.
RESULT_FORMAT = "tltcheck.compare/1"
#: Systems with at most this many states are stored inline in their records (for drawing).
SMALL_SYSTEM = 12
#: Name of the extra proposition of a refutation graph (a deadlock was reached).
_DEAD = "tltcheck_deadlock"


# ------------------------------------------------------------------ memory
def _reset_peak() -> bool:
    """Reset the kernel's resident-set high-water mark of this process (Linux ≥ 4.0)."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False



# ------------------------------------------------------------- refutation
def refute_winning(system: CTS, formula: str | spot.formula, x0: int, game: Any) -> dict:
    """Show independently that the controller cannot win from ``x0``.

    Reads the environment's strategy from the solved arena of ``game`` (a
    :class:`~tltcheck.exact.game.GameResult` solved with ``keep_arena=True``),
    unfolds the plays it allows from ``x0`` into a finite graph — vertex
    ``(x, q)``, one edge per admissible input, to the successor the
    environment picks, each checked to be in ``Post(x, u)`` — and model-checks
    that graph, with every input free, against ``F deadlock | !φ`` using the
    closed-loop checker (Spot's Büchi automaton of the negation, not the
    game's parity automaton).

    Returns
    -------
    dict
        ``refuted`` (bool: every play against that strategy loses for the
        controller), ``graph_states``, ``reason`` when not refuted, and the
        game's own verdict ``game_says_losing``.

    Examples
    --------
    >>> from tltcheck.exact.game import solve_game
    >>> s = CTS.from_edges(2, 1, [0, 0, 1], [0, 0, 0], [0, 1, 1], {"a": [1]})
    >>> g = solve_game(s, "G a", keep_arena=True)
    >>> g.winning.tolist(), refute_winning(s, "G a", 0, g)["refuted"]
    ([False, True], True)
    """
    from ..exact.checker import check_closed_loop
    from ..protocol import MaskController

    f = parse(str(formula), system.ap)
    pa, arena, G = game.automaton, game.arena, game.game
    Q = pa.n_states
    x0 = int(x0)
    out: dict[str, Any] = {"game_says_losing": not bool(game.winning[x0])}
    if game.winning[x0]:
        return {**out, "refuted": False, "reason": "the game says the controller wins"}
    if arena is None:
        if G.n_edges == 0:  # no admissible input anywhere: x0 is a deadlock
            strat = np.zeros(0, np.int64)
        else:
            return {**out, "refuted": False, "reason": "the game was solved without keeping its arena"}
    else:
        strat = np.fromiter(spot.get_strategy(arena), dtype=np.int64, count=G.n_vertices)
    E = G.n_edges
    src_of_edge = np.repeat(np.arange(G.n_vertices, dtype=np.int64), np.diff(G.out_ptr))
    m = system.n_inputs
    # the arena names what each vertex is (x, q, u): no index arithmetic on its numbering
    start = int(G.controller_id[x0 * Q + pa.step(pa.initial, x0)])
    ids = {start: 0}
    order = [start]
    edges: list[tuple[int, int, int]] = []
    dead: list[int] = []
    k = 0
    while k < len(order):
        v = order[k]
        x = int(G.vertex_x[v])
        adm = system.admissible_inputs(x).tolist()
        if not adm:
            dead.append(k)
        seen_u = []
        for pos in range(int(G.out_ptr[v]), int(G.out_ptr[v + 1])):
            d = int(G.dst[pos])
            u = int(G.vertex_u[d])
            seen_u.append(u)
            e = int(strat[d]) if len(strat) else 0
            if not (1 <= e <= E) or src_of_edge[e - 1] != d:
                return {**out, "refuted": False, "reason": f"no environment strategy edge at vertex {d}"}
            w = int(G.dst[e - 1])
            y = int(G.vertex_x[w])
            if y not in set(system.post(x, u).tolist()):  # the strategy must move along Post
                return {**out, "refuted": False, "reason": f"strategy moves {x} -{u}-> {y}, not a transition"}
            if w not in ids:
                ids[w] = len(order)
                order.append(w)
            edges.append((k, u, ids[w]))
        if sorted(seen_u) != adm:  # every input the controller could use must be answered
            return {**out, "refuted": False, "reason": f"the arena offers inputs {seen_u} at {x}, U(x) = {adm}"}
        k += 1
    K = len(order)
    sink = K
    edges += [(d_, 0, sink) for d_ in dead] + [(sink, 0, sink)]
    ap = list(system.ap) + [_DEAD]
    labels = np.zeros((K + 1, len(ap)), dtype=bool)
    labels[:K, : len(system.ap)] = system.labels[[int(G.vertex_x[v]) for v in order]]
    labels[sink, -1] = True
    graph = CTS.from_edges(K + 1, max(m, 1), [a for a, _, _ in edges], [b for _, b, _ in edges],
                           [c for _, _, c in edges], labels, ap, None, "refutation")
    claim = f"F {_DEAD} | !({f})"
    res = check_closed_loop(graph, claim, MaskController(graph.admissible), starts=[0])
    out.update(refuted=bool(res.certified[0]), graph_states=K, deadlocks_reached=len(dead))
    if not res.certified[0]:
        out["reason"] = "a play against the environment's strategy satisfies the formula"
    return out


# ----------------------------------------------------------------- verdict
def verdict(root: np.ndarray, winning: np.ndarray, certified: np.ndarray) -> str:
    """The verdict of one variant on one pair (see the module docstring).

    Examples
    --------
    >>> t, f = True, False
    >>> [verdict(np.array(r), np.array(w), np.array(c)) for r, w, c in
    ...  [([t], [t], [t]), ([t], [f], [f]), ([t], [t], [f]), ([f], [t], [t])]]
    ['sound', 'over-claims', 'stuck', 'violated']
    """
    if (certified & ~(root & winning)).any():
        return "violated"
    if (root & ~winning).any():
        return "over-claims"
    if (root & ~certified).any():
        return "stuck"
    return "sound"


def _ratio(a: int, b: int) -> float | None:
    return round(a / b, 6) if b else None


#: Witnesses built per run (the report shows one; every violation's kind is counted regardless).
MAX_WITNESSES = 200

#: Largest Spot arena (estimated bytes) a comparison also solves with Spot, to cross-check our solver.
SPOT_CROSS_CHECK_BYTES = 50_000_000


#: Largest Spot arena solved to refute an over-claim (rare: worth a bigger arena).
SPOT_REFUTATION_BYTES = 2_000_000_000


def _spot_game(system: CTS, text: str, limit: int = SPOT_CROSS_CHECK_BYTES) -> tuple[Any, str]:
    """The game solved by Spot (arena kept, for refutations), or None and why not."""
    from ..exact.arena import arena_bytes_estimate
    from ..exact.automaton import translate
    from ..exact.game import solve_game

    need = arena_bytes_estimate(system, translate(system, spot.formula(text)))
    if need > limit:
        return None, f"Spot's explicit arena would need about {need / 1e9:.1f} GB"
    return solve_game(system, spot.formula(text), solver="spot", keep_arena=True), ""


def _witness_len(w) -> int:
    return len(w.prefix) + len(w.cycle)


def compare_pair(system: CTS, formula: str | spot.formula, *, until: Sequence[str] = ("set", "layered"),
                 selection: Sequence[str] = ("any", "time-optimal"), keep_sets: bool = True,
                 rules: Sequence[str] = ("paper",)) -> dict:
    """Compare the tree method with the automaton baseline on one pair.

    Parameters
    ----------
    system : CTS
    formula : str or spot.formula
    until, selection : sequence of str
        The variants of the controller to run (all combinations).
    rules : sequence of str
        The rule sets to judge (docs/rules.md). ``paper``, the method under test,
        fills the record's ``tree``, ``ratios``, ``over_claim`` and the runs without a
        ``rules`` key, as it always has; every other rule set adds an entry to
        ``rule_sets`` and runs named by their ``rules`` key.
    keep_sets : bool
        Store the state sets themselves (lists of states), not only their sizes.

    Returns
    -------
    dict
        JSON-ready: ``formula``, ``class``, ``sizes``, ``exact``, ``tree``,
        ``ratios``, ``runs`` (one per variant, with its ``verdict``),
        ``over_claim`` (None, or the states and the checked witness),
        ``seconds``.
    """
    from ..exact.game import solve_game
    from ..tlt.tree import build_tree

    t_start = time.perf_counter()
    f = parse(str(formula), system.ap)
    text = canonical_text(f)
    t0 = time.perf_counter()
    game = solve_game(system, spot.formula(text))  # a copy: translate rebinds its argument
    t1 = time.perf_counter()
    tree = build_tree(system, spot.formula(text))
    t2 = time.perf_counter()
    spot_game, spot_note = _spot_game(system, text)
    t_spot = time.perf_counter() - t2
    W = np.asarray(game.winning, dtype=bool)
    root = np.asarray(tree.root, dtype=bool)
    nW, nR = int(W.sum()), int(root.sum())
    rec: dict[str, Any] = {
        "formula": text,
        "class": formula_class(text),
        "sizes": {"states": system.n_states, "inputs": system.n_inputs, "transitions": system.n_transitions,
                  "deadlocks": int(len(system.deadlocks())), "formula_size": formula_size(f)},
        "exact": {"n": nW, "seconds": round(t1 - t0, 6), "timings": {k: round(v, 6) for k, v in game.timings.items()},
                  "game": game.sizes, "solver": game.solver, "spot_seconds": round(t_spot, 6),
                  # our solver's W against Spot's solve_parity_game, wherever Spot's arena fits
                  "spot_agrees": (None if spot_game is None
                                  else bool(np.array_equal(spot_game.winning, game.winning))),
                  **({"spot_skipped": spot_note} if spot_note else {})},
        "tree": {"n": nR, "seconds": round(t2 - t1, 6), "nodes": len(list(tree.subtrees()))},
        "ratios": {"root_over_winning": _ratio(nR, nW)},
    }
    if keep_sets:
        rec["exact"]["winning"] = mask_to_list(W)
        rec["tree"]["root"] = mask_to_list(root)
    bad = root & ~W
    runs, first_check = _variant_runs(system, text, tree.builder, root, W, until, selection, keep_sets, None) \
        if "paper" in rules else ([], None)
    others: dict[str, dict] = {}
    for r in rules:
        if r == "paper":
            continue
        # every other rule set: its own claim, judged by the same W and the same checker
        rs = rule_set(r)
        t5 = time.perf_counter()
        tree_r = build_tree(system, spot.formula(text), rules=rs)
        root_r = np.asarray(tree_r.root, dtype=bool)
        t6 = time.perf_counter()
        nR_r = int(root_r.sum())
        over_r = root_r & ~W
        entry: dict[str, Any] = {"rules": rs.describe(), "n": nR_r, "seconds": round(t6 - t5, 6),
                                 "nodes": len(list(tree_r.subtrees())), "approximation": tree_r.approximation(),
                                 "cut": sorted(canonical_text(n.formula) for n in tree_r.subtrees() if n.cut),
                                 "ratios": {"root_over_winning": _ratio(nR_r, nW)},
                                 "over_claim": ({"states": mask_to_list(over_r), "n": int(over_r.sum())}
                                                if over_r.any() else None)}
        if keep_sets:
            entry["root"] = mask_to_list(root_r)
        others[r] = entry
        pairs = rs.variants(until, selection)
        more, _ = _variant_runs(system, text, tree_r.builder, root_r, W, [u for u, _ in pairs], None, keep_sets, r,
                                pairs=pairs)
        runs.extend(more)
    rec["runs"] = runs
    if others:
        rec["rule_sets"] = others
    rec["over_claim"] = None
    if bad.any():
        x = int(np.flatnonzero(bad)[0])
        if spot_game is None:
            # an over-claim is refuted on Spot's arena even where the cross-check skipped it
            spot_game, spot_note = _spot_game(system, text, SPOT_REFUTATION_BYTES)
            if spot_game is not None:
                rec["exact"]["spot_agrees"] = bool(np.array_equal(spot_game.winning, game.winning))
                rec["exact"].pop("spot_skipped", None)
        oc: dict[str, Any] = {"states": mask_to_list(bad), "n": int(bad.sum()), "state": x,
                              "refutation": (refute_winning(system, text, x, spot_game) if spot_game is not None else
                                             {"game_says_losing": True, "refuted": False,
                                              "reason": f"no Spot arena to read the environment's strategy from: {spot_note}"})}
        w = first_check.witness_for(x) if first_check is not None else None
        if w is not None:
            oc["closed_loop"] = {"until": runs[0]["until"], "selection": runs[0]["selection"], **w.to_dict()}
        rec["over_claim"] = oc
    if system.n_states <= SMALL_SYSTEM:
        rec["system_inline"] = system.to_dict()
    rec["seconds"] = round(time.perf_counter() - t_start, 6)
    return rec


def _variant_runs(system: CTS, text: str, builder, root: np.ndarray, W: np.ndarray, until, selection,
                  keep_sets: bool, rules: str | None, pairs=None) -> tuple[list[dict], Any]:
    """The closed-loop runs of one rule set's variants on one pair (``rules`` None: paper's,
    whose runs carry no ``rules`` key), and the first check (for the over-claim's witness)."""
    from ..exact.checker import check_closed_loop
    from ..tlt.controller import TreeController

    nW, nR = int(W.sum()), int(root.sum())
    # the variants share the tree just built (and its whole-array results)
    runs = []
    first_check = None
    if pairs is None:
        pairs = [(u, s) for u in until for s in selection]
    for u, s in pairs:
        t3 = time.perf_counter()
        ctl = TreeController(system, spot.formula(text), until=u, selection=s, builder=builder,
                             rules=None if rules is None else builder.rules)
        # witnesses only where the report reads them: the root states the loop does not certify
        res = check_closed_loop(system, spot.formula(text), ctl, witness_starts=root, max_witnesses=MAX_WITNESSES)
        t4 = time.perf_counter()
        cert = np.asarray(res.certified, dtype=bool)
        nC = int(cert.sum())
        missing = root & ~cert
        run: dict[str, Any] = {
            "until": u, "selection": s, "verdict": verdict(root, W, cert), "n_certified": nC,
            "certified_over_winning": _ratio(nC, nW), "certified_over_root": _ratio(nC, nR),
            "seconds": round(t4 - t3, 6), "n_root_not_certified": int(missing.sum()),
            "configurations": res.stats.get("configurations"),
            "check_timings": {k: round(v, 6) for k, v in res.stats.items() if k.startswith("time_")},
            "certified_outside_root": mask_to_list(cert & ~root),
            "certified_outside_winning": mask_to_list(cert & ~W),
        }
        if keep_sets:
            run["certified"] = mask_to_list(cert)
        kinds = {k: v for k, v in res.stats["violation_kinds"].items() if v}
        best = None
        for w in res.witnesses:
            if missing[w.initial]:
                if best is None or (_witness_len(w), w.initial) < (_witness_len(best), best.initial):
                    best = w
        run["witness_kinds"] = kinds
        if best is not None:
            run["witness"] = best.to_dict()
        if rules is not None:
            run["rules"] = rules
        if first_check is None:
            first_check = res
        runs.append(run)
    return runs, first_check


# -------------------------------------------------------------------- jobs
def _content_spec(spec) -> dict:
    """A system entry as the fingerprint sees it: a file by its content's hash, not by its path,
    which depends on where the corpus lives (a checkout, or an installed package's data)."""
    d = spec.to_dict()
    path = d.get("params", {}).get("path")
    if path is not None:
        try:
            digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()
        except OSError:
            digest = f"unreadable:{path}"
        d = {**d, "params": {**d["params"], "path": digest}}
    return d


class CompareJob:
    """A comparison run as a job of the runner (:mod:`tltcheck.harness.runner`).

    The parent holds the corpus and sends each case process its pair and
    its built system (:meth:`case_payload`); a case process gets only the
    light snapshot (:meth:`to_dict`) and never rebuilds the corpus.

    Parameters
    ----------
    corpus : Corpus
    output : str or Path, optional
        Directory under which ``compare/<corpus>/`` is written (default: the
        corpus's ``compare.output``).
    workers : int, optional
    """

    def __init__(self, corpus: Corpus | None, output: str | Path | None = None, workers: int | None = None,
                 settings: Mapping | None = None):
        self.corpus = corpus
        c = corpus.compare if corpus is not None else settings
        self.name = corpus.name if corpus is not None else settings["name"]
        self.until = list(c["until"])
        self.selection = list(c["selection"])
        self.rules = list(c.get("rules", ["paper"]))
        self.time_limit = float(c["time_limit"])
        self.memory_limit = int(c["memory_limit"])
        self.workers = int(workers or c["workers"])
        self.chunk = int(c["chunk"])
        self.output = str(output if output is not None else c["output"])
        # no shrinking: a comparison records what it finds on the corpus as written
        self.shrink = {"enabled": False, "max_steps": 0, "time_limit": 1.0}
        self.source = corpus.source if corpus is not None else settings.get("source", "<snapshot>")

    # ------------------------------------------------------------ identity
    @property
    def directory(self) -> Path:
        return Path(self.output) / "compare" / self.name

    @property
    def results_path(self) -> Path:
        return self.directory / "results.jsonl"

    def fingerprint(self) -> str:
        """Hash of the pairs and the variants (what decides the records), with the
        tltcheck and Spot versions (:func:`~tltcheck.harness.runner.job_fingerprint`)."""
        d = {"pairs": [(p.system, p.formula) for p in self.corpus.pairs()],
             "systems": [_content_spec(s) for s in self.corpus.systems], "until": self.until, "selection": self.selection}
        if self.rules != ["paper"]:
            # absent means paper alone: a comparison of the method under test keeps its fingerprint
            d["rules"] = [rule_set(r).describe() for r in self.rules]
        return job_fingerprint({"compare": d})

    def to_dict(self) -> dict:
        """The snapshot every case process receives (small: no corpus)."""
        return {"name": self.name, "until": self.until, "selection": self.selection, "rules": self.rules,
                "time_limit": self.time_limit,
                "memory_limit": self.memory_limit, "workers": self.workers, "chunk": self.chunk,
                "output": self.output, "source": self.source}

    @classmethod
    def from_snapshot(cls, d: Mapping) -> "CompareJob":
        return cls(None, d["output"], d["workers"], settings=d)

    # --------------------------------------------------------------- cases
    def case_payload(self, index: int) -> dict:
        """What the case process needs: the pair and its built system (run in the parent, no Spot call)."""
        p = self.corpus.pairs()[index]
        spec = self.corpus.spec(p.system)
        system = self.corpus.system(p.system)
        return {"pair": {"system": p.system, "formula": p.formula, "spec": p.spec, "source": p.source,
                         "pattern": p.pattern},
                "kind": spec.kind, "layout": spec.layout(system), "cts": system,
                "until": spec.until, "selection": spec.selection}

    def describe_case(self, index: int, payload: Mapping) -> dict:
        p = payload["pair"]
        return {"system": p["system"], "formula": p["formula"], "spec": p["spec"], "source": p["source"]}

    def evaluate_case(self, index: int, payload: Mapping | None = None,
                      arm_shrink: Callable[[], float] | None = None) -> dict:
        """The record of pair ``index`` (what ``results.jsonl`` holds); without ``payload``
        (in the process that holds the corpus) it is :meth:`case_payload`."""
        if payload is None:
            payload = self.case_payload(index)
        p = payload["pair"]
        system = payload["cts"]
        measured = _reset_peak()
        # a system may run fewer variants than the corpus (a large abstraction)
        rec = compare_pair(system, p["formula"], until=payload.get("until") or self.until,
                           selection=payload.get("selection") or self.selection, rules=self.rules)
        return {"index": int(index), "status": "ok", "system": p["system"], "system_kind": payload["kind"],
                "spec": p["spec"], "source": p["source"], "pattern": p["pattern"], **rec,
                "layout": payload["layout"], "peak_mib": _peak_mib(), "peak_scope": "pair" if measured else "process"}


def read_compare_results(path: str | Path) -> dict[int, dict]:
    """The finished pairs of a comparison results file, by index (torn last line ignored)."""
    return read_results(path)


def run_compare(corpus: Corpus | str | Path, *, output: str | Path | None = None, workers: int | None = None,
                scheduler: str | None = None, fresh: bool = False, progress: bool = True,
                max_new: int | None = None) -> dict:
    """Run (or resume) the comparison of a corpus; returns a short summary.

    Parameters
    ----------
    corpus : Corpus, or path of a corpus file
    output : str or Path, optional
        Overrides the corpus's ``compare.output``.
    workers : int, optional
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler; local worker processes otherwise.
    fresh : bool
        Discard earlier results instead of resuming.
    progress : bool
        Show a progress bar on stderr.
    max_new : int, optional
        Stop after this many new pairs.

    Raises
    ------
    ScenarioError
        when the directory holds results of another corpus, other variants
        or another tltcheck or Spot version (resuming would mix them).
    OutputError
        when another run is writing the same directory.
    """
    if not isinstance(corpus, Corpus):
        corpus = load_corpus(corpus)
    job = CompareJob(corpus, output, workers)
    pairs = corpus.pairs()
    if not pairs:
        raise ScenarioError(f"{corpus.source}: the corpus has no (system, formula) pairs "
                            "(no formulas, or every pattern needs more propositions than its system has)")
    exp = corpus.expand()
    store = ResultsStore(job.directory, "compare.json", job.fingerprint(), corpus.source,
                         owned=("report.html", "report.json", "report.md"))
    with store:
        done = store.open({
            "format": RESULT_FORMAT, "corpus": corpus.to_dict(),
            "pairs": len(pairs), "skipped_patterns": exp.skipped, "duplicate_formulas": exp.duplicates,
            "until": job.until, "selection": job.selection, "machine": machine_info(),
            "command": " ".join(["tltcheck", "compare"] + sys.argv[2:]) if sys.argv and sys.argv[0].endswith("tltcheck") else None,
        }, fresh=fresh)
        todo = [i for i in range(len(pairs)) if i not in done]
        if max_new is not None:
            todo = todo[:max_new]
        over = run_and_record(job, store, todo, done, total=len(pairs), desc=corpus.name, unit="pair",
                              counter="over_claims", counts=lambda r: r.get("over_claim"), progress=progress,
                              scheduler=scheduler)
    statuses: dict[str, int] = {}
    for r in done.values():
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    return {"corpus": corpus.name, "pairs": len(pairs), "done": len(done), "statuses": statuses,
            "over_claims": over, "results": str(job.results_path)}
