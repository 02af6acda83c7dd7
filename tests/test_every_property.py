"""Every registered property runs in CI on random cases (issue 24: the smoke campaign said
"every property" and ran 5 of 11), and a campaign's description says what it runs."""

from __future__ import annotations

import re

import pytest

from tltcheck.harness.campaign import load_config, run_campaign
from tltcheck.harness.properties import builtin_property_names
from tltcheck.resources import builtin


@pytest.mark.parametrize("name", sorted(builtin("campaign")))
def test_descriptions_say_what_the_campaign_runs(name):
    import tomllib

    cfg = load_config(name)
    text = tomllib.loads(builtin("campaign")[name].read_text())["campaign"].get("description", "").lower()
    if "every property" in text or "all properties" in text:
        assert set(cfg.properties) == set(builtin_property_names()), f"{name} says every property, runs {cfg.properties}"
    m = re.search(r"\b(\d+) (?:soundness )?properties", text)
    if m:
        assert int(m.group(1)) == len(cfg.properties), f"{name}: {m.group(0)}, runs {len(cfg.properties)}"


@pytest.mark.slow
def test_every_property_holds_on_random_cases(tmp_path):
    # the exactness campaign names no properties: it runs every registered one; the sound
    # rule set beside paper, for the properties of a rule set that claims certified = root.
    # (tltcheck's own properties: other tests of the same process may have loaded plug-in ones)
    import dataclasses

    cfg = load_config("exactness", {"cases": 12, "output": str(tmp_path), "workers": 2})
    cfg = dataclasses.replace(cfg, rules=["paper", "sound"])
    assert set(cfg.properties) == set(builtin_property_names())
    summary = run_campaign(cfg, progress=False)
    assert summary["statuses"] == {"ok": 12}
    for prop in builtin_property_names():
        cells = summary["properties"][prop].values()
        assert not any(c.get("violated") or c.get("error") for c in cells), (prop, summary["properties"][prop])
        assert sum(c.get("holds", 0) for c in cells) > 0, f"{prop} never ran to a verdict: {cells}"
