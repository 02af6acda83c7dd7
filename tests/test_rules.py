"""Rule sets (docs/rules.md): the seam, the paper's rules unchanged, guarded, and the sound repair.

The sound rule set is judged by the exact side only: the parity game's ``W``
(``root ⊆ W``) and the closed-loop checker (``certified = root``). Neither
imports the method; the checks here compare them with what the rule set claims.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import spot
from hypothesis import assume, example, given, strategies as st

from tltcheck.errors import InvalidArgument, TltcheckError
from tltcheck.exact.checker import check_closed_loop
from tltcheck.exact.game import solve_game
from tltcheck.harness.strategies import formulas, systems
from tltcheck.logic import parse, to_tree_form
from tltcheck.system import CTS, load_system
from tltcheck.tlt.controller import TreeController
from tltcheck.tlt.rules import RULE_SETS, RuleSet, register_rules, rule_set
from tltcheck.tlt.sound import sequencing
from tltcheck.tlt.tree import TreeBuilder, build_tree



def _judge(s: CTS, f: str, rules: str, until: str | None = None, selection: str = "any") -> dict:
    """root, W and certified of one rule set on one pair, from the exact side."""
    W = np.asarray(solve_game(s, spot.formula(f)).winning, bool)
    ctl = TreeController(s, spot.formula(f), until=until, selection=selection, rules=rules)
    res = check_closed_loop(s, spot.formula(f), ctl)
    root = np.asarray(ctl.root, bool)
    return {"root": root, "W": W, "certified": np.asarray(res.certified, bool)}


def _sys(n, m, edges, labels, names=None) -> CTS:
    src, inp, dst = zip(*edges)
    return CTS.from_edges(n, m, list(src), list(inp), list(dst), labels)


# the counterexample shapes, each on a system where the paper's rules over-claim
GFA = _sys(3, 2, [(0, 0, 1), (0, 1, 0), (1, 0, 2), (2, 0, 2)], {"a": [1], "b": [2]})  # x -u-> y -> z -> z, x -v-> x
FORK = _sys(3, 2, [(0, 0, 1), (0, 1, 2), (1, 0, 1), (2, 0, 2)], {"a": [1], "b": [2]})  # x -u-> y(a), x -v-> z(b)
BOTH = _sys(3, 2, [(0, 0, 1), (0, 1, 2), (1, 0, 1), (2, 0, 2)], {"a": [0, 1], "b": [0, 2]})
PINNED = [("X a & X !a", GFA), ("G X a", GFA), ("G F a", GFA), ("X a & X b", FORK), ("F a & F b", FORK),
          ("G a & G b", BOTH)]


@pytest.mark.parametrize("formula, system", PINNED, ids=[f for f, _ in PINNED])
def test_pinned_shapes_paper_over_claims_the_repair_does_not(formula, system):
    paper = _judge(system, formula, "paper", "layered", "time-optimal")
    assert (paper["root"] & ~paper["W"]).any(), "the paper's rules should over-claim here"
    sound = _judge(system, formula, "sound")
    assert not (sound["root"] & ~sound["W"]).any()
    assert np.array_equal(sound["certified"], sound["root"])
    guarded = _judge(system, formula, "guarded", "layered", "time-optimal")
    assert not (guarded["root"] & ~guarded["W"]).any()


def test_sound_rules_keep_what_the_paper_certifies_on_the_readme_example():
    s = load_system("rooms")
    r = _judge(s, "home U out", "sound")
    assert np.array_equal(r["root"], r["W"]) and np.array_equal(r["certified"], r["root"])
    # set/any gets stuck in the hall (README); the sound rules force progress
    assert r["root"][s.state_index("hall")]


def test_sequencing_sees_both_orders_of_a_conjunction_of_eventualities():
    # from x the disturbance decides whether a or b comes first; from either the other is reachable
    s = _sys(4, 1, [(0, 0, 1), (0, 0, 2), (1, 0, 2), (2, 0, 3), (3, 0, 3)], {"a": [1, 3], "b": [2]})
    r = _judge(s, "F a & F b", "sound")
    assert r["W"][0] and r["root"][0] and r["certified"][0]


@given(st.data())
@example(data=None)
def test_sound_root_inside_W_and_certified_equals_root(data):
    if data is None:  # pinned: the starvation found while building the sequencing rule (docs/rules.md)
        from tltcheck.harness.strategies import RandomSource, draw_system

        s = draw_system(RandomSource.for_case(7, 1447), max_states=30, max_inputs=3, max_successors=2,
                        nondeterminism=0.3, ap=("a", "b"))
        f = "Ga | ((Fb U a) W a)"
    else:
        s = data.draw(systems(max_states=7, max_inputs=3, max_successors=2, ap=("a", "b")))
        f = str(data.draw(formulas(ap=("a", "b"), max_size=10)))
    r = _judge(s, f, "sound")
    assert not (r["root"] & ~r["W"]).any(), f
    assert np.array_equal(r["certified"], r["root"]), f


@given(formulas(ap=("a", "b", "c"), max_size=12))
def test_every_rewritten_node_is_equivalent_to_its_formula(f):
    s = _sys(2, 1, [(0, 0, 1), (1, 0, 0)], {"a": [0], "b": [1], "c": []})
    b = TreeBuilder(s, rules="sound")
    b.tree(f)
    for key, node in b._memo.items():
        assert spot.are_equivalent(key, node.formula), (str(key), str(node.formula))
        if key.kind() == spot.op_And and sequencing(key) is not None:
            left, right = sequencing(key)
            assert spot.are_equivalent(key, spot.formula.U(left, right)), str(key)


@given(st.data())
def test_guarded_root_inside_W_and_cut_nodes_are_empty(data):
    s = data.draw(systems(max_states=6, max_inputs=2, max_successors=2, ap=("a", "b")))
    f = str(data.draw(formulas(ap=("a", "b"), max_size=9)))
    t = build_tree(s, f, rules="guarded")
    W = np.asarray(solve_game(s, spot.formula(f)).winning, bool)
    assert not (t.root & ~W).any(), f
    assert all(not n.set.any() for n in t.subtrees() if n.cut)
    assert t.approximation() in ("exact", "under")


def test_paper_is_the_default_and_its_records_name_no_rule_set():
    s = load_system("rooms")
    default, paper = TreeController(s, "F out"), TreeController(s, "F out", rules="paper")
    assert default.describe() == paper.describe() and "rule_set" not in default.describe()
    assert "rule_set" not in build_tree(s, "F out").to_dict()
    d = TreeController(s, "F out", rules="sound").describe()
    assert d["rule_set"] == {"name": "sound"} and d["until"] == "layered"
    assert build_tree(s, "G F out", rules="guarded").to_dict()["rule_set"] == {"name": "guarded"}


def test_resolution_and_registration_errors_name_the_problem():
    with pytest.raises(InvalidArgument, match="did you mean 'sound'"):
        rule_set("sond")
    with pytest.raises(InvalidArgument, match="until must be one of 'layered'"):
        TreeController(load_system("rooms"), "F out", until="set", rules="sound")
    with pytest.raises(InvalidArgument, match="no parameter 'depth'"):
        rule_set("paper", depth=3)
    with pytest.raises(InvalidArgument, match="cannot be loaded"):
        rule_set("no.such.module:Rules")

    class Twin(RuleSet):
        name = "paper"

    with pytest.raises(TltcheckError, match="rule set 'paper' is already registered"):
        register_rules(Twin)
    assert RULE_SETS["paper"].__name__ == "PaperRules"


def test_a_users_rule_set_loads_by_module_attribute(tmp_path, monkeypatch):
    (tmp_path / "myrules.py").write_text(textwrap.dedent('''
        from tltcheck.tlt.paper import PaperRules
        from tltcheck.tlt.rules import register_rules

        @register_rules
        class Nothing(PaperRules):
            """Claims nothing: sound, and useless."""
            name = "nothing-test"
            def claim(self, builder, node, monitor=None):
                return node.set & False
    '''))
    monkeypatch.syspath_prepend(str(tmp_path))
    rs = rule_set("myrules:Nothing")
    assert rs.name == "nothing-test" and rule_set("nothing-test").name == "nothing-test"
    assert not build_tree(load_system("rooms"), "F out", rules=rs).root.any()
    del RULE_SETS["nothing-test"]
    # the module came in as a plug-in (versioned, sent to case processes): forget it, since the
    # directory it came from leaves sys.path with this test
    from tltcheck import plugins
    from tltcheck.tlt import rules as rules_module

    assert any(p.name == "myrules" for p in plugins.loaded())
    plugins._forget(plugins.load("myrules"))
    rules_module._ORIGINS.pop("nothing-test", None)
    sys.modules.pop("myrules", None)


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "tltcheck", *args], capture_output=True, text=True, cwd=cwd)


def test_cli_rules_option(tmp_path):
    p = tmp_path / "gfa.json"
    p.write_text(json.dumps({"format": "tltcheck.cts/1", "name": "gfa", "states": ["x", "y", "z"],
                             "inputs": ["u", "v"], "ap": ["a"], "labels": {"a": ["y"]},
                             "transitions": [["x", "u", ["y"]], ["x", "v", ["x"]], ["y", "u", ["z"]],
                                             ["z", "u", ["z"]]]}))
    paper = _cli("check", str(p), "-f", "G F a", "--until", "layered", "--selection", "time-optimal")
    assert paper.returncode == 1 and "stuck" in paper.stdout
    sound = _cli("check", str(p), "-f", "G F a", "--rules", "sound", "--json")
    assert sound.returncode == 0, sound.stderr
    assert json.loads(sound.stdout)["controller"]["rule_set"] == {"name": "sound"}
    bad = _cli("check", str(p), "-f", "G F a", "--rules", "sond")
    assert bad.returncode == 2 and "did you mean 'sound'" in bad.stderr and bad.stderr.count("\n") == 1
    tree = _cli("tlt", str(p), "-f", "G F a", "--rules", "guarded")
    assert tree.returncode == 0 and "cut to the empty set" in tree.stdout


def test_campaign_rules_axis_names_rule_sets_and_keeps_papers_fingerprint():
    from tltcheck.harness.campaign import CampaignConfig, evaluate_case

    base = {"campaign": {"name": "r", "cases": 3, "seed": 4},
            "system": {"generator": "systems", "max_states": 5},
            "formula": {"generator": "formulas", "max_size": 6},
            "check": {"properties": ["root_subset_winning", "certified_equals_root"], "until": ["layered"],
                      "selection": ["any"]}}
    plain = CampaignConfig.from_dict(base)
    named = CampaignConfig.from_dict({**base, "check": {**base["check"], "rules": ["paper"]}})
    assert plain.fingerprint() == named.fingerprint()
    both = CampaignConfig.from_dict({**base, "check": {**base["check"], "rules": ["paper", "sound"]}})
    assert both.fingerprint() != plain.fingerprint()
    rec = evaluate_case(both, 0)
    tags = {(r["property"], r.get("rules")) for r in rec["results"]}
    assert ("certified_equals_root", "sound") in tags and ("root_subset_winning", None) in tags
    sound = [r for r in rec["results"] if r.get("rules") == "sound"]
    assert all(r["status"] == "holds" for r in sound), sound
    paper_eq = [r for r in rec["results"] if r["property"] == "certified_equals_root" and "rules" not in r]
    assert paper_eq and all(r["status"] == "skipped" for r in paper_eq)


def test_the_tutorial_rule_set_runs_through_compare(tmp_path):
    """docs/rules.md's own example, as a reader would run it (on the corpus's first pairs)."""
    import re
    from pathlib import Path

    doc = (Path(__file__).resolve().parent.parent / "docs" / "rules.md").read_text(encoding="utf-8")
    code = re.search(r"```python\n# cautious.py\n(.*?)```", doc, re.S).group(1)
    (tmp_path / "cautious.py").write_text(code)
    command = re.search(r"```sh\n(tltcheck compare small [^\n]*)\n```", doc).group(1).split()
    assert command[:3] == ["tltcheck", "compare", "small"]
    args = [a if a != "reports/cautious" else str(tmp_path / "out") for a in command[1:]]
    r = _cli(*args, "--max-pairs", "6", "--no-progress", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    md = (tmp_path / "out" / "compare" / "small" / "report.md").read_text()
    assert "| cautious layered/any |" in md and "| paper set/any |" in md


@given(st.data())
def test_on_exact_combinations_the_fixpoint_removes_nothing(data):
    """The sound rules claim a node's own set on exact combinations without the closure;
    the closure's fixpoint must agree (docs/rules.md)."""
    from tltcheck.harness.strategies import exact_combinations
    from tltcheck.tlt.sound import closure

    s = data.draw(systems(max_states=7, max_inputs=3, max_successors=2, ap=("a", "b")))
    f = to_tree_form(parse(str(data.draw(exact_combinations(ap=("a", "b")))), s.ap))
    b = TreeBuilder(s, rules="sound")
    node = b.node(f)
    assert np.array_equal(closure(b).plan(f).claim, node.set), str(f)
    assert np.array_equal(b.rules.claim(b, node), node.set)


