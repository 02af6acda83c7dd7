"""The LTL front end on Spot (docs/semantics.md §2).

Formulas are written in Spot's LTL syntax and parsed by Spot. This module
turns text into a checked :class:`spot.formula` (with errors that give the
column of a syntax error, name an unknown proposition, or refuse PSL/SERE),
puts it in negation normal form, and rewrites every LTL operator into the
operators the tree knows (docs/semantics.md §2)::

    F p = true U p        p W q = (p U q) | G p
    p R q = q W (p & q)   p M q = q U (p & q)     X[!] p = X p

Spot keeps ``true U p`` as ``F p``; the tree reads ``F p`` as that until.

Examples
--------
>>> f = parse("a W !(b | X c)", ap=["a", "b", "c"])
>>> to_tree_form(f) == parse("(a U (!b & X !c)) | G a")
True
>>> parse("a U d", ap=["a"])
Traceback (most recent call last):
...
tltcheck.errors.UnknownPropositionError: unknown atomic proposition 'd' (the system defines: a)
"""

from __future__ import annotations

import re
from functools import lru_cache
from typing import Iterable

import spot

from .errors import FormulaError, UnknownPropositionError

__all__ = [
    "parse",
    "nnf",
    "atoms",
    "nesting_depth",
    "to_tree_form",
    "is_state_formula",
    "rename_literals",
    "formula_size",
    "canonical_text",
    "display_text",
    "translate",
    "TEMPORAL_KINDS",
]

#: Spot's kind of ``X[!]`` (its Python binding exports no ``op_strong_X`` name).
_OP_STRONG_X = spot.formula("X[!]a").kind()

#: Spot kinds of the temporal operators (everything that is not boolean or an atom).
TEMPORAL_KINDS = frozenset(
    {spot.op_X, _OP_STRONG_X, spot.op_F, spot.op_G, spot.op_U, spot.op_W, spot.op_R, spot.op_M}
)



def _syntax_message(text: str, spot_message: str) -> str:
    """One line from Spot's multi-line diagnostic: column and first message."""
    lines = [ln for ln in spot_message.splitlines() if ln.strip()]
    col = None
    msg = "syntax error"
    for i, ln in enumerate(lines):
        if ln.startswith(">>> ") and i + 2 < len(lines) + 1:
            caret = lines[i + 1] if i + 1 < len(lines) else ""
            if "^" in caret:
                col = caret.index("^") - 4 + 1
                msg = lines[i + 2].strip() if i + 2 < len(lines) else msg
                break
    where = f" at column {col}" if col is not None else ""
    return f"syntax error in formula {_excerpt(text, col)}{where}: {msg}"


#: How much of a formula an error message quotes (a 60 KB formula is not echoed whole).
EXCERPT = 80


