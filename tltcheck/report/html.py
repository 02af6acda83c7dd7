"""Soundness reports from comparison and campaign results (``tltcheck report``).

:func:`build_report` reads result files — comparison runs
(:mod:`tltcheck.harness.compare`) and campaigns (:mod:`tltcheck.harness.campaign`), each a
``results.jsonl`` — and computes the report as one JSON-ready record;
:func:`write_report` writes it three ways:

``report.json``
    the record: findings matrix, over-claims per formula class, conservatism,
    timings, memory, campaign property counts;
``report.md``
    a short summary for CI logs;
``report.html``
    a self-contained page (inline SVG, no script, no network access): the
    findings matrix with a link from every cell to its smallest witness,
    conservatism distributions, a log–log scatter of tree against automaton
    time, maps of the root, certified and exact sets of 2-D systems, and
    every linked witness drawn (small systems as graphs, runs as sequences
    of states and inputs).

The findings matrix
-------------------
Rows are formula classes (Spot's :func:`spot.mp_class`, see
:data:`tltcheck.harness.corpus.FORMULA_CLASSES`), columns until variant ×
selection, and a cell counts the pairs by verdict (worst first):
``violated`` (``certified ⊄ root ∩ W``), ``over-claims`` (``root ⊄ W``),
``stuck`` (``certified ⊊ root ⊆ W``), ``sound`` (``certified = root ⊆ W``);
see :func:`tltcheck.harness.compare.verdict`. Campaign cases enter the same matrix
from their properties ``certified_subset_root_winning`` and
``root_subset_winning``.

Every string that comes from a corpus or result file (system names,
formulas, sources) is HTML-escaped (:func:`html.escape`) before it is
written into the page.

Examples
--------
>>> rep = build_report([{"index": 0, "status": "ok", "system": "s", "formula": "Fa", "class": "guarantee",
...     "exact": {"n": 1, "seconds": 0.01}, "tree": {"n": 1, "seconds": 0.001}, "over_claim": None,
...     "runs": [{"until": "set", "selection": "any", "verdict": "sound", "certified_over_winning": 1.0}]}])
>>> rep["findings"]["guarantee"]["set/any"]["counts"]
{'sound': 1}
>>> rep = build_report([{"index": 1, "status": "timeout", "system": "<script>x</script>", "formula": "Fa"}])
>>> page = render_html(rep)
>>> "<script>" in page, "&lt;script&gt;x&lt;/script&gt;" in page
(False, True)
"""

from __future__ import annotations

import html
import json
import math
import statistics
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from ..harness.patterns import FORMULA_CLASSES, formula_class
from ..errors import ScenarioError
from ..records import machine_info, write_json_atomic, write_text_atomic

__all__ = ["load_results", "build_report", "render_html", "render_markdown", "write_report", "REPORT_FORMAT"]

REPORT_FORMAT = "tltcheck.report/1"
_VERDICTS = ("violated", "over-claims", "stuck", "sound")
_CLASS_ORDER = list(FORMULA_CLASSES.values())
#: Colours of the verdicts (also used in the maps).
_COLOUR = {"violated": "#7b2cbf", "over-claims": "#d62828", "stuck": "#f4a261", "sound": "#2a9d8f"}
_MAX_MAPS = 6


def _e(s: Any) -> str:
    """Escape text for HTML content and attributes."""
    return html.escape(str(s), quote=True)