def test_the_report_has_a_rule_set_section_only_beside_other_rule_sets():
    from tltcheck.harness.compare import compare_pair
    from tltcheck.report.aggregate import build_report
    from tltcheck.report.markdown import render_markdown

    s = load_system("revisit")
    paper = {"index": 0, "status": "ok", "system": "revisit", **compare_pair(s, "G F a", until=["layered"],
                                                                           selection=["time-optimal"])}
    assert "rule_sets" not in paper and all("rules" not in r for r in paper["runs"])
    assert "rule_sets" not in build_report([paper]) and "## Rule sets" not in render_markdown(build_report([paper]))
    both = {"index": 0, "status": "ok", "system": "revisit",
            **compare_pair(s, "G F a", until=["layered"], selection=["time-optimal"], rules=["paper", "sound", "guarded"])}
    assert both["rule_sets"]["guarded"]["cut"] == ["GFa"]
    assert [r.get("rules") for r in both["runs"]] == [None, "sound", "guarded"]
    rep = build_report([both])
    rows = rep["rule_sets"]["rows"]
    assert rows["paper layered/time-optimal"]["all"]["over_claims"] == 1
    assert rows["sound layered/time-optimal"]["all"]["over_claims"] == 0
    assert rows["guarded layered/time-optimal"]["all"]["cut"] == 1
    md = render_markdown(rep)
    assert "## Rule sets" in md and "| sound layered/time-optimal | **all** | 1 | 0 |" in md


