"""Formula sets of the corpora: Spot's pattern families, the Manna–Pnueli classes, atom mapping.

Spot's patterns (:mod:`spot.gen`, the families of ``genltl``) are written over
``p0, p1, …``; :func:`map_atoms` renames them onto a system's propositions and
refuses (returns None) when there are too few, since folding two atoms onto one
proposition would change the formula's meaning and its class.
:func:`formula_class` names a formula's class as the reports group them.
"""

from __future__ import annotations

import re
from typing import Sequence

import spot
import spot.gen as sgen

from ..errors import InvalidArgument

__all__ = ["FAMILIES", "FORMULA_CLASSES", "formula_class", "pattern_family", "map_atoms"]

#: Short names of the pattern families of :mod:`spot.gen` (any other
#: ``LTL_*`` family of ``spot.gen`` may be named in full).
FAMILIES = {
    "dac": "LTL_DAC_PATTERNS",   # Dwyer, Avrunin, Corbett: property specification patterns
    "eh": "LTL_EH_PATTERNS",     # Etessami, Holzmann
    "sb": "LTL_SB_PATTERNS",     # Somenzi, Bloem
    "p": "LTL_P_PATTERNS",       # Pelánek (BEEM)
    "hkrss": "LTL_HKRSS_PATTERNS",
    "lily": "LTL_LILY_PATTERNS",
}

#: Spot's letters (:func:`spot.mp_class`) and the names the reports use. ``B``
#: ("bottom") are the formulas that are both safety and guarantee.
FORMULA_CLASSES = {
    "B": "safety∩guarantee",
    "S": "safety",
    "G": "guarantee",
    "O": "obligation",
    "P": "persistence",
    "R": "recurrence",
    "T": "reactivity",
}

_ATOM = re.compile(r"^p(\d+)$")


def formula_class(formula: str | spot.formula) -> str:
    """The class of ``formula`` in the Manna–Pnueli hierarchy, as Spot decides it.

    Examples
    --------
    >>> [formula_class(f) for f in ["a", "G a", "F a", "G a | F b", "F G a", "G F a", "G F a -> G F b"]]
    ['safety∩guarantee', 'safety', 'guarantee', 'obligation', 'persistence', 'recurrence', 'reactivity']
    """
    f = spot.formula(str(formula))  # a copy: Spot's algorithms may rebind their argument
    return FORMULA_CLASSES[spot.mp_class(f)]


def pattern_family(family: str, limit: int = 0) -> list[tuple[str, spot.formula]]:
    """The formulas of a :mod:`spot.gen` pattern family, as ``(source, formula)``.

    ``source`` is ``"<family name>:<number>"`` (Spot's numbering, from 1).

    Examples
    --------
    >>> [(s, str(f)) for s, f in pattern_family("dac", 2)]
    [('dac-patterns:1', 'G!p0'), ('dac-patterns:2', 'Fp0 -> (!p1 U p0)')]
    """
    const = FAMILIES.get(family, family)
    if not const.startswith("LTL_") or not hasattr(sgen, const):
        raise InvalidArgument(f"unknown pattern family {family!r}; known: {', '.join(FAMILIES)} "
                              "or a spot.gen LTL_* name")
    from ..limits import check_size
    from ..limits import limit as size_limit

    pid = getattr(sgen, const)
    label = sgen.ltl_pattern_name(pid)
    most = size_limit("max_family")
    check_size(f"formulas of family {family!r}", limit, "max_family")
    if not limit and sgen.ltl_pattern_max(pid) == 0:  # LTL_AND_F, ...: a family without end
        raise InvalidArgument(f"pattern family {family!r} has no last formula: give per_family "
                              f"(at most {most}: TLTCHECK_MAX_FAMILY; tltcheck docs limits)")
    out = []
    i = 1
    while not limit or i <= limit:
        if i > most:
            raise InvalidArgument(f"pattern family {family!r} has more than {most} formulas: give per_family "
                                  "(at most TLTCHECK_MAX_FAMILY; tltcheck docs limits)")
        try:
            f = sgen.ltl_pattern(pid, i)
        except (RuntimeError, ValueError, IndexError):
            break  # the family has no formula i: it is exhausted
        out.append((f"{label}:{i}", f))
        i += 1
    return out


def map_atoms(formula: spot.formula, propositions: Sequence[str]) -> spot.formula | None:
    """Rename the pattern atoms ``p<i>`` of ``formula`` to ``propositions[i]``.

    Returns None when the formula needs more propositions than there are
    (see the module docstring). Atoms not of the form ``p<i>`` are kept.

    Examples
    --------
    >>> str(map_atoms(spot.formula("p0 U (p1 & G p0)"), ["goal", "safe"]))
    'goal U (safe & Ggoal)'
    >>> map_atoms(spot.formula("p0 U p2"), ["goal", "safe"]) is None
    True
    """
    names: dict[str, str] = {}
    for a in spot.atomic_prop_collect(formula):
        m = _ATOM.match(a.ap_name())
        if m is None:
            continue
        i = int(m.group(1))
        if i >= len(propositions):
            return None
        names[a.ap_name()] = propositions[i]

    def go(g: spot.formula) -> spot.formula:
        if g.kind() == spot.op_ap:
            return spot.formula.ap(names.get(g.ap_name(), g.ap_name()))
        return g.map(go)

    return go(formula)
