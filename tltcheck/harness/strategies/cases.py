"""Strategies for lasso words and for (system, formula) cases."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import spot
from hypothesis import strategies as st

from ...errors import InvalidArgument
from ...system import CTS
from .formulas import formula_text
from .formulas import formulas as _formulas
from .sources import _check_ap, _check_rate, _from_draw, _Source
from .systems import systems as _systems

__all__ = ["LassoWord", "lasso_words", "draw_lasso", "Case", "cases"]


# -------------------------------------------------------------------- words
@dataclass(frozen=True)
class LassoWord:
    """An ultimately periodic word ``prefix · cycle^ω`` over sets of propositions.

    Examples
    --------
    >>> w = LassoWord((frozenset({"a"}),), (frozenset(), frozenset({"b"})), ("a", "b"))
    >>> w.to_spot()
    'a & !b; cycle{!a & !b; !a & b}'
    >>> w.satisfies("a & X G F b"), w.satisfies("G a")
    (True, False)
    """

    prefix: tuple[frozenset, ...]
    cycle: tuple[frozenset, ...]
    ap: tuple[str, ...]

    def __post_init__(self) -> None:
        if not self.cycle:
            raise InvalidArgument("the cycle of a lasso word must not be empty")

    def letter(self, i: int) -> frozenset:
        """The ``i``-th letter (0-based)."""
        if i < len(self.prefix):
            return self.prefix[i]
        return self.cycle[(i - len(self.prefix)) % len(self.cycle)]

    def _letter_text(self, s: frozenset) -> str:
        return " & ".join(a if a in s else f"!{a}" for a in self.ap) or "1"

    def to_spot(self) -> str:
        """The word in Spot's syntax (``spot.parse_word``)."""
        pre = "".join(self._letter_text(s) + "; " for s in self.prefix)
        return pre + "cycle{" + "; ".join(self._letter_text(s) for s in self.cycle) + "}"

    def satisfies(self, formula: str | spot.formula) -> bool:
        """Whether the word satisfies ``formula``, decided by Spot."""
        f = spot.formula(formula) if isinstance(formula, str) else formula
        d = spot.make_bdd_dict()
        aut = spot.parse_word(self.to_spot(), d).as_automaton()
        neg = spot.translate(spot.formula.Not(f), dict=d)
        return not aut.intersects(neg)

    def to_dict(self) -> dict:
        return {"prefix": [sorted(s) for s in self.prefix], "cycle": [sorted(s) for s in self.cycle], "ap": list(self.ap)}


def draw_lasso(src: _Source, *, ap: Sequence[str] = ("a", "b"), max_prefix: int = 3, max_cycle: int = 3,
               density: float = 0.5) -> LassoWord:
    """Draw one lasso word (behind :func:`lasso_words`)."""
    ap = _check_ap(ap)
    if max_prefix < 0 or max_cycle < 1:
        raise InvalidArgument("max_prefix must be >= 0 and max_cycle >= 1")
    n_pre = src.integer(0, max_prefix)
    n_cyc = src.integer(1, max_cycle)

    def letter() -> frozenset:
        return frozenset(a for a in ap if src.chance(density))

    prefix = tuple(letter() for _ in range(n_pre))
    return LassoWord(prefix, tuple(letter() for _ in range(n_cyc)), ap)


def lasso_words(ap: Sequence[str] = ("a", "b"), *, max_prefix: int = 3, max_cycle: int = 3,
                density: float = 0.5) -> st.SearchStrategy[LassoWord]:
    """Strategy for lasso words; shrinks to an empty prefix and a one-letter, empty-set cycle.

    Examples
    --------
    >>> from hypothesis import find
    >>> w = find(lasso_words(["a"]), lambda w: len(w.cycle) > 1)
    >>> w.to_spot().startswith("cycle{") or w.to_spot().endswith("}")   # typically cycle{!a; !a}
    True
    """
    ap = _check_ap(ap)
    _check_rate("density", density)
    if max_prefix < 0 or max_cycle < 1:
        raise InvalidArgument("max_prefix must be >= 0 and max_cycle >= 1")

    return _from_draw(draw_lasso, ap=ap, max_prefix=max_prefix, max_cycle=max_cycle, density=density)


# -------------------------------------------------------------------- cases
@dataclass(eq=False)
class Case:
    """A system and a formula over its propositions.

    Attributes
    ----------
    system : CTS
    formula : spot.formula
    meta : dict
        Where the case came from (campaign, seed, index), JSON-ready.
    """

    system: CTS
    formula: spot.formula
    meta: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready record (the system in ``tltcheck.cts/1``)."""
        return {"formula": formula_text(self.formula), "system": self.system.to_dict(), "meta": dict(self.meta)}

    @classmethod
    def from_dict(cls, data: Mapping, source: str = "<dict>") -> "Case":
        from ...logic import parse

        system = CTS.from_dict(data["system"], source)
        return cls(system, parse(data["formula"], system.ap), dict(data.get("meta", {})))

    def __repr__(self) -> str:
        s = self.system
        return f"Case({s.n_states} states, {s.n_inputs} inputs, {s.n_transitions} transitions, {str(self.formula)!r})"


def cases(systems: st.SearchStrategy[CTS] | None = None,
          formulas: Callable[[tuple[str, ...]], st.SearchStrategy[spot.formula]] | st.SearchStrategy[spot.formula] | None = None,
          ) -> st.SearchStrategy[Case]:
    """Strategy for (system, formula) cases: the system first, then a
    formula over the system's propositions.

    Parameters
    ----------
    systems : SearchStrategy of CTS, optional
        Default :func:`systems` with its defaults.
    formulas : callable or SearchStrategy, optional
        A function from the system's propositions to a formula strategy, or
        a fixed formula strategy. Default ``lambda ap: formulas(ap)``.

    Examples
    --------
    >>> from hypothesis import find
    >>> from tltcheck.harness.strategies import systems, exact_formulas
    >>> from tltcheck.logic import formula_size
    >>> c = find(cases(systems(max_states=3), lambda ap: exact_formulas(ap)), lambda c: c.system.n_states > 1)
    >>> c.system.n_states > 1, formula_size(c.formula) <= 8   # typically 2 states and Fa
    (True, True)
    """
    sys_st = _systems() if systems is None else systems
    if formulas is None:
        formulas = _formulas
    fml = formulas

    @st.composite
    def _cases(draw):
        system = draw(sys_st)
        f = draw(fml if isinstance(fml, st.SearchStrategy) else fml(system.ap))
        return Case(system, f)

    return _cases()