def test_the_consistency_fixpoint_prunes_what_every_node_allows():
    """``G(b -> X X a)`` on two states: every node's committed control set is non-empty at both,
    yet the next tasks cannot be met (W = ∅); only the fixpoint over the tasks sees it."""
    from tltcheck.tlt.sound import closure

    s = _sys(2, 2, [(0, 0, 1), (1, 0, 1), (1, 1, 0)], {"a": [0], "b": [0, 1]})
    f = "G(b -> X X a)"
    plan = closure(TreeBuilder(s, rules="sound")).plan(to_tree_form(parse(f, s.ap)))
    assert plan.holds.all() and not plan.claim.any()
    r = _judge(s, f, "sound")
    assert not r["W"].any() and not r["root"].any()


# G over a temporal child (docs/rules.md, "recurrence"): the eventualities' layers inside the
# invariant's own set, generalised Büchi conditions met in turn, and lazy invariants.
DETOUR = _sys(5, 2, [(0, 0, 3), (0, 1, 1), (1, 0, 2), (2, 0, 0), (3, 0, 4), (4, 0, 4)], {"a": [2, 3], "b": [0, 4]})
# 0 -u-> 3(a) -> 4 -> 4 is the short way to a, a dead end; 0 -v-> 1 -> 2(a) -> 0 the way round
EITHER_WAY = _sys(3, 2, [(0, 0, 1), (0, 1, 2), (1, 0, 0), (2, 0, 0)], {"a": [1], "b": [2]})
# from 0 one of a, b at a time: no input brings both nearer
RND10 = CTS.from_dict({"format": "tltcheck.cts/1", "name": "rnd-10", "states": 7, "inputs": 3, "ap": ["a", "b"],
                       "labels": {"a": [1, 4], "b": [2, 6]},
                       "transitions": [[0, 0, [3]], [0, 1, [1, 2]], [0, 2, [5]], [1, 0, [5, 6]], [2, 0, [2]],
                                       [2, 2, [0]], [3, 0, [1]], [3, 1, [1, 3]], [4, 0, [2]], [4, 1, [1, 4]],
                                       [4, 2, [5]], [5, 0, [3, 5]], [5, 1, [4]], [6, 0, [2, 5]]]})
