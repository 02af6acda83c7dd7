"""Spot's deterministic parity automaton, tabulated on a system's letters (docs/semantics.md §3).

Both solvers of the automaton baseline start here: the formula is translated
by Spot into a deterministic, complete, coloured ``parity max odd``
automaton, and its transition function is evaluated once per *distinct*
label vector of the system (the edge guards are walked as BDDs on all
letters at once), giving dense tables ``δ(q, ℓ)`` and ``colour(q, ℓ)``.

Examples
--------
>>> from tltcheck.system import CTS
>>> s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1]})
>>> pa = translate(s, spot.formula("G a"))
>>> pa.n_states, pa.letters.tolist(), pa.step(pa.initial, 1) == pa.initial
(2, [[False], [True]], True)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import spot  # spot before buddy: spottl ships buddy inside the spot package
import buddy

from ..logic import translate as translate_safely
from ..system import CTS

__all__ = ["ParityAutomaton", "translate"]


# --------------------------------------------------------------- automaton
@dataclass(frozen=True, eq=False)
class ParityAutomaton:
    """A deterministic complete parity automaton as dense tables over letters.

    Attributes
    ----------
    aut : spot.twa_graph
        The automaton Spot produced (``parity max odd``, coloured, complete).
    ap : tuple of str
        The propositions the automaton reads (a subset of the formula's).
    n_states, n_colours, initial : int
    letters : ndarray of bool, shape (n_letters, len(ap))
        The distinct label vectors of the system, projected on ``ap``.
    letter_of_state : ndarray of int, shape (n_system_states,)
        Index into ``letters`` of ``L(x)``.
    delta, colour : ndarray of int, shape (n_states, n_letters)
        ``δ(q, ℓ)`` and the colour of that transition.
    """

    aut: Any
    ap: tuple[str, ...]
    n_states: int
    n_colours: int
    initial: int
    letters: np.ndarray
    letter_of_state: np.ndarray
    delta: np.ndarray
    colour: np.ndarray

    def step(self, q: int, x: int) -> int:
        """``δ(q, L(x))``."""
        return int(self.delta[q, self.letter_of_state[x]])


def _parity_automaton(f: spot.formula) -> Any:
    """Spot's deterministic complete coloured ``parity max odd`` automaton for ``f``."""
    aut = translate_safely(f, "parity max odd", "deterministic", "colored", "complete")
    ok, is_max, is_odd = aut.acc().is_parity()
    coloured = all(len(list(e.acc.sets())) == 1 for e in aut.edges())
    if not (ok and is_max and is_odd) or aut.num_sets() == 0 or not coloured:
        # Spot 2.13 may ignore "colored" (e.g. for GFa M FX(a R Xb) it returns
        # "Fin(0) | Inf(1)" with an uncoloured transient edge): normalise here
        aut = spot.change_parity(aut, spot.parity_kind_max, spot.parity_style_odd)
        aut = spot.colorize_parity(aut, True)
    if not spot.is_deterministic(aut) or not spot.is_complete(aut):
        raise AssertionError(f"Spot returned a non-deterministic or incomplete automaton for {f}")
    return aut


def _eval_bdd(cond: Any, letters: np.ndarray, column_of_var: dict[int, int], memo: dict[int, np.ndarray]) -> np.ndarray:
    """Boolean mask over ``letters``: which letters satisfy the BDD ``cond``.

    Walks the BDD once; each node costs one ``np.where`` over all letters,
    so a guard is evaluated on every letter at the price of its node count.
    """
    key = cond.id()
    hit = memo.get(key)
    if hit is not None:
        return hit
    if cond == buddy.bddtrue:
        out = np.ones(len(letters), dtype=bool)
    elif cond == buddy.bddfalse:
        out = np.zeros(len(letters), dtype=bool)
    else:
        col = letters[:, column_of_var[buddy.bdd_var(cond)]]
        hi = _eval_bdd(buddy.bdd_high(cond), letters, column_of_var, memo)
        lo = _eval_bdd(buddy.bdd_low(cond), letters, column_of_var, memo)
        out = np.where(col, hi, lo)
    memo[key] = out
    return out


def translate(system: CTS, formula: spot.formula) -> ParityAutomaton:
    """Translate ``formula`` and tabulate its transitions on the system's letters.

    Examples
    --------
    >>> from tltcheck.system import CTS
    >>> s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1], "b": []})
    >>> pa = translate(s, spot.formula("F a"))
    >>> pa.ap, pa.letters.tolist(), pa.letter_of_state.tolist()
    (('a',), [[False], [True]], [0, 1])
    """
    aut = _parity_automaton(formula)
    ap = tuple(a.ap_name() for a in aut.ap())  # bare names: str() quotes names like "a b"
    cols = [system.ap_index(a) for a in ap]
    projected = system.labels[:, cols] if cols else np.zeros((system.n_states, 0), dtype=bool)
    if system.n_states and 0 < len(ap) < 63:
        # one integer per row, the first proposition most significant: the same
        # (lexicographic) order as unique over rows, at a 1-D sort's cost
        weights = np.left_shift(np.uint64(1), np.arange(len(ap) - 1, -1, -1, dtype=np.uint64))
        keys = projected.astype(np.uint64) @ weights
        ukeys, letter_of_state = np.unique(keys, return_inverse=True)
        letters = ((ukeys[:, None] & weights[None, :]) != 0)
    elif system.n_states:
        letters, letter_of_state = np.unique(projected, axis=0, return_inverse=True)
        letter_of_state = letter_of_state.reshape(-1)
    else:
        letters, letter_of_state = np.zeros((0, len(ap)), dtype=bool), np.zeros(0, dtype=np.int64)
    bdict = aut.get_dict()
    column_of_var = {bdict.varnum(a): i for i, a in enumerate(aut.ap())}
    Q, nl = aut.num_states(), len(letters)
    delta = np.full((Q, nl), -1, dtype=np.int64)
    colour = np.full((Q, nl), -1, dtype=np.int64)
    memo: dict[int, np.ndarray] = {}
    for e in aut.edges():
        mask = _eval_bdd(e.cond, letters, column_of_var, memo)
        sets = list(e.acc.sets())
        if len(sets) != 1:
            raise AssertionError(f"edge {e.src}->{e.dst} has colours {sets}; expected exactly one")
        if np.any(delta[e.src, mask] >= 0):
            raise AssertionError("the automaton is not deterministic on the system's letters")
        delta[e.src, mask] = e.dst
        colour[e.src, mask] = sets[0]
    if np.any(delta < 0):
        raise AssertionError("the automaton is not complete on the system's letters")
    return ParityAutomaton(aut, ap, Q, int(aut.num_sets()), int(aut.get_init_state_number()),
                           letters, letter_of_state.astype(np.int64), delta, colour)
