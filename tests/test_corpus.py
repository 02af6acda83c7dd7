"""Corpus files: validation that names file and field, pattern families, atom mapping, system kinds."""

import json

import pytest
import spot

from tltcheck.harness.corpus import FAMILIES, load_corpus, load_corpus_data, map_atoms, pattern_family
from tltcheck.errors import ScenarioError

BASE = {"format": "tltcheck.corpus/1", "name": "t",
        "systems": [{"kind": "grid", "name": "g", "width": 3, "height": 2,
                     "regions": {"goal": [[2, 1]], "wall": [[0, 0, 1, 0]]}}]}


def with_(**changes):
    d = json.loads(json.dumps(BASE))
    for path, value in changes.items():
        keys = path.split("__")
        t = d
        for k in keys[:-1]:
            t = t[int(k)] if isinstance(t, list) else t[k]
        t[keys[-1]] = value
    return d


@pytest.mark.parametrize("data, field", [
    (with_(format="tltcheck.corpus/0"), "format"),
    (with_(colour="red"), "colour"),
    (with_(systems=[]), "systems"),
    (with_(systems__0__kind="maze"), "systems[0].kind"),
    (with_(systems__0__width=-1), "systems[0].width"),
    (with_(systems__0__regions={"goal": [[5, 5]]}), "systems[0].regions.goal[0]"),
    (with_(systems__0__regions={"goal": [[1]]}), "systems[0].regions.goal[0]"),
    (with_(systems__0__slip="yes"), "systems[0].slip"),
    (with_(systems__0__formulas=["F ("]), "systems[0].formulas[0]"),
    (with_(formulas={"families": ["nope"]}), "formulas.families[0]"),
    (with_(formulas={"extra": ["G G ("]}), "formulas.extra[0]"),
    (with_(compare={"until": ["sometimes"]}), "compare.until[0]"),
    (with_(compare={"time_limit": 0}), "compare.time_limit"),
    (with_(systems=[{"kind": "random", "seeds": [1], "knobs": {"max_states": 0}}]), "systems[0].knobs"),
    (with_(systems=[{"kind": "random", "seeds": [1], "knobs": {"colour": 1}}]), "systems[0].knobs.colour"),
    (with_(systems=[{"kind": "random", "seed": 1, "seeds": [2]}]), "systems[0].seeds"),
    (with_(systems=[{"kind": "file", "path": "no/such.json"}]), "systems[0].path"),
    (with_(systems=[{"kind": "scenario", "scenario": "no_such_scenario"}]), "systems[0].scenario"),
    (with_(systems=[BASE["systems"][0], BASE["systems"][0]]), "systems"),
])
def test_bad_corpus_names_file_and_field(data, field):
    with pytest.raises(ScenarioError) as exc:
        load_corpus_data(data, "bad.toml").pairs()
    assert str(exc.value).startswith(f"bad.toml: field {field!r}:"), str(exc.value)


def test_unknown_proposition_in_a_system_formula_is_an_error():
    with pytest.raises(ScenarioError, match=r"bad.toml: field 'systems\[0\]'.*unknown atomic proposition 'door'"):
        load_corpus_data(with_(systems__0__formulas=["F door"]), "bad.toml").pairs()


def test_load_corpus_reports_unreadable_and_invalid_files(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read file"):
        load_corpus(tmp_path / "none.toml")
    p = tmp_path / "c.toml"
    p.write_text("format = \n")
    with pytest.raises(ScenarioError, match=f"{p}: not valid TOML"):
        load_corpus(p)
    q = tmp_path / "c.json"
    q.write_text("{")
    with pytest.raises(ScenarioError, match=f"{q}: not valid JSON"):
        load_corpus(q)


def test_pattern_families_have_the_published_sizes():
    # genltl --dac-patterns lists 55 formulas, --eh-patterns 12, --sb-patterns 27, --p-patterns 20
    sizes = {fam: len(pattern_family(fam)) for fam in ("dac", "eh", "sb", "p")}
    assert sizes == {"dac": 55, "eh": 12, "sb": 27, "p": 20}
    assert [str(f) for _, f in pattern_family("eh", 2)] == ["p0 U (p1 & Gp2)", "p0 U (p1 & X(p2 U p3))"]
    assert set(FAMILIES) >= {"dac", "eh", "sb", "p"}


def test_atoms_map_in_order_and_oversized_patterns_are_skipped():
    f = spot.formula("G(p0 -> F(p1 & !p2))")
    assert str(map_atoms(f, ["req", "ack", "err"])) == "G(req -> F(ack & !err))"
    assert map_atoms(f, ["req", "ack"]) is None
    c = load_corpus_data(with_(formulas={"families": ["p"]}, systems__0__propositions=["wall", "goal"]), "<t>")
    e = c.expand()
    used = {p.pattern for p in e.pairs}
    needs3 = [str(f) for _, f in pattern_family("p") if any(a.ap_name() == "p2" for a in spot.atomic_prop_collect(f))]
    assert needs3 and not used & set(needs3)
    assert e.skipped["g"] == len(needs3)
    first = e.pairs[0]
    assert first.pattern == "G(p0 -> Fp1)" and first.formula == "G(wall -> Fgoal)"


def test_scenario_formulas_are_read_by_polarity():
    c = load_corpus_data({"format": "tltcheck.corpus/1", "formulas": {"extra": ["!p2 U p1"]},
                          "systems": [{"kind": "scenario", "scenario": "lane_change"}]}, "<t>")
    pairs = c.pairs()
    # the scenario's own specification first, then the extra formula mapped onto its sorted regions
    assert pairs[0].formula == "a1_in U a2_in" and pairs[0].source == "system:1"
    assert (pairs[-1].formula, pairs[-1].spec, pairs[-1].source) == ("!a3_out U a2_in", "!a3 U a2", "extra:1")
    lay = c.spec("lane_change").layout(c.system("lane_change"))
    assert lay["shape"] == [150, 10] and lay["column_major"]


def test_random_systems_are_a_function_of_the_seed():
    data = {"format": "tltcheck.corpus/1",
            "systems": [{"kind": "random", "name": "r", "seeds": [5, 6], "knobs": {"max_states": 7}}]}
    a, b = load_corpus_data(data, "<a>"), load_corpus_data(data, "<b>")
    assert [s.id for s in a.systems] == ["r-5", "r-6"]
    sa, sb = a.system("r-5").to_dict(), b.system("r-5").to_dict()
    sa.pop("name"), sb.pop("name")
    assert sa == sb
    assert a.system("r-5").to_dict()["transitions"] != a.system("r-6").to_dict()["transitions"]


def test_grid_rectangles_cover_their_cells():
    c = load_corpus_data(BASE, "<t>")
    s = c.system("g")
    assert s.label_set("wall").nonzero()[0].tolist() == [0, 1]
    assert s.label_set("goal").nonzero()[0].tolist() == [5]


@pytest.mark.parametrize("name", ["small", "whole"])
def test_shipped_corpora_load(name):
    c = load_corpus(f"corpus/compare/{name}.toml")
    pairs = c.pairs()
    assert len(pairs) > 100 and len({(p.system, p.formula) for p in pairs}) == len(pairs)
    sources = {p.source.split(":")[0] for p in pairs}
    assert {"dac-patterns", "eh-patterns", "sb-patterns", "p-patterns"} <= sources