# the whole corpus's rnd-10: G(F a & F b) is won everywhere, by visiting a and b in turn


@pytest.mark.parametrize("formula, system, claimed", [
    ("G F a", DETOUR, [0, 1, 2]),
    ("G(b -> F a)", DETOUR, [0, 1, 2]),
    ("G F a & G F b", EITHER_WAY, [0, 1, 2]),
    ("G(F a & F b)", EITHER_WAY, [0, 1, 2]),
    ("G F a & F b", EITHER_WAY, [0, 1, 2]),
    ("G(F a & F b)", RND10, list(range(7))),
], ids=["GFa-detour", "response-detour", "GFa&GFb", "G(Fa&Fb)", "GFa&Fb", "G(Fa&Fb)-rnd10"])
def test_recurrence_is_claimed_where_it_can_be_met_again_and_again(formula, system, claimed):
    r = _judge(system, formula, "sound")
    assert np.flatnonzero(r["W"]).tolist() == claimed
    assert np.array_equal(r["root"], r["W"]) and np.array_equal(r["certified"], r["root"])


def test_a_disjunction_commits_to_a_child_whose_own_claim_holds_the_state():
    """On this system ``GFb & FG!a`` holds at state 5 before the fixpoint but cannot be kept; the
    other disjunct can. The disjunction must pick the one its task can keep."""
    s = CTS.from_dict({"format": "tltcheck.cts/1", "name": "rnd-5", "states": 6, "inputs": 3, "ap": ["a", "b"],
                       "labels": {"a": [1, 3, 4], "b": [0, 4]},
                       "transitions": [[0, 0, [3]], [0, 1, [0, 1]], [0, 2, [0]], [1, 0, [1, 5]], [2, 0, [3]],
                                       [2, 1, [4]], [2, 2, [1]], [3, 0, [0]], [3, 1, [5]], [3, 2, [5]],
                                       [5, 0, [5]], [5, 1, [1]], [5, 2, [2, 3]]]})
    r = _judge(s, "!(GFa <-> GFb)", "sound")
    assert r["W"][5] and np.array_equal(r["root"], r["W"]) and np.array_equal(r["certified"], r["root"])


