"""JUnit XML of campaign properties (``tltcheck junit``), for CI systems.

One ``<testsuite>`` per campaign results file; one ``<testcase>`` per
property and controller variant (``classname`` the campaign, ``name``
``property[until/selection]``). A case is a ``<failure>`` when any campaign
case violated the property (the message names how many and the smallest
shrunk failure file), an ``<error>`` when the property raised, and
``<skipped>`` when it never applied. Cases that timed out, ran out of
memory or crashed are one more test case, ``cases-completed``.

Examples
--------
>>> recs = [{"index": 0, "status": "ok", "formula": "Fa", "results": [
...     {"property": "root_subset_winning", "status": "violated", "witness": {"state": 0}}],
...     "failures": [{"property": "root_subset_winning", "until": None, "file": "failures/0.json", "states": 2}]}]
>>> xml = junit_xml({"<camp>": recs})
>>> '<failure message="1 of 1 cases violated root_subset_winning' in xml, "&lt;camp&gt;" in xml
(True, True)
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Mapping, Sequence

from ..errors import ScenarioError
from ..records import write_text_atomic

__all__ = ["junit_xml", "write_junit"]


def _add(rec: dict, cells: dict, lost: dict) -> None:
    """Count one campaign record into the cells (property × variant) and the lost cases."""
    if rec.get("status") != "ok":
        lost[rec.get("status", "?")] = lost.get(rec.get("status", "?"), 0) + 1
        return
    for r in rec.get("results", []):
        key = r["property"] + (f"[{r['until']}/{r['selection']}]" if "until" in r else "")
        c = cells.setdefault(key, {"n": 0, "violated": 0, "error": 0, "skipped": 0, "smallest": None,
                                   "property": r["property"], "until": r.get("until")})
        c["n"] += 1
        st = r["status"]
        if st in ("violated", "error"):
            c[st] += 1
            if st == "violated":
                for fl in rec.get("failures", []):
                    if fl["property"] == r["property"] and fl.get("until") in (None, r.get("until")):
                        k = (fl.get("states", 0), len(fl.get("formula", "")), rec["index"])
                        if c["smallest"] is None or k < c["smallest"][0]:
                            c["smallest"] = (k, fl.get("file"), fl.get("formula"))
        elif st in ("skipped", "unavailable"):
            c["skipped"] += 1


def _testcases(name: str, records: Sequence[dict]) -> list[ET.Element]:
    cells: dict[str, dict] = {}
    lost: dict[str, int] = {}
    for rec in records:
        try:
            _add(rec, cells, lost)
        except (KeyError, IndexError, TypeError, AttributeError) as exc:
            where = str(rec.get("_source", name)) + (f": line {rec['_line']}" if "_line" in rec else "")
            raise ScenarioError(f"{where}: not a campaign result record ({type(exc).__name__}: {exc})") from None
    out = []
    for key, c in sorted(cells.items()):
        tc = ET.Element("testcase", classname=name, name=key)
        if c["violated"]:
            msg = f"{c['violated']} of {c['n']} cases violated {c['property']}"
            f = ET.SubElement(tc, "failure", message=msg, type="violated")
            if c["smallest"]:
                f.text = f"smallest shrunk failure: {c['smallest'][1]} (formula {c['smallest'][2]})"
        elif c["error"]:
            ET.SubElement(tc, "error", message=f"{c['error']} of {c['n']} cases raised in {c['property']}", type="error")
        elif c["skipped"] == c["n"]:
            ET.SubElement(tc, "skipped", message="the property applied to no case")
        out.append(tc)
    tc = ET.Element("testcase", classname=name, name="cases-completed")
    if lost:
        ET.SubElement(tc, "failure", message=", ".join(f"{v} {k}" for k, v in sorted(lost.items())), type="incomplete")
    out.append(tc)
    return out


#: What XML 1.0 cannot hold: control characters other than tab, newline and carriage return,
#: lone surrogates and U+FFFE/U+FFFF. A parser refuses a file with one, escaped or not.
_NOT_XML = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ud800-\udfff\ufffe\uffff]")


def xml_safe(text: str) -> str:
    r"""``text`` with every character XML cannot hold written as a visible escape (``\x1b``).

    >>> xml_safe("run\x1b[31m\x00")
    'run\\x1b[31m\\x00'
    """
    return _NOT_XML.sub(lambda m: f"\\x{ord(m.group()):02x}" if ord(m.group()) < 256 else f"\\u{ord(m.group()):04x}",
                        text)


def _sanitise(root: ET.Element) -> None:
    """Make every attribute and text of the tree XML-safe (names of directories, formulas
    and error messages of edited records can hold control characters)."""
    for el in root.iter():
        for k, v in el.attrib.items():
            el.set(k, xml_safe(str(v)))
        if el.text:
            el.text = xml_safe(el.text)


def junit_xml(campaigns: Mapping[str, Sequence[dict]]) -> str:
    """JUnit XML text for ``{campaign name: its result records}``.

    Raises
    ------
    ScenarioError
        naming the file and line of a record that is not a campaign result.
    """
    root = ET.Element("testsuites", name="tltcheck")
    for name, records in campaigns.items():
        cases = _testcases(name, records)
        suite = ET.SubElement(root, "testsuite", name=name, tests=str(len(cases)),
                              failures=str(sum(1 for c in cases if c.find("failure") is not None)),
                              errors=str(sum(1 for c in cases if c.find("error") is not None)),
                              skipped=str(sum(1 for c in cases if c.find("skipped") is not None)))
        suite.extend(cases)
    _sanitise(root)
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write_junit(paths: Sequence[str | Path], out: str | Path) -> dict:
    """Write the JUnit XML of campaign result files; returns counts per suite."""
    from .results import load_results

    campaigns: dict[str, list[dict]] = {}
    for p in paths:
        recs = [r for r in load_results([p]) if r["_kind"] == "campaign"]
        if not recs:
            raise ScenarioError(f"{p}: no campaign result records (junit reads the results of tltcheck campaign, "
                                "not of tltcheck compare)")
        name = (Path(p) if Path(p).is_dir() else Path(p).resolve().parent).name
        campaigns[name] = recs
    text = junit_xml(campaigns)
    root = ET.fromstring(text)  # parsed before it is written: an invalid file is never left at --out
    counts = {s.get("name"): {k: int(s.get(k)) for k in ("tests", "failures", "errors", "skipped")} for s in root}
    write_text_atomic(out, text)
    return counts
