"""The campaign part of a report: properties × variants, shrunk failures, throughput and time per case.

:func:`campaign_section` renders ``report["campaign"]`` (built by
:func:`tltcheck.report.aggregate.build_report` from a campaign's
``results.jsonl``) in the style of the comparison report: a matrix with
counts and percentages, one card per distinct shrunk failure (with its system
graph, the system JSON and the ``tltcheck replay`` command of the stored
case) and the distribution of the time per case.

Examples
--------
>>> camp = {"cases": 2, "properties": {"<p>": {"-": {"holds": 1, "violated": 1}}}, "failures": [],
...         "distinct_failures": 0, "failed_cases": 0, "seconds": {"n": 0}, "seconds_values": [],
...         "worker_seconds": 0, "cases_per_worker_second": None}
>>> s = campaign_section(camp)
>>> "&lt;p&gt;" in s and "50.0%" in s
True
"""

from __future__ import annotations

from typing import Mapping

from .cards import badge, render_card
from .fmt import e, num, pct, seconds
from .svg import histogram

__all__ = ["campaign_section", "STATUS_ORDER"]

STATUS_ORDER = ("violated", "error", "holds", "skipped")


def campaign_section(camp: Mapping) -> str:
    """The HTML of the campaign part of a report."""
    props = camp.get("properties", {})
    variants: list[str] = []
    for row in props.values():
        for v in row:
            if v not in variants:
                variants.append(v)
    variants.sort(key=lambda v: (v != "-", v))
    h = ["<h2>Campaign</h2>",
         f"<p>{e(num(camp.get('cases')))} cases; {e(num(camp.get('failed_cases', 0)))} failing cases, "
         f"{e(num(camp.get('distinct_failures', 0)))} distinct shrunk failures.</p>",
         '<table id="properties"><thead><tr><th>property</th>' + "".join(f"<th>{'root set' if v == '-' else e(v)}</th>" for v in variants)
         + "</tr></thead><tbody>"]
    for p in sorted(props):
        h.append(f"<tr><th><code>{e(p)}</code></th>")
        for v in variants:
            c = props[p].get(v)
            if not c:
                h.append('<td class="na">–</td>')
                continue
            tot = sum(c.values())
            order = [s for s in STATUS_ORDER if s in c] + sorted(s for s in c if s not in STATUS_ORDER)
            h.append("<td>" + " ".join(badge(s, f"{s} {num(c[s])} ({pct(c[s], tot)})") for s in order) + "</td>")
        h.append("</tr>")
    h.append('</tbody></table><p class="small">Columns: until variant / selection; "root set" is the column of '
             "the properties of the tree's root set, which no variant changes.</p>")
    sec = camp.get("seconds", {})
    if sec.get("n"):
        h.append("<h3>Time per case</h3><table><thead><tr><th>cases</th><th>min</th><th>10%</th><th>median</th>"
                 "<th>90%</th><th>max</th><th>worker time</th><th>throughput</th></tr></thead><tbody><tr>"
                 + "".join(f"<td>{e(x)}</td>" for x in (
                     num(sec["n"]), seconds(sec["min"]), seconds(sec["p10"]), seconds(sec["median"]),
                     seconds(sec["p90"]), seconds(sec["max"]), seconds(camp.get("worker_seconds")),
                     f"{num(camp.get('cases_per_worker_second'))} cases per worker-second"))
                 + "</tr></tbody></table>")
        h.append('<div class="figs">' + histogram(camp.get("seconds_values", []), "time per case", bins=12, log=True,
                                                  xlabel="seconds (log)") + "</div>")
    if camp.get("failures"):
        h.append("<h3>Shrunk failures</h3>")
        h += [render_card(f) for f in camp["failures"]]
        if camp.get("distinct_failures", 0) > len(camp["failures"]):
            h.append(f'<p class="small">the {e(num(len(camp["failures"])))} smallest of '
                     f'{e(num(camp["distinct_failures"]))} distinct failures are shown.</p>')
    return "".join(h)
