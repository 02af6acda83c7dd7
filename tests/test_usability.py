"""Issue 24, usable beyond the toy: ``check`` prints a summary that scales (counts, violations
by kind, the first few violations by name or cell centre), ``--out`` writes at most
``--max-witnesses`` files named by state."""

from __future__ import annotations

import json

import pytest

from tltcheck.cli import main

#: a 8 x 8 reach-avoid grid whose paper tree (until=set) over-claims 36 of its 40 root cells
SCENARIO = """format = "tltcheck.scenario/1"
name = "usability_demo"
[model]
name = "single_integrator"
params = { dim = 2, tau = 1.0 }
[states]
lower = [0, 0]
upper = [8, 8]
eta = 1
[inputs]
lower = [-2, -2]
upper = [2, 2]
eta = 0.5
[disturbance]
lower = [-0.1, -0.1]
upper = [0.1, 0.1]
[regions.goal]
boxes = [[6, 8, 6, 8]]
[regions.wall]
boxes = [[3, 5, 0, 5]]
[specification]
formula = "!wall U goal"
initial = [[0.5, 0.5]]
"""


@pytest.fixture
def scenario(tmp_path, monkeypatch):
    monkeypatch.setenv("TLTCHECK_CACHE_DIR", str(tmp_path / "cache"))
    p = tmp_path / "sc.toml"
    p.write_text(SCENARIO)
    return str(p)


def _run(capsys, argv) -> tuple[int, list[str]]:
    code = main([str(a) for a in argv])
    return code, capsys.readouterr().out.splitlines()


def test_check_summarises_a_grid_by_counts_kinds_and_cell_centres(scenario, capsys):
    code, rec = main(["check", scenario, "--json"]), json.loads(capsys.readouterr().out)
    assert code == 1
    n_viol = len(rec["violations"])
    assert n_viol > 10  # the summary below must cut
    code, lines = _run(capsys, ["check", scenario])
    assert code == 1
    text = "\n".join(lines)
    assert f"root       {len(rec['root'])} of 65 states (--all lists them)" in text
    assert "certified  4 of 65 states: (6.5,6.5) (6.5,7.5) (7.5,6.5) (7.5,7.5)" in text
    lasso = sum(v["kind"] == "lasso" for v in rec["violations"])
    assert (f"violations: {n_viol} of the {len(rec['root'])} root states are not certified "
            f"({lasso} lasso, {n_viol - lasso} stuck)") in text
    shown = [ln for ln in lines if ln.startswith("violation from ")]
    assert len(shown) == 5 and shown[0].startswith("violation from (0.5,0.5): lasso: ")
    assert f"... and {n_viol - 5} more violations" in text
    # --max-violations and --all show more; --all lists every state
    assert sum(ln.startswith("violation from ") for ln in _run(capsys, ["check", scenario, "--max-violations", 2])[1]) == 2
    code, lines = _run(capsys, ["check", scenario, "--all"])
    assert sum(ln.startswith("violation from ") for ln in lines) == n_viol
    assert not any("more violations" in ln or "--all lists" in ln for ln in lines)
    root_line = next(ln for ln in lines if ln.startswith("root "))
    assert root_line.count("(") == len(rec["root"])


def test_check_json_keeps_its_content(scenario, capsys):
    main(["check", scenario, "--json", "--max-violations", "1"])
    rec = json.loads(capsys.readouterr().out)
    assert set(rec) == {"scenario", "formula_as_given", "formula", "controller", "root", "certified", "exact",
                        "violations", "stats"}
    assert len(rec["violations"]) == len(set(rec["root"]) - set(rec["certified"]))  # every one, not the first


def test_lane_change_prints_at_most_30_lines(capsys):
    code, lines = _run(capsys, ["check", "lane_change"])
    assert code == 1 and len(lines) <= 30
    assert max(len(ln) for ln in lines) < 300  # no line of index ranges
    assert any(ln.startswith("violation from (0.5,-4.5): lasso") for ln in lines)


def test_a_small_named_system_lists_its_states(capsys):
    code, lines = _run(capsys, ["check", "rooms", "-f", "home U out"])
    assert code == 1
    assert "root       3 of 4 states: hall kitchen garden" in lines
    assert "violations: 1 of the 3 root states is not certified (1 lasso, 0 stuck)" in lines