RECURRENT = ["G(A)", "GF(A) & GF(B)", "G(A) & (B)", "G(F(A) & F(B) & (C))", "G((A) | F(B))", "G(A) | GF(B)",
             "FG(A) | GF(B)", "G(A) & F(B) & F(C)", "GF(A) & FG(B)", "(GF(A)) U (B)", "G((A) -> F(B))",
             "G(F(A) & ((B) | F(C)))", "G((C) & F(A)) & ((B) U (C))", "G((C) | F(A)) & F(B)"]


@given(st.data())
def test_sound_recurrent_shapes_root_inside_W_and_certified_equals_root(data):
    """G over temporal formulas, the shapes the recurrence rules rewrite or relativise, on small systems."""
    s = data.draw(systems(max_states=8, max_inputs=3, max_successors=3, ap=("a", "b", "c")))
    parts = [str(data.draw(formulas(ap=("a", "b", "c"), max_size=5))) for _ in range(3)]
    f = data.draw(st.sampled_from(RECURRENT))
    for name, part in zip("ABC", parts):
        f = f.replace(name, part)
    r = _judge(s, f, "sound", selection=data.draw(st.sampled_from(["any", "time-optimal"])))
    assert not (r["root"] & ~r["W"]).any(), f
    assert np.array_equal(r["certified"], r["root"]), f


