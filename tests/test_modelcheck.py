"""Model checking without control against independent definitions.

* ``universal ⊆ all-paths ⊆ existential`` on random systems and formulas
  (Spot's ``randltl`` and fixed shapes).
* The all-paths set (Spot product with ``!φ``, SCC emptiness) equals the
  exact winning set of the game where the disturbance also picks the input
  (the system with its inputs merged into one): two unrelated algorithms.
* On the shapes where the universal rules are exact (state formulas under
  ``X``, ``U``, ``G``), the universal set equals the all-paths set, and on
  state formulas the all-paths set equals a brute-force walk over paths.
"""

from __future__ import annotations

import numpy as np
import spot
from hypothesis import given, strategies as st

from test_game import expected_winning, systems  # the same random systems as the game tests

from tltcheck.exact.game import solve_game
from tltcheck.exact.modelcheck import all_paths_set, existential_set, model_check, universal_set
from tltcheck.system import CTS


def merged(s: CTS) -> CTS:
    """The same system with one input whose Post is the union over inputs."""
    m = max(s.n_inputs, 1)
    src = s.pair_of_edge // m
    return CTS.from_edges(s.n_states, 1, src, np.zeros(len(src), int), s.succ, s.labels, ap=s.ap)


def random_formula(seed: int) -> str:
    return str(next(iter(spot.randltl(["p", "q"], 1, seed=seed, tree_size=10))))


@given(systems(), st.integers(0, 2**31 - 1))
def test_universal_within_all_paths_within_existential(s, seed):
    f = random_formula(seed)
    u, a, e = universal_set(s, f), all_paths_set(s, f), existential_set(s, f)
    assert not (u & ~a).any(), f"universal ⊄ all-paths for {f}"
    assert not (a & ~e).any(), f"all-paths ⊄ existential for {f}"


@given(systems(max_states=6), st.integers(0, 2**31 - 1))
def test_all_paths_equals_game_without_choice(s, seed):
    """With one merged input the controller has no choice: W = all-paths set."""
    f = random_formula(seed)
    assert (all_paths_set(s, f) == solve_game(merged(s), f).winning).all(), f


SHAPES = ["p U q", "F p", "G p", "X p", "X (p U q)", "G (p & X q)", "p & X p"]


@given(systems(), st.sampled_from(SHAPES))
def test_universal_is_exact_without_disjunction(s, f):
    """Without ``∨`` between temporal subformulas the universal rules are exact."""
    assert (universal_set(s, f) == all_paths_set(s, f)).all()


def _all_paths_brute(s: CTS, name: str) -> set[int]:
    """Fixpoints over the input-free graph: the game's reference fixpoints on
    the system with its inputs merged into one (no choice left to the controller)."""
    return expected_winning(merged(s), name)


@given(systems(), st.sampled_from(["F G p", "G F p", "p W q"]))
def test_all_paths_on_persistence_and_recurrence(s, name):
    assert set(np.flatnonzero(all_paths_set(s, name)).tolist()) == _all_paths_brute(s, name)


def test_deadlock_paths_violate():
    # 0 -> 1 (deadlock) and 0 -> 0: "G p" holds on the infinite path 0^ω, but
    # the maximal path 0 1 is finite, so 0 is not in the all-paths set; the
    # existential set keeps 0 (some infinite path satisfies G p).
    s = CTS.from_edges(2, 2, [0, 0], [0, 1], [0, 1], {"p": [0, 1], "q": []})
    assert all_paths_set(s, "G p").tolist() == [False, False]
    assert universal_set(s, "G p").tolist() == [False, False]
    assert existential_set(s, "G p").tolist() == [True, False]


def test_strict_inclusions_by_hand():
    """0 → {0, 1}, 1 → 1, p at 0, q at 1.

    ``G p | F q``: every path either stays in 0 (G p) or reaches 1 (F q), so
    0 is in the all-paths set; the universal tree asks one disjunct to hold
    on all paths and loses 0. ``G p & F q``: no single path does both, yet
    the existential tree finds a path for each conjunct and keeps 0.
    """
    s = CTS.from_edges(2, 1, [0, 0, 1], [0, 0, 0], [0, 1, 1], {"p": [0], "q": [1]})
    assert universal_set(s, "G p | F q").tolist() == [False, True]
    assert all_paths_set(s, "G p | F q").tolist() == [True, True]
    assert all_paths_set(s, "G p & F q").tolist() == [False, False]
    assert existential_set(s, "G p & F q").tolist() == [True, False]


def test_empty_system_and_record():
    empty = CTS.from_edges(0, 1, [], [], [], {"p": [], "q": []})
    assert all_paths_set(empty, "F p").tolist() == []
    assert universal_set(empty, "F p").tolist() == existential_set(empty, "F p").tolist() == []
    s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"p": [1], "q": []})
    rec = model_check(s, "F p")
    assert rec["universal"] == rec["all_paths"] == rec["existential"] == [0, 1]
    assert set(rec["timings"]) == {"universal", "all_paths", "existential"}
    assert all_paths_set(s, "true").tolist() == [True, True]
    assert all_paths_set(s, "false").tolist() == [False, False]


def test_modelcheck_command(tmp_path, capsys):
    import json

    from tltcheck.cli import main

    s = CTS.from_edges(2, 1, [0, 0, 1], [0, 0, 0], [0, 1, 1], {"p": [0], "q": [1]})
    path = tmp_path / "s.json"
    s.save(path)
    assert main(["modelcheck", str(path), "--formula", "G p | F q", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["universal"] == [1] and rec["all_paths"] == [0, 1] and rec["existential"] == [0, 1]
    assert main(["modelcheck", str(path), "--formula", "G r"]) == 2


def test_quoted_proposition_names():
    """Regression: the tree sets read a proposition by ``str(g)``, which quotes
    names like ``"a b"`` and ``"X1"``, and failed on them; names are bare."""
    s = CTS.from_edges(2, 1, [0, 0, 1], [0, 0, 0], [0, 1, 1], {"p": [0], "q": [1]})
    t = s.with_labels(s.labels, ("a b", "X1"))
    for text, qtext in (("G p | F q", 'G "a b" | F "X1"'), ("p U !q", '"a b" U !"X1"')):
        for fn in (universal_set, all_paths_set, existential_set):
            assert fn(s, text).tolist() == fn(t, qtext).tolist(), (fn.__name__, text)
