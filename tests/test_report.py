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
from tltcheck.report.html import CSP, build_report, load_results, render_html, write_report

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


def test_one_card_per_distinct_witness_listing_its_variants(fork_results):
    # the fork corpus runs both untils: the over-claim of "X b & X !b" is one card for both
    rep = build_report(load_results([fork_results]))
    cards = [w for w in rep["witnesses"].values() if w["verdict"] == "over-claims"]
    assert len(cards) == 1 and sorted(cards[0]["variants"]) == sorted(rep["variants"]) and len(rep["variants"]) > 1
    w = cards[0]
    assert w["replay"].startswith("tltcheck check system.json --formula 'X!b & Xb' --until set --selection any")
    page = render_html(rep)
    assert page.count(f'id="w-{w["id"]}"') == 1 and "applies to: <b>" + ", ".join(w["variants"]) in page
    # the card carries a drawn graph (inputs on the edges, the run highlighted), the run's tasks and the JSON
    card = page[page.index(f'id="w-{w["id"]}"'):].split("</section>")[0]
    assert ">u0<" in card and ">u1<" in card and 'class="run"' in card and "stuck: no input offered" in card
    assert "<code>X!b &amp; Xb</code></td>" in card  # the task at step 0
    assert "&quot;format&quot;: &quot;tltcheck.cts/1&quot;" in card and "tltcheck replay witness/" in card
    # totals and percentages; no Python reprs
    assert "<th>total</th>" in page and "100.0%" in page and "{'" not in page and "tree " in page


def test_replayed_command_reproduces_the_witness(fork_results, tmp_path, capsys):
    # the card's commands, run as written on the card's system JSON, find the violation and replay it
    rep = build_report(load_results([fork_results]))
    w = next(w for w in rep["witnesses"].values() if w["verdict"] == "over-claims")
    (tmp_path / "system.json").write_text(json.dumps(w["system_inline"]))
    check_cmd, replay_cmd = [c.strip() for c in w["replay"].split(";")]
    cwd = os.getcwd()
    try:
        os.chdir(tmp_path)
        import shlex

        assert main(shlex.split(check_cmd)[1:]) == 1
        files = sorted(Path("witness").glob("witness-*.json"))
        assert files and all(main(["replay", str(f)]) == 0 for f in files)
    finally:
        os.chdir(cwd)
    assert replay_cmd == "tltcheck replay witness/witness-*.json"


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


def test_new_fields_are_escaped_node_and_edge_labels_json_and_replay(tmp_path):
    # a system whose proposition, state and input names are script tags: node labels, edge labels,
    # the copyable JSON and the replay command all carry them
    evil_sys = {"format": "tltcheck.cts/1", "name": EVIL, "states": [EVIL, "s1", "s2"], "inputs": [EVIL, "v"],
                "ap": ["b"], "labels": {"b": [1]}, "transitions": [[0, 0, [1]], [0, 1, [2]], [1, 0, [1]], [2, 0, [2]]]}
    (tmp_path / "evil.json").write_text(json.dumps(evil_sys))
    data = {"format": "tltcheck.corpus/1", "compare": {"selection": ["any"], "until": ["set"]},
            "systems": [{"kind": "file", "path": str(tmp_path / "evil.json"), "formulas": ["X b & X !b"]}]}
    recs = load_results([results_of(data, tmp_path)])
    for r in recs:
        r["system_inline"]["ap"] = [EVIL]
        r["system_inline"]["labels"] = {EVIL: [1]}
        r.update(formula=f'X "{EVIL}" & X !"{EVIL}"')
    rep = build_report(recs)
    w = next(iter(rep["witnesses"].values()))
    assert EVIL in w["replay"] and EVIL in json.dumps(w["system_inline"])
    page = render_html(rep)
    assert "<script" not in page.lower()
    card = page[page.index('class="wit"'):]
    esc = "&lt;script&gt;alert(1)&lt;/script&gt;"
    assert card.count(esc) >= 6  # title, node label, edge label, system JSON, replay command, run table
    assert f'<meta http-equiv="Content-Security-Policy" content="{CSP}">' in page and "script-src" not in CSP


CAMPAIGN_CASES = 30


def campaign_results(tmp_path):
    """A small campaign over the paper's rules, run in this process: some cases fail root ⊆ W."""
    from tltcheck.harness.campaign import load_config, run_campaign

    cfg = load_config("corpus/campaigns/quality-overclaim.toml",
                      {"name": "mini", "cases": CAMPAIGN_CASES, "workers": 1, "output": str(tmp_path)})
    run_campaign(cfg, progress=False)
    return tmp_path / "mini"


def test_campaign_report_matrix_failures_and_times(tmp_path):
    d = campaign_results(tmp_path)
    out = write_report([d], tmp_path / "rep", title="campaign mini")
    rep = out["report"]
    camp = rep["campaign"]
    assert camp["cases"] == camp["seconds"]["n"] == CAMPAIGN_CASES and camp["cases_per_worker_second"] > 0
    summary = json.loads((d / "summary.json").read_text())
    assert camp["properties"] == summary["properties"]  # the same counts as the campaign's own summary
    page = Path(out["html"]).read_text()
    assert '<table id="properties">' in page and "time per case" in page
    if camp["failures"]:  # every shrunk failure: its graph, system JSON and the replay command of its file
        f = camp["failures"][0]
        assert f["replay"] == f"tltcheck replay {f['file']}" and Path(f["file"]).exists()
        assert main(["replay", f["file"]]) == 0
        assert f'id="w-{f["id"]}"' in page and "<svg" in page.split(f'id="w-{f["id"]}"')[1][:20000]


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
