"""Deciding a lasso word against a formula with Spot (an independent oracle)."""

import spot


def letter_formula(letter, ap) -> str:
    return " & ".join(a if a in letter else f"!{a}" for a in ap) or "1"


def word_text(prefix, cycle, ap) -> str:
    pre = "".join(f"{letter_formula(l, ap)}; " for l in prefix)
    return pre + "cycle{" + "; ".join(letter_formula(l, ap) for l in cycle) + "}"


def satisfies(formula, prefix, cycle, ap) -> bool:
    """Does the word prefix·cycle^ω satisfy the formula?  (Spot: word automaton ∩ formula automaton.)"""
    f = spot.formula(str(formula))
    w = spot.parse_word(word_text(prefix, cycle, ap))
    return w.as_automaton().intersects(spot.translate(f))


def shift(prefix, cycle):
    """The word without its first letter."""
    if prefix:
        return list(prefix[1:]), list(cycle)
    return [], list(cycle[1:]) + [cycle[0]]
