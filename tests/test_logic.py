"""The LTL front end: errors, NNF and the reduction to the tree's operators."""

import pytest
import spot

from tltcheck.errors import FormulaError, UnknownPropositionError
from tltcheck.logic import atoms, nnf, parse, rename_literals, to_tree_form


def equivalent(f, g) -> bool:
    return spot.are_equivalent(spot.formula(str(f)), spot.formula(str(g)))


def test_syntax_error_gives_column():
    with pytest.raises(FormulaError, match=r"column 1: missing closing parenthesis"):
        parse("(a U b")
    with pytest.raises(FormulaError, match=r"column \d+"):
        parse("a U U b")


def test_unknown_proposition_is_named():
    with pytest.raises(UnknownPropositionError) as info:
        parse("a U zz", ap=["a", "b"])
    assert info.value.name == "zz" and "'zz'" in str(info.value)


@pytest.mark.parametrize("text", ["{a;b}[]-> c", "{a*}", "a[*2]"])
def test_psl_and_sere_are_refused(text):
    with pytest.raises(FormulaError, match="PSL/SERE|syntax"):
        parse(text)


def test_empty_formula():
    with pytest.raises(FormulaError, match="empty"):
        parse("  ")


OPS = ["X a", "X[!] a", "F a", "G a", "a U b", "a W b", "a R b", "a M b", "!(a U b)", "a -> F b",
       "a <-> X b", "a xor G b", "true", "false", "!(a W (b R !a))", "G F a -> F G b", "(a M b) W !a"]


@pytest.mark.parametrize("text", OPS)
def test_tree_form_is_equivalent_and_uses_tree_operators(text):
    f = parse(text)
    g = to_tree_form(f)
    assert equivalent(f, g)
    allowed = {spot.op_tt, spot.op_ff, spot.op_ap, spot.op_Not, spot.op_And, spot.op_Or, spot.op_X,
               spot.op_U, spot.op_F, spot.op_G}

    def check(h):
        assert h.kind() in allowed, (str(h), h.kindstr())
        if h.kind() == spot.op_Not:
            assert h[0].kind() == spot.op_ap
        for c in h:
            check(c)

    check(g)


def test_design_rewrites():
    # Spot orders n-ary operands by creation, so compare formulas, not strings
    assert to_tree_form(parse("a W b")) == parse("(a U b) | G a")
    assert to_tree_form(parse("a R b")) == parse("(b U (a & b)) | G b")
    assert to_tree_form(parse("a M b")) == parse("b U (a & b)")
    assert to_tree_form(parse("F a")) == parse("F a")  # the tree reads F p as true U p


def test_nnf_and_atoms():
    assert str(nnf(parse("!(a U b)"))) == "!a R !b"
    assert atoms(parse("a U (c & X b)")) == ["a", "b", "c"]


def test_rename_by_polarity():
    f = rename_literals(parse("!(a | X !a)"), {"a": "a_in"}, {"a": "a_out"})
    assert str(f) == "!a_out & Xa_in"


def test_canonical_text_reads_back_and_ignores_creation_order():
    from tltcheck.logic import canonical_text

    gen = spot.randltl(["a", "b", "c"], seed=11, tree_size=(3, 25))
    for _ in range(300):
        f = next(gen)
        text = canonical_text(f)
        assert spot.formula(text) == f, (str(f), text)
    g1 = spot.formula("(c & b) | (a U (c | b))")
    g2 = spot.formula("(a U (b | c)) | (b & c)")
    assert g1 == g2 and canonical_text(g1) == canonical_text(g2) == "(a U (b | c)) | (b & c)"
