"""The JSON Schemas shipped in the package (tltcheck schema KIND): every built-in file validates
against its schema, and on a set of bad files the schema and the hand-written loader agree:
each is rejected by both (the loaders' messages stay as they are)."""

from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

import pytest

jsonschema = pytest.importorskip("jsonschema")  # a test dependency (pyproject's 'test' extra)

from tltcheck.cli import main  # noqa: E402
from tltcheck.errors import TltcheckError  # noqa: E402
from tltcheck.resources import SCHEMA_KINDS, schema  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "corpus"
EXAMPLES = ROOT / "examples" / "plugins"
FOLDERS = {"system": "systems", "scenario": "scenarios", "corpus": "compare", "campaign": "campaigns",
           "adaptive": "adaptive"}


def validator(kind: str):
    s = schema(kind)
    jsonschema.Draft202012Validator.check_schema(s)
    return jsonschema.Draft202012Validator(s)


def read(path: Path):
    return json.loads(path.read_text()) if path.suffix == ".json" else tomllib.loads(path.read_text())


def builtin_files() -> list[tuple[str, Path]]:
    out = [(kind, p) for kind, folder in FOLDERS.items() for p in sorted((CORPUS / folder).iterdir())
           if p.suffix in (".json", ".toml")]
    kinds = {"damped2d.toml": "scenario", "corpus.toml": "corpus", "campaign.toml": "campaign",
             "adaptive.toml": "adaptive"}
    out += [(kinds[p.name], p) for p in sorted(EXAMPLES.glob("*.toml"))]
    return out


def test_every_kind_has_a_valid_schema_and_the_command_prints_it(capsys):
    for kind in SCHEMA_KINDS:
        validator(kind)
        assert main(["schema", kind]) == 0
        assert json.loads(capsys.readouterr().out) == schema(kind)


@pytest.mark.parametrize("kind,path", builtin_files(), ids=lambda v: v.name if isinstance(v, Path) else v)
def test_every_builtin_file_validates(kind, path):
    errors = [e.message for e in validator(kind).iter_errors(read(path))]
    assert not errors, f"{path}: {errors}"


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """Witness files and results records, written by the commands that write them."""
    d = tmp_path_factory.mktemp("gen")
    assert main(["check", "rooms", "--formula", "home U out", "--out", str(d / "w")]) == 1
    camp = d / "c.toml"
    camp.write_text(f'[campaign]\nname = "g"\ncases = 3\nworkers = 1\noutput = "{d}"\n[system]\nmax_states = 3\n'
                    '[check]\nproperties = ["root_subset_winning", "witnesses_replay"]\nuntil = ["set"]\n'
                    'selection = ["any"]\n')
    assert main(["campaign", str(camp), "--no-progress"]) == 0
    return sorted((d / "w").glob("*.json")), d / "g" / "results.jsonl"


def test_generated_witnesses_and_records_validate(generated):
    witnesses, results = generated
    assert witnesses
    for w in witnesses:
        assert not list(validator("witness").iter_errors(json.loads(w.read_text())))
    lines = [json.loads(x) for x in results.read_text().splitlines()]
    assert len(lines) == 3
    for rec in lines:
        assert not list(validator("record").iter_errors(rec))


# ------------------------------------------------------------------ bad files
def _drop(d, *path):
    d = copy.deepcopy(d)
    t = d
    for k in path[:-1]:
        t = t[k]
    del t[path[-1]]
    return d


def _set(d, value, *path):
    d = copy.deepcopy(d)
    t = d
    for k in path[:-1]:
        t = t[k]
    t[path[-1]] = value
    return d


SYSTEM = read(CORPUS / "systems" / "rooms.json")
SCENARIO = read(CORPUS / "scenarios" / "lane_change.toml")
CORPUS_DOC = read(CORPUS / "compare" / "small.toml")
CAMPAIGN = read(CORPUS / "campaigns" / "smoke.toml")
ADAPTIVE = read(CORPUS / "adaptive" / "lane_change.toml")