# ------------------------------------------------------------------ input
def load_results(paths: Iterable[str | Path]) -> list[dict]:
    """Records of the given result files (a ``results.jsonl`` or a directory holding one).

    Each record gets ``_source`` (the file) and ``_kind`` (``compare`` or
    ``campaign``). A torn last line (a run killed while writing) is ignored.

    Raises
    ------
    ScenarioError
        naming the file, when it is missing or a line is not a result record.
    """
    out: list[dict] = []
    seen_files: set[Path] = set()
    for p in paths:
        path = Path(p)
        if path.is_dir():
            path = path / "results.jsonl"
        if not path.exists():
            raise ScenarioError(f"{path}: no such results file")
        if path.resolve() in seen_files:  # the same file named twice is read once
            continue
        seen_files.add(path.resolve())
        seen_index: set[int] = set()
        try:
            lines = path.read_bytes().split(b"\n")
        except OSError as exc:
            raise ScenarioError(f"{path}: cannot read file: {exc.strerror or exc}") from None
        complete = lines[:-1]  # the part after the last newline is empty or torn
        if not any(line.strip() for line in complete):
            raise ScenarioError(f"{path}: no result records (the file is empty"
                                + (", or holds only an unfinished line)" if lines[-1].strip() else ")"))
        for n, line in enumerate(complete, 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except (ValueError, RecursionError):
                raise ScenarioError(f"{path}: line {n}: not valid JSON") from None
            if not isinstance(rec, dict) or "index" not in rec or "status" not in rec:
                raise ScenarioError(f"{path}: line {n}: field 'index'/'status': not a result record")
            if rec["index"] in seen_index:  # written twice (two runs at once, before the lock): counted once
                continue
            seen_index.add(rec["index"])
            rec["_source"] = str(path)
            rec["_line"] = n
            rec["_kind"] = "compare" if "runs" in rec or "system_kind" in rec else "campaign"
            out.append(rec)
    return out


# ------------------------------------------------------------- aggregation
def _median(v: Sequence[float]) -> float | None:
    return round(statistics.median(v), 6) if v else None


def _quantiles(v: Sequence[float]) -> dict:
    if not v:
        return {"n": 0}
    s = sorted(v)
    q = lambda p: s[min(len(s) - 1, int(p * (len(s) - 1) + 0.5))]  # noqa: E731
    return {"n": len(s), "min": s[0], "q1": q(0.25), "median": _median(s), "q3": q(0.75), "max": s[-1],
            "mean": round(sum(s) / len(s), 6)}


def _record_id(rec: dict) -> str:
    stem = Path(rec.get("_source", "results")).parent.name or "results"
    return f"{stem}-{rec['index']}"


def _size_key(rec: dict, wit_len: int) -> tuple:
    # a comparison record has "sizes"; a campaign record a "system" summary
    sizes = rec.get("sizes") or (rec["system"] if isinstance(rec.get("system"), dict) else {})
    return (sizes.get("states", 0), sizes.get("formula_size", len(str(rec.get("formula", "")))), wit_len, rec["index"])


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
            v, w = "stuck", {}
        else:
            v, w = "sound", {}
        fails = [f for f in rec.get("failures", []) if f.get("until") in (None, r["until"])]
        if fails:
            w = {**w, "file": fails[0].get("file")}
        out.append((f"{r['until']}/{r['selection']}", v, w))
    return out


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
    witnesses: dict[str, dict] = {}
    maps: list[dict] = []
    lost: list[dict] = []

    def cell(cls: str, var: str) -> dict:
        if var not in variants:
            variants.append(var)
        return findings.setdefault(cls, {}).setdefault(var, {"counts": {}, "smallest": None, "_key": None})

    def note(c: dict, v: str, key: tuple, wid: str | None) -> None:
        c["counts"][v] = c["counts"].get(v, 0) + 1
        if wid is None:
            return
        k = (_VERDICTS.index(v),) + key  # the smallest witness of the cell's worst verdict
        if c["_key"] is None or k < c["_key"]:
            c["_key"], c["smallest"] = k, {"verdict": v, "witness": wid}

    for rec in records:
        kind = "result"
        try:
            kind = rec.get("_kind", "compare" if "runs" in rec else "campaign")
            statuses[kind][rec["status"]] = statuses[kind].get(rec["status"], 0) + 1
            if rec["status"] != "ok":
                lost.append({"id": _record_id(rec), "status": rec["status"], "system": rec.get("system"),
                             "formula": rec.get("formula"), "error": rec.get("error")})
                continue
            try:
                cls = rec.get("class") or formula_class(rec["formula"])
            except Exception:  # a formula Spot cannot read back is reported, not fatal
                cls = "unknown"
            rid = _record_id(rec)
            if kind == "campaign":
                for var, v, w in _campaign_cells(rec):
                    wid = None
                    if v != "sound":
                        wid = f"{rid}-{var.replace('/', '-')}"
                        witnesses[wid] = {"id": wid, "kind": "campaign", "verdict": v, "formula": rec.get("formula"),
                                          "system": rec.get("system"), "variant": var, "detail": w, "source": rec["_source"]}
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
                var = f"{run['until']}/{run['selection']}"
                v = run["verdict"]
                if run.get("certified_over_winning") is not None:
                    conserv.setdefault(var, []).append(round(run["certified_over_winning"], 4))
                wid = None
                wlen = 0
                if v != "sound":
                    wid = f"{rid}-{var.replace('/', '-')}"
                    if v == "over-claims":
                        w = {"state": oc["state"], "states": oc["states"], "refutation": oc.get("refutation"),
                             "run": oc.get("closed_loop")}
                    elif v == "violated":
                        w = {"certified_outside_root": run.get("certified_outside_root"),
                             "certified_outside_winning": run.get("certified_outside_winning")}
                    else:
                        w = {"run": run.get("witness"), "kinds": run.get("witness_kinds")}
                    r = w.get("run") or {}
                    wlen = len(r.get("prefix", [])) + len(r.get("cycle", []))
                    witnesses[wid] = {"id": wid, "kind": "compare", "verdict": v, "formula": rec["formula"],
                                      "spec": rec.get("spec"), "system": rec.get("system"), "source": rec.get("source"),
                                      "variant": var, "detail": w, "system_inline": rec.get("system_inline"),
                                      "sizes": rec.get("sizes"), "n_winning": nW, "n_root": rec["tree"]["n"]}
                note(cell(cls, var), v, _size_key(rec, wlen), wid)
            if rec.get("layout") and "winning" in rec["exact"]:
                interest = 0 if oc else (1 if any(r["verdict"] == "stuck" for r in rec["runs"]) else 2)
                maps.append({"_key": (interest, rec["sizes"]["states"], rec["index"]), "id": rid,
                             "system": rec["system"], "formula": rec["formula"], "layout": rec["layout"],
                             "root": rec["tree"]["root"], "winning": rec["exact"]["winning"],
                             "certified": rec["runs"][0].get("certified", []),
                             "variant": f"{rec['runs'][0]['until']}/{rec['runs'][0]['selection']}"})
        except (KeyError, IndexError, TypeError, AttributeError, ValueError) as exc:
            # a record that has the index and status but not the shape of a result
            where = f"{rec.get('_source', '<records>')}" + (f": line {rec['_line']}" if "_line" in rec else "")
            raise ScenarioError(f"{where}: not a {kind} result record ({type(exc).__name__}: {exc})") from None

    # only the witnesses some cell links to are kept (the report stays small)
    linked = {c["smallest"]["witness"] for row in findings.values() for c in row.values() if c["smallest"]}
    for row in findings.values():
        for c in row.values():
            c.pop("_key", None)
    maps.sort(key=lambda m: m["_key"])
    maps = maps[:_MAX_MAPS]
    for m in maps:
        m.pop("_key", None)
    ratios = [t["tree_s"] / t["game_s"] for t in timing if t["game_s"] > 0 and t["tree_s"] > 0]
    order = {c: i for i, c in enumerate(_CLASS_ORDER)}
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
        "over_claims_by_class": over_by_class,
        "pairs_over_claiming": sum(d["pairs"] for d in over_by_class.values()),
        "pairs_compared": sum(statuses["compare"].values()),
        "conservatism": {var: _quantiles(v) for var, v in conserv.items()},
        "conservatism_values": conserv,
        "root_over_winning": _quantiles(root_ratio),
        "speed_ratio_tree_over_automaton": _quantiles(ratios),
        "timing": timing,
        "peak_mib": _quantiles(peaks),
        "maps": maps,
        "witnesses": {k: v for k, v in witnesses.items() if k in linked},
    }


