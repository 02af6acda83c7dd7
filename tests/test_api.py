"""Issue 24, the Python API: names where the system has them, short reprs, rich display in
Jupyter, a docstring on every public method, and the same witnesses as the command line
when asked for them (``witness_starts``)."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import json

import numpy as np
import pytest

import tltcheck
from tltcheck.cli import main
from tltcheck.system import CTS

#: the public classes whose every public method, property and own __init__ has a docstring
SCOPE = {
    "tltcheck": None,  # everything of tltcheck.__all__
    "tltcheck.exact.checker": ["CheckResult"], "tltcheck.exact.game": ["GameResult"],
    "tltcheck.tlt.tree": ["Tree", "Node", "TreeBuilder"], "tltcheck.exact.witness": ["Witness", "ReplayResult"],
    "tltcheck.tlt.controller": ["TreeController", "Decision"],
    "tltcheck.abstraction.store": ["Abstraction"], "tltcheck.abstraction.grid": ["Grid", "InputSet"],
}


def _classes():
    for m, names in SCOPE.items():
        mod = importlib.import_module(m)
        for n in names or mod.__all__:
            obj = getattr(mod, n)
            if inspect.isclass(obj):
                yield f"{m}.{n}", obj


def test_every_public_method_has_a_docstring():
    missing = []
    for qn, cls in _classes():
        assert inspect.getdoc(cls), qn
        for k, v in vars(cls).items():
            if k.startswith("_") and k != "__init__" or k == "__init__" and dataclasses.is_dataclass(cls):
                continue  # a dataclass's generated __init__ is described by its class's attributes
            f = v.fget if isinstance(v, property) else getattr(v, "__func__", v)
            if inspect.isfunction(f) and not (f.__doc__ if k == "__init__" else inspect.getdoc(getattr(cls, k))):
                missing.append(f"{qn}.{k}")
    assert not missing, missing


@pytest.fixture(scope="module")
def rooms():
    s = tltcheck.load_system("rooms")
    ctl = tltcheck.TreeController(s, "home U out")
    return s, ctl, tltcheck.check_closed_loop(s, "home U out", ctl)


def test_sets_by_name_where_the_system_names_its_states(rooms):
    s, ctl, res = rooms
    assert tltcheck.build_tree(s, "home U out").root_states == ["hall", "kitchen", "garden"]
    assert tltcheck.solve_game(s, "home U out").winning_states == ["hall", "kitchen", "garden"]
    assert tltcheck.solve_game(s, "home U out", solver="spot").winning_states == ["hall", "kitchen", "garden"]
    assert res.certified_states == ["kitchen", "garden"]
    assert res.witness_for("hall") is res.witness_for(0) is not None


def test_sets_by_index_where_it_does_not():
    s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 2], {"a": [2]})
    ctl = tltcheck.TreeController(s, "F a")
    assert tltcheck.build_tree(s, "F a").root_states == [0, 1, 2]
    assert tltcheck.solve_game(s, "F a").winning_states == [0, 1, 2]
    assert tltcheck.check_closed_loop(s, "F a", ctl).certified_states == [0, 1, 2]


def test_the_api_reports_the_clis_witnesses_when_given_the_root(rooms, capsys):
    s, ctl, res = rooms
    # by default every uncertified checked state has a witness, outside the root too
    assert sorted(w.initial for w in res.witnesses) == [0, 3] and not ctl.root[3]
    claimed = tltcheck.check_closed_loop(s, "home U out", ctl, witness_starts=ctl.root)
    main(["check", "rooms", "-f", "home U out", "--json"])
    cli = json.loads(capsys.readouterr().out)["violations"]
    assert [w.to_dict()["initial"] for w in claimed.witnesses] == [v["initial"] for v in cli] == [0]


def _objects():
    from tltcheck.abstraction.scenario import load_scenario, resolve_scenario

    s = tltcheck.load_system("rooms")
    ctl = tltcheck.TreeController(s, "home U out")
    res = tltcheck.check_closed_loop(s, "home U out", ctl)
    tree = tltcheck.build_tree(s, "home U out")
    ab, _ = load_scenario(resolve_scenario("lane_change")).abstraction()
    return {"CTS": s, "TreeController": ctl, "CheckResult": res, "Witness": res.witnesses[0],
            "ReplayResult": tltcheck.replay_witness(res.witness_record(0)), "GameResult": tltcheck.solve_game(s, "F out"),
            "Tree": tree, "Node": tree.top, "TreeBuilder": tree.builder, "Decision": ctl.decide(0, ctl.initial_memory(0)),
            "Abstraction": ab, "Grid": ab.grid, "InputSet": ab.inputs, "abstraction CTS": ab.system}


def test_reprs_are_short_lines(tmp_path, monkeypatch):
    monkeypatch.setenv("TLTCHECK_CACHE_DIR", str(tmp_path))
    for name, obj in _objects().items():
        r = repr(obj)
        assert "\n" not in r and len(r) <= 200 and "array(" not in r, (name, r)
        assert " object at 0x" not in r, (name, r)


def test_results_show_themselves_in_jupyter(rooms):
    s, ctl, res = rooms
    html = res._repr_html_()
    assert html.startswith("<table>") and "kitchen garden" in html and "1 lasso, 1 stuck" in html
    game = tltcheck.solve_game(s, "home U out")
    assert "3 of 4 states: hall kitchen garden" in game._repr_html_()
    w = res.witness_for("hall")._repr_html_()
    assert "lasso" in w and "hall (repeated forever)" in w
    # text is escaped, never markup
    odd = CTS.from_dict({"format": "tltcheck.cts/1", "states": ["<b>", "c"], "inputs": ["u"],
                         "transitions": [["<b>", "u", ["c"]], ["c", "u", ["c"]]], "ap": ["a"], "labels": {"a": ["c"]}})
    assert "&lt;b&gt;" in tltcheck.solve_game(odd, "F a")._repr_html_()
