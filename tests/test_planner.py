"""The task planner: each part against its definition, and scenario files."""

import json

import numpy as np
import pytest
import spot
from hypothesis import given, settings, strategies as st

from conftest import examples

from brute import masks, systems
from test_tree import FORMULAS
from tltcheck.tlt.controller import TreeController
from tltcheck.errors import InvalidArgument, ScenarioError
from tltcheck.logic import parse, to_tree_form
from tltcheck.tlt.planner import Event, Exploration, Planner, sensing_masks, strengthen_untils, substitute

AP = ("a", "b", "o")


@given(systems(ap=AP[:2]), st.sampled_from(FORMULAS), st.data())
@settings(max_examples=examples(60))
def test_planner_without_exploration_or_events_is_the_monitor(s, f, data):
    """The planner's monitor part is exactly the tree controller's task update."""
    p = Planner()
    ctl = TreeController(s, f)
    ctl.monitor = p.monitor
    m = p.initial(s, ctl.formula, 0)
    task = ctl.initial_memory(0)
    assert m.task == task
    x = 0
    for _ in range(5):
        y = data.draw(st.integers(0, s.n_states - 1))
        m = p.step(s, m, x, y)
        task = ctl.update(task, x, 0, y)
        assert m.task == task
        x = y


@given(st.sampled_from(FORMULAS), st.sampled_from(["!o", "a | !o", "!a & !o"]))
@settings(max_examples=examples(60))
def test_strengthened_untils_mean_the_same_under_the_invariant(f, s):
    """(f ∧ G s) ≡ (strengthen(f, s) ∧ G s), decided by Spot."""
    g = to_tree_form(f)
    sf = spot.formula(s)
    lhs = spot.formula.And([g, spot.formula.G(sf)])
    rhs = spot.formula.And([strengthen_untils(g, sf), spot.formula.G(sf)])
    assert spot.are_equivalent(lhs, rhs)


def test_substitute_remove_and_replace():
    f = parse("(a U b) & G a & F (a U b)")
    assert substitute(f, parse("a U b"), spot.formula.tt()) == parse("G a & F 1")
    assert substitute(f, parse("G a"), parse("G b")) == parse("(a U b) & G b & F (a U b)")
    assert substitute(f, parse("F b"), parse("G b")) == f  # absent: unchanged


def _sys():
    from tltcheck.system import CTS

    return CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 0], {"a": [1], "b": [2], "o": [2]})


def test_events_fire_once_at_their_step_or_condition():
    s = _sys()
    p = Planner(events=[Event("add", add="F b", at_step=1), Event("cond", replace="F b", by="F a", when="b"),
                        Event("rm", remove="F a", at_step=3)])
    m = p.initial(s, to_tree_form(parse("F a")), 0)
    seen = [m]
    for x, y in [(0, 1), (1, 2), (2, 0), (0, 1), (1, 2)]:
        seen.append(p.step(s, seen[-1], x, y))
    # 0: F a; 1: + F b; 2: a held (F a done), b holds: F b -> F a; 3: F a removed
    assert [m.task for m in seen] == [parse(t) for t in ["F a", "F a & F b", "F a", "1", "1", "1"]]
    assert [sorted(m.fired) for m in seen][-1] == ["add", "cond", "rm"]
    assert seen[-1].step == p.horizon == 4  # the counter saturates: the planner state stays finite


def test_exploration_adds_g_not_and_knows_the_region():
    s = _sys()
    p = Planner(Exploration({"o": np.array([False, True, False])}))
    m = p.initial(s, to_tree_form(parse("F b")), 0)
    assert "o" not in m.known
    m = p.step(s, m, 0, 1)
    assert m.task == p.monitor.canonical(parse("F b & G !o")) and "o" in m.known
    m = p.step(s, m, 1, 2)  # progression reads the label of the state left
    assert m.task == p.monitor.canonical(parse("F b & G !o"))
    assert p.step(s, m, 2, 0).task == spot.formula.ff()  # at state 2, b and o hold together


def test_bad_events_are_refused():
    for kw in ({"add": "F a"}, {"add": "F a", "at_step": 1, "when": "a"}, {"at_step": 1},
               {"add": "F a", "remove": "F a", "at_step": 1}, {"replace": "F a", "at_step": 1},
               {"add": "F a", "at_step": -1}):
        with pytest.raises(InvalidArgument):
            Event("e", **kw)


@given(st.data())
@settings(max_examples=examples(40))
def test_sensing_masks_are_distances_to_the_box(data):
    from tltcheck.abstraction.transitions import Abstraction, Grid, InputSet, Region
    from tltcheck.abstraction.dynamics import get_model

    nx, ny = data.draw(st.integers(1, 6)), data.draw(st.integers(1, 6))
    ab = Abstraction.build(get_model("single_integrator", dim=2), Grid.from_bounds([0, 0], [nx, ny], [1, 1]),
                           InputSet(np.array([[0.0, 0.0]])), measurement_error=0.0)
    x0, x1 = sorted(data.draw(st.floats(0, nx)) for _ in range(2))
    y0, y1 = sorted(data.draw(st.floats(0, ny)) for _ in range(2))
    r = data.draw(st.floats(0, 4))
    got = sensing_masks(ab, {"o": Region.boxes([[x0, x1, y0, y1]])}, r)["o"]
    for c in range(ab.n_cells):
        cx, cy = np.asarray(ab.grid.centers(np.array([c]))).reshape(-1)[:2]
        dx = max(x0 - cx, 0, cx - x1)
        dy = max(y0 - cy, 0, cy - y1)
        assert got[c] == ((dx * dx + dy * dy) ** 0.5 <= r + 1e-12)
    assert not got[ab.outside]