# -------------------------------------------------------------------- SVG
def _svg(w: int, h: int, body: list[str], label: str) -> str:
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" '
            f'role="img" aria-label="{_e(label)}">' + "".join(body) + "</svg>")


def _histogram(values: Sequence[float], label: str, bins: int = 10) -> str:
    W, H, L, B = 300, 170, 34, 26
    counts = [0] * bins
    for v in values:
        counts[min(bins - 1, max(0, int(v * bins)))] += 1
    top = max(counts) or 1
    bw = (W - L - 8) / bins
    body = [f'<text x="{W / 2}" y="12" text-anchor="middle" font-size="11">{_e(label)} (n={len(values)})</text>']
    for i, c in enumerate(counts):
        h = (H - B - 20) * c / top
        body.append(f'<rect x="{L + i * bw + 1:.1f}" y="{H - B - h:.1f}" width="{bw - 2:.1f}" height="{h:.1f}" '
                    f'fill="#457b9d"><title>{i / bins:.1f}–{(i + 1) / bins:.1f}: {c}</title></rect>')
    body.append(f'<line x1="{L}" y1="{H - B}" x2="{W - 8}" y2="{H - B}" stroke="#333"/>')
    for t in (0, 0.5, 1):
        body.append(f'<text x="{L + t * (W - L - 8):.1f}" y="{H - B + 14}" text-anchor="middle" font-size="10">{t}</text>')
    body.append(f'<text x="{L - 4}" y="{H - B - (H - B - 20) + 4:.1f}" text-anchor="end" font-size="10">{top}</text>')
    body.append(f'<text x="{W / 2}" y="{H - 2}" text-anchor="middle" font-size="10">|certified| / |W|</text>')
    return _svg(W, H, body, label)


