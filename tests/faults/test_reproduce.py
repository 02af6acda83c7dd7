"""Records reproduce: two fresh runs of the same job give byte-identical results files
once the fields that measure the run are removed (docs/limits.md §5).

Before every case ran in a process forked from a clean fork server, some
records (automaton sizes, witnesses, refutations) depended on the cases a
worker had run before, because Spot's translation depends on the formulas
a process has made.
"""

from __future__ import annotations

import pytest

import json

from tltcheck.harness.runner import canonical_results, strip_measurements

from .common import ROOT, run

pytestmark = pytest.mark.slow


def test_two_fresh_compare_runs_are_byte_identical(tmp_path):
    corpus = ROOT / "corpus" / "compare" / "small.toml"
    outs = []
    for k in (1, 2):
        out = tmp_path / f"run{k}"
        # run 2 in a different order of arrival: one worker instead of two
        r = run(["compare", corpus, "--out", out, "--no-progress", "--no-report", "--max-pairs", "40",
                 "--workers", str(k)])
        assert r.returncode == 0, r.stderr
        outs.append(canonical_results(out / "compare" / "small" / "results.jsonl"))
    assert outs[0] == outs[1] and outs[0].count(b"\n") == 40


def test_two_fresh_campaign_runs_are_byte_identical(tmp_path):
    outs = []
    for k in (1, 2):
        out = tmp_path / f"run{k}"
        # this seed finds over-claims early: the shrunk failure files are compared too
        r = run(["campaign", "quality-overclaim", "--out", out, "--no-progress", "--cases", "12", "--seed", "7",
                 "--workers", str(k)])
        assert r.returncode == 0, r.stderr
        outs.append(canonical_results(out / "quality-overclaim" / "results.jsonl"))
        failures = sorted((out / "quality-overclaim" / "failures").glob("*.json"))
        assert failures
        outs.append(b"".join(p.name.encode() + b"\n" + json.dumps(strip_measurements(json.loads(p.read_text())),
                                                                   sort_keys=True).encode() for p in failures))
    assert outs[0] == outs[2] and outs[1] == outs[3]
