"""docs/cli.md defines the vocabulary of the command line: every command, option and value
of an option that ``--help`` shows, every key of the JSON records of the commands run here,
and every word their text output uses (issue 24: no term that docs/cli.md does not define)."""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import pytest

from test_cli_help import COMMANDS
from tltcheck.cli import main

DOC = (Path(__file__).resolve().parents[1] / "docs" / "cli.md").read_text(encoding="utf-8")
WORDS = set(re.findall(r"[a-z][a-z0-9_'-]*", DOC.lower()))


def test_every_command_option_and_value_is_in_the_doc():
    missing = []
    for name, p in COMMANDS.items():
        missing += [word for word in name.split()[1:] if word not in WORDS]
        for a in p._actions:
            if a.help == argparse.SUPPRESS or isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            missing += [f"{name} {o}" for o in a.option_strings if o not in DOC]
            missing += [f"{name} {a.option_strings} value {c}" for c in (a.choices or ()) if str(c) not in DOC]
            if isinstance(a.metavar, str) and a.metavar not in DOC:
                missing.append(f"{name} {a.option_strings} metavar {a.metavar}")
    assert not missing, missing


def _keys(rec, skip=()) -> set[str]:
    out = set()
    if isinstance(rec, dict):
        for k, v in rec.items():
            if k in skip:
                continue
            out.add(k)
            out |= _keys(v, skip)
    elif isinstance(rec, list) and rec:
        out |= _keys(rec[0], skip)
    return out


#: fast commands on the named system rooms (their JSON and text are checked against the doc)
RUNS = [
    ["solve", "rooms", "-f", "F out"],
    ["solve", "rooms", "-f", "F out", "--engine", "automaton"],
    ["solve", "rooms", "-f", "true"],
    ["tlt", "rooms", "-f", "home U out"],
    ["tlt", "rooms", "-f", "home U out", "--rules", "sound"],
    ["control", "rooms", "-f", "home U out", "-x", "hall"],
    ["control", "rooms", "-f", "home U out", "-x", "cellar"],
    ["check", "rooms", "-f", "home U out"],
    ["check", "rooms", "-f", "home U out", "--no-exact"],
    ["check", "rooms", "-f", "home U out", "--until", "layered"],
    ["modelcheck", "rooms", "-f", "F out"],
    ["corpus", "path", "system", "rooms"],
]


@pytest.mark.parametrize("argv", RUNS, ids=[" ".join(a) for a in RUNS])
def test_record_keys_and_output_words_are_in_the_doc(argv, capsys):
    from tltcheck.system import load_system

    main([*argv, "--json"])
    rec = json.loads(capsys.readouterr().out)
    keys = {k for k in _keys(rec, skip=("sizes", "timings")) if not re.fullmatch(r"time_\w+_s", k)}
    assert not {k for k in keys if f"`{k}`" not in DOC}, sorted(k for k in keys if f"`{k}`" not in DOC)
    main(argv)
    text = re.sub(r"\S*/\S*", " ", capsys.readouterr().out)  # paths are data
    s = load_system("rooms")
    data = {w.lower() for w in (*s.state_names, *s.input_names, *s.ap)}
    # formulas are data too: Spot writes F out as Fout
    words = {w for w in re.findall(r"[a-z][a-z_'-]*[a-z]", text.lower()) if w not in data and re.sub("^[fgx]+", "", w) not in data}
    assert not words - WORDS, sorted(words - WORDS)


def test_witness_and_replay_words_are_in_the_doc(tmp_path, capsys):
    assert main(["check", "rooms", "-f", "home U out", "--out", str(tmp_path)]) == 1
    capsys.readouterr()
    (w,) = tmp_path.glob("witness-*.json")
    main(["replay", str(w), "--json"])
    keys = _keys(json.loads(capsys.readouterr().out))
    assert {k for k in keys if f"`{k}`" not in DOC} == set()
    main(["replay", str(w)])
    first = capsys.readouterr().out.splitlines()[0]  # the verdict line (the checked lines quote the file)
    words = set(re.findall(r"[a-z][a-z_'-]*[a-z]", first.lower())) - {"hall", "witness-hall", "json"}
    words = {x for x in words if x not in str(tmp_path).lower()}
    assert not words - WORDS, sorted(words - WORDS)


def _words(text: str, data: set[str]) -> set[str]:
    text = re.sub(r"\S*/\S*", " ", text)
    # whole words only (a hash such as bf2b387a is data)
    return {w for w in re.findall(r"\b[a-z][a-z_'-]*[a-z]\b", text.lower()) if w not in data}


def test_scenario_and_campaign_outputs_use_defined_words(tmp_path, capsys):
    ex = str(Path(__file__).resolve().parents[1] / "examples" / "reach_avoid_400.toml")
    data = {"reach_avoid_400", "obstacle", "target", "obstacle_in", "obstacle_out", "target_in", "target_out", "smoke", "small"}
    runs = [["abstract", ex], ["solve-scenario", ex], ["check", ex],
            ["simulate", ex, "--steps", "20", "--out", str(tmp_path / "s.json")],
            ["campaign", "smoke", "--cases", "1", "--out", str(tmp_path), "--no-progress"],
            ["compare", "small", "--max-pairs", "2", "--out", str(tmp_path), "--no-progress", "--no-report"]]
    from tltcheck.harness.properties import PROPERTIES

    data |= set(PROPERTIES)
    for argv in runs:
        main(argv)
        missing = _words(capsys.readouterr().out, data) - WORDS
        assert not missing, (argv[0], sorted(missing))


#: Plain English words of the ``--help`` texts, which docs/cli.md need not define. A word of a
#: help text that is neither in docs/cli.md nor here is a term the doc must define (add it to the
#: doc's list of help words, or here only if it is plain English).
PLAIN_HELP_WORDS = frozenset("""
able action anyway arguments axis bar bare clearing comma-separated commit comparison comparisons
computation construction continue delete directories discard draft drawn earlier either elsewhere
evaluate fell fill found games held idle if ins installed instead interleaved judge leaves listed
loaders loading location long longer maximum message milliseconds most much must needed needs new
number off optional our override pages parameter pass plot plug point points positional progress
property-based re-run reaching rebuilt registering reported resolve resolves resumable resume
sampling save see sets ships show simulations small solves soon stay store take terminal tools
update usage used uses verification wait wall way write
""".split())


def _help_words(text: str) -> set[str]:
    # one word across a line break of the help's layout, possessives as their noun
    flat = re.sub(r"-\s*\n\s*", "-", text.lower())
    return {re.sub(r"'s$", "", w) for w in re.findall(r"[a-z][a-z'-]*[a-z]", flat)}


def test_every_word_of_the_help_texts_is_in_the_doc_or_plain_english():
    doc = _help_words(DOC)
    unknown = {}
    for name, p in COMMANDS.items():
        for w in sorted(_help_words(p.format_help()) - doc - PLAIN_HELP_WORDS):
            if "-" in w and all(part in doc or part in PLAIN_HELP_WORDS for part in w.split("-") if part):
                continue  # a compound of known words (the layout may join them across a line)
            unknown.setdefault(w, name)
    assert not unknown, f"--help words docs/cli.md does not define (word: a command using it): {unknown}"