def _scatter(points: Sequence[dict]) -> str:
    W, H, L, B = 420, 360, 52, 40
    pts = [(p["game_s"], p["tree_s"], p) for p in points if p["game_s"] > 0 and p["tree_s"] > 0]
    body = ['<text x="210" y="14" text-anchor="middle" font-size="12">time per pair: tree (root set) vs automaton (W)</text>']
    if not pts:
        return _svg(W, H, body + ['<text x="210" y="180" text-anchor="middle">no timings</text>'], "scatter")
    lo = math.floor(math.log10(min(min(a, b) for a, b, _ in pts)))
    hi = math.ceil(math.log10(max(max(a, b) for a, b, _ in pts)))
    hi = max(hi, lo + 1)
    sx = lambda v: L + (math.log10(v) - lo) / (hi - lo) * (W - L - 12)  # noqa: E731
    sy = lambda v: H - B - (math.log10(v) - lo) / (hi - lo) * (H - B - 24)  # noqa: E731
    body.append(f'<rect x="{L}" y="24" width="{W - L - 12}" height="{H - B - 24}" fill="none" stroke="#333"/>')
    for k in range(lo, hi + 1):
        v = 10.0 ** k
        body.append(f'<text x="{sx(v):.1f}" y="{H - B + 14}" text-anchor="middle" font-size="10">1e{k}</text>')
        body.append(f'<text x="{L - 4}" y="{sy(v) + 3:.1f}" text-anchor="end" font-size="10">1e{k}</text>')
    body.append(f'<line x1="{sx(10.0 ** lo):.1f}" y1="{sy(10.0 ** lo):.1f}" x2="{sx(10.0 ** hi):.1f}" '
                f'y2="{sy(10.0 ** hi):.1f}" stroke="#999" stroke-dasharray="4 3"/>')
    palette = ["#e63946", "#f4a261", "#2a9d8f", "#457b9d", "#6a4c93", "#8d99ae", "#1d3557"]
    for a, b, p in pts:
        col = palette[_CLASS_ORDER.index(p["class"]) % len(palette)] if p["class"] in _CLASS_ORDER else "#000"
        body.append(f'<circle cx="{sx(a):.1f}" cy="{sy(b):.1f}" r="2.4" fill="{col}" fill-opacity="0.6">'
                    f'<title>{_e(p["id"])}: tree {b:.2e} s, automaton {a:.2e} s</title></circle>')
    body.append(f'<text x="{(W + L) / 2}" y="{H - 6}" text-anchor="middle" font-size="11">automaton baseline (s, log)</text>')
    body.append(f'<text x="12" y="{H / 2}" text-anchor="middle" font-size="11" transform="rotate(-90 12 {H / 2})">tree (s, log)</text>')
    for i, c in enumerate(_CLASS_ORDER):
        body.append(f'<circle cx="{L + 8}" cy="{34 + 12 * i}" r="3" fill="{palette[i % len(palette)]}"/>'
                    f'<text x="{L + 14}" y="{37 + 12 * i}" font-size="9">{_e(c)}</text>')
    return _svg(W, H, body, "log-log scatter of tree time against automaton time")


