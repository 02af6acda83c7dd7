"""The report record: findings matrix, distinct witnesses, conservatism, timings, campaign tables.

:func:`build_report` turns result records (:func:`tltcheck.report.results.load_results`)
into one JSON-ready record, the input of every renderer (HTML, Markdown, JSON).

Witnesses are kept once per *distinct case*: an over-claim ``root ⊄ W`` is a
property of the tree's root set, not of the until variant or the selection,
so the four variants of one (system, formula) pair share one card, which
lists the variants it applies to. A card is keyed by (result record, verdict);
the findings matrix links every cell to the smallest card of its worst
verdict (fewest states, then formula size, then run length).

Examples
--------
>>> run = lambda u, s: {"until": u, "selection": s, "verdict": "sound", "certified_over_winning": 1.0}
>>> rep = build_report([{"index": 0, "status": "ok", "system": "s", "formula": "Fa", "class": "guarantee",
...     "exact": {"n": 1, "seconds": 0.01}, "tree": {"n": 1, "seconds": 0.001}, "over_claim": None,
...     "runs": [run("set", "any"), run("layered", "any")]}])
>>> rep["findings"]["guarantee"]["set/any"]["counts"], rep["totals"]["set/any"]
({'sound': 1}, {'sound': 1, 'n': 1})
>>> rep["speed_ratio_tree_over_automaton"]["median"]
0.1
"""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from typing import Sequence

from ..errors import ScenarioError
from ..harness.patterns import FORMULA_CLASSES, formula_class
from ..records import machine_info
from .fmt import VERDICTS

__all__ = ["build_report", "quantiles", "REPORT_FORMAT", "CLASS_ORDER"]

REPORT_FORMAT = "tltcheck.report/2"
CLASS_ORDER = list(FORMULA_CLASSES.values())
_MAX_MAPS = 6
_MAX_FAILURE_CARDS = 40


