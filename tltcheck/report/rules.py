"""The rule-set section of a report: rule set × formula class (docs/rules.md, docs/reports.md).

Built from comparison records (``rule_sets`` and the runs named by ``rules``;
paper's runs carry no ``rules`` key) and from campaign records (property
results named by ``rules``). For every rule set and variant, per formula
class:

- ``pairs``: pairs (cases) judged;
- ``over_claims``: pairs whose root is not inside ``W``;
- ``stuck``, ``violating``: pairs where some claimed state's closed loop gets
  stuck, or runs a lasso that violates the formula (comparisons only: a
  campaign's record says only ``not_certified``);
- ``not_certified``: pairs where ``certified ≠ root``;
- ``cut``: pairs where the rule set cut a node whose rule lost the
  under-approximation (the guarded rules; comparisons only);
- ``root_over_winning``, ``certified_over_winning``: quantiles of
  ``|root|/|W|`` and ``|certified|/|W|`` over the pairs with ``W ≠ ∅``;
- ``smallest``: the smallest pair of each non-zero count (system, formula);

and per rule set, the median ratio of its tree's time to paper's on the same
pairs (comparisons only). The section is present only when a rule set other
than paper was judged: a report of the method under test alone is unchanged.

Examples
--------
>>> rec = {"index": 0, "status": "ok", "system": "s", "formula": "Fa", "class": "guarantee",
...        "exact": {"n": 2}, "tree": {"n": 2, "seconds": 0.01}, "sizes": {"states": 3, "formula_size": 2},
...        "rule_sets": {"sound": {"n": 1, "seconds": 0.02, "over_claim": None}},
...        "runs": [{"until": "set", "selection": "any", "verdict": "sound", "n_certified": 2},
...                 {"until": "layered", "selection": "any", "verdict": "sound", "n_certified": 1, "rules": "sound"}]}
>>> m = rule_matrix([rec])
>>> sorted(m["rows"]), m["rows"]["sound layered/any"]["classes"]["guarantee"]["root_over_winning"]["median"]
(['paper set/any', 'sound layered/any'], 0.5)
>>> m["tree_time_over_paper"]["sound"]["median"]
2.0
"""

from __future__ import annotations

from typing import Iterable, Mapping

from ..harness.patterns import formula_class
from .aggregate import quantiles

__all__ = ["rule_matrix", "rules_markdown", "rules_html"]

_COUNTS = ("over_claims", "stuck", "violating", "not_certified", "cut")


def _row_label(rules: str, until: str | None, selection: str | None) -> str:
    return f"{rules} {until or '-'}/{selection or '-'}"


def _size(rec: Mapping) -> tuple:
    s = rec.get("sizes") or (rec.get("system") if isinstance(rec.get("system"), dict) else {}) or {}
    return (s.get("states", 0), s.get("formula_size", len(str(rec.get("formula", "")))), rec.get("index", 0))


def rule_matrix(records: Iterable[Mapping]) -> dict | None:
    """The rule set × formula class matrix of ``records`` (``None`` when only paper was judged)."""
    records = list(records)
    if not any(rec.get("rule_sets") or any("rules" in r for r in rec.get("results", ())) for rec in records):
        return None
    rows: dict[str, dict] = {}
    times: dict[str, list[float]] = {}
    others = False

    def cell(label: str, cls: str) -> dict:
        row = rows.setdefault(label, {"classes": {}, "all": None})
        return row["classes"].setdefault(cls, {"pairs": 0, **{k: 0 for k in _COUNTS}, "root": [], "cert": [],
                                               "smallest": {}})

    def mark(c: dict, what: str, rec: Mapping) -> None:
        c[what] += 1
        key = _size(rec)
        have = c["smallest"].get(what)
        if have is None or key < tuple(have["_key"]):
            sysname = rec.get("system")
            c["smallest"][what] = {"_key": list(key), "formula": rec.get("formula"), "index": rec.get("index"),
                                   "system": sysname.get("name") if isinstance(sysname, dict) else sysname,
                                   "source": rec.get("_source")}

    for rec in records:
        if rec.get("status") != "ok":
            continue
        try:
            cls = rec.get("class") or formula_class(rec["formula"])
        except Exception:  # a formula Spot cannot read back
            cls = "unknown"
        if "runs" in rec:  # a comparison record
            nW = rec["exact"]["n"]
            sets = rec.get("rule_sets", {})
            others = others or bool(sets)
            for name, e in sets.items():
                if rec["tree"].get("seconds"):
                    times.setdefault(name, []).append(e["seconds"] / rec["tree"]["seconds"])
            for run in rec["runs"]:
                name = run.get("rules", "paper")
                nR = rec["tree"]["n"] if name == "paper" else sets[name]["n"]
                over = bool(rec.get("over_claim")) if name == "paper" else bool(sets[name].get("over_claim"))
                c = cell(_row_label(name, run.get("until"), run.get("selection")), cls)
                c["pairs"] += 1
                if over:
                    mark(c, "over_claims", rec)
                if name != "paper" and sets[name].get("cut"):
                    mark(c, "cut", rec)
                kinds = run.get("witness_kinds") or {}
                if kinds.get("stuck"):
                    mark(c, "stuck", rec)
                if kinds.get("lasso"):
                    mark(c, "violating", rec)
                if run.get("n_root_not_certified", 0) or run.get("verdict") == "violated":
                    mark(c, "not_certified", rec)
                if nW and run.get("n_certified") is not None:
                    c["root"].append(nR / nW)
                    c["cert"].append(run["n_certified"] / nW)
        else:  # a campaign record: the sizes of its property results
            res = rec.get("results", [])
            roots = {r.get("rules", "paper"): r for r in res if r["property"] == "root_subset_winning"}
            for r in res:
                if r["property"] != "certified_subset_root_winning" or r["status"] not in ("holds", "violated"):
                    continue
                name = r.get("rules", "paper")
                others = others or name != "paper"
                det = r.get("detail", {})
                c = cell(_row_label(name, r.get("until"), r.get("selection")), cls)
                c["pairs"] += 1
                rs = roots.get(name)
                if rs is not None and rs["status"] == "violated":
                    mark(c, "over_claims", rec)
                if det.get("not_certified_in_root", 0) or r["status"] == "violated":
                    mark(c, "not_certified", rec)
                nW = det.get("winning", 0)
                if nW:
                    c["root"].append(det.get("root", 0) / nW)
                    c["cert"].append(det.get("certified", 0) / nW)
    if not others:
        return None
    for row in rows.values():
        tot = {"pairs": 0, **{k: 0 for k in _COUNTS}, "root": [], "cert": []}
        for c in row["classes"].values():
            for k in ("pairs",) + _COUNTS:
                tot[k] += c[k]
            tot["root"] += c["root"]
            tot["cert"] += c["cert"]
            c["root_over_winning"], c["certified_over_winning"] = quantiles(c.pop("root")), quantiles(c.pop("cert"))
            for s in c["smallest"].values():
                s.pop("_key", None)
        tot["root_over_winning"], tot["certified_over_winning"] = quantiles(tot.pop("root")), quantiles(tot.pop("cert"))
        row["all"] = tot
    return {"rows": rows, "tree_time_over_paper": {k: quantiles(v) for k, v in times.items()}}