def _map(m: dict, which: str) -> str:
    lay = m["layout"]
    cols, rows = lay["shape"]
    sets = {k: set(m[k]) for k in ("root", "certified", "winning")}
    s = sets[which]
    cell = max(3, min(18, int(220 / max(cols, rows))))
    W, H = cols * cell + 2, rows * cell + 16
    body = [f'<text x="1" y="11" font-size="10">{_e(which)}</text>',
            f'<rect x="1" y="14" width="{cols * cell}" height="{rows * cell}" fill="#fff" stroke="#999"/>']
    for x in range(min(lay["cells"], cols * rows)):
        if lay.get("column_major"):
            c, r = divmod(x, rows)
        else:
            r, c = divmod(x, cols)
        inside = x in s
        if which == "root" and inside and x not in sets["winning"]:
            col = _COLOUR["over-claims"]  # claimed but lost: an over-claim
        elif inside:
            col = "#2a9d8f"
        elif which != "winning" and x in sets["winning"]:
            col = "#e9ecef"  # winning, but not in this set: conservatism
        else:
            col = "#ffffff"
        y = 14 + (rows - 1 - r) * cell  # row 0 at the bottom
        if col == "#ffffff":
            continue  # the background is white: only cells in some set are drawn
        tip = f"<title>state {x}</title>" if cols * rows <= 400 else ""  # tooltips only where they stay small
        body.append(f'<rect x="{1 + c * cell}" y="{y}" width="{cell}" height="{cell}" fill="{col}">{tip}</rect>')
    return _svg(W, H, body, f"{which} set map")


def _run_strip(run: Mapping) -> str:
    steps = list(run.get("prefix", [])) + list(run.get("cycle", []))
    n_pre = len(run.get("prefix", []))
    bw, H = 64, 62
    W = max(1, len(steps)) * bw + 30
    body = []
    for i, st in enumerate(steps):
        x = 4 + i * bw
        fill = "#fde2e4" if i >= n_pre else "#edf2fb"
        body.append(f'<rect x="{x}" y="6" width="{bw - 14}" height="30" rx="4" fill="{fill}" stroke="#555">'
                    f'<title>{_e(json.dumps(st.get("memory")))}</title></rect>')
        body.append(f'<text x="{x + (bw - 14) / 2}" y="20" text-anchor="middle" font-size="11">x{_e(st.get("state"))}</text>')
        lab = ",".join(st.get("label", []) or []) if isinstance(st.get("label"), list) else str(st.get("label", ""))
        body.append(f'<text x="{x + (bw - 14) / 2}" y="32" text-anchor="middle" font-size="8">{_e(lab[:12])}</text>')
        u = st.get("input")
        if i + 1 < len(steps) or run.get("cycle"):
            body.append(f'<text x="{x + bw - 8}" y="18" text-anchor="middle" font-size="9">u{_e(u)}</text>'
                        f'<line x1="{x + bw - 14}" y1="22" x2="{x + bw}" y2="22" stroke="#555"/>')
    if run.get("cycle"):
        x0 = 4 + n_pre * bw + (bw - 14) / 2
        x1 = 4 + (len(steps) - 1) * bw + bw
        body.append(f'<path d="M{x1} 22 L{x1} 50 L{x0} 50 L{x0} 36" fill="none" stroke="#d62828"/>'
                    f'<text x="{(x0 + x1) / 2}" y="60" text-anchor="middle" font-size="9">cycle</text>')
    elif steps:
        body.append(f'<text x="{4 + (len(steps) - 1) * bw}" y="50" font-size="9" fill="#d62828">stuck</text>')
    return _svg(W, H, body, "witness run")


