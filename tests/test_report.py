"""Reports: findings matrix and witnesses, escaping of corpus strings, campaign reports, JUnit XML, figures.

The pages in headless Chromium: tests/test_report_browser.py.
"""

import json
import os
import re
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


def test_campaign_cards_are_escaped():
    from tltcheck.report.campaign import campaign_section

    sys_ = {"format": "tltcheck.cts/1", "name": EVIL, "states": [EVIL, "s"], "inputs": [EVIL], "ap": [EVIL],
            "labels": {EVIL: [1]}, "transitions": [[0, 0, [1]], [1, 0, [1]]]}
    card = {"id": EVIL, "kind": "campaign", "verdict": "violated", "property": EVIL, "variants": [EVIL],
            "formula": EVIL, "system": EVIL, "system_inline": sys_, "detail": {"state": 0, "states": [0]},
            "original": {"formula": EVIL, "states": 3}, "shrink": {"evaluations": 2}, "cases": [1],
            "file": EVIL, "replay": f"tltcheck replay {EVIL}"}
    camp = {"cases": 1, "properties": {EVIL: {EVIL: {EVIL: 1}}}, "failures": [card], "distinct_failures": 1,
            "failed_cases": 1, "seconds": {"n": 0}, "seconds_values": [], "worker_seconds": 0,
            "cases_per_worker_second": None}
    page = campaign_section(camp)
    assert "<script" not in page.lower() and page.count("&lt;script&gt;alert(1)&lt;/script&gt;") >= 10


def campaign_results(tmp_path):
    """A small campaign over the paper's rules, run in this process: some cases fail root ⊆ W."""
    from tltcheck.harness.campaign import load_config, run_campaign

    text = Path("corpus/campaigns/quality-overclaim.toml").read_text()
    text = text.replace('properties = ["root_subset_winning"]',
                        'properties = ["root_subset_winning", "certified_subset_root_winning"]')
    assert "certified_subset_root_winning" in text
    (tmp_path / "mini.toml").write_text(text)
    cfg = load_config(tmp_path / "mini.toml",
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
    # every shrunk failure: its graph, system JSON and the replay command of its stored case
    assert camp["failures"] and camp["failed_cases"] == sum(len(f["cases"]) for f in camp["failures"])
    for f in camp["failures"]:
        assert f["replay"] == f"tltcheck replay {f['file']}" and Path(f["file"]).exists()
        assert main(["replay", f["file"]]) == 0
        card = page.split(f'id="w-{f["id"]}"')[1].split("</section>")[0]
        assert "<svg" in card and "&quot;transitions&quot;" in card and f"tltcheck replay {f['file']}" in card
    # the findings matrix links each over-claiming cell to the shrunk, replayable case
    cells = [c for row in rep["findings"].values() for c in row.values()
             if c["smallest"] and c["smallest"]["verdict"] == "over-claims"]
    assert cells
    for c in cells:
        linked = rep["witnesses"][c["smallest"]["witness"]]
        assert linked["system_inline"] and linked["replay"].startswith("tltcheck replay ")
        assert f'href="#w-{linked["id"]}"' in page and f'id="w-{linked["id"]}"' in page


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


# ------------------------------------------------------------------ figures
def test_figures_draw_on_the_given_axes_and_show_the_control_set_before_selection():
    import matplotlib.pyplot as plt
    import numpy as np

    from tltcheck.abstraction.transitions import Region
    from tltcheck.report import figures as F

    points = np.array([[x, y] for x in (-1.0, 0.0, 1.0) for y in (-0.5, 0.5)])
    run = {"states": [[0.2, 0.2], [1.2, 0.4], [2.5, 1.5]], "events": [{"kind": "sensed", "region": "o", "state": [1.2, 0.4]}],
           "tasks": ["a U b", "(a & !o) U b", "(a & !o) U b"], "input_values": [[1.0, 0.5], [0.0, -0.5]],
           "control_sets": [[5], [2]],  # after selection: one input each
           "synthesised_control_sets": [[3, 5], [0, 2, 4]]}  # U(x_k) before it
    fig, axes = plt.subplots(4, 1)
    assert F.plot_workspace({"o": Region.boxes([[1, 2, 0, 1]])}, [0, 0], [4, 2], ax=axes[0], labels={"o": "O1"},
                            dividers=[1.0]) is axes[0]
    assert F.plot_trajectories([run], ax=axes[0], labels={"o": "O1"}) is axes[0]
    texts = [t.get_text() for t in axes[0].texts]
    assert "O1" in texts and any(t.startswith("O1 sensed at (1.2, 0.4)") for t in texts)
    assert {h.get_label() for h in axes[0].get_legend_handles_labels()[0]} >= {"under φ₀", "under φ₁", "lane divider"}
    assert axes[0].get_aspect() == 1.0
    assert F.plot_inputs(run, points, 0, -1.0, 1.0, ax=axes[1], label="u0") is axes[1]
    mesh = axes[1].collections[0].get_array()  # rows: the values -1, 0, 1; columns: the steps
    shown = ~np.ma.getmaskarray(mesh).reshape(3, 2)
    assert shown.tolist() == [[False, True], [True, True], [True, True]]  # U(x_0) = {0, 1} in u0, U(x_1) = {-1, 0, 1}
    assert [t.get_text() for t in axes[1].get_legend().get_texts()][0].startswith("control set")
    assert F.plot_tasks(run, ax=axes[2]) is axes[2]
    assert [t.get_text() for t in axes[2].get_yticklabels()] == ["φ₀", "φ₁"]
    F.task_key(fig, F.task_order([run]))
    assert "φ₁ = (a & !o) U b" in fig.texts[-1].get_text()
    plt.close(fig)
