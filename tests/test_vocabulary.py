"""Issue 24, one vocabulary: the output location is ``--out`` on every command (the old
spellings are hidden aliases that warn once), ``--time-limit`` bounds the whole command and
``--case-time-limit`` one case, every JSON output is one line with names beside indices, and
``check --no-exact`` skips the exact game."""

from __future__ import annotations

import argparse
import json
import warnings

import pytest

from tltcheck.cli import build_parser, main
from tltcheck.errors import TltcheckWarning

from test_cli_help import COMMANDS

#: (old argv, the value --out must get)
OLD_SPELLINGS = [
    (["check", "rooms", "--witness-dir", "w"], "w"),
    (["tlt", "rooms", "-f", "F out", "--dot", "t.dot"], "t.dot"),
    (["bench", "game", "--out-dir", "b"], "b"),
    (["run", "lane_change", "--out-dir", "r"], "r"),
    (["campaign", "smoke", "--output", "c"], "c"),
    (["compare", "small", "--output", "o"], "o"),
]


def _visible_options(parser: argparse.ArgumentParser) -> set[str]:
    return {o for a in parser._actions if a.help != argparse.SUPPRESS for o in a.option_strings}


def test_every_output_location_is_spelt_out():
    old = {"--out-dir", "--output", "--witness-dir", "--dot"}
    for name, p in COMMANDS.items():
        assert not old & _visible_options(p), f"{name} shows an old spelling"
        for a in p._actions:
            if "--out" in a.option_strings:  # the help says whether it is a file or a directory
                assert a.help.startswith(("a file", "a directory")), name


@pytest.mark.parametrize("argv,value", OLD_SPELLINGS, ids=[a[0] for a, _ in OLD_SPELLINGS])
def test_old_spellings_still_work_and_warn_once(argv, value):
    from tltcheck.commands import _WARNED

    _WARNED.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        args = build_parser().parse_args(argv)
        build_parser().parse_args(argv)  # a second use in the same process does not warn again
    assert args.out == value
    mine = [w for w in caught if issubclass(w.category, TltcheckWarning)]
    assert len(mine) == 1 and f"{argv[-2]} is now --out" in str(mine[0].message)


def test_old_spelling_warns_on_stderr_through_the_command(tmp_path, capsys):
    from tltcheck.commands import _WARNED

    _WARNED.clear()
    assert main(["check", "rooms", "-f", "home U out", "--witness-dir", str(tmp_path / "w")]) == 1
    err = capsys.readouterr().err
    assert err.count("tltcheck: warning: --witness-dir is now --out") == 1
    assert list((tmp_path / "w").glob("witness-*.json"))


def test_time_limit_bounds_the_whole_command_and_case_time_limit_a_case():
    p = build_parser()
    for name in COMMANDS:
        opts = _visible_options(COMMANDS[name])
        if name in ("tltcheck", "tltcheck cache", "tltcheck corpus"):
            continue
        assert "--time-limit" in opts, name
    for cmd in ("campaign", "compare"):
        args = p.parse_args([cmd, "x", "--case-time-limit", "7", "--case-memory-limit", "100"])
        assert (args.time_limit, args.case_time_limit, args.case_memory_limit) == (None, 7.0, 100)
    args = p.parse_args(["bench", "game"])
    assert args.time_limit > 0 and args.bounded  # bench is bounded too


def test_campaign_memory_limit_is_the_case_bound_under_its_old_spelling():
    from tltcheck.commands import _WARNED

    _WARNED.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        args = build_parser().parse_args(["campaign", "smoke", "--memory-limit", "512"])
    assert args.case_memory_limit == 512 and args.memory_limit == 0
    assert any("--memory-limit is now --case-memory-limit" in str(w.message) for w in caught)


def test_campaign_time_limit_stops_the_whole_run(tmp_path, capsys):
    from tltcheck.commands import _WARNED

    _WARNED.clear()
    code = main(["campaign", "smoke", "--cases", "100000", "--out", str(tmp_path), "--no-progress",
                 "--time-limit", "1.5", "--workers", "1"])
    err = capsys.readouterr().err
    assert code == 2
    assert "stopped after the time limit of 1.5 s" in err
    # given alone, it says once that it is no longer the bound of one case
    assert err.count("--time-limit bounds the whole command; the bound of one case is --case-time-limit") == 1


def test_case_time_limit_overrides_the_files_bound(tmp_path, capsys):
    assert main(["campaign", "smoke", "--cases", "1", "--out", str(tmp_path), "--no-progress",
                 "--case-time-limit", "12.5", "--case-memory-limit", "1000", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["cases_done"] == 1
    config = json.loads((tmp_path / "smoke" / "campaign.json").read_text())["config"]
    assert (config["time_limit"], config["memory_limit"]) == (12.5, 1000)


#: fast commands on the named system ``rooms`` and the keys their JSON must name
NAMED = [
    (["check", "rooms", "-f", "home U out"], {"root_names", "certified_names", "exact_names"}),
    (["solve", "rooms", "-f", "F out"], {"winning_names"}),
    (["solve", "rooms", "-f", "F out", "--engine", "automaton"], {"winning_names"}),
    (["control", "rooms", "-f", "F out", "-x", "hall"], {"state_name", "control_set_names", "inputs_names"}),
    (["tlt", "rooms", "-f", "F out"], {"root_names"}),
    (["modelcheck", "rooms", "-f", "F out"], {"universal_names", "all_paths_names", "existential_names"}),
]


@pytest.mark.parametrize("argv,keys", NAMED, ids=[" ".join(a[:1] + a[-1:]) for a, _ in NAMED])
def test_json_is_one_line_with_names_beside_indices(argv, keys, capsys):
    main([*argv, "--json"])
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    rec = json.loads(out)
    assert keys <= set(rec), keys - set(rec)
    for k in keys:  # the names are those of the indices beside them, in the same order
        base = k.rsplit("_", 1)[0]
        names = ["hall", "kitchen", "garden", "cellar"]
        if isinstance(rec[k], list) and base in rec and base not in ("control_set", "inputs"):
            assert rec[k] == [names[i] for i in rec[base]]


def test_check_violation_names_its_initial_state(capsys):
    main(["check", "rooms", "-f", "home U out", "--json"])
    (v,) = json.loads(capsys.readouterr().out)["violations"]
    assert v["initial_name"] == "hall" and v["initial"] == 0


def test_no_exact_skips_the_game_and_keeps_the_closed_loop(capsys):
    assert main(["check", "rooms", "-f", "home U out", "--json"]) == 1
    full = json.loads(capsys.readouterr().out)
    assert main(["check", "rooms", "-f", "home U out", "--json", "--no-exact"]) == 1
    quick = json.loads(capsys.readouterr().out)
    assert quick["exact"] is None and "exact_names" not in quick
    assert full["exact"] == [0, 1, 2]
    for k in ("root", "certified", "violations"):
        assert quick[k] == full[k], k
    assert main(["check", "rooms", "-f", "home U out", "--no-exact"]) == 1
    assert "exact      not solved (--no-exact)" in capsys.readouterr().out