BAD = {
    "system": [
        _drop(SYSTEM, "format"), _set(SYSTEM, "tltcheck.cts/2", "format"), _set(SYSTEM, 1, "intial"),
        _drop(SYSTEM, "transitions"), _set(SYSTEM, -1, "states"), _set(SYSTEM, "four", "states"),
        _set(SYSTEM, [["hall", "go"]], "transitions"), _set(SYSTEM, ["a", "a"], "ap"),
        _set(SYSTEM, {"home": "hall"}, "labels"), _set(SYSTEM, "hall", "initial"), [],
    ],
    "scenario": [
        _drop(SCENARIO, "model"), _drop(SCENARIO, "states"), _set(SCENARIO, "x", "format"),
        _set(SCENARIO, {}, "disturbence"), _set(SCENARIO, 3, "model", "name"), _set(SCENARIO, -1.0, "states", "eta"),
        _set(SCENARIO, "grid", "states", "align"), _set(SCENARIO, {"boxes": [[0, 1]], "polytopes": [[[1, 0]]]}, "regions", "a1"),
        _set(SCENARIO, {"boxes": [[0, 1]]}, "regions", "Bad-Name"), _set(SCENARIO, "x.py", "plugins"),
        _set(SCENARIO, 5, "specification", "formula"), _set(SCENARIO, [], "inputs", "points"),
        _set(SCENARIO, {"formula": "a1", "extra": 1}, "specification"),
    ],
    "corpus": [
        _drop(CORPUS_DOC, "systems"), _set(CORPUS_DOC, "tltcheck.corpus/0", "format"), _set(CORPUS_DOC, [], "systems"),
        _set(CORPUS_DOC, [{"kind": "maze"}], "systems"), _set(CORPUS_DOC, [{"kind": "grid", "width": 2}], "systems"),
        _set(CORPUS_DOC, [{"kind": "file"}], "systems"), _set(CORPUS_DOC, [{"kind": "scenario"}], "systems"),
        _set(CORPUS_DOC, [{"kind": "random", "seed": 1, "seeds": [2]}], "systems"),
        _set(CORPUS_DOC, 0, "compare", "workers"), _set(CORPUS_DOC, 1, "compare", "typo"),
        _set(CORPUS_DOC, 1, "extra_section"), _set(CORPUS_DOC, [3], "plugins"),
        _set(CORPUS_DOC, [], "compare", "rules"), _set(CORPUS_DOC, ["paper", "paper"], "compare", "rules"),
    ],
    "campaign": [
        _set(CAMPAIGN, {}, "unknown_section"), _set(CAMPAIGN, 0, "campaign", "cases"),
        _set(CAMPAIGN, -1, "campaign", "seed"), _set(CAMPAIGN, "two", "campaign", "workers"),
        _set(CAMPAIGN, 1, "campaign", "typo"), _set(CAMPAIGN, [], "check", "properties"),
        _set(CAMPAIGN, ["set", "set"], "check", "until"), _set(CAMPAIGN, "yes", "shrink", "enabled"),
        _set(CAMPAIGN, 0.0, "campaign", "time_limit"), _set(CAMPAIGN, "x.py", "plugins"),
        _set(CAMPAIGN, -2.0, "system", "weight"), _set(CAMPAIGN, 1, "check", "typo"),
        _set(CAMPAIGN, [], "check", "rules"), _set(CAMPAIGN, [{"until": ["set"]}], "check", "rules"),
        _set(CAMPAIGN, [{"name": "paper", "colour": 1}], "check", "rules"), _set(CAMPAIGN, [3], "check", "rules"),
    ],
    "adaptive": [
        _drop(ADAPTIVE, "scenario"), _set(ADAPTIVE, "tltcheck.adaptive/2", "format"), _set(ADAPTIVE, 1, "typo"),
        _set(ADAPTIVE, "fast", "controller", "until"), _set(ADAPTIVE, {}, "exploration", "regions"),
        _set(ADAPTIVE, 0, "run", "steps"), _set(ADAPTIVE, "gauss", "run", "disturbance"),
        _set(ADAPTIVE, "x.py", "plugins"), _set(ADAPTIVE, {"formula": "a1 U a2", "extra": 1}, "task"),
        _set(ADAPTIVE, ["commit-all"], "controller", "rules"), _set(ADAPTIVE, 3, "controller", "rule_set"),
    ],
}


