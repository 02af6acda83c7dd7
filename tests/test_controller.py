"""The online controller: control sets against docs/semantics.md §5 written naively, and
the paper's Examples 2-4 on a grid version of the Example 1 workspace."""

import json
import numpy as np
import pytest
import spot
from hypothesis import given, settings, strategies as st

from conftest import examples

import brute
from brute import systems
from test_tree import FORMULAS, naive
from tltcheck.tlt.controller import TreeController
from tltcheck.errors import InvalidArgument
from tltcheck.logic import parse, to_tree_form
from tltcheck.system import CTS, load_system
from tltcheck.tlt.tree import build_tree

AP = ("a", "b")


def naive_cset(s, f, x, live, until):
    """C_ψ(x) of docs/semantics.md §5, from the naive rule-table sets."""
    P = brute.post_sets(s)
    m = s.n_inputs
    Y = naive(s, f, live)

    def into(T):
        ts = set(np.flatnonzero(T).tolist())
        return np.array([bool(P[x][u]) and P[x][u] <= ts for u in range(m)])

    if not Y[x]:
        return np.zeros(m, bool)
    k = f.kind()
    if f.is_boolean():
        return into(live)
    if k == spot.op_And:
        return np.logical_and.reduce([naive_cset(s, g, x, live, until) for g in f])
    if k == spot.op_Or:
        return np.logical_or.reduce([naive_cset(s, g, x, live, until) for g in f])
    if k == spot.op_X:
        return into(naive(s, f[0], live))
    if k == spot.op_G:
        return into(Y) & naive_cset(s, f[0], x, live, until)
    left = spot.formula.tt() if k == spot.op_F else f[0]
    right = f[0] if k == spot.op_F else f[1]
    if naive(s, right, live)[x]:
        return naive_cset(s, right, x, live, until)
    if until == "set":
        T = Y
    else:
        layers = np.array(brute.reach_layers(s, naive(s, left, live), naive(s, right, live)))
        T = (layers >= 0) & (layers <= layers[x] - 1)
    return naive_cset(s, left, x, live, until) & into(T)


@given(systems(ap=AP), st.sampled_from(FORMULAS), st.sampled_from(["set", "layered"]))
@settings(max_examples=examples(100))
def test_control_sets_follow_design_5(s, f, until):
    live = brute.rci(s, np.ones(s.n_states, bool))
    c = TreeController(s, f, until=until)
    g = to_tree_form(f)
    for x in range(s.n_states):
        want = naive_cset(s, g, x, live, until)
        assert c.control_set(x, c.formula).tolist() == want.tolist()
        assert c.control(x, c.formula).tolist() == np.flatnonzero(want).tolist()
        d = c.decide(x)
        assert d.stuck == (not want.any())
        assert set(d.inputs) <= set(s.admissible_inputs(x).tolist())


@given(systems(ap=AP), st.sampled_from(FORMULAS))
@settings(max_examples=examples(60))
def test_selections_and_variants_only_restrict(s, f):
    any_ = TreeController(s, f)
    opt = TreeController(s, f, selection="time-optimal", builder=any_.builder)
    first = TreeController(s, f, selection="first", builder=any_.builder)
    lay = TreeController(s, f, until="layered", builder=any_.builder)
    for x in range(s.n_states):
        a = set(any_.control(x, any_.formula).tolist())
        o = set(opt.control(x, opt.formula).tolist())
        assert o <= a and (bool(o) == bool(a))
        assert set(first.control(x, first.formula).tolist()) == ({min(a)} if a else set())
        assert set(lay.control(x, lay.formula).tolist()) <= a


def test_bad_parameters_are_refused():
    s = load_system("corpus/systems/example.json")
    for kw in ({"until": "sometimes"}, {"selection": "best"}, {"rules": ["magic"]}):
        with pytest.raises(InvalidArgument):
            TreeController(s, "F b", **kw)


# --------------------------------------------------------- paper, Examples 2-4
PHI1 = "G(a0 & !(a1 | a2 | a3 | a4))"
PHI2 = "(a0 & !a5) U a6"
PHI3 = "(a0 & !a5) U a7"
PHI4 = "F a5"
PHI5 = "F G a8"
PHI = f"{PHI1} & (({PHI2}) | ({PHI3})) & {PHI4} & {PHI5}"