@pytest.mark.parametrize("option", ["--max-violations", "--max-witnesses"])
@pytest.mark.parametrize("value, message", [("-1", "must be at least 0, got -1"), ("x", "expected a whole number")])
def test_counts_are_checked(option, value, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["check", "rooms", "-f", "home U out", option, value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {option}: {message}" in err and err.count("\n") == 1


def test_witness_dir_writes_at_most_max_witnesses_files_named_by_cell(scenario, tmp_path, capsys):
    d = tmp_path / "w"
    code, lines = _run(capsys, ["check", scenario, "--out", d, "--max-witnesses", 3])
    assert code == 1
    files = sorted(p.name for p in d.glob("witness-*.json"))
    assert files == ["witness-cell-0.5_0.5.json", "witness-cell-0.5_1.5.json", "witness-cell-0.5_2.5.json"]
    assert len(list(d.iterdir())) == 4  # and the one system file they refer to
    assert any(ln.startswith("witnesses: 3 files in ") and "--max-witnesses 3 of" in ln for ln in lines)
    assert main(["replay", *(str(d / f) for f in files)]) == 0
    out = capsys.readouterr().out
    assert out.count("replays and violates the formula") == 3
    # the default is 10 files; 0 writes every one
    d2 = tmp_path / "w2"
    main(["check", scenario, "--out", str(d2)])
    capsys.readouterr()
    assert len(list(d2.glob("witness-*.json"))) == 10
    d3 = tmp_path / "w3"
    main(["check", scenario, "--out", str(d3), "--max-witnesses", "0", "--json"])
    rec = json.loads(capsys.readouterr().out)
    assert len(list(d3.glob("witness-*.json"))) == len(rec["violations"]) == sum("witness" in v for v in rec["violations"])


def test_witness_files_are_named_by_state_name(tmp_path, capsys):
    d = tmp_path / "w"
    assert main(["check", "rooms", "-f", "home U out", "--out", str(d)]) == 1
    assert [p.name for p in d.iterdir()] == ["witness-hall.json"]
    assert "-> " + str(d / "witness-hall.json") in capsys.readouterr().out


def test_witness_filenames_keep_unsafe_and_clashing_names_apart():
    from tltcheck.commands.check import witness_filenames
    from tltcheck.system import CTS

    s = CTS.from_dict({"format": "tltcheck.cts/1", "states": ["a b", "A", "a", "../x", ".hidden"],
                       "inputs": ["u"], "transitions": [[x, "u", [x]] for x in ["a b", "A", "a", "../x", ".hidden"]]})
    names = witness_filenames(s, None, [0, 1, 2, 3, 4])
    assert names == {0: "witness-0-a_b.json", 1: "witness-A.json", 2: "witness-2-a.json",
                     3: "witness-3-.._x.json", 4: "witness-4-.hidden.json"}
    assert len(set(names.values())) == 5 and not any("/" in n for n in names.values())
    unnamed = CTS.from_dict({"format": "tltcheck.cts/1", "states": 2, "inputs": 1,
                             "transitions": [[0, 0, [1]], [1, 0, [1]]]})
    assert witness_filenames(unnamed, None, [1]) == {1: "witness-1.json"}


# ------------------------------------------------------------------ simulate: task verdicts
def _until_verdict(system, cells, stop):
    """``!wall U goal`` by its definition on the visited cells (the step at which it is decided)."""
    wall, goal = system.label_set("wall_out"), system.label_set("goal_in")
    for k, c in enumerate(cells):
        if goal[c]:
            return "met", k
        if wall[c]:
            return "violated", k
    return ("violated", len(cells) - 1) if stop in ("stuck", "left the working space") else ("open", None)


@pytest.mark.parametrize("selection", ["any", "time-optimal"])
def test_simulate_says_whether_each_task_was_met(scenario, tmp_path, capsys, selection):
    from tltcheck.abstraction.scenario import load_scenario

    out = tmp_path / "sim.json"
    code, lines = _run(capsys, ["simulate", scenario, "--realizations", 4, "--steps", 30, "--selection", selection,
                                "--until", "layered", "--out", out])
    assert code == 0
    data = json.loads(out.read_text())
    system = load_scenario(scenario).abstraction()[0].system
    want = [_until_verdict(system, r["cells"], r["stop"]) for r in data["runs"]]
    assert [(r["task"], r["step"]) for r in data["runs"]] == want
    assert [(v["task"], v["step"]) for v in data["verdicts"]] == want
    totals = {k: sum(w[0] == k for w in want) for k in ("met", "violated", "open")}
    assert data["tasks"] == totals and data["selection"] == selection and data["pick"] == "random"
    assert (f"task met {totals['met']}, violated {totals['violated']}, open {totals['open']} within 30 steps"
            in lines[0])
    assert [ln.split(":")[1].split(";")[0] for ln in lines[1:]] == [
        f" task {t}" + (f" at step {k}" if k is not None else "") for t, k in want]
    if selection == "time-optimal":  # layered and time-optimal: every run from the root reaches the goal
        assert totals["met"] == 4


def test_simulate_stop_when_done_ends_each_run_at_its_verdict(scenario, tmp_path, capsys):
    out = tmp_path / "sim.json"
    main(["simulate", scenario, "--realizations", "3", "--steps", "30", "--selection", "time-optimal",
          "--until", "layered", "--stop-when-done", "--out", str(out)])
    data = json.loads(out.read_text())
    for r in data["runs"]:
        assert r["task"] == "met" and len(r["cells"]) - 1 == r["step"] and r["stop"] == "task met"
    assert data["stops"] == {"task met": 3} and data["stop_when_done"] is True


def test_simulate_old_selection_spelling_warns_and_sets_the_pick(scenario, tmp_path, capsys):
    out = tmp_path / "sim.json"
    assert main(["simulate", scenario, "--steps", "5", "--selection", "last", "--out", str(out), "--json"]) == 0
    cap = capsys.readouterr()
    assert cap.err.count("--selection last is now --pick last") == 1 and cap.err.count("\n") == 1
    rec = json.loads(cap.out)
    assert (rec["selection"], rec["pick"]) == ("any", "last")
    # the new spellings do not warn; a value of neither kind is refused as before
    assert main(["simulate", scenario, "--steps", "5", "--selection", "first", "--pick", "last",
                 "--out", str(out), "--json"]) == 0
    cap = capsys.readouterr()
    assert cap.err == "" and (json.loads(cap.out)["selection"], json.loads(cap.out)["pick"]) == ("first", "last")
    with pytest.raises(SystemExit):
        main(["simulate", scenario, "--selection", "foo", "--out", str(out)])
    assert "--selection: invalid choice: 'foo'" in capsys.readouterr().err
    helptext = " ".join(build_help("simulate").split())
    assert "{any,time-optimal,first,lexicographic}" in helptext and "random,last" not in helptext


def build_help(command: str) -> str:
    from tltcheck.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return sub.choices[command].format_help()


def test_task_verdict_by_definition():
    from tltcheck.abstraction.simulation import Run
    from tltcheck.commands.abstraction import task_verdict
    from tltcheck.logic import parse
    from tltcheck.system import CTS

    s = CTS.from_dict({"format": "tltcheck.cts/1", "states": ["p", "q", "r"], "inputs": ["u"], "ap": ["a", "b"],
                       "labels": {"a": ["p", "q"], "b": ["q"]},
                       "transitions": [["p", "u", ["q"]], ["q", "u", ["r"]], ["r", "u", ["r"]]]})
    f = parse("a U (a & b)", s.ap)
    assert task_verdict(s, f, Run(cells=[0, 1], stop="steps")) == {"task": "met", "step": 1}
    assert task_verdict(s, f, Run(cells=[0, 2], stop="steps")) == {"task": "violated", "step": 1}
    assert task_verdict(s, f, Run(cells=[0, 0], stop="steps")) == {"task": "open", "step": None}
    assert task_verdict(s, f, Run(cells=[0], stop="stuck")) == {"task": "violated", "step": 0}
    assert task_verdict(s, parse("G a", s.ap), Run(cells=[0, 1, 0], stop="steps"))["task"] == "open"


# ------------------------------------------------------------------ did you mean; true/false
def _error_line(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


@pytest.mark.parametrize("argv, hint", [
    (["check", "room", "-f", "home U out"], "did you mean the built-in system 'rooms'?"),
    (["check", "lane_chang"], "did you mean the built-in scenario 'lane_change'?"),
    (["solve", "room", "-f", "true"], "did you mean the built-in system 'rooms'?"),
    (["tlt", "room", "-f", "true"], "did you mean the built-in system 'rooms'?"),
    (["compare", "smal"], "did you mean the built-in corpus 'small'?"),
    (["campaign", "smoek"], "did you mean the built-in campaign 'smoke'?"),
    (["compare", "rooms"], "rooms is a built-in system, not a corpus"),
    (["tlt", "lane_change", "-f", "true"], "lane_change is a built-in scenario, not a system"),
    (["abstract", "room"], "did you mean the built-in system 'rooms'?"),
])
def test_unknown_builtin_names_get_a_hint_saying_what_they_are(argv, hint, capsys):
    assert hint in _error_line(capsys, argv)


def test_a_name_check_takes_is_reported_as_a_system_or_scenario(capsys):
    err = _error_line(capsys, ["check", "room", "-f", "home U out"])
    assert "no such scenario or system file, nor a built-in scenario or system of that name" in err
    assert "systems: either, example" in err and "built-in scenarios: dcdc" in err


def test_unknown_properties_and_models_get_a_hint():
    from tltcheck.abstraction.dynamics import get_model
    from tltcheck.errors import InvalidArgument
    from tltcheck.harness.properties import get_property

    with pytest.raises(InvalidArgument, match=r"unknown property 'root_subset_winnin' \(did you mean 'root_subset_winning'\?\)"):
        get_property("root_subset_winnin")
    with pytest.raises(InvalidArgument, match=r"unknown model 'single_integratr' \(did you mean 'single_integrator'\?\)"):
        get_model("single_integratr")
    with pytest.raises(InvalidArgument, match=r"unknown property 'zzzz'; known"):
        get_property("zzzz")


def test_printed_trees_and_tasks_say_true_and_false(capsys):
    assert main(["solve", "rooms", "-f", "true"]) == 0
    assert capsys.readouterr().out.startswith("tlt true: 4 of 4 states")
    assert main(["tlt", "rooms", "-f", "true U out"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].endswith("U  true U out") and lines[1].endswith("leaf  true")
    assert main(["control", "rooms", "-f", "F out", "-x", "garden"]) == 0
    assert "progressed task: true" in capsys.readouterr().out.splitlines()
    assert main(["control", "rooms", "-f", "G home", "-x", "garden"]) == 0
    assert "progressed task: false" in capsys.readouterr().out.splitlines()
    # records keep Spot's text
    assert main(["solve", "rooms", "-f", "true", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["formula"] == "1"


def test_display_text_changes_only_constants():
    import spot

    from tltcheck.logic import display_text, parse

    for text in ["a1 U b0", "G(x10 -> X x01)", '"1" | "0"', "F(a & X[!]b)"]:
        f = spot.formula(text)
        assert display_text(f) == str(f)  # no constant: unchanged
    f = spot.formula("X(1) & G(a | X 0)")
    shown = display_text(f)
    assert "1" not in shown.replace("true", "") and "0" not in shown
    assert parse(shown.replace("true", "1").replace("false", "0")) == f


# ------------------------------------------------------------------ networkx
def test_networkx_round_trip_keeps_state_and_input_names():
    from tltcheck.system import CTS, load_system

    rooms = load_system("rooms")
    g = rooms.to_networkx()
    assert g.nodes[0]["name"] == "hall" and g.graph["input_names"] == list(rooms.input_names)
    assert all(d["input_name"] == rooms.input_names[d["input"]] for _, _, d in g.edges(data=True))
    back = CTS.from_networkx(g)
    assert back.to_dict() == rooms.to_dict()
    # an unnamed system stays unnamed
    plain = CTS.from_edges(2, 2, [0, 1], [1, 0], [1, 1], {"a": [1]})
    assert "name" not in plain.to_networkx().nodes[0]
    again = CTS.from_networkx(plain.to_networkx())
    assert again.state_names is None and again.input_names is None and again.to_dict() == plain.to_dict()


def test_networkx_string_inputs_become_input_names():
    import networkx as nx

    from tltcheck.system import CTS

    g = nx.MultiDiGraph()
    g.add_node("home", labels=["h"])
    g.add_node("out", labels=[])
    g.add_edge("home", "out", input="go")
    g.add_edge("home", "home", input="stay")
    g.add_edge("out", "out", input="stay")
    s = CTS.from_networkx(g)
    assert s.state_names == ("home", "out") and s.input_names == ("go", "stay")
    assert s.post(0, 0).tolist() == [1] and s.post(0, 1).tolist() == [0] and s.post(1, 1).tolist() == [1]
    # input_names fixes the order
    g.graph["input_names"] = ["stay", "go"]
    t = CTS.from_networkx(g)
    assert t.input_names == ("stay", "go") and t.post(0, 1).tolist() == [1]


@pytest.mark.parametrize("edit, message", [
    (lambda g: g.add_edge("a", "b"), "edge 'a' -> 'b' has no 'input' attribute"),
    (lambda g: g.add_edge("a", "b", input=1.5), "edge 'a' -> 'b': 'input' must be an input index"),
    (lambda g: g.add_edge("a", "b", input=-1), "edge 'a' -> 'b': 'input' must be an input index"),
    (lambda g: g.add_edge("a", "b", input=True), "edge 'a' -> 'b': 'input' must be an input index"),
    (lambda g: g.add_edge("b", "a", input=0), "edge 'b' -> 'a': inputs are given both as names and as indices"),
    (lambda g: g.graph.update(input_names=["stay"]), "edge 'a' -> 'b': input 'go' is not in the graph's input_names"),
    (lambda g: g.nodes["a"].update(labels="h"), "node 'a': attribute 'labels' must be a list"),
    (lambda g: g.nodes["a"].update(name=3), "node 'a': attribute 'name' must be a string"),
    (lambda g: (g.graph.update(ap=["h"]), g.nodes["b"].update(labels=["q"])), "node 'b' has label 'q', not a known"),
])
def test_networkx_errors_name_the_node_or_edge(edit, message):
    import networkx as nx

    from tltcheck.errors import SystemFormatError
    from tltcheck.system import CTS

    g = nx.MultiDiGraph()
    g.add_node("a", labels=["h"])
    g.add_node("b", labels=[])
    g.add_edge("a", "b", input="go")
    g.add_edge("b", "b", input="go")
    edit(g)
    with pytest.raises(SystemFormatError) as exc:
        CTS.from_networkx(g)
    assert message in str(exc.value) and "networkx graph" in str(exc.value)
    assert isinstance(exc.value, ValueError)


# ------------------------------------------------------------------ witnesses refer to a large system
def test_large_systems_are_written_once_and_referred_to_by_hash(scenario, tmp_path, capsys):
    import hashlib

    from tests.test_schemas import validator

    d = tmp_path / "w"
    assert main(["check", scenario, "--out", str(d), "--max-witnesses", "4"]) == 1
    capsys.readouterr()
    (sysfile,) = d.glob("system-*.json")
    witnesses = sorted(d.glob("witness-*.json"))
    assert len(witnesses) == 4
    raw = sysfile.read_bytes()
    for w in witnesses:
        data = json.loads(w.read_text())
        assert data["system"] == {"file": sysfile.name, "sha256": hashlib.sha256(raw).hexdigest()}
        assert w.stat().st_size < 5000 and not list(validator("witness").iter_errors(data))
    assert sysfile.name == f"system-{hashlib.sha256(raw).hexdigest()[:16]}.json"
    assert main(["replay", *map(str, witnesses)]) == 0
    capsys.readouterr()
    # the same run again reuses the directory; another formula is refused
    assert main(["check", scenario, "--out", str(d), "--max-witnesses", "4"]) == 1
    capsys.readouterr()
    assert _error_line(capsys, ["check", scenario, "-f", "F goal", "--out", str(d)]).count(
        "already holds a witness of formula") == 1
    # a changed system file is refused in one line, and so is a missing one
    sysfile.write_bytes(raw.replace(b'"name": "usability_demo"', b'"name": "other"'))
    assert raw != sysfile.read_bytes()
    assert "is not the system the witness was written for" in _error_line(capsys, ["replay", str(witnesses[0])])
    sysfile.unlink()
    assert "field 'system': cannot read" in _error_line(capsys, ["replay", str(witnesses[0])])


def test_small_systems_stay_embedded(tmp_path, capsys):
    d = tmp_path / "w"
    assert main(["check", "rooms", "-f", "home U out", "--out", str(d)]) == 1
    assert [p.name for p in d.iterdir()] == ["witness-hall.json"]
    assert json.loads((d / "witness-hall.json").read_text())["system"]["states"][0] == "hall"


def test_a_system_reference_must_be_read_beside_its_file(tmp_path):
    from tltcheck.errors import WitnessError
    from tltcheck.exact.witness import replay_witness

    base = {"format": "tltcheck.witness/1", "formula": "Fa", "controller": {"kind": "none"}, "kind": "lasso",
            "initial": 0, "prefix": [], "cycle": [{"state": 0, "input": 0}]}
    with pytest.raises(WitnessError, match="read the witness from its file"):
        replay_witness({**base, "system": {"file": "system-x.json", "sha256": "0" * 64}})
    p = tmp_path / "w.json"
    p.write_text(json.dumps({**base, "system": {"file": "../system-x.json", "sha256": "0" * 64}}))
    with pytest.raises(WitnessError, match="must be a file name beside the witness"):
        replay_witness(p)


def test_the_measured_reach_avoid_example_is_the_400_cell_grid():
    from pathlib import Path

    from tltcheck.abstraction.scenario import load_scenario

    sc = load_scenario(Path(__file__).resolve().parents[1] / "examples" / "reach_avoid_400.toml")
    assert sc.grid().n_cells == 400 and sc.formula == "!obstacle U target"