# ------------------------------------------------------------ scenario files
def _write(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD = '''format = "tltcheck.adaptive/1"
scenario = "lane_change_fine"
[exploration]
sensing_range = 15.0
regions = { a3 = {} }
'''


@pytest.mark.parametrize("edit, field", [
    ('format = "tltcheck.adaptive/2"', "format"),
    ('scenario = "nope"', "scenario"),
    ('[exploration]\nsensing_range = -1\nregions = { a3 = {} }', "exploration.sensing_range"),
    ('[exploration]\nsensing_range = 1\nregions = { zz = {} }', "exploration.regions.zz"),
    ('[exploration]\nsensing_range = 1\nregions = { a2 = {} }', "exploration.regions"),
    ('[task]\nformula = "F zz"', "task.formula"),
    ('[controller]\nselection = "best"', "controller.selection"),
    ('[[events]]\nadd = "F a1"', "events[0]"),
    ('[[events]]\nadd = "F (" \nat_step = 1', "events[0].add"),
    ('[run]\nsteps = 0', "run.steps"),
    ('colour = 1', "colour"),
])
def test_bad_adaptive_files_name_file_and_field(tmp_path, edit, field):
    from tltcheck.harness.casestudy import load_adaptive

    base = 'format = "tltcheck.adaptive/1"\nscenario = "lane_change_fine"\n'
    text = base.replace(edit.split(" = ")[0] + " = ", "#") if edit.startswith(("format", "scenario")) else base
    text = (edit + "\n" + text) if edit.startswith(("format", "scenario", "colour")) else text + edit + "\n"
    p = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as exc:
        load_adaptive(p)
    assert str(p) in str(exc.value) and f"field {field!r}" in str(exc.value)


def test_good_file_loads_and_cli_exits_2_on_a_bad_one(tmp_path, capsys):
    from tltcheck.harness.casestudy import load_adaptive
    from tltcheck.cli import main

    spec = load_adaptive(_write(tmp_path, GOOD, "good.toml"))
    assert spec.explored == {"a3": {}} and spec.formula == "a1 U a2"
    assert main(["run", str(_write(tmp_path, GOOD.replace("a3 = {}", "a9 = {}")))]) == 2
    err = capsys.readouterr().err
    assert "exploration.regions.a9" in err and "bad.toml" in err


def test_cli_run_writes_records_and_figures(tmp_path):
    from tltcheck.cli import main

    out = tmp_path / "lc"
    assert main(["run", "lane_change", "--realizations", "2", "--out", str(out)]) == 0
    lines = (out / "runs.jsonl").read_text().splitlines()
    assert len(lines) == 2 and json.loads(lines[1])["realization"] == 1
    summ = json.loads((out / "summary.json").read_text())
    assert summ["all_reached"] and summ["none_visited"] == {"a3": True, "a4": True}
    # every step's controller time, per part, and its worst case against the period (issue 26)
    recs = [json.loads(line) for line in lines]
    for rec in recs:
        t = rec["timings"]
        assert all(len(t[f"{k}_ms"]) == rec["steps"] for k in ("query", "planner", "tree", "step"))
        assert t["latency"]["step"]["max_ms"] == max(t["step_ms"])
        assert t["latency"]["deadline_misses"] == sum(s > 50 for s in t["step_ms"])
    lat = summ["timings"]["latency"]
    assert lat["steps"] == sum(r["steps"] for r in recs) and lat["period_ms"] == 50
    assert lat["step"]["max_ms"] == max(max(r["timings"]["step_ms"]) for r in recs)
    assert summ["timings"]["latency_realization0"]["steps"] == recs[0]["steps"]
    assert lat["query"]["median_ms"] <= lat["query"]["p99_ms"] <= lat["query"]["max_ms"]
    for f in ("trajectories.png", "realization0.png", "tasks.png"):
        assert (out / f).stat().st_size > 1000


def test_plan_state_json_does_not_depend_on_creation_order():
    """Regression: ``PlanState.to_json`` wrote ``str(task)``, whose operand order
    is Spot's creation order (differs between processes, so a recorded adaptive
    memory did not match the replaying one)."""
    import spot
    from tltcheck.tlt.planner import PlanState

    keep = spot.formula("zqc U zqd")  # created first: Spot prints it first
    f = spot.formula("(zqa U zqb) | (zqc U zqd)")
    assert str(f).startswith("(zqc") and keep is not None
    assert PlanState(f, frozenset(), frozenset(), 0).to_json()["task"] == "(zqa U zqb) | (zqc U zqd)"
