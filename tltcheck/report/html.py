"""Soundness reports from comparison and campaign results (``tltcheck report``).

:func:`build_report` (:mod:`tltcheck.report.aggregate`) reads result records —
comparison runs (:mod:`tltcheck.harness.compare`) and campaigns
(:mod:`tltcheck.harness.campaign`), each a ``results.jsonl`` read by
:func:`load_results` — into one JSON-ready record; :func:`write_report`
writes it three ways:

``report.json``
    the record: findings matrix with totals, over-claims per formula class,
    conservatism quantiles, timings, memory, campaign tables;
``report.md``
    a short summary for CI logs (:mod:`tltcheck.report.markdown`);
``report.html``
    a self-contained page (inline SVG, no script, no network access, a strict
    Content-Security-Policy): the summary in words, the findings matrix with
    counts and percentages and a link from every cell to its smallest
    witness, conservatism as a quantile table per variant, a log–log scatter
    of tree against automaton time, maps of the root, certified and exact
    sets of 2-D systems, one card per distinct witness
    (:mod:`tltcheck.report.cards`) and, for campaigns, the properties ×
    variants matrix, the shrunk failures and the time per case
    (:mod:`tltcheck.report.campaign`).

The findings matrix
-------------------
Rows are formula classes (Spot's :func:`spot.mp_class`, see
:data:`tltcheck.harness.patterns.FORMULA_CLASSES`), columns until variant ×
selection, and a cell counts the pairs by verdict (worst first):
``violated`` (``certified ⊄ root ∩ W``), ``over-claims`` (``root ⊄ W``),
``stuck`` (``certified ⊊ root ⊆ W``), ``sound`` (``certified = root ⊆ W``);
see :func:`tltcheck.harness.compare.verdict`. Campaign cases enter the same matrix
from their properties ``certified_subset_root_winning`` and
``root_subset_winning``.

Every string that comes from a corpus or result file (system names,
formulas, sources, node and edge labels, system JSON, commands) is
HTML-escaped (:func:`html.escape`) before it is written into the page.

Examples
--------
>>> rep = build_report([{"index": 0, "status": "ok", "system": "s", "formula": "Fa", "class": "guarantee",
...     "exact": {"n": 1, "seconds": 0.01}, "tree": {"n": 1, "seconds": 0.001}, "over_claim": None,
...     "runs": [{"until": "set", "selection": "any", "verdict": "sound", "certified_over_winning": 1.0}]}])
>>> rep["findings"]["guarantee"]["set/any"]["counts"]
{'sound': 1}
>>> "tree 10× faster" in render_html(rep)
True
>>> rep = build_report([{"index": 1, "status": "timeout", "system": "<script>x</script>", "formula": "Fa"}])
>>> page = render_html(rep)
>>> "<script>" in page, "&lt;script&gt;x&lt;/script&gt;" in page
(False, True)
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Mapping, Sequence

from ..records import to_jsonable, write_files_atomic
from .aggregate import CLASS_ORDER, REPORT_FORMAT, build_report
from .campaign import campaign_section
from .cards import badge, render_card
from .fmt import VERDICTS, counts_text, statuses_text, e, num, pct, speed_words
from .markdown import render_markdown
from .results import load_results
from .svg import grid_map, histogram, scatter

__all__ = ["load_results", "build_report", "render_html", "render_markdown", "write_report", "REPORT_FORMAT", "CSP"]

#: The page's policy: no script, no remote resource of any kind.
CSP = "default-src 'none'; style-src 'unsafe-inline'; img-src data:"

_CSS = """body{font-family:system-ui,sans-serif;margin:1.5em auto;max-width:1340px;padding:0 1em;color:#222;line-height:1.4}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:.3em .5em;font-size:13px;vertical-align:top;text-align:left}
th{background:#f1f3f5}td.num{text-align:right;font-variant-numeric:tabular-nums}td.na{color:#999;text-align:center}
.v{display:inline-block;padding:0 .35em;border-radius:3px;margin:1px;font-size:12px;white-space:nowrap}
.figs{display:flex;flex-wrap:wrap;gap:1.2em;align-items:flex-start}figure{margin:0}figcaption{font-size:12px;color:#555;max-width:560px}
code{background:#f6f8fa;padding:0 .2em;overflow-wrap:anywhere}
pre.copy{background:#f6f8fa;border:1px solid #ddd;padding:.5em;white-space:pre-wrap;overflow-wrap:anywhere;font-size:12px;user-select:all;max-width:1300px}
.wit{border:1px solid #ddd;border-radius:4px;padding:.6em 1em;margin:1em 0}.small{color:#555;font-size:12px}
table.run td{font-size:12px}table.run tr.cycle td{background:#fdf3e7}.cellp{color:#555;font-size:11px}
h3 code{font-size:.95em}"""


def _summary(rep: Mapping) -> list[str]:
    st = rep.get("statuses", {})
    sp = rep.get("speed_ratio_tree_over_automaton", {})
    cons = rep.get("conservatism", {})
    n = rep.get("pairs_compared", 0)
    h = ["<h2>Summary</h2><ul>"]
    if n:
        ok = st.get("compare", {}).get("ok", 0)
        h.append(f"<li><b>{e(num(n))}</b> (system, formula) pairs compared: {e(statuses_text(st.get('compare', {})))}"
                 + ("" if ok == n else f" ({e(pct(ok, n))} with a result)") + ".</li>")
        oc = rep.get("pairs_over_claiming", 0)
        by = rep.get("over_claims_by_class", {})
        h.append(f"<li>The tree's root set over-claims (root ⊄ W) on <b>{e(num(oc))}</b> pairs ({e(pct(oc, n))})"
                 + (": " + ", ".join(f"{e(c)} {e(num(d['pairs']))}" for c, d in by.items())
                    + f"; {e(num(sum(d['refuted'] for d in by.values())))} of them refuted independently" if by else "")
                 + ".</li>")
        if cons:
            h.append("<li>Median conservatism |certified| / |W| (pairs with W ≠ ∅): "
                     + ", ".join(f"{e(v)} {e(num(q.get('median')))}" for v, q in cons.items()) + ".</li>")
        if sp.get("n"):
            h.append(f"<li>Speed: median time ratio tree / automaton {e(num(sp.get('median'), 2))}, that is "
                     f"<b>{e(speed_words(sp.get('median')))}</b> (middle half: {e(speed_words(sp.get('q3')))} to "
                     f"{e(speed_words(sp.get('q1')))}; {e(num(sp['n']))} pairs).</li>")
        pk = rep.get("peak_mib", {})
        if pk.get("n"):
            h.append(f"<li>Peak memory per pair: median {e(num(pk['median']))} MiB, max {e(num(pk['max']))} MiB "
                     "(with the imported libraries).</li>")
    if st.get("campaign"):
        h.append(f"<li>Campaign cases: {e(statuses_text(st['campaign']))}.</li>")
    h.append("</ul>")
    return h


def _findings(rep: Mapping) -> list[str]:
    variants = rep.get("variants", [])
    h = ['<h2>Findings</h2><table id="findings"><thead><tr><th>formula class</th><th>pairs</th>']
    h += [f"<th>{e(v)}</th>" for v in variants]
    h.append("</tr></thead><tbody>")
    for cls in rep.get("classes", []):
        row = rep["findings"].get(cls, {})
        n_row = max((sum(c["counts"].values()) for c in row.values()), default=0)
        h.append(f'<tr><th>{e(cls)}</th><td class="num">{e(num(n_row))}</td>')
        for var in variants:
            c = row.get(var)
            if not c:
                h.append('<td class="na">–</td>')
                continue
            tot = sum(c["counts"].values())
            parts = [badge(v, f"{v} {num(c['counts'][v])}") + f'<span class="cellp">{e(pct(c["counts"][v], tot))}</span>'
                     for v in VERDICTS if v in c["counts"]]
            if c.get("smallest"):
                parts.append(f'<br><a href="#w-{e(c["smallest"]["witness"])}">smallest {e(c["smallest"]["verdict"])} '
                             "witness</a>")
            h.append(f"<td>{' '.join(parts)}</td>")
        h.append("</tr>")
    tot = rep.get("totals", {})
    if tot:
        n_all = max((t.get("n", 0) for t in tot.values()), default=0)
        h.append(f'<tr><th>total</th><td class="num"><b>{e(num(n_all))}</b></td>')
        for var in variants:
            t = tot.get(var, {})
            h.append("<td>" + " ".join(badge(v, f"{v} {num(t[v])}") + f'<span class="cellp">{e(pct(t[v], t["n"]))}</span>'
                                       for v in VERDICTS if v in t) + "</td>")
        h.append("</tr>")
    h.append("</tbody></table>")
    h.append('<p class="small">Columns: until variant / selection. violated: certified ⊄ root ∩ W; over-claims: '
             "root ⊄ W; stuck: certified ⊊ root ⊆ W (from a claimed state the controller gets stuck or runs a "
             "violating path); sound: certified = root ⊆ W. Percentages are of the cell's pairs.</p>")
    return h


_QCOLS = (("n", "pairs"), ("min", "min"), ("p10", "10%"), ("q1", "25%"), ("median", "median"), ("q3", "75%"),
          ("p90", "90%"), ("max", "max"), ("mean", "mean"))


def _quantile_table(rows: Mapping[str, Mapping], first: str) -> str:
    h = [f'<table class="quant"><thead><tr><th>{e(first)}</th>' + "".join(f"<th>{e(t)}</th>" for _, t in _QCOLS)
         + "<th>share at max</th></tr></thead><tbody>"]
    for name, q in rows.items():
        if not q.get("n"):
            continue
        h.append(f"<tr><th>{e(name)}</th>" + "".join(f'<td class="num">{e(num(q.get(k)))}</td>' for k, _ in _QCOLS)
                 + f'<td class="num">{e(pct(q.get("share_at_max", 0), 1))}</td></tr>')
    h.append("</tbody></table>")
    return "".join(h)


def _conservatism(rep: Mapping) -> list[str]:
    cons = rep.get("conservatism", {})
    if not any(q.get("n") for q in cons.values()):
        return []
    rows = dict(cons)
    if rep.get("root_over_winning", {}).get("n"):
        rows = {**rows, "|root| / |W| (all variants)": rep["root_over_winning"]}
    h = ["<h2>Conservatism</h2><p>|certified| / |W| per variant, over the pairs with W ≠ ∅ (1 = the controller "
         "delivers every winning state).</p>", _quantile_table(rows, "variant")]
    spread = [(v, vals) for v, vals in rep.get("conservatism_values", {}).items()
              if cons.get(v, {}).get("p10") != cons.get(v, {}).get("p90")]
    if spread:
        h.append('<p class="small">Histograms where the middle 80% is spread over more than one value:</p><div class="figs">'
                 + "".join(histogram(vals, var) for var, vals in spread) + "</div>")
    return h


def _maps(rep: Mapping) -> list[str]:
    if not rep.get("maps"):
        return []
    h = ['<h2>Maps of 2-D systems</h2><p class="small">Blue: in the set; grey: winning but not in the set '
         "(conservatism); vermillion: claimed by the root set but not winning (an over-claim). Outlines: the "
         "propositions' regions. Row 0 at the bottom.</p>"]
    for mp in rep["maps"]:
        h.append(f"<h3>{e(mp['system'])}: <code>{e(mp['formula'])}</code> "
                 f"<span class='small'>(certified: {e(mp['variant'])})</span></h3>")
        h.append("<div class='figs'>" + "".join(grid_map(mp, k) for k in ("root", "certified", "winning")) + "</div>")
    return h


def render_html(rep: Mapping) -> str:
    """The self-contained HTML page of a report record."""
    title = rep.get("title", "report")
    m = rep.get("machine", {})
    h: list[str] = ['<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">',
                    f"<title>{e(title)}</title>",
                    # no script, no remote resource: the policy says so to the browser too
                    f'<meta http-equiv="Content-Security-Policy" content="{CSP}">',
                    '<meta name="viewport" content="width=device-width, initial-scale=1">',
                    f"<style>{_CSS}</style></head><body>", f"<h1>{e(title)}</h1>",
                    f'<p class="small">{e(rep.get("tool", ""))}, Spot {e(m.get("spot", "?"))}, '
                    f'{e(m.get("cpu", m.get("machine", "")))}, {e(m.get("cpus", "?"))} CPUs. '
                    f'Sources: {e(", ".join(rep.get("sources", [])))}.</p>']
    h += _summary(rep)
    if rep.get("classes"):
        h += _findings(rep)
    h += _conservatism(rep)
    if rep.get("rule_sets"):
        from .rules import rules_html

        h.append(rules_html(rep["rule_sets"]))
    if rep.get("timing"):
        h.append("<h2>Time</h2><div class='figs'>" + scatter(rep["timing"], [c for c in CLASS_ORDER])
                 + "</div><p class='small'>Below the dashed diagonal the tree is faster.</p>")
    h += _maps(rep)
    if rep.get("witnesses"):
        h.append("<h2>Witnesses</h2><p class='small'>One card per distinct case (system, formula, verdict), "
                 "listing the variants it applies to.</p>")
        vorder = {v: i for i, v in enumerate(VERDICTS)}
        for w in sorted(rep["witnesses"].values(), key=lambda w: (vorder.get(w["verdict"], 9), w["id"])):
            h.append(render_card(w))
    if rep.get("campaign"):
        h.append(campaign_section(rep["campaign"]))
    if rep.get("lost"):
        h.append("<h2>Pairs without a result</h2><ul>" + "".join(
            f"<li>{e(x['id'])}: {e(x['status'])} {e(x.get('system') or '')} <code>{e(x.get('formula') or '')}</code>"
            + (f" <span class='small'>{e(x['error'])}</span>" if x.get("error") else "") + "</li>"
            for x in rep["lost"]) + "</ul>")
    h.append("</body></html>\n")
    return "".join(h)


def write_report(paths: Sequence[str | Path], out_dir: str | Path, title: str = "tltcheck soundness report") -> dict:
    """Read result files, write ``report.json``, ``report.md`` and ``report.html`` into ``out_dir``.

    Returns the paths written and the report record.
    """
    records = load_results(paths)
    rep = build_report(records, sources=[str(p) for p in paths], title=title)
    out = Path(out_dir)
    # one set, replaced as a unit: a full disk leaves the old report whole, never a new
    # report.json beside an old report.html
    write_files_atomic({out / "report.json": json.dumps(to_jsonable(rep), indent=1) + "\n",
                        out / "report.md": render_markdown(rep), out / "report.html": render_html(rep)})
    return {"json": str(out / "report.json"), "md": str(out / "report.md"), "html": str(out / "report.html"), "report": rep}