@pytest.fixture(scope="module")
def grid():
    """The Example 1 workspace as a 7x5 grid (corpus/systems/example1_grid.json):
    obstacles a1 (2,1)-(2,2), a2 (4,1)-(4,2), a3 (3,2), a4 (5,0); targets
    a5 (3,4), a6 (0,4), a7 (6,0), a8 (6,3)-(6,4); start (0,0)."""
    return load_system("corpus/systems/example1_grid.json")


def test_example3_tree_has_the_fragments_of_fig_2a(grid):
    s = grid
    tree = build_tree(s, PHI)
    assert tree.top.kind == "and"
    by_formula = {str(n.formula): n for n in tree.subtrees()}
    L = s.label_set
    O = L("a1") | L("a2") | L("a3") | L("a4")
    live = np.ones(s.n_states, bool)  # every cell can stay put
    from tltcheck.tlt.operators import rci, reach

    Y1 = rci(s, L("a0") & ~O)
    Y2 = reach(s, L("a0") & ~L("a5"), L("a6")).mask
    Y3 = reach(s, L("a0") & ~L("a5"), L("a7")).mask
    Y4 = reach(s, live, L("a5")).mask
    Y6 = rci(s, L("a8"))
    Y5 = reach(s, live, Y6).mask
    frag = {to_tree_form(parse(t)): (kind, Y) for t, kind, Y in [
        (PHI1, "always", Y1), (PHI2, "until", Y2), (PHI3, "until", Y3), (PHI4, "until", Y4),
        (PHI5, "until", Y5), ("G a8", "always", Y6)]}
    nodes = {n.formula: n for n in tree.subtrees()}
    for f, (kind, Y) in frag.items():
        assert nodes[f].kind == kind and nodes[f].set.tolist() == Y.tolist(), str(f)
    # ϕ2 ∨ ϕ3 is one ∨ node under the top ∧, as in Fig. 2(a)
    ors = [c for c in tree.top.children if c.kind == "or"]
    assert len(ors) == 1 and {str(c.formula) for c in ors[0].children} == {str(to_tree_form(parse(PHI2))), str(to_tree_form(parse(PHI3)))}
    assert tree.root[0] and tree.root.tolist() == (Y1 & (Y2 | Y3) & Y4 & Y5).tolist()
    del by_formula


def walk(s, ctl, steps=30):
    x, m = 0, ctl.initial_memory(0)
    tasks, states = [m], [x]
    for _ in range(steps):
        u = ctl.control(x, m)
        assert len(u), f"stuck at {s.state_name(x)} with task {m}"
        y = int(s.post(x, u[0])[0])
        m = ctl.update(m, x, int(u[0]), y)
        x = y
        states.append(x)
        if m != tasks[-1]:
            tasks.append(m)
    return tasks, states


def test_example4_tasks_follow_the_paper(grid):
    s = grid
    ctl = TreeController(s, PHI, selection="time-optimal")
    tasks, states = walk(s, ctl)
    want = [PHI, f"{PHI1} & {PHI4} & {PHI5}", f"{PHI1} & {PHI5}"]
    for got, w in zip(tasks, want):
        assert got == to_tree_form(parse(w)), (str(got), w)
    assert s.label_set("a6")[states].any() and s.label_set("a5")[states].any()
    assert s.label_set("a8")[states[-1]]


def test_example4_last_step_with_the_commit_rule(grid):
    """The paper's last step (task becomes □a8 once the state is in Y6 = RCI(a8))
    is the optional rule commit-fg: F G a8 becomes G a8 inside Y6, and φ1's
    G(safe) is dropped since ⟦a8⟧ ⊆ ⟦safe⟧ on this workspace."""
    s = grid
    ctl = TreeController(s, PHI, selection="time-optimal", monitor_rules=["commit-fg"])
    tasks, states = walk(s, ctl)
    assert tasks[-1] == parse("G a8")
    assert len(tasks) == 4 and tasks[2] == to_tree_form(parse(f"{PHI1} & {PHI5}"))
    first_in_y6 = next(i for i, x in enumerate(states) if s.label_set("a8")[x])
    # the task switches at the first state of Y6
    ctl2 = TreeController(s, PHI, selection="time-optimal", monitor_rules=["commit-fg"])
    m = ctl2.initial_memory(0)
    for a, b in zip(states[:first_in_y6], states[1:first_in_y6 + 1]):
        m = ctl2.update(m, a, 0, b)
    assert m == parse("G a8")