def _graph(system: Mapping, highlight: Iterable[int] = ()) -> str:
    from ..errors import SystemFormatError
    from ..system import CTS

    try:  # the stored system file, read by the system's own reader (states may be names)
        cts = CTS.from_dict(system, "<witness system>")
    except SystemFormatError:
        return ""
    n = cts.n_states
    if not n:
        return ""
    R, C = 90, 110
    W = H = 2 * C
    pos = [(C + R * math.cos(2 * math.pi * i / n - math.pi / 2), C + R * math.sin(2 * math.pi * i / n - math.pi / 2))
           for i in range(n)]
    hi = set(highlight)
    lab_of = {i: sorted(cts.label_of(i)) for i in range(n)}
    transitions = [(x, u, cts.post(x, u).tolist()) for x in range(n) for u in range(cts.n_inputs) if len(cts.post(x, u))]
    body = ['<defs><marker id="ah" viewBox="0 0 10 10" refX="10" refY="5" markerWidth="6" markerHeight="6" '
            'orient="auto-start-reverse"><path d="M0 0 L10 5 L0 10 z" fill="#666"/></marker></defs>']
    for x, u, ys in transitions:
        for y in ys:
            (x1, y1), (x2, y2) = pos[x], pos[y]
            if x == y:
                body.append(f'<circle cx="{x1}" cy="{y1 - 16:.1f}" r="7" fill="none" stroke="#666"><title>{x} -u{u}-> {y}</title></circle>')
                continue
            dx, dy = x2 - x1, y2 - y1
            d = math.hypot(dx, dy) or 1
            ox, oy = -dy / d * 6 * (1 + u % 3), dx / d * 6 * (1 + u % 3)  # bend by input, so parallel edges part
            ex, ey = x2 - dx / d * 12, y2 - dy / d * 12
            body.append(f'<path d="M{x1:.1f} {y1:.1f} Q{(x1 + x2) / 2 + ox:.1f} {(y1 + y2) / 2 + oy:.1f} {ex:.1f} {ey:.1f}" '
                        f'fill="none" stroke="#666" marker-end="url(#ah)"><title>{x} -u{u}-> {y}</title></path>')
    for i, (x, y) in enumerate(pos):
        body.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="11" fill="{"#ffd6a5" if i in hi else "#fff"}" stroke="#333"/>'
                    f'<text x="{x:.1f}" y="{y + 4:.1f}" text-anchor="middle" font-size="10">{i}</text>'
                    f'<text x="{x:.1f}" y="{y + 22:.1f}" text-anchor="middle" font-size="8">{_e(",".join(lab_of[i]))}</text>')
    return _svg(W, H, body, "system graph")


# ------------------------------------------------------------------- HTML
_CSS = """body{font-family:system-ui,sans-serif;margin:1.5em;max-width:1200px;color:#222}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:.25em .5em;font-size:13px;vertical-align:top}
th{background:#f1f3f5}.v{display:inline-block;padding:0 .3em;border-radius:3px;color:#fff;margin:1px;font-size:12px}
.figs{display:flex;flex-wrap:wrap;gap:1em;align-items:flex-start}code{background:#f6f8fa;padding:0 .2em}
.wit{border:1px solid #ddd;padding:.5em;margin:.6em 0}.small{color:#666;font-size:12px}"""


def _badge(v: str, n: int) -> str:
    return f'<span class="v" style="background:{_COLOUR.get(v, "#666")}">{_e(v)} {n}</span>'