def _witness() -> dict:
    from tltcheck import check_closed_loop, load_system, TreeController

    s = load_system("rooms")
    r = check_closed_loop(s, "home U out", TreeController(s, "home U out", until="set"))
    return r.witness_record(r.witnesses[0])


def _bad_witnesses(w: dict) -> list:
    return [_drop(w, "format"), _set(w, "tltcheck.witness/0", "format"), _drop(w, "cycle"), _set(w, "loop", "kind"),
            _set(w, -1, "initial"), _set(w, "hall", "initial"), _set(w, [{"state": 0}], "prefix"),
            _set(w, [], "cycle"), _set(w, {"name": "x"}, "controller"), _set(w, 3, "formula"),
            _set(w, _drop(w["system"], "transitions"), "system"), _set(w, [{"state": 0, "input": "go"}], "cycle")]


def _rejected_by_loader(kind: str, data, tmp_path: Path) -> bool:
    from tltcheck.abstraction.scenario import load_scenario_data
    from tltcheck.exact.witness import replay_witness
    from tltcheck.harness.campaign import CampaignConfig
    from tltcheck.harness.casestudy import load_adaptive_data
    from tltcheck.harness.corpus import load_corpus_data
    from tltcheck.harness.runner import read_results
    from tltcheck.system_format import parse_system

    loaders = {
        "system": lambda d: parse_system(d, "bad.json"),
        "scenario": lambda d: load_scenario_data(d, "bad.toml", base_dir=tmp_path),
        "corpus": lambda d: load_corpus_data(d, "bad.toml", CORPUS / "compare"),
        "campaign": lambda d: CampaignConfig.from_dict(d, "bad.toml"),
        "adaptive": lambda d: load_adaptive_data(d, "bad.toml", CORPUS / "adaptive"),
        "witness": lambda d: replay_witness(d),
    }
    try:
        if kind == "record":
            p = tmp_path / "results.jsonl"
            p.write_text(json.dumps(data) + "\n" + json.dumps({"index": 99, "status": "ok"}) + "\n")
            read_results(p)
        else:
            loaders[kind](data)
    except TltcheckError:
        return True
    return False


BAD_RECORDS = [{"status": "ok"}, {"index": -1, "status": "ok"}, {"index": "3", "status": "ok"},
               {"index": True, "status": "ok"}, [1, 2], "ok"]


def test_the_schema_and_the_loader_reject_the_same_bad_files(tmp_path):
    cases = [(k, d) for k, ds in BAD.items() for d in ds] + [("witness", d) for d in _bad_witnesses(_witness())]
    assert len(cases) > 60
    for i, (kind, data) in enumerate(cases):
        schema_says = list(validator(kind).iter_errors(data))
        assert schema_says, f"{kind} case {i}: the schema accepts {json.dumps(data)[:300]}"
        assert _rejected_by_loader(kind, data, tmp_path), f"{kind} case {i}: the loader accepts it"


def test_records_the_store_refuses_the_schema_refuses(tmp_path):
    # the results store's reader checks only what it needs (an index); the schema says the same of these
    for data in BAD_RECORDS:
        assert list(validator("record").iter_errors(data)), data
        assert _rejected_by_loader("record", data, tmp_path), data


def test_the_good_files_pass_both(tmp_path):
    # the other direction on the same originals: neither side refuses them
    for kind, data in [("system", SYSTEM), ("scenario", SCENARIO), ("corpus", CORPUS_DOC), ("campaign", CAMPAIGN),
                       ("adaptive", ADAPTIVE), ("witness", _witness())]:
        assert not list(validator(kind).iter_errors(data)), kind
        assert not _rejected_by_loader(kind, data, tmp_path), kind
