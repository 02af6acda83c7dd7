"""Fault injection on whole runs (slow tier, each test a few seconds to a minute).

Each test plants a fault of issue 16 in a real ``tltcheck`` process and
asserts the outcome: kills at random moments and resume (every case exactly
once, the verdicts of an uninterrupted run), a concurrent second run
refused, no process left after SIGKILL of the run's process, a pair that
Spot cannot finish neither hanging ``compare`` nor ignoring Ctrl-C, and the
planted crashes, hangs and memory blow-ups of tests/faults/planted.py.
"""

from __future__ import annotations

import json
import random
import signal
import time
import uuid

import pytest

from .common import ROOT, kill_when, lines, records, run, start, tagged, verdicts, wait_gone

pytestmark = pytest.mark.slow

CAMPAIGN = """
[campaign]
name = "{name}"
seed = 3
cases = {cases}
workers = 2
time_limit = 20.0
output = "{output}"

[system]
max_states = 4
max_inputs = 2

[formula]
generator = "formulas"
max_size = 7

[check]
properties = ["root_subset_winning", "certified_subset_root_winning"]
until = ["set", "layered"]
selection = ["any"]

[shrink]
enabled = true
max_steps = 40
time_limit = 10.0
"""

SYSTEM = ROOT / "corpus" / "systems" / "example.json"


def campaign(tmp_path, name, cases=30):
    p = tmp_path / f"{name}.toml"
    p.write_text(CAMPAIGN.format(name=name, cases=cases, output=tmp_path / "out"))
    return p


def corpus(tmp_path, name="tiny"):
    p = tmp_path / f"{name}.json"
    p.write_text(json.dumps({
        "format": "tltcheck.corpus/1", "name": name,
        "compare": {"until": ["set"], "selection": ["any", "time-optimal"], "workers": 2, "time_limit": 60},
        "formulas": {"families": ["dac"], "per_family": 6},
        "systems": [{"kind": "file", "path": str(SYSTEM)},
                    {"kind": "random", "name": "r", "seeds": [1, 2], "knobs": {"max_states": 5, "ap": ["a", "b", "c"]}}]}))
    return p


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
def test_killed_campaign_resumes_to_the_uninterrupted_result(tmp_path, sig):
    rng = random.Random(int(sig))
    cfg = campaign(tmp_path, "killed")
    res = tmp_path / "out" / "killed" / "results.jsonl"
    tags = []
    for _ in range(2):
        tag = uuid.uuid4().hex
        tags.append(tag)
        proc = start(["campaign", cfg, "--no-progress"], tag=tag)
        kill_when(proc, res, lines(res) + rng.randint(1, 8), sig)
        assert not wait_gone(tag), "a process of the killed run lives on"
    assert run(["campaign", cfg, "--no-progress"]).returncode == 0
    assert run(["campaign", campaign(tmp_path, "clean"), "--no-progress"]).returncode == 0
    got, want = records(res), records(tmp_path / "out" / "clean" / "results.jsonl")
    assert sorted(got) == list(range(30))
    assert verdicts(got) == verdicts(want)
    # failures were shrunk and stored by the runs that found them, whichever was killed
    for r in got.values():
        for fl in r.get("failures", []):
            assert (tmp_path / "out" / "killed" / fl["file"]).exists()


def test_killed_compare_resumes_to_the_uninterrupted_result(tmp_path):
    c = corpus(tmp_path)
    res = tmp_path / "out" / "compare" / "tiny" / "results.jsonl"
    for k in (2, 6):
        tag = uuid.uuid4().hex
        proc = start(["compare", c, "--out", tmp_path / "out", "--no-progress", "--no-report"], tag=tag)
        kill_when(proc, res, k)
        assert not wait_gone(tag)
    assert run(["compare", c, "--out", tmp_path / "out", "--no-progress", "--no-report"]).returncode == 0
    assert run(["compare", c, "--out", tmp_path / "clean", "--no-progress", "--no-report"]).returncode == 0
    got = records(res)
    want = records(tmp_path / "clean" / "compare" / "tiny" / "results.jsonl")
    assert got == want  # not only the verdicts: the whole records, measurements aside


def test_a_concurrent_second_run_is_refused_at_once(tmp_path):
    # long enough that the first run is still going when the second starts (cases run at 50-100 a second now)
    cfg = campaign(tmp_path, "busy", cases=20000)
    res = tmp_path / "out" / "busy" / "results.jsonl"
    first = start(["campaign", cfg, "--no-progress"])
    try:
        deadline = time.monotonic() + 120
        while lines(res) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        t0 = time.monotonic()
        second = run(["campaign", cfg, "--no-progress"], timeout=60)
        assert second.returncode == 2 and time.monotonic() - t0 < 20
        assert "another tltcheck run is writing this directory" in second.stderr
        assert len(second.stderr.strip().splitlines()) == 1
    finally:
        first.send_signal(signal.SIGINT)
        first.wait(timeout=60)
    assert first.returncode == 130
    recs = records(res)  # each case once: the refused run wrote nothing
    assert recs


def test_sigkill_of_the_parent_alone_leaves_no_process(tmp_path):
    """Only the run's process is killed (not its group): its fork server and case processes must go too."""
    cfg = campaign(tmp_path, "orphans", cases=200)
    tag = uuid.uuid4().hex
    proc = start(["campaign", cfg, "--no-progress"], tag=tag)
    kill_when(proc, tmp_path / "out" / "orphans" / "results.jsonl", 5, signal.SIGKILL)
    assert not wait_gone(tag, 10), f"survivors: {tagged(tag)}"


