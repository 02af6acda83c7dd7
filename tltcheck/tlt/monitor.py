"""The task monitor: LTL progression with a canonical boolean form (docs/semantics.md §5).

``progress(ψ, σ)`` is the formula a word must satisfy from its second letter
when its first letter is ``σ``:  ``σ w ⊨ ψ  iff  w ⊨ progress(ψ, σ)``.
Fulfilled subformulas drop out (they become ``true``), violated ones become
``false``.

Progression alone does not keep the set of tasks finite
(``F((q | F!p) R Fq)`` grows without bound under constant propagation), so
the boolean structure *around* the temporal subformulas is put in a
canonical form: a BDD whose variables are the maximal temporal subformulas
and the atoms, turned back into a formula (an irredundant sum of products).
The temporal subformulas themselves are never rewritten — the tree depends
on their syntax. Spot's LTL simplifier is offered as the named option
``"spot"``; ``"none"`` keeps only Spot's constant propagation.

Examples
--------
>>> import spot
>>> from tltcheck.logic import canonical_text   # str() orders & by creation: process-dependent
>>> mon = Monitor()
>>> psi = spot.formula("(a U b) & G c")
>>> canonical_text(mon.progress(psi, {"a", "c"}))
'(a U b) & Gc'
>>> canonical_text(mon.progress(psi, {"b", "c"}))
'Gc'
>>> canonical_text(mon.progress(psi, {"b"}))
'0'
"""

from __future__ import annotations

from typing import Iterable

import spot
import buddy  # noqa: E402  (spot must be imported first)

from ..errors import InvalidArgument
from ..logic import _OP_STRONG_X, to_tree_form

__all__ = ["Monitor", "SIMPLIFY_MODES", "progress"]

SIMPLIFY_MODES = ("bdd", "none", "spot")

_F = spot.formula


def progress(f: spot.formula, letter: Iterable[str]) -> spot.formula:
    """Plain LTL progression of ``f`` through one letter (a set of true
    propositions), with Spot's constant propagation only.

    Examples
    --------
    >>> str(progress(spot.formula("X a | F b"), {"a"}))
    'a | Fb'
    """
    return _progress(f, frozenset(letter))


def _progress(f: spot.formula, sigma: frozenset) -> spot.formula:
    k = f.kind()
    if k == spot.op_tt or k == spot.op_ff:
        return f
    if k == spot.op_ap:
        return _F.tt() if f.ap_name() in sigma else _F.ff()
    if k == spot.op_Not:
        # negation normal form: the operand is an atom
        return _F.ff() if f[0].ap_name() in sigma else _F.tt()
    if k == spot.op_And:
        return _F.And([_progress(g, sigma) for g in f])
    if k == spot.op_Or:
        return _F.Or([_progress(g, sigma) for g in f])
    if k == spot.op_X or k == _OP_STRONG_X:
        return f[0]
    if k == spot.op_F:
        return _F.Or([_progress(f[0], sigma), f])
    if k == spot.op_G:
        return _F.And([_progress(f[0], sigma), f])
    if k == spot.op_U:
        return _F.Or([_progress(f[1], sigma), _F.And([_progress(f[0], sigma), f])])
    if k == spot.op_W:
        return _F.Or([_progress(f[1], sigma), _F.And([_progress(f[0], sigma), f])])
    if k == spot.op_R:
        return _F.And([_progress(f[1], sigma), _F.Or([_progress(f[0], sigma), f])])
    if k == spot.op_M:
        return _F.And([_progress(f[1], sigma), _F.Or([_progress(f[0], sigma), f])])
    raise InvalidArgument(f"cannot progress {str(f)!r}: not an LTL formula in negation normal form")