def render_html(rep: Mapping) -> str:
    """The self-contained HTML page of a report record."""
    h: list[str] = ['<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">',
                    f"<title>{_e(rep.get('title', 'report'))}</title>",
                    # no script, no remote resource: the policy says so to the browser too
                    '<meta http-equiv="Content-Security-Policy" content="default-src \'none\'; style-src \'unsafe-inline\'; img-src data:">',
                    f"<style>{_CSS}</style></head><body>",
                    f"<h1>{_e(rep.get('title', 'report'))}</h1>"]
    st = rep.get("statuses", {})
    m = rep.get("machine", {})
    h.append(f'<p class="small">{_e(rep.get("tool", ""))}, Spot {_e(m.get("spot", "?"))}, {_e(m.get("cpu", m.get("machine", "")))}, '
             f'{_e(m.get("cpus", "?"))} CPUs. Sources: {_e(", ".join(rep.get("sources", [])))}.</p>')
    sp = rep.get("speed_ratio_tree_over_automaton", {})
    cons = rep.get("conservatism", {})
    h.append("<h2>Summary</h2><ul>")
    h.append(f"<li>{_e(rep.get('pairs_compared', 0))} (system, formula) pairs compared (statuses {_e(st.get('compare', {}))}); "
             f"campaign cases: {_e(st.get('campaign', {}))}.</li>")
    h.append(f"<li>The tree's root set over-claims (root ⊄ W) on <b>{_e(rep.get('pairs_over_claiming', 0))}</b> pairs: "
             + ", ".join(f"{_e(c)} {_e(d['pairs'])} ({_e(d['refuted'])} refuted independently)"
                         for c, d in rep.get("over_claims_by_class", {}).items()) + ".</li>")
    h.append("<li>Median conservatism |certified|/|W| (pairs with W ≠ ∅): "
             + ", ".join(f"{_e(v)} {_e(q.get('median'))}" for v, q in cons.items()) + ".</li>")
    h.append(f"<li>Median speed ratio tree / automaton: {_e(sp.get('median'))} (n={_e(sp.get('n', 0))}).</li></ul>")
    # findings matrix
    h.append('<h2>Findings</h2><table id="findings"><thead><tr><th>formula class</th>')
    variants = rep.get("variants", [])
    h += [f"<th>{_e(v)}</th>" for v in variants]
    h.append("</tr></thead><tbody>")
    for cls in rep.get("classes", []):
        h.append(f"<tr><th>{_e(cls)}</th>")
        for var in variants:
            c = rep["findings"].get(cls, {}).get(var)
            if not c:
                h.append("<td></td>")
                continue
            parts = [_badge(v, c["counts"][v]) for v in _VERDICTS if v in c["counts"]]
            if c.get("smallest"):
                wid = c["smallest"]["witness"]
                parts.append(f'<br><a href="#w-{_e(wid)}">smallest {_e(c["smallest"]["verdict"])} witness</a>')
            h.append(f"<td>{''.join(parts)}</td>")
        h.append("</tr>")
    h.append("</tbody></table>")
    h.append('<p class="small">violated: certified ⊄ root ∩ W; over-claims: root ⊄ W; stuck: certified ⊊ root ⊆ W '
             "(from a claimed state the controller gets stuck or runs a violating path); sound: certified = root ⊆ W.</p>")
    # figures
    h.append("<h2>Conservatism</h2><div class='figs'>")
    for var, vals in rep.get("conservatism_values", {}).items():
        h.append(_histogram(vals, var))
    h.append("</div>")
    h.append("<h2>Time</h2><div class='figs'>" + _scatter(rep.get("timing", [])) + "</div>")
    if rep.get("maps"):
        h.append("<h2>Maps of 2-D systems</h2><p class='small'>teal: in the set; grey: winning but not in the set; "
                 "red: claimed by the root but not winning (over-claim); row 0 at the bottom.</p>")
        for mp in rep["maps"]:
            h.append(f"<h3>{_e(mp['system'])}: <code>{_e(mp['formula'])}</code> <span class='small'>(certified: {_e(mp['variant'])})</span></h3>")
            h.append("<div class='figs'>" + "".join(_map(mp, k) for k in ("root", "certified", "winning")) + "</div>")
    # witnesses
    h.append("<h2>Witnesses</h2>")
    for wid, w in sorted(rep.get("witnesses", {}).items()):
        h.append(f'<div class="wit" id="w-{_e(wid)}"><h3>{_e(w["verdict"])} — {_e(w.get("system"))}, {_e(w["variant"])}</h3>')
        h.append(f"<p>formula <code>{_e(w.get('formula'))}</code>"
                 + (f" (from <code>{_e(w.get('source'))}</code>)" if w.get("source") else "")
                 + (f", sizes {_e(w.get('sizes'))}" if w.get("sizes") else "") + "</p>")
        det = w.get("detail") or {}
        if w["verdict"] == "over-claims" and "state" in det:
            ref = det.get("refutation") or {}
            h.append(f"<p>state {_e(det['state'])} is in the root set but not in W "
                     f"(over-claimed states {_e(det.get('states'))}). Game: losing = {_e(ref.get('game_says_losing'))}; "
                     f"refuted by the environment's strategy ({_e(ref.get('graph_states'))}-state play graph, "
                     f"checked with Spot): <b>{_e(ref.get('refuted'))}</b>.</p>")
        if det.get("run"):
            h.append(f"<p>closed-loop run of the TLT controller ({_e(det['run'].get('kind', ''))}):</p>" + _run_strip(det["run"]))
        if w.get("system_inline"):
            hl = [det.get("state")] if det.get("state") is not None else []
            h.append(_graph(w["system_inline"], hl))
        if w["kind"] == "campaign" or w["verdict"] == "violated":
            h.append(f"<pre>{_e(json.dumps(det, indent=1)[:3000])}</pre>")
        h.append("</div>")
    if rep.get("lost"):
        h.append("<h2>Pairs without a result</h2><ul>" + "".join(
            f"<li>{_e(x['id'])}: {_e(x['status'])} {_e(x.get('system'))} <code>{_e(x.get('formula'))}</code></li>"
            for x in rep["lost"]) + "</ul>")
    h.append("</body></html>\n")
    return "".join(h)