@given(st.lists(formulas(ap=("a", "b", "c"), max_size=6), min_size=2, max_size=4), st.booleans())
def test_the_recurrence_chain_is_an_equivalence(parts, with_state):
    from tltcheck.tlt.sound import recurrence_chain

    kids = [spot.formula.F(p) for p in parts] + ([spot.formula("a | !c")] if with_state else [])
    f = spot.formula.G(spot.formula.And(kids))
    assume(f.kind() == spot.op_G)  # Spot folds G(F 1 & …) and the like
    g = recurrence_chain(f)
    fs = [k for k in (f[0] if f[0].kind() == spot.op_And else [f[0]]) if k.kind() == spot.op_F]
    if len(fs) >= 2 and all(k[0].is_boolean() for k in fs):
        assert g is not None
    if g is not None:
        assert spot.are_equivalent(f, g), (str(f), str(g))
    # also over temporal eventualities, where the rule does not apply (see the test below)
    chain = kids[-1] if kids[-1].kind() == spot.op_F else spot.formula.F(parts[-1])
    for p in reversed(parts[:-1]):
        chain = spot.formula.F(spot.formula.And([p, chain]))
    assert spot.are_equivalent(spot.formula.G(spot.formula.And([spot.formula.F(p) for p in parts])),
                               spot.formula.G(chain))


def test_the_tasks_stay_finitely_many_under_a_recurrence_over_temporal_eventualities():
    """Campaign case 9948 of corpus/campaigns/rules.toml: chaining ``G(F !a & F(!a & …))`` again
    and again (its G merges with the G's it spawns) built ever longer chains; the chain is now
    over state eventualities only."""
    s = CTS.from_dict({"format": "tltcheck.cts/1", "name": "rules-9948", "states": 17, "inputs": 1,
                       "ap": ["a", "b", "c"],
                       "labels": {"a": [2, 7, 8, 10, 12, 15], "b": [2, 6, 7, 14, 16], "c": [0, 4, 7, 10, 13]},
                       "transitions": [[0, 0, [4]], [1, 0, [0, 9]], [2, 0, [5]], [3, 0, [6]], [4, 0, [12]],
                                       [5, 0, [15]], [6, 0, [5, 7]], [7, 0, [13]], [8, 0, [0]], [9, 0, [3]],
                                       [10, 0, [1, 2]], [11, 0, [16]], [12, 0, [0, 1]], [13, 0, [7]],
                                       [14, 0, [15]], [16, 0, [4]]]})
    from tltcheck.tlt.sound import closure

    f = "GFG!G(c U Ga)"
    ctl = TreeController(s, f, rules="sound")
    assert len(closure(ctl.builder, ctl.monitor).tasks) < 100
    r = _judge(s, f, "sound")
    assert not (r["root"] & ~r["W"]).any() and np.array_equal(r["certified"], r["root"])
