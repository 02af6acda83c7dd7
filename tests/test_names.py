"""Names for states and inputs in system files, on the command line and in outputs;
system files refuse unknown fields and repeated (state, input) entries."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from conftest import examples
from tltcheck.cli import main
from tltcheck.errors import InvalidArgument, SystemFormatError
from tltcheck.system import CTS, load_system

NAMED = {"format": "tltcheck.cts/1", "name": "rooms",
         "states": ["hall", "kitchen", "garden", "cellar"], "inputs": ["stay", "go"],
         "ap": ["home", "out"], "labels": {"home": ["hall", "kitchen"], "out": ["garden"]},
         "transitions": [["hall", "go", ["kitchen", "garden"]], ["hall", "stay", ["hall"]],
                         ["kitchen", "go", ["garden"]], ["garden", "stay", ["garden"]], ["cellar", "go", ["cellar"]]],
         "initial": ["hall"]}


def _indexed(d: dict) -> dict:
    """The same record written with indices only (the reference the named one must equal)."""
    s = {n: i for i, n in enumerate(d["states"])}
    u = {n: i for i, n in enumerate(d["inputs"])}
    out = dict(d, states=len(d["states"]), inputs=len(d["inputs"]))
    out["labels"] = {a: [s[x] for x in xs] for a, xs in d["labels"].items()}
    out["transitions"] = [[s[x], u[i], [s[y] for y in ys]] for x, i, ys in d["transitions"]]
    out["initial"] = [s[x] for x in d["initial"]]
    return out


def _same(a: CTS, b: CTS) -> bool:
    return (a.same_transitions(b) and np.array_equal(a.labels, b.labels) and a.ap == b.ap
            and np.array_equal(a.initial, b.initial))


def test_names_in_labels_transitions_and_initial():
    s = CTS.from_dict(NAMED)
    ref = CTS.from_dict(_indexed(NAMED))
    assert _same(s, ref)
    assert s.state_names == ("hall", "kitchen", "garden", "cellar") and ref.state_names is None
    assert s.post(s.state_index("hall"), s.input_index("go")).tolist() == [1, 2]
    assert s.label_of(s.state_index("kitchen")) == {"home"}
    assert s.name_record(0, 1) == {"state_name": "hall", "input_name": "go"}
    assert ref.name_record(0, 1) == {}


@st.composite
def named_records(draw):
    n = draw(st.integers(1, 6))
    m = draw(st.integers(1, 3))
    states = [f"s{i}_{draw(st.sampled_from('abc'))}" for i in range(n)]
    inputs = [f"u{i}" for i in range(m)]
    pairs = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, m - 1)), unique=True, max_size=n * m))
    # each reference is written either as a name or as an index: both mean the same state
    def ref(names, i):
        return names[i] if draw(st.booleans()) else i
    trans = [[ref(states, x), ref(inputs, u), [ref(states, y) for y in draw(st.lists(st.integers(0, n - 1), max_size=3))]]
             for x, u in pairs]
    labels = {"a": [ref(states, x) for x in draw(st.lists(st.integers(0, n - 1), max_size=n))]}
    initial = [ref(states, x) for x in draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=n))]
    return {"format": "tltcheck.cts/1", "states": states, "inputs": inputs, "ap": ["a"], "labels": labels,
            "transitions": trans, "initial": initial}


@given(named_records())
@settings(max_examples=examples(60))
def test_a_name_means_the_same_as_its_index(rec):
    s = CTS.from_dict(rec)
    # reference: rewrite every name as its index, with nothing else changed
    si = {n: i for i, n in enumerate(rec["states"])}
    ui = {n: i for i, n in enumerate(rec["inputs"])}
    def idx(table, v):
        return table[v] if isinstance(v, str) else v
    plain = dict(rec, states=len(rec["states"]), inputs=len(rec["inputs"]),
                 transitions=[[idx(si, x), idx(ui, u), [idx(si, y) for y in ys]] for x, u, ys in rec["transitions"]],
                 labels={"a": [idx(si, x) for x in rec["labels"]["a"]]},
                 initial=[idx(si, x) for x in rec["initial"]])
    assert _same(s, CTS.from_dict(plain))


@pytest.mark.parametrize("change, field, message", [
    (lambda d: d.update(intial=[0]), "intial", "unknown field"),
    (lambda d: d.update(transitions=d["transitions"] + [["hall", "go", ["cellar"]]]), "transitions[5]",
     "second entry for state 'hall' and input 'go' (the first is transitions[0])"),
    (lambda d: d["transitions"].append(["attic", "go", []]), "transitions[5][0]", "unknown state name 'attic'"),
    (lambda d: d["transitions"].append(["cellar", "fly", []]), "transitions[5][1]", "unknown input name 'fly'"),
    (lambda d: d["labels"].update(out=["moon"]), "labels.out[0]", "unknown state name 'moon'"),
    (lambda d: d.update(initial=["nowhere"]), "initial[0]", "unknown state name 'nowhere'"),
    (lambda d: d.update(states=4), "labels.home[0]", "'hall' is a name, but 'states' is a count"),
    (lambda d: d.update(inputs=2), "transitions[0][1]", "'go' is a name, but 'inputs' is a count"),
])
def test_bad_fields_are_one_line_errors_naming_file_and_field(tmp_path, change, field, message):
    d = json.loads(json.dumps(NAMED))
    change(d)
    p = tmp_path / "rooms.json"
    p.write_text(json.dumps(d))
    with pytest.raises(SystemFormatError) as exc:
        load_system(p)
    text = str(exc.value)
    assert "\n" not in text and text.startswith(f"{p}: field {field!r}: ") and message in text, text


def test_duplicate_pair_with_indices_is_refused_too():
    d = {"format": "tltcheck.cts/1", "states": 2, "inputs": 1, "transitions": [[0, 0, [1]], [0, 0, [0]]]}
    with pytest.raises(SystemFormatError, match=r"field 'transitions\[1\]': second entry for state 0 and input 0"):
        CTS.from_dict(d)


def test_state_index_and_errors():
    s = CTS.from_dict(NAMED)
    assert s.state_index("2") == 2 and s.state_index(3) == 3
    with pytest.raises(InvalidArgument, match="no state 'attic'"):
        s.state_index("attic")
    with pytest.raises(InvalidArgument, match="out of range"):
        s.state_index(9)
    plain = CTS.from_dict(_indexed(NAMED))
    with pytest.raises(InvalidArgument, match="have no names"):
        plain.state_index("hall")


def test_repr_is_short_and_svg_falls_back_without_graphviz(monkeypatch):
    s = CTS.from_dict(NAMED)
    assert repr(s) == "CTS('rooms': 4 states, 2 inputs, 6 transitions, ap=['home', 'out'], 1 initial)"
    big = CTS.from_edges(10**5, 1, np.arange(10**5), np.zeros(10**5, int), np.arange(10**5))
    assert len(repr(big)) < 120 and big._repr_svg_() is None
    import tltcheck.drawing as D

    monkeypatch.setattr(D.shutil, "which", lambda exe: None)
    svg = s._repr_svg_()
    assert svg.startswith("<svg") and "hall" in svg and "go" in svg and "without Graphviz" in svg
    import xml.etree.ElementTree as ET

    from tltcheck.tlt.tree import build_tree

    tree_svg = build_tree(s, "(home U out) & F G out")._repr_svg_()
    for text in (svg, tree_svg):  # well-formed SVG: one element per node and per edge
        root = ET.fromstring(text)
        assert root.tag.endswith("svg")
    assert tree_svg.count("<ellipse") == 11 and "home U out" in tree_svg  # 7 distinct set nodes + 4 operators
    assert len(repr(build_tree(s, "home U out"))) < 80
    dot = s.to_dot()
    assert '"hall\\n{home}"' in dot and 'label="go"' in dot


def test_svg_uses_graphviz_when_installed():
    import shutil

    if shutil.which("dot") is None:
        pytest.skip("Graphviz's dot is not installed")
    svg = CTS.from_dict(NAMED)._repr_svg_()
    assert svg.startswith("<svg") and "without Graphviz" not in svg and "hall" in svg


def _write(tmp_path, d) -> str:
    p = tmp_path / "rooms.json"
    p.write_text(json.dumps(d))
    return str(p)


def test_cli_accepts_and_prints_names(tmp_path, capsys):
    path = _write(tmp_path, NAMED)
    assert main(["control", path, "--formula", "F out", "--state", "hall"]) == 0
    out = capsys.readouterr().out
    assert "state hall" in out and "go" in out
    assert main(["control", path, "--formula", "F out", "-x", "hall", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["state"] == 0 and rec["state_name"] == "hall" and "go" in rec["control_set_names"]
    assert main(["solve", path, "--formula", "F out"]) == 0
    out = capsys.readouterr()
    assert "hall" in out.out and "garden" in out.out
    assert "1 of 4 states have no admissible input" not in out.err  # cellar loops: no deadlock
    assert main(["control", path, "--formula", "F out", "--state", "attic"]) == 2
    assert "no state 'attic'" in capsys.readouterr().err


def test_deadlock_warning_on_stderr(tmp_path, capsys):
    d = json.loads(json.dumps(NAMED))
    d["transitions"] = [t for t in d["transitions"] if t[0] != "cellar"]
    path = _write(tmp_path, d)
    assert main(["solve", path, "--formula", "F out"]) == 0
    err = capsys.readouterr().err
    assert "warning: rooms: 1 of 4 states have no admissible input (deadlocks: cellar)" in err
    assert err.count("\n") == 1


def test_witness_steps_carry_names(tmp_path, capsys):
    path = _write(tmp_path, NAMED)
    # the set variant lets the hall "stay" forever (the hall is in R(home, out)): a lasso
    assert main(["check", path, "--formula", "home U out", "--json", "--out", str(tmp_path / "w")]) == 1
    rec = json.loads(capsys.readouterr().out)
    assert [v["initial"] for v in rec["violations"]] == [0]
    steps = rec["violations"][0]["prefix"] + rec["violations"][0]["cycle"]
    assert steps and all(s["state_name"] == NAMED["states"][s["state"]] for s in steps)
    assert all(s["input_name"] == NAMED["inputs"][s["input"]] for s in steps)
    w = json.loads((tmp_path / "w" / "witness-hall.json").read_text())
    assert w["cycle"][0]["state_name"] == "hall"
    assert main(["replay", str(tmp_path / "w" / "witness-hall.json")]) == 0  # names do not disturb the replay
    assert "lasso witness from state hall (0) replays" in capsys.readouterr().out
    assert main(["check", path, "--formula", "home U out"]) == 1
    out = capsys.readouterr().out
    assert "violation from hall: lasso: (hall)^w" in out and "root       3 of 4 states: hall kitchen garden" in out