def _heavy_corpus(tmp_path, n=500):
    ap = [f"p{i}" for i in range(n)]
    system = {"format": "tltcheck.cts/1", "states": 2, "inputs": 1, "ap": ap,
              "labels": {a: [i % 2] for i, a in enumerate(ap)}, "transitions": [[0, 0, [1]], [1, 0, [0]]]}
    (tmp_path / "wide.json").write_text(json.dumps(system))
    p = tmp_path / "heavy.json"
    p.write_text(json.dumps({
        "format": "tltcheck.corpus/1", "name": "heavy",
        "compare": {"until": ["set"], "selection": ["any"], "workers": 1, "time_limit": 2},
        "systems": [{"kind": "file", "path": str(tmp_path / "wide.json"),
                     "formulas": ["F p0", " & ".join(f"F p{i}" for i in range(n)), "G p1"]}]}))
    return p


def test_a_pair_spot_cannot_finish_neither_hangs_compare_nor_ignores_ctrl_c(tmp_path):
    c = _heavy_corpus(tmp_path)
    t0 = time.monotonic()
    r = run(["compare", c, "--out", tmp_path / "out", "--no-progress", "--no-report"], timeout=120)
    assert r.returncode == 0, r.stderr
    assert time.monotonic() - t0 < 60
    recs = records(tmp_path / "out" / "compare" / "heavy" / "results.jsonl")
    assert [recs[i]["status"] for i in range(3)] == ["ok", "timeout", "ok"]
    assert recs[1]["formula"].startswith("Fp0 & Fp1") and recs[1]["system"] == "wide"
    # Ctrl-C while the heavy pair runs: out within a second, the finished pair kept
    tag = uuid.uuid4().hex
    proc = start(["compare", c, "--out", tmp_path / "again", "--no-progress", "--no-report"], tag=tag)
    kill_when(proc, tmp_path / "again" / "compare" / "heavy" / "results.jsonl", 1, signal.SIGINT)
    assert proc.returncode == 130
    assert not wait_gone(tag, 5)


def test_planted_crashes_hangs_and_memory_blowups_are_recorded(tmp_path):
    plugin = ROOT / "tests" / "faults" / "planted.py"
    p = tmp_path / "planted.toml"
    p.write_text(CAMPAIGN.format(name="planted", cases=8, output=tmp_path / "out").replace(
        'properties = ["root_subset_winning", "certified_subset_root_winning"]',
        'properties = ["t_crash", "t_sleep", "t_memory", "t_raise", "t_block", "t_killworker"]').replace(
        "time_limit = 20.0", "time_limit = 1.0\nmemory_limit = 512").replace("enabled = true", "enabled = false"))
    import subprocess
    import sys

    # the planted properties come in with --plugin, as a user's own would
    r = subprocess.run([sys.executable, "-m", "tltcheck", "campaign", str(p), "--no-progress", "--plugin", str(plugin)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    got = records(tmp_path / "out" / "planted" / "results.jsonl")
    # records() asserts that every case is there once: case 7, queued behind the case whose worker died, ran
    assert [got[i]["status"] for i in range(8)] == ["ok", "crash", "timeout", "memory", "ok", "timeout", "crash", "ok"]
    assert got[1]["signal"] == "SIGSEGV" and got[5]["killed"] and "formula" in got[1]
    assert got[6]["worker_died"] and got[6]["signal"] == "SIGKILL" and "formula" in got[6]


def test_killed_campaign_with_a_plugin_property_resumes_to_the_uninterrupted_result(tmp_path):
    # the issue-22 target: a campaign whose property comes from a plug-in file (loaded by the
    # parent and by every case process), killed twice and resumed, gives the uninterrupted records
    example = ROOT / "examples" / "plugins"
    for f in ("deadlocks.py", "bounded.py"):  # a plug-in property and a plug-in rule set
        (tmp_path / f).write_bytes((example / f).read_bytes())
    text = (example / "campaign.toml").read_text().replace("cases = 12", "cases = 30")
    for out in ("killed", "clean"):
        (tmp_path / f"{out}.toml").write_text(text.replace('name = "plugin-deadlocks"',
                                                           f'name = "plugin-deadlocks"\noutput = "{tmp_path / out}"'))
    res = tmp_path / "killed" / "plugin-deadlocks" / "results.jsonl"
    rng = random.Random(22)
    for _ in range(2):
        tag = uuid.uuid4().hex
        proc = start(["campaign", tmp_path / "killed.toml", "--no-progress"], tag=tag)
        kill_when(proc, res, lines(res) + rng.randint(2, 8), signal.SIGKILL)
        assert not wait_gone(tag), "a process of the killed run lives on"
    assert 0 < lines(res) < 30
    assert run(["campaign", tmp_path / "killed.toml", "--no-progress"]).returncode == 0
    assert run(["campaign", tmp_path / "clean.toml", "--no-progress"]).returncode == 0
    got, want = records(res), records(tmp_path / "clean" / "plugin-deadlocks" / "results.jsonl")
    assert sorted(got) == list(range(30))
    assert got == want  # the whole records (fingerprint and plug-in versions too), measurements aside
    assert all(r["plugins"] == got[0]["plugins"] and sorted(r["plugins"]) == ["bounded", "deadlocks"]
               for r in got.values())
    assert {x["property"] for r in got.values() for x in r["results"]} == {"root_excludes_deadlocks",
                                                                           "root_subset_winning"}
