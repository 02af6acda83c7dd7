"""The worked examples of docs/extending.md (examples/plugins/), run end to end as a user runs
them from a fresh clone: ``tltcheck`` commands from the repository's root, no Python typed."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EX = "examples/plugins"


@pytest.fixture(scope="module")
def tl(tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")
    env = {**os.environ, "TLTCHECK_CACHE_DIR": str(cache)}

    def run(*args: str, code: int = 0) -> str:
        r = subprocess.run([sys.executable, "-m", "tltcheck", *map(str, args)], cwd=ROOT, env=env,
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == code, f"tltcheck {' '.join(map(str, args))}: exit {r.returncode}\n{r.stderr}"
        return r.stdout + r.stderr
    return run


def test_the_model_from_abstract_solve_scenario_and_check(tl):
    rec = json.loads(tl("abstract", f"{EX}/damped2d.toml", "--json"))
    assert rec["model"]["name"] == "damped2d" and rec["model"]["plugin"][0] == "damped2d"
    assert rec["cells"] == 1024 and rec["inputs"] == 81
    solved = json.loads(tl("solve-scenario", f"{EX}/damped2d.toml", "--json"))
    assert solved["winning_cells"] == 924 and solved["initial_winning"] == [True]
    assert solved["plugins"] == {"damped2d": rec["model"]["plugin"][1]}  # the record names the plug-in
    out = tl("solve-scenario", f"{EX}/damped2d.toml")
    assert "924 of 1024 cells win '!wall U goal'" in out and "initial cell 132 wins" in out
    assert "no violation: every root state is certified" in tl("check", f"{EX}/damped2d.toml", "--until", "layered")
    checked = json.loads(tl("check", f"{EX}/damped2d.toml", "--until", "layered", "--json"))
    assert checked["plugins"] == solved["plugins"]
    assert "violation from" in tl("check", f"{EX}/damped2d.toml", code=1)  # the set variant may wait forever


def test_the_model_by_plugin_option_and_without_it(tl, tmp_path):
    # the first complaint: a scenario naming a model of one's own, from the command line
    text = (ROOT / EX / "damped2d.toml").read_text().replace('plugins = ["damped2d.py"]\n', "")
    (tmp_path / "ra2.toml").write_text(text)
    err = tl("solve-scenario", tmp_path / "ra2.toml", code=2)
    assert err.strip().splitlines() == [f"tltcheck solve-scenario: error: {tmp_path / 'ra2.toml'}: field 'model.name': "
                                        "unknown model 'damped2d'; known: boost_converter, double_integrator, "
                                        "scots_vehicle, single_integrator, unicycle"]
    assert "924 of 1024" in tl("solve-scenario", tmp_path / "ra2.toml", "--plugin", f"{EX}/damped2d.py")


def test_the_model_from_compare_and_run(tl, tmp_path):
    out = tl("compare", f"{EX}/corpus.toml", "--out", tmp_path, "--no-progress", "--no-report")
    assert "2 of the corpus's 2 (system, formula) pairs compared (ran 2); over-claims: 0" in out
    recs = [json.loads(x) for x in (tmp_path / "compare" / "plugin-damped2d" / "results.jsonl").read_text().splitlines()]
    assert {r["system"] for r in recs} == {"damped2d"} and all(r["plugins"]["damped2d"].startswith("sha256:") for r in recs)
    assert all(sorted(r["plugins"]) == ["bounded", "damped2d"] for r in recs)
    assert all({x.get("rules", "paper") for x in r["runs"]} == {"paper", "bounded"} for r in recs)
    out = tl("run", f"{EX}/adaptive.toml", "--out", tmp_path / "run", "--no-figures", "--verify")
    assert "target: reached by 3 of 3 realizations" in out and "verified on the abstraction: certified" in out
    assert json.loads((tmp_path / "run" / "run.json").read_text())["plugins"][0]["name"] == "damped2d"
    out = tl("run", f"{EX}/adaptive.toml", "--rules", "bounded", "--plugin", f"{EX}/bounded.py",
             "--out", tmp_path / "run-bounded", "--no-figures")
    assert "target: reached by 3 of 3 realizations" in out


def test_the_property_and_the_rule_set_from_campaign(tl, tmp_path):
    out = tl("campaign", f"{EX}/campaign.toml", "--out", tmp_path, "--no-progress")
    assert "12 of 12 cases done (ran 12)" in out
    assert "root_excludes_deadlocks          bounded              holds 12" in out  # the two plug-ins together
    summary = json.loads(tl("campaign", f"{EX}/campaign.toml", "--out", tmp_path, "--summary", "--json"))
    assert summary["cases_done"] == 12
    meta = json.loads((tmp_path / "plugin-deadlocks" / "campaign.json").read_text())
    assert [p["name"] for p in meta["plugins"]] == ["deadlocks", "bounded"]


def test_plugins_lists_the_examples_by_kind(tl):
    rec = json.loads(tl("plugins", "--json", "--plugin", f"{EX}/damped2d.py", "--plugin", f"{EX}/deadlocks.py"))
    rows = {r["name"]: r for rows in rec["kinds"].values() for r in rows}
    assert rows["damped2d"]["plugin"] == "damped2d" and rows["root_excludes_deadlocks"]["plugin"] == "deadlocks"
    assert rows["single_integrator"]["builtin"]
    assert [p["name"] for p in rec["plugins"]] == ["damped2d", "deadlocks"]
    text = tl("plugins", "--plugin", f"{EX}/damped2d.py", "--kind", "models")
    assert "damped2d" in text and "sha256:" in text


def test_the_rule_set_from_solve_and_check(tl):
    out = tl("solve", f"{EX}/damped2d.toml", "--rules", "bounded", "--plugin", f"{EX}/bounded.py")
    assert out.startswith("tlt !wall_out U goal_in: 894 of 1025 states")  # the paper's: 924 (horizon 25)
    out = tl("check", "rooms", "--formula", "home U out", "--rules", "bounded", "--plugin", f"{EX}/bounded.py")
    assert "(rules=bounded, until=layered, selection=any)" in out and "no violation" in out
    err = tl("check", "rooms", "--formula", "home U out", "--rules", "bounded", code=2)
    assert "unknown rule set 'bounded'" in err  # without the plug-in, one line
    rec = json.loads(tl("plugins", "--kind", "rules", "--json", "--plugin", f"{EX}/bounded.py"))
    assert {r["name"]: r["builtin"] for r in rec["kinds"]["rules"]} == {"guarded": True, "paper": True, "sound": True,
                                                                      "bounded": False}