class Monitor:
    """Progression with memoisation and a canonical boolean form.

    One instance keeps one BDD variable order, so equal boolean functions of
    the same temporal subformulas give the *same* formula object: the
    controller's memory is then a finite set of tasks and configurations of
    a closed loop can be compared with ``==``.

    Parameters
    ----------
    simplify : {"bdd", "none", "spot"}
        ``"bdd"`` (default) canonical boolean form over temporal
        subformulas; ``"none"`` Spot's constant propagation only;
        ``"spot"`` the canonical form followed by Spot's LTL simplifier
        (rewrites temporal subformulas: changes the tree, measured as a variant).
    """

    def __init__(self, simplify: str = "bdd"):
        if simplify not in SIMPLIFY_MODES:
            raise InvalidArgument(f"simplify must be one of {SIMPLIFY_MODES}, not {simplify!r}")
        self.simplify = simplify
        self._dict = spot.make_bdd_dict()
        self._owner = spot.make_twa_graph(self._dict)
        self._var_of: dict[spot.formula, int] = {}
        self._atom_of_name: dict[str, spot.formula] = {}
        self._canon: dict[spot.formula, spot.formula] = {}
        self._prog: dict[tuple[spot.formula, frozenset], spot.formula] = {}
        self._simplifier = spot.tl_simplifier() if simplify == "spot" else None

    # ---------------------------------------------------------- canonical form
    def _var(self, atom: spot.formula) -> int:
        v = self._var_of.get(atom)
        if v is None:
            # every variable, atoms included, gets a private name: a proposition
            # may be called anything, even like a generated name, and two
            # variables with one name would be one BDD variable
            name = f"v{len(self._var_of)}"
            v = self._owner.register_ap(name)
            self._var_of[atom] = v
            self._atom_of_name[name] = atom
        return v

    def _to_bdd(self, f: spot.formula):
        k = f.kind()
        if k == spot.op_tt:
            return buddy.bddtrue
        if k == spot.op_ff:
            return buddy.bddfalse
        if k == spot.op_And:
            b = buddy.bddtrue
            for g in f:
                b = b & self._to_bdd(g)
            return b
        if k == spot.op_Or:
            b = buddy.bddfalse
            for g in f:
                b = b | self._to_bdd(g)
            return b
        if k == spot.op_Not:
            return buddy.bdd_nithvar(self._var(f[0]))
        return buddy.bdd_ithvar(self._var(f))

    def _factored(self, b) -> spot.formula:
        """The literals every satisfying assignment shares, conjoined with an
        irredundant sum of products of the rest: a function of the BDD only,
        and it keeps ``φ1 ∧ (φ2 ∨ φ3) ∧ φ4`` in that shape rather than
        multiplying it out."""
        if b == buddy.bddtrue or b == buddy.bddfalse:
            return spot.bdd_to_formula(b, self._dict)
        must = buddy.bddtrue
        sup = buddy.bdd_support(b)
        while sup != buddy.bddtrue:
            v = buddy.bdd_var(sup)
            pos, neg = buddy.bdd_ithvar(v), buddy.bdd_nithvar(v)
            if (b & neg) == buddy.bddfalse:
                must = must & pos
            elif (b & pos) == buddy.bddfalse:
                must = must & neg
            sup = buddy.bdd_high(sup)
        rest = buddy.bdd_restrict(b, must)
        return spot.formula.And([spot.bdd_to_formula(must, self._dict), spot.bdd_to_formula(rest, self._dict)])

    def _from_formula_of_vars(self, g: spot.formula) -> spot.formula:
        if g.kind() == spot.op_ap:
            return self._atom_of_name[g.ap_name()]
        return g.map(self._from_formula_of_vars)

    def canonical(self, f: spot.formula) -> spot.formula:
        """The canonical form of ``f`` (identity for ``simplify="none"``)."""
        if self.simplify == "none":
            return f
        out = self._canon.get(f)
        if out is None:
            out = self._from_formula_of_vars(self._factored(self._to_bdd(f)))
            if self._simplifier is not None:
                # Spot's simplifier writes W, R, M (``(a U b) | G a`` -> ``a W b``):
                # back to the operators the tree knows
                out = to_tree_form(self._simplifier.simplify(out))
            self._canon[f] = out
            self._canon.setdefault(out, out)
        return out

    # -------------------------------------------------------------- progress
    def progress(self, f: spot.formula, letter: Iterable[str]) -> spot.formula:
        """Progress ``f`` through ``letter`` and put the result in canonical form."""
        sigma = frozenset(letter)
        key = (f, sigma)
        out = self._prog.get(key)
        if out is None:
            out = self.canonical(_progress(f, sigma))
            self._prog[key] = out
        return out
