"""Reports: findings matrix and witnesses, escaping of corpus strings, JUnit XML, the page in headless Chromium."""

import json
import os
import re
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from tltcheck.cli import main
from tltcheck.harness.compare import CompareJob
from tltcheck.harness.corpus import load_corpus_data
from tltcheck.errors import ScenarioError
from tltcheck.report.junit import write_junit
from tltcheck.records import append_jsonl
from tltcheck.report.html import build_report, load_results, render_html, write_report

EVIL = "<script>alert(1)</script>"


def results_of(corpus_data, tmp_path, name="r"):
    """Evaluate a corpus in this process and write its results file."""
    corpus = load_corpus_data(corpus_data, f"<{name}>")
    job = CompareJob(corpus, tmp_path)
    path = tmp_path / name / "results.jsonl"
    for i in range(len(corpus.pairs())):
        append_jsonl(path, job.evaluate_case(i))
    return path


FORK = {"format": "tltcheck.cts/1", "name": "fork", "states": 3, "inputs": 2, "ap": ["b"], "labels": {"b": [1]},
        "transitions": [[0, 0, [1]], [0, 1, [2]], [1, 0, [1]], [2, 0, [2]]]}


@pytest.fixture
def fork_results(tmp_path):
    (tmp_path / "fork.json").write_text(json.dumps(FORK))
    data = {"format": "tltcheck.corpus/1", "compare": {"selection": ["any"]},
            "systems": [{"kind": "file", "path": str(tmp_path / "fork.json"),
                         "formulas": ["X b & X !b", "F b", "G !b", "b U !b"]}]}
    return results_of(data, tmp_path)


def test_findings_matrix_counts_and_links_the_smallest_witness(fork_results):
    rep = build_report(load_results([fork_results]))
    assert rep["pairs_compared"] == 4 and rep["pairs_over_claiming"] == 1
    assert rep["over_claims_by_class"] == {"safety∩guarantee": {"pairs": 1, "refuted": 1}}
    cell = rep["findings"]["safety∩guarantee"]["set/any"]
    assert cell["counts"]["over-claims"] == 1 and cell["smallest"]["verdict"] == "over-claims"
    wid = cell["smallest"]["witness"]
    w = rep["witnesses"][wid]
    assert w["formula"] == "X!b & Xb" and w["detail"]["state"] == 0 and w["detail"]["refutation"]["refuted"]
    page = render_html(rep)
    assert f'href="#w-{wid}"' in page and f'id="w-{wid}"' in page
    assert '<table id="findings">' in page and "<svg" in page
    # self-contained: no script, no remote resource
    assert "<script" not in page and not re.search(r'(src|href)="(https?:)?//', page)


def test_corpus_strings_are_escaped(tmp_path):
    # Real records of a grid world (maps, witnesses), whose names and formulas are then
    # replaced by a script tag, as a corpus file with such names would deliver them.
    # (The full pipeline cannot carry one yet: Spot needs it quoted, "<script>…", and
    # tltcheck.logic.atoms returns quoted names, so parse() refuses the proposition.)
    data = {"format": "tltcheck.corpus/1", "compare": {"selection": ["any"], "until": ["set"]},
            "systems": [{"kind": "grid", "name": "g", "width": 2, "height": 1, "regions": {"p": [[1, 0]]},
                         "formulas": ["X p & X !p", "F p"]}]}
    recs = load_results([results_of(data, tmp_path)])
    for r in recs:
        r.update(system=EVIL, formula=f'F "{EVIL}"', spec=EVIL, source=EVIL)
    recs.append({"index": 99, "status": "timeout", "system": EVIL, "formula": f'F "{EVIL}"', "_source": EVIL,
                 "_kind": "compare"})
    rep = build_report(recs, sources=[EVIL], title=EVIL)
    assert rep["maps"] and rep["witnesses"] and rep["lost"]  # every place a name is written
    page = render_html(rep)
    assert "<script" not in page.lower()
    assert page.count("&lt;script&gt;alert(1)&lt;/script&gt;") >= 5


def test_bad_results_file_names_file_and_line(tmp_path):
    p = tmp_path / "results.jsonl"
    p.write_text('{"index": 0, "status": "ok"}\nnot json\n')
    with pytest.raises(ScenarioError, match=f"{p}: line 2: not valid JSON"):
        load_results([p])
    assert main(["report", str(tmp_path / "none"), "--out", str(tmp_path)]) == 2
    # a torn last line (a killed run) is not an error
    p.write_text('{"index": 0, "status": "ok", "formula": "Fa", "results": []}\n{"index": 1, "sta')
    assert len(load_results([p])) == 1


def test_junit_of_a_campaign(tmp_path):
    p = tmp_path / "camp" / "results.jsonl"
    append_jsonl(p, {"index": 0, "status": "ok", "formula": "Fa", "results": [
        {"property": "root_subset_winning", "status": "holds"},
        {"property": "certified_subset_root_winning", "until": "set", "selection": "any", "status": "violated",
         "witness": {"state": 1}}],
        "failures": [{"property": "certified_subset_root_winning", "until": "set", "selection": "any",
                      "file": "failures/000000.json", "states": 2, "formula": "Fa"}]})
    append_jsonl(p, {"index": 1, "status": "timeout"})
    counts = write_junit([p.parent], tmp_path / "junit.xml")
    assert counts == {"camp": {"tests": 3, "failures": 2, "errors": 0, "skipped": 0}}
    root = ET.parse(tmp_path / "junit.xml").getroot()
    fail = root.find(".//testcase[@name='certified_subset_root_winning[set/any]']/failure")
    assert fail is not None and "failures/000000.json" in fail.text
    assert main(["junit", str(p.parent), "--out", str(tmp_path / "j.xml")]) == 1


# ------------------------------------------------------------------ browser
CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def chromium(url: str, *extra: str) -> tuple[str, list[str]]:
    """Load ``url`` headless; return the DOM after load and the console messages."""
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
                               *extra, url], capture_output=True, text=True, timeout=120)
    console = [ln for ln in proc.stderr.splitlines() if ":CONSOLE" in ln]
    return proc.stdout, console


@pytest.fixture
def need_chromium():
    if not os.path.exists(CHROMIUM):
        if os.environ.get("CI") == "true":
            pytest.fail(f"{CHROMIUM} is missing; .ci/run installs Debian's chromium")
        pytest.skip(f"{CHROMIUM} is not installed (apt-get install -y chromium); CI runs this test")


def test_report_page_loads_in_chromium_without_console_errors(need_chromium, fork_results, tmp_path):
    out = write_report([fork_results], tmp_path / "rep")
    # the console capture must see a message when there is one (else the test could not fail)
    probe = tmp_path / "probe.html"
    probe.write_text('<html><body><script>console.error("tltcheck-probe")</script></body></html>')
    _, console = chromium(probe.as_uri(), "--dump-dom")
    assert any("tltcheck-probe" in ln for ln in console), console
    url = Path(out["html"]).resolve().as_uri()
    dom, console = chromium(url, "--dump-dom")
    assert console == []
    assert re.search(r'<table id="findings">.*<th>safety∩guarantee</th>', dom, re.S)
    shot = Path("reports") / "report-screenshot.png"
    shot.parent.mkdir(exist_ok=True)
    if shot.exists():
        shot.unlink()
    chromium(url, f"--screenshot={shot.resolve()}", "--window-size=1280,1600", "--hide-scrollbars")
    assert shot.exists() and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
