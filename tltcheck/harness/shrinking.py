"""Greedy shrinking of a failing campaign case (docs/campaigns.md).

A case that violates a property is made smaller while it keeps failing:
fewer states, then a smaller formula (a subformula replaced by one of its
children or a constant), then fewer inputs, transitions and labels. Every
accepted candidate is smaller in the order (states, formula size, inputs,
transitions, labels), so shrinking terminates; candidates are tried in an
order fixed by their own text (never by Spot's history-dependent
identifiers), so a shrink is the same on every run.
"""

from __future__ import annotations

import json
import time
from typing import Callable, Iterable

import numpy as np
import spot

from ..logic import atoms, formula_size
from ..system import CTS
from .runner import CaseTimeout
from .strategies import Case, formula_text

__all__ = ["shrink_case", "measure"]


def _rebuild(f: spot.formula, kids: list[spot.formula]) -> spot.formula:
    k = f.kind()
    if f.size() == 0 or not kids:
        return f
    if len(list(f)) == 1 and k not in (spot.op_And, spot.op_Or):
        return spot.formula.unop(k, kids[0])
    if k in (spot.op_And, spot.op_Or):
        return spot.formula.multop(k, kids)
    return spot.formula.binop(k, kids[0], kids[1])


def _formula_candidates(f: spot.formula) -> list[spot.formula]:
    """Formulas obtained from ``f`` by replacing one subformula by a child or a constant."""
    out: list[spot.formula] = []
    kids = list(f)
    out.extend(kids)
    if f.kind() not in (spot.op_tt, spot.op_ff):
        out.extend((spot.formula.tt(), spot.formula.ff()))
    for i, c in enumerate(kids):
        for c2 in _formula_candidates(c):
            out.append(_rebuild(f, kids[:i] + [c2] + kids[i + 1:]))
    return out


def _edges(s: CTS) -> list[tuple[int, int, int]]:
    m = max(s.n_inputs, 1)
    return [(int(p) // m, int(p) % m, int(y)) for p, y in zip(s.pair_of_edge.tolist(), s.succ.tolist())]


def _make(n: int, m: int, edges: Iterable[tuple[int, int, int]], labels: np.ndarray, ap, name) -> CTS:
    e = list(edges)
    return CTS.from_edges(n, m, [a for a, _, _ in e], [b for _, b, _ in e], [c for _, _, c in e],
                          labels, ap, None, name)


def _system_candidates(s: CTS):
    """Smaller systems: one state, input, transition or label fewer (in that order)."""
    edges = _edges(s)
    n, m = s.n_states, s.n_inputs
    for x in reversed(range(n)):
        if n == 1:
            break
        ren = {y: (y if y < x else y - 1) for y in range(n) if y != x}
        ne = [(ren[a], u, ren[b]) for a, u, b in edges if a != x and b != x]
        yield _make(n - 1, m, ne, np.delete(s.labels, x, axis=0), s.ap, s.name)
    for u in reversed(range(m)):
        if m == 1:
            break
        ne = [(a, v if v < u else v - 1, b) for a, v, b in edges if v != u]
        yield _make(n, m - 1, ne, s.labels, s.ap, s.name)
    for i in reversed(range(len(edges))):
        yield _make(n, m, edges[:i] + edges[i + 1:], s.labels, s.ap, s.name)
    for x in range(n):
        for j in range(len(s.ap)):
            if s.labels[x, j]:
                lab = s.labels.copy()
                lab[x, j] = False
                yield _make(n, m, edges, lab, s.ap, s.name)


def measure(case: Case) -> tuple:
    s = case.system
    return (s.n_states, formula_size(case.formula), s.n_inputs, s.n_transitions, int(s.labels.sum()))


def shrink_case(case: Case, still_fails: Callable[[Case], bool], max_steps: int = 400,
                deadline: float | None = None) -> tuple[Case, dict]:
    """Greedy shrinking of a failing case.

    Tries, in order, smaller systems (fewer states, then inputs, transitions,
    labels) and smaller formulas (a subformula replaced by one of its
    children or a constant), keeping the first candidate that still fails,
    until none does, ``max_steps`` candidates have been evaluated, or the
    ``deadline`` (a :func:`time.monotonic` value) passes; then drops the
    propositions the formula no longer uses. Every kept
    candidate is smaller in the order (states, formula size, inputs,
    transitions, labels), so shrinking terminates.

    Returns
    -------
    (Case, dict)
        The smallest failing case found and statistics (``evaluations``,
        ``accepted``, ``complete``: whether a fixpoint was reached).

    Examples
    --------
    >>> from tltcheck.system import CTS
    >>> s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 2], {"a": [2]})
    >>> small, stats = shrink_case(Case(s, spot.formula("F a & G !a")), lambda c: c.system.n_states >= 2)
    >>> small.system.n_states, str(small.formula), stats["complete"]
    (2, '0', True)
    """
    best = case
    evaluations = accepted = 0
    complete = False
    seen: set = set()

    def candidates(c: Case):
        for s2 in _system_candidates(c.system):
            yield Case(s2, c.formula, c.meta)
        # sorted by their own text, not Spot's history-dependent identifiers
        for f2 in sorted(set(_formula_candidates(c.formula)), key=lambda g: (formula_size(g), formula_text(g))):
            if formula_size(f2) < formula_size(c.formula):
                yield Case(c.system, f2, c.meta)

    try:
        while True:
            improved = False
            for cand in candidates(best):
                if evaluations >= max_steps or (deadline is not None and time.monotonic() > deadline):
                    raise StopIteration
                if not measure(cand) < measure(best):
                    continue
                key = (json.dumps(cand.system.to_dict(), sort_keys=True), formula_text(cand.formula))
                if key in seen:
                    continue
                seen.add(key)
                evaluations += 1
                try:
                    ok = still_fails(cand)
                except (KeyboardInterrupt, CaseTimeout, MemoryError):
                    raise
                except Exception:
                    ok = False  # never shrink into a different failure (a crash of the pipeline)
                if ok:
                    best, improved = cand, True
                    accepted += 1
                    break
            if not improved:
                complete = True
                break
    except (StopIteration, CaseTimeout):
        pass
    # last, cosmetic: drop the propositions the formula does not use
    used = set(atoms(best.formula))
    keep = [j for j, a in enumerate(best.system.ap) if a in used]
    if len(keep) < len(best.system.ap) and (deadline is None or time.monotonic() < deadline):
        s = best.system
        cand = Case(s.with_labels(s.labels[:, keep], [s.ap[j] for j in keep]), best.formula, best.meta)
        try:
            if still_fails(cand):
                best = cand
        except (KeyboardInterrupt, CaseTimeout, MemoryError):
            raise
        except Exception:
            pass
    return best, {"evaluations": evaluations, "accepted": accepted, "complete": complete}