def quantiles(v: Sequence[float]) -> dict:
    """n, min, 10 %, 25 %, median, 75 %, 90 %, max and mean of ``v`` (nearest rank), rounded to 6 digits.

    >>> quantiles([1, 2, 3, 4])["median"], quantiles([])
    (2.5, {'n': 0})
    """
    if not v:
        return {"n": 0}
    s = sorted(float(x) for x in v)
    n = len(s)

    def q(p: float) -> float:
        return round(s[min(n - 1, int(p * (n - 1) + 0.5))], 6)

    med = s[n // 2] if n % 2 else (s[n // 2 - 1] + s[n // 2]) / 2
    return {"n": n, "min": round(s[0], 6), "p10": q(0.10), "q1": q(0.25), "median": round(med, 6), "q3": q(0.75),
            "p90": q(0.90), "max": round(s[-1], 6), "mean": round(sum(s) / n, 6),
            "share_at_max": round(sum(1 for x in s if x == s[-1]) / n, 6)}


def _record_id(rec: dict) -> str:
    stem = Path(rec.get("_source", "results")).parent.name or "results"
    return f"{stem}-{rec['index']}"


def _size_key(rec: dict, wit_len: int) -> tuple:
    # a comparison record has "sizes"; a campaign record a "system" summary
    sizes = rec.get("sizes") or (rec["system"] if isinstance(rec.get("system"), dict) else {})
    return (sizes.get("states", 0), sizes.get("formula_size", len(str(rec.get("formula", "")))), wit_len, rec["index"])


def _variant(r: dict) -> str:
    v = f"{r['until']}/{r['selection']}" if r.get("until") else "-"
    # a rule set other than paper names itself (paper's labels never change)
    return f"{r['rules']}:{v}" if r.get("rules") else v


def replay_command(system_file: str, formula: str, until: str, selection: str, rules: str | None = None) -> str:
    """The shell commands that reproduce a comparison witness from the system saved as ``system_file``.

    >>> replay_command("system.json", "F a", "set", "any")
    "tltcheck check system.json --formula 'F a' --until set --selection any --out witness; tltcheck replay witness/witness-*.json"
    """
    extra = f" --rules {shlex.quote(rules)}" if rules else ""
    return (f"tltcheck check {shlex.quote(system_file)} --formula {shlex.quote(formula)} --until {shlex.quote(until)} "
            f"--selection {shlex.quote(selection)}{extra} --out witness; tltcheck replay witness/witness-*.json")


def _campaign_cells(rec: dict) -> list[tuple[str, str, dict]]:
    """(variant, verdict, witness) of a campaign case, from its property results."""
    res = rec.get("results", [])
    over = next((r for r in res if r["property"] == "root_subset_winning"), None)
    out = []
    for r in res:
        if r["property"] != "certified_subset_root_winning" or r["status"] not in ("holds", "violated"):
            continue
        det = r.get("detail", {})
        if r["status"] == "violated":
            v, w = "violated", r.get("witness", {})
        elif over is not None and over["status"] == "violated":
            v, w = "over-claims", over.get("witness", {})
        elif det.get("not_certified_in_root", 0) > 0:
            v, w = "stuck", {"not_certified_in_root": det["not_certified_in_root"]}
        else:
            v, w = "sound", {}
        out.append((_variant(r), v, w))
    return out


def _failure_card(rec: dict, fl: dict) -> dict:
    """A card of a campaign's shrunk failure, read from its stored case file when it is there."""
    base = Path(rec.get("_source", ".")).parent
    path = base / fl["file"] if fl.get("file") else None
    case = None
    if path is not None and path.exists():
        try:
            case = json.loads(path.read_text())
        except (OSError, ValueError):
            case = None
    res = (case or {}).get("result", {})
    wit = res.get("witness") or {}
    return {"id": "", "kind": "campaign", "verdict": "violated", "property": fl["property"],
            "variants": [_variant(fl)], "formula": (case or {}).get("formula", fl.get("formula")),
            "system": ((case or {}).get("system") or {}).get("name", rec.get("system", {}).get("name")
                                                              if isinstance(rec.get("system"), dict) else None),
            "system_inline": (case or {}).get("system"), "detail": {"state": wit.get("state"), "states": wit.get("states"),
                                                                   "result_detail": res.get("detail")},
            "original": {"formula": ((case or {}).get("original") or {}).get("formula"),
                         "states": (((case or {}).get("original") or {}).get("system") or {}).get("states")},
            "shrink": (case or {}).get("shrink"), "case": rec["index"], "file": str(path) if path else None,
            "replay": f"tltcheck replay {shlex.quote(str(path))}" if path else None,
            "_key": (fl.get("states", 0), len(str(fl.get("formula", ""))), rec["index"])}


def build_report(records: Sequence[dict], *, sources: Sequence[str] = (), title: str = "tltcheck soundness report") -> dict:
    """The report as one JSON-ready record (see the module docstring)."""
    from .. import __version__

    findings: dict[str, dict[str, dict]] = {}
    variants: list[str] = []
    over_by_class: dict[str, dict[str, int]] = {}
    conserv: dict[str, list[float]] = {}
    root_ratio: list[float] = []
    timing: list[dict] = []
    peaks: list[float] = []
    statuses: dict[str, dict[str, int]] = {"compare": {}, "campaign": {}}
    cards: dict[str, dict] = {}
    maps: list[dict] = []
    lost: list[dict] = []
    props: dict[str, dict[str, dict[str, int]]] = {}
    case_seconds: list[float] = []
    failures: dict[str, dict] = {}

    def cell(cls: str, var: str) -> dict:
        if var not in variants:
            variants.append(var)
        return findings.setdefault(cls, {}).setdefault(var, {"counts": {}, "smallest": None, "_key": None})

    def note(c: dict, v: str, key: tuple, wid: str | None) -> None:
        c["counts"][v] = c["counts"].get(v, 0) + 1
        if wid is None:
            return
        k = (VERDICTS.index(v),) + key  # the smallest witness of the cell's worst verdict
        if c["_key"] is None or k < c["_key"]:
            c["_key"], c["smallest"] = k, {"verdict": v, "witness": wid}

    def card(wid: str, var: str, make) -> None:
        if wid not in cards:
            cards[wid] = make()
        if var not in cards[wid]["variants"]:
            cards[wid]["variants"].append(var)

    for rec in records:
        kind = "result"
        try:
            kind = rec.get("_kind", "compare" if "runs" in rec else "campaign")
            statuses[kind][rec["status"]] = statuses[kind].get(rec["status"], 0) + 1
            if kind == "campaign" and rec.get("seconds") is not None:
                case_seconds.append(float(rec["seconds"]))
            if rec["status"] != "ok":
                sysname = rec.get("system")
                lost.append({"id": _record_id(rec), "status": rec["status"],
                             "system": sysname.get("name") if isinstance(sysname, dict) else sysname,
                             "formula": rec.get("formula"), "error": rec.get("error")})
                continue
            try:
                cls = rec.get("class") or formula_class(rec["formula"])
            except Exception:  # a formula Spot cannot read back is reported, not fatal
                cls = "unknown"
            rid = _record_id(rec)
            if kind == "campaign":
                for r in rec.get("results", []):
                    c = props.setdefault(r["property"], {}).setdefault(_variant(r), {})
                    c[r["status"]] = c.get(r["status"], 0) + 1
                for fl in rec.get("failures", []):
                    fc = _failure_card(rec, fl)
                    key = json.dumps([fc["property"], fc["formula"], fc["system_inline"]], sort_keys=True)
                    if key in failures:
                        failures[key]["cases"].append(rec["index"])
                        if fc["variants"][0] not in failures[key]["variants"]:
                            failures[key]["variants"].append(fc["variants"][0])
                    else:
                        fc["cases"] = [rec["index"]]
                        fc["id"] = f"{rid}-{fc['property']}"
                        failures[key] = fc
                shrunk = {fl["property"]: fl for fl in rec.get("failures", [])}
                for var, v, w in _campaign_cells(rec):
                    wid = None
                    if v != "sound":
                        wid = f"{rid}-{v}"
                        fl = shrunk.get("root_subset_winning" if v == "over-claims" else "certified_subset_root_winning")
                        if fl is not None:  # the matrix links to the shrunk, stored case: drawn and replayable
                            card(wid, var, lambda: {**_failure_card(rec, fl), "id": wid, "verdict": v, "variants": []})
                        else:
                            card(wid, var, lambda: {"id": wid, "kind": "campaign", "verdict": v,
                                                    "formula": rec.get("formula"), "variants": [], "detail": w,
                                                    "system": (rec.get("system") or {}).get("name")
                                                    or f"campaign case {rec['index']}",
                                                    "source": rec["_source"], "case": rec["index"],
                                                    "sizes": rec.get("system") if isinstance(rec.get("system"), dict)
                                                    else None})
                    note(cell(cls, var), v, _size_key(rec, 0), wid)
                continue
            oc = rec.get("over_claim")
            if oc:
                d = over_by_class.setdefault(cls, {"pairs": 0, "refuted": 0})
                d["pairs"] += 1
                d["refuted"] += bool(oc.get("refutation", {}).get("refuted"))
            nW = rec["exact"]["n"]
            if rec.get("ratios", {}).get("root_over_winning") is not None:
                root_ratio.append(rec["ratios"]["root_over_winning"])
            timing.append({"id": rid, "tree_s": float(f'{rec["tree"]["seconds"]:.3g}'),
                           "game_s": float(f'{rec["exact"]["seconds"]:.3g}'), "class": cls})
            if rec.get("peak_mib") is not None:
                peaks.append(rec["peak_mib"])
            for run in rec["runs"]:
                var = _variant(run)
                v = run["verdict"]
                if run.get("certified_over_winning") is not None:
                    conserv.setdefault(var, []).append(round(run["certified_over_winning"], 4))
                wid = None
                wlen = 0
                if v != "sound":
                    wid = f"{rid}-{v}" + (f"-{run['rules']}" if run.get("rules") else "")
                    if v == "over-claims" and run.get("rules"):
                        ocr = rec["rule_sets"][run["rules"]]["over_claim"] or {}
                        w = {"state": (ocr.get("states") or [None])[0], "states": ocr.get("states"),
                             "run": run.get("witness")}
                        shown = run
                    elif v == "over-claims":
                        w = {"state": oc["state"], "states": oc["states"], "refutation": oc.get("refutation"),
                             "run": oc.get("closed_loop")}
                        shown = {k: oc.get("closed_loop", {}).get(k, run[k]) for k in ("until", "selection")}
                    elif v == "violated":
                        w = {"certified_outside_root": run.get("certified_outside_root"),
                             "certified_outside_winning": run.get("certified_outside_winning")}
                        shown = run
                    else:
                        w = {"run": run.get("witness"), "kinds": run.get("witness_kinds")}
                        shown = run
                    r = w.get("run") or {}
                    wlen = len(r.get("prefix", [])) + len(r.get("cycle", []))
                    card(wid, var, lambda: {
                        "id": wid, "kind": "compare", "verdict": v, "formula": rec["formula"], "spec": rec.get("spec"),
                        "system": rec.get("system"), "source": rec.get("source"), "variants": [], "detail": w,
                        "run_variant": _variant(shown), "system_inline": rec.get("system_inline"),
                        "sizes": rec.get("sizes"), "n_winning": nW, "n_root": rec["tree"]["n"],
                        "replay": replay_command("system.json", rec["formula"], shown["until"], shown["selection"],
                                                 run.get("rules"))
                        if rec.get("system_inline") else None})
                note(cell(cls, var), v, _size_key(rec, wlen), wid)
            if rec.get("layout") and "winning" in rec["exact"]:
                interest = 0 if oc else (1 if any(r["verdict"] == "stuck" for r in rec["runs"]) else 2)
                inline = rec.get("system_inline") or {}
                maps.append({"_key": (interest, rec["sizes"]["states"], rec["index"]), "id": rid,
                             "system": rec["system"], "formula": rec["formula"], "layout": rec["layout"],
                             "root": rec["tree"]["root"], "winning": rec["exact"]["winning"],
                             "certified": rec["runs"][0].get("certified", []),
                             "regions": inline.get("labels", {}) if isinstance(inline, dict) else {},
                             "variant": _variant(rec["runs"][0])})
        except (KeyError, IndexError, TypeError, AttributeError, ValueError) as exc:
            # a record that has the index and status but not the shape of a result
            where = f"{rec.get('_source', '<records>')}" + (f": line {rec['_line']}" if "_line" in rec else "")
            raise ScenarioError(f"{where}: not a {kind} result record ({type(exc).__name__}: {exc})") from None

    # only the cards some cell links to are kept (the report stays small)
    linked = {c["smallest"]["witness"] for row in findings.values() for c in row.values() if c["smallest"]}
    totals: dict[str, dict[str, int]] = {}
    for row in findings.values():
        for var, c in row.items():
            c.pop("_key", None)
            t = totals.setdefault(var, {})
            for v, n in c["counts"].items():
                t[v] = t.get(v, 0) + n
            t["n"] = t.get("n", 0) + sum(c["counts"].values())
    maps.sort(key=lambda m: m["_key"])
    maps = maps[:_MAX_MAPS]
    for m in maps:
        m.pop("_key", None)
    fail_list = sorted(failures.values(), key=lambda f: f["_key"])[:_MAX_FAILURE_CARDS]
    for f in fail_list + list(cards.values()):
        f.pop("_key", None)
    ratios = [t["tree_s"] / t["game_s"] for t in timing if t["game_s"] > 0 and t["tree_s"] > 0]
    order = {c: i for i, c in enumerate(CLASS_ORDER)}
    n_camp = sum(statuses["campaign"].values())
    from .rules import rule_matrix

    # only when a rule set other than paper was judged: a report of the method under test is unchanged
    matrix = rule_matrix(records)
    extra = {"rule_sets": matrix} if matrix is not None else {}
    return {
        "format": REPORT_FORMAT,
        "title": title,
        "tool": f"tltcheck {__version__}",
        "machine": machine_info(),
        "sources": list(sources),
        "records": len(records),
        "statuses": statuses,
        "lost": lost[:50],
        "variants": variants,
        "classes": sorted(findings, key=lambda c: order.get(c, len(order))),
        "findings": findings,
        "totals": totals,
        "over_claims_by_class": over_by_class,
        "pairs_over_claiming": sum(d["pairs"] for d in over_by_class.values()),
        "pairs_compared": sum(statuses["compare"].values()),
        "conservatism": {var: quantiles(v) for var, v in conserv.items()},
        "conservatism_values": conserv,
        "root_over_winning": quantiles(root_ratio),
        "speed_ratio_tree_over_automaton": quantiles(ratios),
        "timing": timing,
        "peak_mib": quantiles(peaks),
        "maps": maps,
        "witnesses": {k: v for k, v in cards.items() if k in linked},
        "campaign": None if not n_camp else {
            "cases": n_camp, "properties": props, "failures": fail_list, "distinct_failures": len(failures),
            "failed_cases": sum(len(f["cases"]) for f in failures.values()),
            "seconds": quantiles(case_seconds), "seconds_values": [round(s, 4) for s in case_seconds],
            "worker_seconds": round(sum(case_seconds), 3),
            "cases_per_worker_second": round(len(case_seconds) / sum(case_seconds), 3) if sum(case_seconds) > 0 else None},
        **extra,
    }