def _q(q: Mapping, key: str = "mean") -> str:
    v = q.get(key) if q else None
    return "-" if v is None else f"{v:.3f}"


def rules_markdown(m: Mapping | None) -> list[str]:
    """The section as Markdown lines (none without other rule sets)."""
    if not m:
        return []
    out = ["", "## Rule sets", "",
           "Per rule set and variant: pairs, over-claims (root ⊄ W), stuck and violating pairs "
           "(closed loop from a claimed state), pairs with certified ≠ root, and the mean (median) of "
           "|root|/|W| and |certified|/|W| over the pairs with W ≠ ∅.", "",
           "| rule set | class | pairs | over-claims | stuck | violating | certified ≠ root | nodes cut | root/W | certified/W |",
           "|---|---|---:|---:|---:|---:|---:|---:|---|---|"]
    for label in sorted(m["rows"]):
        row = m["rows"][label]
        for cls, c in sorted(row["classes"].items()) + [("**all**", row["all"])]:
            out.append(f"| {label} | {cls} | {c['pairs']} | {c['over_claims']} | {c['stuck']} | {c['violating']} | "
                       f"{c['not_certified']} | {c['cut']} | {_q(c['root_over_winning'])} ({_q(c['root_over_winning'], 'median')}) | "
                       f"{_q(c['certified_over_winning'])} ({_q(c['certified_over_winning'], 'median')}) |")
    t = m.get("tree_time_over_paper") or {}
    if t:
        out += ["", "Tree time relative to paper on the same pairs: " + "; ".join(
            f"{k} median {_q(q, 'median')}×, p90 {_q(q, 'p90')}×" for k, q in sorted(t.items()) if q.get("n"))]
    return out


def rules_html(m: Mapping | None) -> str:
    """The section as HTML (empty without other rule sets)."""
    import html

    if not m:
        return ""
    h = ["<h2>Rule sets</h2><p class='small'>Per rule set and variant, per formula class: over-claims "
         "(root ⊄ W), stuck and violating pairs, certified ≠ root, mean (median) |root|/|W| and |certified|/|W| "
         "over the pairs with W ≠ ∅; the smallest pair of each non-zero count.</p>",
         "<table id='rule-sets'><thead><tr><th>rule set</th><th>class</th><th>pairs</th><th>over-claims</th>"
         "<th>stuck</th><th>violating</th><th>certified ≠ root</th><th>nodes cut</th><th>root/W</th><th>certified/W</th>"
         "<th>smallest</th></tr></thead><tbody>"]
    for label in sorted(m["rows"]):
        row = m["rows"][label]
        for cls, c in sorted(row["classes"].items()) + [("all", row["all"])]:
            small = "; ".join(f"{k}: {html.escape(str(s.get('system')))} {html.escape(str(s.get('formula')))}"
                              for k, s in sorted(c.get("smallest", {}).items()))
            h.append(f"<tr><td>{html.escape(label)}</td><td>{html.escape(cls)}</td><td>{c['pairs']}</td>"
                     f"<td>{c['over_claims']}</td><td>{c['stuck']}</td><td>{c['violating']}</td>"
                     f"<td>{c['not_certified']}</td><td>{c['cut']}</td><td>{_q(c['root_over_winning'])} "
                     f"({_q(c['root_over_winning'], 'median')})</td><td>{_q(c['certified_over_winning'])} "
                     f"({_q(c['certified_over_winning'], 'median')})</td><td class='small'>{small}</td></tr>")
    h.append("</tbody></table>")
    t = m.get("tree_time_over_paper") or {}
    if t:
        h.append("<p>Tree time relative to paper on the same pairs: " + "; ".join(
            f"{html.escape(k)} median {_q(q, 'median')}×, p90 {_q(q, 'p90')}×" for k, q in sorted(t.items())
            if q.get("n")) + "</p>")
    return "".join(h)
