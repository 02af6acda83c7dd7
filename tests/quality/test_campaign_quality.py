"""Quality tests, in the manner of Hypothesis's ``tests/quality``: a
campaign finds what it is meant to find, within its budget."""

from pathlib import Path

import pytest

from tltcheck.harness import campaign as cp

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_paper_rules_overclaim_is_found_and_shrunk(tmp_path):
    cfg = cp.load_config(ROOT / "corpus" / "campaigns" / "quality-overclaim.toml", {"output": str(tmp_path)})
    summary = cp.run_campaign(cfg, progress=False)
    assert summary["statuses"] == {"ok": cfg.cases}
    assert summary["properties"]["root_subset_winning"]["-"].get("violated", 0) >= 1
    smallest = summary["smallest_failures"]["root_subset_winning"]
    assert smallest["states"] <= 4, smallest
    # the stored case still fails when replayed on its own
    assert cp.replay_failure(cfg.directory / smallest["file"])["result"]["status"] == "violated"


@pytest.mark.slow
def test_certified_sets_are_never_violated(tmp_path):
    cfg = cp.load_config(ROOT / "corpus" / "campaigns" / "quality-certified.toml", {"output": str(tmp_path)})
    summary = cp.run_campaign(cfg, progress=False)
    assert summary["cases_done"] == cfg.cases
    for prop in cfg.properties:
        for variant, cell in summary["properties"][prop].items():
            assert cell == {"holds": cfg.cases}, (prop, variant, cell)
