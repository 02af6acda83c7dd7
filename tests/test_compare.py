"""The differential comparison: verdicts, independently refuted over-claims, resumable runs, the command."""

import json

import pytest
from hypothesis import given, settings

from conftest import examples

from tltcheck.cli import main
from tltcheck.harness.compare import CompareJob, compare_pair, refute_winning, run_compare
from tltcheck.harness.corpus import load_corpus_data
from tltcheck.errors import ScenarioError
from tltcheck.exact.game import solve_game
from tltcheck.harness.strategies import formulas, systems
from tltcheck.system import CTS



def fork():
    """0 -u0-> 1 (b), 0 -u1-> 2 (!b); 1 and 2 loop. ``X b & X !b`` is unsatisfiable,
    but each conjunct's Pre holds 0 through a different input."""
    return CTS.from_edges(3, 2, [0, 0, 1, 2], [0, 1, 0, 0], [1, 2, 1, 2], {"b": [1]})


def test_conjunction_of_next_over_claims_and_the_claim_is_refuted():
    rec = compare_pair(fork(), "X b & X !b", until=["set"], selection=["any"])
    assert rec["tree"]["root"] == [0] and rec["exact"]["winning"] == []
    assert rec["runs"][0]["verdict"] == "over-claims"
    oc = rec["over_claim"]
    assert oc["state"] == 0 and oc["states"] == [0]
    assert oc["refutation"] == {"game_says_losing": True, "refuted": True, "graph_states": 3, "deadlocks_reached": 0}
    # the TLT controller's own run from 0 shows the failure too
    assert oc["closed_loop"]["initial"] == 0 and oc["closed_loop"]["kind"] in ("lasso", "stuck")


def test_refutation_fails_where_the_controller_can_win():
    s = fork()
    g = solve_game(s, "G !b", keep_arena=True)  # 0 loses G !b?  no: input 1 keeps !b forever
    assert g.winning.tolist() == [True, False, True]
    assert refute_winning(s, "G !b", 0, g)["refuted"] is False
    # a losing verdict of another formula is not accepted as a refutation of this one:
    # 0 loses "G b" (its own label is !b) but wins "F b"
    g2 = solve_game(s, "G b", keep_arena=True)
    assert not g2.winning[0]
    r = refute_winning(s, "F b", 0, g2)
    assert r["refuted"] is False and "satisfies" in r["reason"]


def test_deadlocks_lose_and_are_refuted():
    s = CTS.from_edges(2, 1, [1], [0], [1], {"a": [0]})  # state 0 has no input
    rec = compare_pair(s, "a | G !a", until=["set"], selection=["any"])
    assert rec["exact"]["winning"] == [1] and 0 not in rec["tree"]["root"]
    g = solve_game(s, "F a", keep_arena=True)
    r = refute_winning(s, "F a", 0, g)
    assert r["refuted"] and r["deadlocks_reached"] == 1


def test_layered_until_forces_the_progress_the_set_variant_does_not():
    # 0 -u0-> 0 (loop), 0 -u1-> 1 (a): with 'any' the set variant may loop at 0 forever
    s = CTS.from_edges(2, 2, [0, 0, 1], [0, 1, 0], [0, 1, 1], {"a": [1]})
    rec = compare_pair(s, "F a", until=["set", "layered"], selection=["any"])
    v = {r["until"]: r for r in rec["runs"]}
    assert v["set"]["verdict"] == "stuck" and v["set"]["witness"]["kind"] == "lasso"
    assert v["layered"]["verdict"] == "sound" and v["layered"]["certified"] == [0, 1]


@settings(max_examples=examples(40), deadline=None)
@given(systems(max_states=5, max_inputs=3, ap=("a", "b")), formulas(ap=("a", "b"), max_size=8))
def test_records_are_consistent_on_random_cases(system, formula):
    rec = compare_pair(system, formula, until=["set", "layered"], selection=["any", "time-optimal"])
    W, root = set(rec["exact"]["winning"]), set(rec["tree"]["root"])
    json.dumps(rec)  # JSON-ready
    assert rec["exact"]["n"] == len(W) and rec["tree"]["n"] == len(root)
    over = root - W
    assert (rec["over_claim"] is None) == (not over)
    if over:
        assert set(rec["over_claim"]["states"]) == over
        ref = rec["over_claim"]["refutation"]
        assert ref["game_says_losing"] and ref["refuted"], ref
    for run in rec["runs"]:
        cert = set(run["certified"])
        assert cert <= root & W, run  # docs/semantics.md §6 invariants
        assert run["verdict"] == ("over-claims" if over else "stuck" if root - cert else "sound")


CORPUS = {"format": "tltcheck.corpus/1", "name": "tiny",
          "compare": {"workers": 2, "time_limit": 30, "until": ["set", "layered"], "selection": ["any"]},
          "formulas": {"families": ["sb"], "per_family": 6},
          "systems": [{"kind": "grid", "name": "g", "width": 3, "height": 2, "drift": True,
                       "regions": {"goal": [[2, 1]], "wall": [[1, 0]], "dock": [[0, 0]]}},
                      {"kind": "random", "name": "r", "seeds": [3], "knobs": {"max_states": 4, "ap": ["a", "b", "c"]}}]}


def test_run_resumes_without_duplicates_and_refuses_another_corpus(tmp_path):
    corpus = load_corpus_data(CORPUS, str(tmp_path / "tiny.toml"))
    n = len(corpus.pairs())
    first = run_compare(corpus, output=tmp_path, progress=False, max_new=3)
    assert first["done"] == 3
    second = run_compare(load_corpus_data(CORPUS, str(tmp_path / "tiny.toml")), output=tmp_path, progress=False)
    assert second["done"] == n and second["statuses"] == {"ok": n}
    lines = (tmp_path / "compare" / "tiny" / "results.jsonl").read_text().splitlines()
    idx = [json.loads(x)["index"] for x in lines]
    assert sorted(idx) == list(range(n))
    # the same pairs in one process give the same sets as in the workers
    rec = json.loads(lines[0])
    job = CompareJob(corpus, tmp_path)
    again = job.evaluate_case(rec["index"], job.case_payload(rec["index"]))
    assert again["exact"]["winning"] == rec["exact"]["winning"] and again["tree"]["root"] == rec["tree"]["root"]
    other = dict(CORPUS, compare=dict(CORPUS["compare"], selection=["time-optimal"]))
    with pytest.raises(ScenarioError, match="another configuration or version"):
        run_compare(load_corpus_data(other, str(tmp_path / "tiny.toml")), output=tmp_path, progress=False)


def test_compare_command_writes_results_and_report(tmp_path, capsys):
    jpath = tmp_path / "tiny.json"
    jpath.write_text(json.dumps(CORPUS))
    code = main(["compare", str(jpath), "--out", str(tmp_path), "--workers", "1", "--no-progress"])
    assert code == 0
    d = tmp_path / "compare" / "tiny"
    assert (d / "results.jsonl").exists() and (d / "report.html").exists() and (d / "report.json").exists()
    rep = json.loads((d / "report.json").read_text())
    assert rep["pairs_compared"] == len(load_corpus_data(CORPUS, "<t>").pairs())


def test_compare_command_bad_corpus_is_one_line_and_exit_2(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text('format = "tltcheck.corpus/1"\n[[systems]]\nkind = "grid"\nwidth = 0\n')
    assert main(["compare", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{p}: field 'systems[0].width'" in err[0]
