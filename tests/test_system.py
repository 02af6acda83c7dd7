"""The explicit system format: every malformed input names file and field, exit code 2."""

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given

from tltcheck.cli import main
from tltcheck.errors import SystemFormatError, TltcheckError
from tltcheck.system import CTS, load_system

from brute import post_sets, systems

GOOD = {"format": "tltcheck.cts/1", "name": "example", "states": 5, "inputs": 2,
        "ap": ["a", "b"], "labels": {"a": [0, 2], "b": [4]},
        "transitions": [[0, 0, [1, 2]], [0, 1, [3]]], "initial": [0]}


def variant(**changes):
    d = json.loads(json.dumps(GOOD))
    for k, v in changes.items():
        if v is KeyError:
            del d[k]
        else:
            d[k] = v
    return d


BAD = {
    "label not in ap": (variant(labels={"a": [0], "c": [1]}), "labels.c", "not declared"),
    "state out of range in labels": (variant(labels={"a": [7]}), "labels.a[0]", "out of range"),
    "state out of range in transitions": (variant(transitions=[[0, 0, [9]]]), "transitions[0][2][0]", "out of range"),
    "input out of range": (variant(transitions=[[0, 5, [1]]]), "transitions[0][1]", "out of range"),
    "negative id": (variant(transitions=[[-1, 0, [1]]]), "transitions[0][0]", "non-negative"),
    "non-integer id": (variant(initial=[0.5]), "initial[0]", "integer"),
    "boolean id": (variant(labels={"a": [True]}), "labels.a[0]", "integer"),
    "duplicate proposition": (variant(ap=["a", "b", "a"]), "ap[2]", "duplicate"),
    "missing field": (variant(transitions=KeyError), "transitions", "missing"),
    "missing states": (variant(states=KeyError), "states", "missing"),
    "wrong format tag": (variant(format="tltcheck.cts/9"), "format", "unsupported format"),
    "missing format tag": (variant(format=KeyError), "format", "missing"),
    "malformed transition": (variant(transitions=[[0, 0, 1]]), "transitions[0]", "must be"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_malformed_file_names_file_and_field(tmp_path, case, capsys):
    data, field, words = BAD[case]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(SystemFormatError) as info:
        load_system(path)
    msg = str(info.value)
    assert str(path) in msg and repr(field) in msg and words in msg
    assert main(["solve", str(path), "--formula", "F a"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]


def test_not_json(tmp_path, capsys):
    path = tmp_path / "broken.json"
    path.write_text('{"format": "tltcheck.cts/1", "states": 2,,}')
    with pytest.raises(SystemFormatError, match=r"broken.json: not valid JSON: .* line 1, column 42"):
        load_system(path)
    assert main(["tlt", str(path), "--formula", "a"]) == 2
    assert "not valid JSON" in capsys.readouterr().err


def test_console_script_exit_code(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(BAD["label not in ap"][0]))
    proc = subprocess.run([sys.executable, "-m", "tltcheck.cli", "solve", str(path), "-f", "F a"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stdout == "" and "labels.c" in proc.stderr


def test_bad_formula_exit_code(tmp_path, capsys):
    path = tmp_path / "ok.json"
    path.write_text(json.dumps(GOOD))
    assert main(["solve", str(path), "--formula", "a U (b"]) == 2
    assert "column" in capsys.readouterr().err
    assert main(["control", str(path), "--formula", "F zz", "--state", "0"]) == 2
    assert "'zz'" in capsys.readouterr().err


def test_good_file_roundtrip(tmp_path):
    path = tmp_path / "ok.json"
    path.write_text(json.dumps(GOOD))
    s = load_system(path)
    assert (s.n_states, s.n_inputs, s.ap, s.initial.tolist()) == (5, 2, ("a", "b"), [0])
    assert s.post(0, 0).tolist() == [1, 2] and s.post(1, 0).tolist() == []
    # states 1..4 have no admissible input: deadlocks are allowed and reported
    assert s.deadlocks().tolist() == [1, 2, 3, 4]
    assert s.summary()["deadlocks"] == 4
    s.save(tmp_path / "again.json")
    t = load_system(tmp_path / "again.json")
    assert t.to_dict() == s.to_dict()


def test_names_for_states_and_inputs():
    s = CTS.from_dict(variant(states=["s0", "s1", "s2", "s3", "s4"], inputs=["left", "right"]))
    assert s.state_name(3) == "s3" and s.input_name(1) == "right"
    with pytest.raises(SystemFormatError, match="duplicate name"):
        CTS.from_dict(variant(inputs=["l", "l"]))


def test_errors_share_one_root():
    assert issubclass(SystemFormatError, TltcheckError) and issubclass(SystemFormatError, ValueError)


@given(systems())
def test_networkx_roundtrip(s):
    g = s.to_networkx()
    t = CTS.from_networkx(g)
    assert post_sets(t) == post_sets(s)
    assert t.labels.tolist() == s.labels.tolist() and t.ap == s.ap
    assert sum(1 for _ in g.edges) == s.n_transitions
    assert (t.state_names, t.input_names) == (s.state_names, s.input_names)  # the names survive too


@given(systems())
def test_json_roundtrip(s):
    t = CTS.from_dict(json.loads(json.dumps(s.to_dict())))
    assert post_sets(t) == post_sets(s) and t.labels.tolist() == s.labels.tolist()


def test_from_csr_validates():
    with pytest.raises(ValueError):
        CTS.from_csr(2, 1, np.array([0, 2, 2]), np.array([1, 1]))
    s = CTS.from_csr(2, 1, np.array([0, 2, 2]), np.array([0, 1]))
    assert s.post(0, 0).tolist() == [0, 1]


def test_absurd_sizes_are_refused_before_allocating(tmp_path):
    path = tmp_path / "huge.json"
    path.write_text(json.dumps(variant(states=10**12, transitions=[])))
    with pytest.raises(SystemFormatError, match=r"field 'states'.*more than tltcheck handles"):
        load_system(path)


@given(systems())
def test_reverse_lists_every_predecessor_pair_in_order(s):
    """The reverse CSR against the definition: every pair with successor y, increasing."""
    P = post_sets(s)
    want = [[x * s.n_inputs + u for x in range(s.n_states) for u in range(s.n_inputs) if y in P[x][u]]
            for y in range(s.n_states)]
    rindptr, rpair = s.reverse
    assert [rpair[rindptr[y]:rindptr[y + 1]].tolist() for y in range(s.n_states)] == want