def test_cli_control_prints_progressed_task(grid, capsys):
    from tltcheck.cli import main

    assert main(["control", "corpus/systems/example1_grid.json", "-f", PHI, "-x", "28", "--json"]) == 0
    import json

    rec = json.loads(capsys.readouterr().out)
    assert rec["label"] == ["a0", "a6"] and not rec["stuck"]
    assert parse(rec["progressed_task"]) == to_tree_form(parse(f"{PHI1} & {PHI4} & {PHI5}"))


# --------------------------------------------------------------- commit-fg
from hypothesis import example  # noqa: E402

from tltcheck.logic import translate  # noqa: E402
from tltcheck.system import CTS  # noqa: E402

COMMIT_FORMULAS = ["F G a & F G b", "F G a & F G !b & G (a | b)", "F G a & G a & F G (a & b)",
                   "G b & F G a & (a U b)", "F G (a | b) & F G a & G b", "F G a"]


def _letters_invariant(s):
    """G(the label of some state): holds on every word of the system."""
    F = spot.formula
    letters = []
    for x in range(s.n_states):
        lab = s.label_of(x)
        letters.append(F.And([F.ap(a) if a in lab else F.Not(F.ap(a)) for a in s.ap]))
    return F.G(F.Or(letters))


@given(systems(max_states=5, max_inputs=2), st.sampled_from(COMMIT_FORMULAS))
@example(CTS.from_edges(2, 2, [0, 0, 1], [0, 1, 0], [0, 1, 1], {"a": [0], "b": [0]}, ["a", "b"]),
         "F G a & F G b")
@settings(max_examples=examples(40))
def test_commit_fg_only_strengthens_the_task(s, text):
    """On every word of the system, the task after commit-fg implies the task
    before it. Regression: two committed conjuncts with the same ⟦p⟧ each
    dropped the other, so ``F G a & F G b`` with ⟦a⟧ = ⟦b⟧ became ``true``."""
    phi = to_tree_form(parse(text, s.ap))
    ctl = TreeController(s, phi, monitor_rules=["commit-fg"])
    inv = _letters_invariant(s)
    for x in range(s.n_states):
        new = ctl.apply_rules(phi, x)
        bad = spot.formula.And([new, inv, spot.formula.Not(phi)])
        assert translate(bad).is_empty(), (x, str(new))


# ------------------------------------------------------------ lexicographic
_LEX_SCRIPT = r"""
import json, sys
import spot
for text in sys.argv[1:]:
    spot.formula(text)  # formula history: which conjunct Spot creates first
from tltcheck.system import CTS
from tltcheck.tlt.controller import TreeController
s = CTS.from_edges(4, 2, [0, 0, 1, 2, 3], [0, 1, 0, 0, 0], [1, 2, 3, 3, 3], {"a": [1, 3], "b": [2, 3]})
c = TreeController(s, "F a & F b", selection="lexicographic")
print(json.dumps([c.control(0, c.initial_memory(0)).tolist(),
                  [str(x.formula) for x in TreeController.conjuncts(c.builder.node(c.formula))]]))
"""


def test_lexicographic_does_not_depend_on_formula_history():
    """Spot orders a conjunction's operands by creation order: the ranking must not."""
    import subprocess
    import sys

    outs = [subprocess.run([sys.executable, "-c", _LEX_SCRIPT, *first], capture_output=True, text=True,
                           timeout=120, check=True).stdout for first in (["F a", "F b"], ["F b", "F a"])]
    assert outs[0] == outs[1]
    inputs, order = json.loads(outs[0])
    assert order == ["Fa", "Fb"]
    assert inputs == [0]  # input 0 reaches a in one step; b only after it


def test_lexicographic_priority_ranks_first():
    s = CTS.from_edges(4, 2, [0, 0, 1, 2, 3], [0, 1, 0, 0, 0], [1, 2, 3, 3, 3], {"a": [1, 3], "b": [2, 3]})
    c = TreeController(s, "F a & F b", selection="lexicographic", priority=["F b"])
    assert c.control(0, c.initial_memory(0)).tolist() == [1]
    assert c.describe()["priority"] == ["Fb"]
    with pytest.raises(InvalidArgument):
        TreeController(s, "F a & F b", selection="any", priority=["F b"])
