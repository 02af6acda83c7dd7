"""The Markdown summary of a report (``report.md``, printed by ``tltcheck report``), for CI logs.

Examples
--------
>>> from tltcheck.report.aggregate import build_report
>>> rep = build_report([{"index": 0, "status": "ok", "system": "s", "formula": "Fa", "class": "guarantee",
...     "exact": {"n": 1, "seconds": 0.01}, "tree": {"n": 1, "seconds": 0.002}, "over_claim": None,
...     "runs": [{"until": "set", "selection": "any", "verdict": "sound", "certified_over_winning": 1.0}]}])
>>> print(render_markdown(rep).splitlines()[2])
- pairs compared: 1 (ran 1)
>>> "tree 5× faster" in render_markdown(rep)
True
"""

from __future__ import annotations

from typing import Mapping

from .fmt import VERDICTS, counts_text, statuses_text, num, pct, seconds, speed_words, visible

__all__ = ["render_markdown"]


def _md(s: object) -> str:
    return visible(s).replace("|", "\\|")


def _md_text(text: object) -> str:
    r"""Text as literal Markdown: one line, every mark that Markdown reads escaped.

    >>> print(_md_text("<b>*x*</b>\n# y"))
    \<b\>\*x\*\</b\> \# y
    """
    s = " ".join(visible(text).splitlines())
    return "".join("\\" + c if c in "\\`*_[]<>#|~&" else c for c in s)


def render_markdown(rep: Mapping) -> str:
    """A short summary of a report record."""
    lines = [f"# {_md_text(rep.get('title', 'report'))}", ""]
    st = rep.get("statuses", {})
    n = rep.get("pairs_compared", 0)
    if n:
        lines.append(f"- pairs compared: {num(n)} ({statuses_text(st.get('compare', {}))})")
        oc = rep.get("pairs_over_claiming", 0)
        lines.append(f"- pairs whose root set over-claims (root ⊄ W): {num(oc)} ({pct(oc, n)})")
        for c, d in rep.get("over_claims_by_class", {}).items():
            lines.append(f"  - {c}: {num(d['pairs'])} ({num(d['refuted'])} refuted independently)")
        for var, q in rep.get("conservatism", {}).items():
            if q.get("n"):
                lines.append(f"- conservatism |certified|/|W| {var}: median {num(q.get('median'))}, "
                             f"10% quantile {num(q.get('p10'))}, min {num(q.get('min'))} ({num(q['n'])} pairs)")
        sp = rep.get("speed_ratio_tree_over_automaton", {})
        if sp.get("n"):
            lines.append(f"- speed: median ratio tree / automaton {num(sp.get('median'), 2)}: "
                         f"{speed_words(sp.get('median'))} ({num(sp['n'])} pairs)")
    variants = rep.get("variants", [])
    if rep.get("classes"):
        lines += ["", "| class | pairs | " + " | ".join(variants) + " |", "|---|---:|" + "---|" * len(variants)]
        for cls in rep.get("classes", []):
            row = rep["findings"].get(cls, {})
            cells = []
            for var in variants:
                c = row.get(var, {"counts": {}})
                tot = sum(c["counts"].values())
                cells.append(", ".join(f"{v} {num(c['counts'][v])} ({pct(c['counts'][v], tot)})"
                                       for v in VERDICTS if v in c["counts"]))
            n_row = max((sum(c["counts"].values()) for c in row.values()), default=0)
            lines.append(f"| {_md(cls)} | {num(n_row)} | " + " | ".join(_md(c) for c in cells) + " |")
        tot = rep.get("totals", {})
        cells = [", ".join(f"{v} {num(t[v])} ({pct(t[v], t['n'])})" for v in VERDICTS if v in t)
                 for t in (tot.get(var, {}) for var in variants)]
        n_all = max((t.get("n", 0) for t in tot.values()), default=0)
        lines.append(f"| **total** | {num(n_all)} | " + " | ".join(cells) + " |")
    from .rules import rules_markdown

    lines += rules_markdown(rep.get("rule_sets"))
    camp = rep.get("campaign")
    if camp:
        lines += ["", f"Campaign: {num(camp['cases'])} cases ({statuses_text(st.get('campaign', {}))}); "
                      f"{num(camp['failed_cases'])} failing, {num(camp['distinct_failures'])} distinct shrunk failures; "
                      f"median {seconds(camp['seconds'].get('median'))} per case.", ""]
        for p, row in sorted(camp["properties"].items()):
            lines.append(f"- {p}: " + "; ".join(f"{v} {counts_text(c)}" for v, c in row.items()))
        for f in camp.get("failures", [])[:10]:
            if f.get("replay"):
                lines.append(f"  - `{f['replay']}` ({f['property']}, `{f.get('formula')}`)")
    return "\n".join(lines) + "\n"
