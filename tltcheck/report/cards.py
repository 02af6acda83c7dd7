"""Witness cards of the HTML report: one per distinct case, with its graph, run, system JSON and replay command.

A card says what was found (verdict, system, formula, the variants it
applies to), shows the system with the run on it
(:func:`tltcheck.report.graphs.witness_graph`) and the run as a table with
the task at each step, and gives everything needed to reproduce it: the
system as JSON to copy into ``system.json`` and the exact commands
(``tltcheck check … --out witness; tltcheck replay …``, or for a
campaign's stored failure ``tltcheck replay FILE``).

Examples
--------
>>> c = render_card({"id": "a<b", "kind": "compare", "verdict": "stuck", "formula": "F <x>", "system": "<s>",
...                  "variants": ["set/any"], "detail": {}, "system_inline": {"name": "<s>"}, "replay": "tltcheck <r>"})
>>> "<x>" in c or "<s>" in c or "<r>" in c
False
"""

from __future__ import annotations

import json
from typing import Mapping

from .fmt import VERDICT_COLOUR, VERDICT_TEXT, e, num
from .graphs import run_table, witness_graph

__all__ = ["render_card", "badge"]


def badge(v: str, text: str) -> str:
    """A coloured verdict label."""
    return (f'<span class="v" style="background:{VERDICT_COLOUR.get(v, "#666")};color:{VERDICT_TEXT.get(v, "#fff")}">'
            f"{e(text)}</span>")


def _what(w: Mapping) -> str:
    det = w.get("detail") or {}
    v = w["verdict"]
    if w["kind"] == "campaign" and w.get("property"):
        orig = w.get("original") or {}
        sh = w.get("shrink") or {}
        return (f"<p>Property <code>{e(w['property'])}</code> is violated at state {e(det.get('state'))}"
                + (f" (states {e(', '.join(map(str, det.get('states') or [])))})" if det.get("states") else "")
                + f". Shrunk from {e(num(orig.get('states')))} states and <code>{e(orig.get('formula'))}</code>"
                + (f" in {e(num(sh.get('evaluations')))} evaluations" if sh.get("evaluations") else "")
                + f"; case{'s' if len(w.get('cases') or []) > 1 else ''} "
                  f"{e(', '.join(map(str, w.get('cases') or [w.get('case')])))}.</p>")
    if v == "over-claims" and "state" in det:
        ref = det.get("refutation") or {}
        refuted = "yes" if ref.get("refuted") else "no"
        return (f"<p>State <b>{e(det['state'])}</b> is in the tree's root set but not in the winning set W "
                f"(over-claimed states: {e(', '.join(map(str, det.get('states') or [])))}). "
                f"The game says it is losing: {'yes' if ref.get('game_says_losing') else 'no'}; "
                f"refuted independently by the environment's strategy "
                f"({e(num(ref.get('graph_states')))}-state play graph, checked with Spot): <b>{refuted}</b>. "
                "Over-claims do not depend on the until variant or the selection.</p>")
    if v == "violated":
        return (f"<p>Certified states outside the root set: {e(', '.join(map(str, det.get('certified_outside_root') or [])) or 'none')}; "
                f"outside W: {e(', '.join(map(str, det.get('certified_outside_winning') or [])) or 'none')}.</p>")
    if v == "stuck" and w["kind"] == "campaign":
        return (f"<p>The root set is inside W, but {e(num(det.get('not_certified_in_root')))} of its states are not "
                f"certified (certified ⊊ root). A campaign records the counts of this verdict, not a run "
                f"(case {e(w.get('case'))} of the campaign; its system is a function of the campaign's seed and "
                "the case index).</p>")
    if v == "stuck":
        kinds = det.get("kinds") or {}
        return ("<p>The root set is inside W, but from a claimed state the controller "
                + ("runs a violating lasso" if "lasso" in kinds else "gets stuck")
                + (f" (witness kinds: {e(', '.join(f'{k} {num(n)}' for k, n in kinds.items()))})" if kinds else "")
                + ".</p>")
    return ""


def render_card(w: Mapping) -> str:
    """The HTML of one witness card (every field escaped)."""
    det = w.get("detail") or {}
    vs = ", ".join("the root set (every variant)" if v == "-" else v for v in w.get("variants", []))
    h = [f'<section class="wit" id="w-{e(w["id"])}"><h3>{badge(w["verdict"], w["verdict"])} '
         f'{e(w.get("system"))}: <code>{e(w.get("formula"))}</code></h3>',
         f'<p class="small">applies to: <b>{e(vs)}</b>'
         + (f"; from <code>{e(w['source'])}</code>" if w.get("source") and w["kind"] == "compare" else "")
         + (f"; {e(num(w['sizes'].get('states')))} states, {e(num(w['sizes'].get('inputs')))} inputs, "
            f"{e(num(w['sizes'].get('transitions')))} transitions" if w.get("sizes") else "")
         + (f"; |W| = {e(num(w['n_winning']))}, |root| = {e(num(w['n_root']))}" if w.get("n_winning") is not None else "")
         + "</p>", _what(w)]
    run = det.get("run")
    hl = [det["state"]] if det.get("state") is not None else []
    graph = witness_graph(w["system_inline"], run, hl) if w.get("system_inline") else ""
    if graph or run:
        cap = (f"run of the TLT controller ({e(w.get('run_variant', ''))}) from state {e(run.get('initial'))}: "
               f"{e(run.get('kind', ''))}" if run else "the system; the ringed state is the witness")
        h.append(f'<div class="figs"><figure>{graph}<figcaption>{cap}. Blue: the run; edges carry their inputs.'
                 "</figcaption></figure>" + (f"<div>{run_table(run)}</div>" if run else "") + "</div>")
    if w.get("system_inline"):
        h.append('<details open><summary>system (save as <code>system.json</code>)</summary>'
                 f'<pre class="copy">{e(json.dumps(w["system_inline"], ensure_ascii=False))}</pre></details>')
    if w.get("replay"):
        h.append(f'<p>reproduce:</p><pre class="copy">{e(w["replay"])}</pre>')
    h.append("</section>")
    return "".join(h)