def _md(text: Any) -> str:
    r"""Text as literal Markdown: one line, every ASCII punctuation mark that Markdown reads escaped.

    >>> print(_md("<b>*x*</b>\n# y"))
    \<b\>\*x\*\</b\> \# y
    """
    s = " ".join(str(text).splitlines())
    return "".join("\\" + c if c in "\\`*_[]<>#|~&" else c for c in s)


def render_markdown(rep: Mapping) -> str:
    """A short summary of a report record, for CI logs."""
    lines = [f"# {_md(rep.get('title', 'report'))}", ""]
    lines.append(f"- pairs compared: {rep.get('pairs_compared', 0)}, statuses {rep['statuses'].get('compare', {})}; "
                 f"campaign cases: {rep['statuses'].get('campaign', {})}")
    lines.append(f"- pairs whose root set over-claims (root ⊄ W): {rep.get('pairs_over_claiming', 0)}")
    for c, d in rep.get("over_claims_by_class", {}).items():
        lines.append(f"  - {c}: {d['pairs']} ({d['refuted']} refuted independently)")
    for var, q in rep.get("conservatism", {}).items():
        lines.append(f"- conservatism |certified|/|W| {var}: median {q.get('median')} (n={q.get('n')})")
    sp = rep.get("speed_ratio_tree_over_automaton", {})
    lines.append(f"- speed ratio tree / automaton: median {sp.get('median')} (n={sp.get('n', 0)})")
    lines += ["", "| class | " + " | ".join(rep.get("variants", [])) + " |",
              "|---|" + "---|" * len(rep.get("variants", []))]
    for cls in rep.get("classes", []):
        cells = []
        for var in rep.get("variants", []):
            c = rep["findings"].get(cls, {}).get(var, {"counts": {}})
            cells.append(", ".join(f"{v} {c['counts'][v]}" for v in _VERDICTS if v in c["counts"]))
        lines.append(f"| {cls} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_report(paths: Sequence[str | Path], out_dir: str | Path, title: str = "tltcheck soundness report") -> dict:
    """Read result files, write ``report.json``, ``report.md`` and ``report.html`` into ``out_dir``.

    Returns the paths written and the report record.
    """
    records = load_results(paths)
    rep = build_report(records, sources=[str(p) for p in paths], title=title)
    out = Path(out_dir)
    write_json_atomic(out / "report.json", rep)
    write_text_atomic(out / "report.md", render_markdown(rep))
    write_text_atomic(out / "report.html", render_html(rep))
    return {"json": str(out / "report.json"), "md": str(out / "report.md"), "html": str(out / "report.html"), "report": rep}