def _excerpt(text: str, col: int | None) -> str:
    """``text`` quoted, or, when it is longer than :data:`EXCERPT` characters, the part
    around column ``col`` (1-based), with the formula's length and where the part starts.

    >>> _excerpt("F a", 2)
    "'F a'"
    >>> _excerpt("a & " * 50 + "(", 201)
    "...' & a & a & a & a & a & a & a & a & a & a & a & a & a & a & a & a & a & a & a & (' (201 characters; from column 122)"
    """
    if len(text) <= EXCERPT:
        return repr(text)
    at = (col or 1) - 1
    lo = max(0, min(at - EXCERPT // 2, len(text) - EXCERPT))
    part = text[lo:lo + EXCERPT]
    return (f"{'...' if lo else ''}{part!r}{'...' if lo + EXCERPT < len(text) else ''} "
            f"({len(text)} characters; from column {lo + 1})")


def parse(text: str, ap: Iterable[str] | None = None) -> spot.formula:
    """Parse an LTL formula with Spot and check it against the propositions ``ap``.

    Parameters
    ----------
    text : str
        A formula in Spot's LTL syntax.
    ap : iterable of str, optional
        The propositions the system defines; a formula naming another one is
        refused. ``None`` accepts any proposition.

    Raises
    ------
    FormulaError
        on a syntax error (with its column) or a PSL/SERE operator.
    UnknownPropositionError
        when the formula names a proposition outside ``ap``.
    """
    if isinstance(text, spot.formula):
        f = text
    else:
        if not isinstance(text, str):
            from .arguments import type_error

            raise type_error("formula", text, "a string or a spot.formula")
        if not text.strip():
            raise FormulaError("the formula is empty")
        try:
            f = spot.formula(text)
        except SyntaxError as exc:
            raise FormulaError(_syntax_message(text, str(exc))) from None
    if not f.is_ltl_formula():
        raise FormulaError(f"formula {str(f)!r} uses PSL/SERE operators; only LTL is accepted")
    depth = nesting_depth(f)
    from .limits import limit

    if depth > limit("max_depth"):
        # the tree, the monitor and the checker recurse on the formula: refuse before the stack overflows
        raise FormulaError(f"the formula is nested {depth} levels deep, over the limit of {limit('max_depth')} "
                           "(set TLTCHECK_MAX_DEPTH to raise it; tltcheck docs limits)")
    if ap is not None:
        known = tuple(ap)
        for a in atoms(f):
            if a not in known:
                raise UnknownPropositionError(a, known)
    return f


def nesting_depth(f: spot.formula) -> int:
    """Operators on the longest path from the root of ``f`` to a leaf, plus one (iteratively: no recursion).

    Examples
    --------
    >>> nesting_depth(spot.formula("a")), nesting_depth(spot.formula("X X a | b"))
    (1, 4)
    """
    best = 0
    stack = [(f, 1)]
    while stack:
        g, d = stack.pop()
        best = max(best, d)
        stack.extend((c, d + 1) for c in g)
    return best


def atoms(f: spot.formula) -> list[str]:
    """Names of the atomic propositions of ``f``, sorted."""
    return sorted(a.ap_name() for a in spot.atomic_prop_collect(f))


def nnf(f: spot.formula) -> spot.formula:
    """Negation normal form (negations on atoms only; ``-> <-> xor`` expanded)."""
    return spot.negative_normal_form(f)


@lru_cache(maxsize=65536)
def _tree_form(f: spot.formula) -> spot.formula:
    k = f.kind()
    if k in (spot.op_tt, spot.op_ff, spot.op_ap, spot.op_Not):
        return f
    kids = [_tree_form(c) for c in f]
    F = spot.formula
    if k == spot.op_And:
        return F.And(kids)
    if k == spot.op_Or:
        return F.Or(kids)
    if k in (spot.op_X, _OP_STRONG_X):
        # on infinite words the strong and the weak next coincide
        return F.X(kids[0])
    if k == spot.op_F:
        return F.F(kids[0])
    if k == spot.op_G:
        return F.G(kids[0])
    if k == spot.op_U:
        return F.U(kids[0], kids[1])
    if k == spot.op_W:
        p, q = kids
        return F.Or([F.U(p, q), F.G(p)])
    if k == spot.op_R:
        p, q = kids  # p R q = q W (p & q)
        pq = F.And([p, q])
        return F.Or([F.U(q, pq), F.G(q)])
    if k == spot.op_M:
        p, q = kids  # p M q = q U (p & q)
        return F.U(q, F.And([p, q]))
    raise FormulaError(f"operator {f.kindstr()} of {str(f)!r} is not LTL")


def to_tree_form(f: spot.formula) -> spot.formula:
    """NNF over the tree's operators only: ``tt ff a !a & | X U G`` (and ``F``
    standing for ``true U``)."""
    return _tree_form(nnf(f))


def is_state_formula(f: spot.formula) -> bool:
    """True when ``f`` has no temporal operator."""
    return f.is_boolean()


def formula_size(f: spot.formula) -> int:
    """Number of nodes of the formula's syntax DAG counted as a tree."""
    return 1 + sum(formula_size(c) for c in f)


def rename_literals(f: spot.formula, positive: dict[str, str], negative: dict[str, str]) -> spot.formula:
    """Rename the propositions of an NNF formula by polarity.

    A positive occurrence ``a`` becomes ``positive[a]`` and a negated one
    ``!a`` becomes ``!negative[a]`` (the inner and outer labellings of a
    region, docs/semantics.md §7). Propositions in neither map are left alone.

    Examples
    --------
    >>> str(rename_literals(parse("a U !a"), {"a": "a_in"}, {"a": "a_out"}))
    'a_in U !a_out'
    """
    f = nnf(f)

    def go(g: spot.formula) -> spot.formula:
        k = g.kind()
        if k == spot.op_ap:
            return spot.formula.ap(positive.get(g.ap_name(), g.ap_name()))
        if k == spot.op_Not:
            return spot.formula.Not(spot.formula.ap(negative.get(g[0].ap_name(), g[0].ap_name())))
        return g.map(go)

    return go(f)


_BINARY = None


@lru_cache(maxsize=65536)
def canonical_text(f: spot.formula) -> str:
    """Spot syntax of ``f`` with the operands of ``&`` and ``|`` sorted by
    their own text, so that the text does not depend on the order in which
    subformulas were first created in this process (Spot orders n-ary
    operands by creation; likewise ``<->`` and ``xor``). Use it wherever
    formulas are written to results
    that must be identical across processes; ``parse`` reads it back to the
    same formula.

    Examples
    --------
    >>> canonical_text(spot.formula("G b & (a | X c)")) == canonical_text(spot.formula("(X c | a) & G b"))
    True
    >>> canonical_text(spot.formula("(c | a) U !(b & a)"))
    '(a | c) U !(a & b)'
    >>> canonical_text(spot.formula("X(0) | G F b"))
    'GFb | X(0)'
    """
    global _BINARY
    if _BINARY is None:
        _BINARY = {spot.op_U: "U", spot.op_W: "W", spot.op_R: "R", spot.op_M: "M",
                   spot.op_Implies: "->", spot.op_Equiv: "<->", spot.op_Xor: "xor"}
    k = f.kind()
    if k in (spot.op_tt, spot.op_ff, spot.op_ap):
        return str(f)
    if k in (spot.op_And, spot.op_Or):
        return (" & " if k == spot.op_And else " | ").join(sorted(_operand(g) for g in f))
    if k in (spot.op_Equiv, spot.op_Xor):  # commutative: Spot orders these by creation too
        left, right = sorted(_operand(g) for g in f)
        return f"{left} {_BINARY[k]} {right}"
    if k in _BINARY:
        return f"{_operand(f[0])} {_BINARY[k]} {_operand(f[1])}"
    prefix = {spot.op_Not: "!", spot.op_X: "X", _OP_STRONG_X: "X[!]", spot.op_F: "F", spot.op_G: "G"}.get(k)
    if prefix is None:
        raise FormulaError(f"canonical_text: operator {f.kindstr()} is not LTL")
    child = f[0]
    if child.kind() in (spot.op_tt, spot.op_ff):
        return f"{prefix}({child})"  # "X0" would read as a proposition named X0
    return prefix + _operand(child)  # atoms print themselves quoted where needed (G"X1")


#: a quoted atom (Spot quotes an atom that is not an identifier, such as "1"), or a bare
#: constant 1 / 0 that no letter, digit, quote or bracket touches (so "a1", "X[1]" stay)
_CONSTANT = re.compile(r'"(?:[^"\\]|\\.)*"|(?<![\w.\[\]"*:])([01])(?![\w.\[\]"])')


def display_text(f: spot.formula | str) -> str:
    """A formula as the CLI prints it to a person: Spot's text with its constants spelt
    ``true`` and ``false`` (Spot prints ``1`` and ``0``); records keep Spot's text.

    Examples
    --------
    >>> display_text(spot.formula("1 U out"))
    'true U out'
    >>> display_text(spot.formula("X(0) | G a1"))
    'X(false) | Ga1'
    >>> display_text(spot.formula('"1" & F"0"'))
    '"1" & F"0"'
    >>> display_text(spot.formula("1")), display_text(spot.formula("0"))
    ('true', 'false')
    """
    text = f if isinstance(f, str) else str(f)

    def word(m: re.Match) -> str:
        if m.group(1) is None:
            return m.group(0)  # a quoted atom stays as it is
        return "true" if m.group(1) == "1" else "false"
    return _CONSTANT.sub(word, text)


def _operand(g: spot.formula) -> str:
    text = canonical_text(g)
    simple = g.kind() in (spot.op_tt, spot.op_ff, spot.op_ap, spot.op_Not, spot.op_X, _OP_STRONG_X,
                          spot.op_F, spot.op_G)
    return text if simple else f"({text})"


def translate(f: spot.formula, *options: str, **kwargs):
    """``spot.translate`` on a private handle of ``f``.

    Spot 2.13's ``translate`` simplifies the formula *in place*: the Python
    object passed in holds the simplified formula afterwards. That would
    corrupt every memo table keyed by the formula and every later stage
    that reads it, so all of tltcheck translates through this function.

    Examples
    --------
    >>> f = spot.formula("G(a | F a)")
    >>> aut = translate(f, "Buchi")
    >>> str(f)
    'G(a | Fa)'
    """
    return spot.translate(spot.formula.And([f]), *options, **kwargs)
