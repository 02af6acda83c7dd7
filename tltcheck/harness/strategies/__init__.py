"""Hypothesis strategies for systems, formulas, words and cases (public).

The package is split by concern — :mod:`.sources` (the two sources of
choices), :mod:`.systems`, :mod:`.formulas`, :mod:`.cases` (lasso words and
cases) — and re-exports every public name here, so
``tltcheck.harness.strategies`` and its alias ``tltcheck.strategies`` are
the only import paths users need.

Every strategy here is a plain Hypothesis strategy and can be used in any
test suite. The same generators also run outside Hypothesis, driven by a
seeded numpy generator: that is how a campaign (:mod:`tltcheck.harness.campaign`)
draws case ``i`` of seed ``s`` identically on every machine and every run.
Both paths call one function per kind of object, written against a small
*source* of choices (:class:`RandomSource` or Hypothesis's ``draw``), so the
knobs mean the same thing in a test and in a campaign.

Choices are arranged so that Hypothesis shrinks towards small, plain
objects: the number of states is drawn first and shrinks to the minimum;
an optional feature (an extra successor, a label, a deadlock) is "absent"
at the shrunk end; in a formula the first alternative of every choice is a
leaf, so formulas shrink towards atoms.

Strategies
----------
:func:`systems`
    controlled transition systems (:class:`~tltcheck.system.CTS`) with knobs
    for states, inputs, nondeterminism, deadlock rate, label density and an
    optional grid structure.
:func:`formulas`
    LTL formulas over all operators, with operator weights and a size bound.
:func:`randltl_formulas`
    formulas from Spot's ``randltl`` with a drawn seed.
:func:`exact_formulas`
    the fragment on which the tree is exact (``p U q``, ``F p``, ``G p``,
    ``X p`` with state formulas ``p``, ``q``; docs/semantics.md §6).
:func:`exact_combinations`
    ``&``/``|`` combinations of state formulas and one formula of that
    fragment, where ``certified = root = W`` (docs/testing.md).
:func:`state_formulas`
    formulas without temporal operators.
:func:`lasso_words`
    ultimately periodic words ``u v^ω`` (:class:`LassoWord`).
:func:`cases`
    a system and a formula over its propositions (:class:`Case`).

Examples
--------
In a user's own test file::

    from hypothesis import given
    from tltcheck import strategies as tst
    from tltcheck.tlt.tree import build_tree

    @given(tst.cases(systems=tst.systems(max_states=6, deadlock_rate=0.1),
                     formulas=lambda ap: tst.formulas(ap, max_size=8)))
    def test_root_is_a_state_set(case):
        root = build_tree(case.system, case.formula).root
        assert root.shape == (case.system.n_states,)

The generators can be driven without Hypothesis, deterministically:

>>> src = RandomSource.for_case(seed=7, index=3)
>>> s = draw_system(src, min_states=2, max_states=4, ap=("a",))
>>> 2 <= s.n_states <= 4 and s.ap == ("a",)
True
>>> f = draw_formula(RandomSource.for_case(7, 3), ap=("a", "b"), max_size=6)
>>> from tltcheck.logic import formula_size
>>> formula_size(f) <= 6
True
"""

from __future__ import annotations

from .cases import Case, LassoWord, cases, draw_lasso, lasso_words
from .formulas import (DEFAULT_WEIGHTS, EXACT_SHAPES, FORMULA_GENERATORS, OPERATORS, draw_exact_combination,
                       draw_exact_formula, draw_formula, draw_randltl, draw_state_formula, exact_combinations,
                       exact_formulas, formula_text, formulas, randltl_formulas, state_formulas)
from .sources import RandomSource
from .systems import SYSTEM_GENERATORS, draw_system, systems

__all__ = [
    "Case",
    "LassoWord",
    "RandomSource",
    "OPERATORS",
    "DEFAULT_WEIGHTS",
    "EXACT_SHAPES",
    "systems",
    "formulas",
    "randltl_formulas",
    "exact_formulas",
    "exact_combinations",
    "state_formulas",
    "lasso_words",
    "cases",
    "draw_system",
    "draw_formula",
    "draw_randltl",
    "draw_exact_formula",
    "draw_exact_combination",
    "draw_state_formula",
    "draw_lasso",
    "SYSTEM_GENERATORS",
    "FORMULA_GENERATORS",
    "formula_text",
]
