"""Every command and option of ``tltcheck`` documents itself: help text on every
option, ``choices`` wherever the values are a fixed set, and ``--json`` on every
command that prints a result."""

from __future__ import annotations

import argparse

import pytest

from tltcheck.cli import build_parser

PARSER = build_parser()


def _commands(parser: argparse.ArgumentParser, prefix: str = "tltcheck"):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _commands(sub, f"{prefix} {name}")
            return
    yield prefix, parser


COMMANDS = dict(_commands(PARSER))
#: commands that print no result record (they write files, or run a server of results elsewhere)
NO_JSON: set[str] = set()


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_option_has_help(name):
    missing = [a.option_strings or a.dest for a in COMMANDS[name]._actions
               if not a.help and not isinstance(a, argparse._HelpAction)]
    assert not missing, f"{name}: options without help text: {missing}"


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_has_json(name):
    if name in NO_JSON:
        return
    opts = {o for a in COMMANDS[name]._actions for o in a.option_strings}
    assert "--json" in opts, f"{name} has no --json"


def test_variant_and_selection_choices_match_the_controller():
    from tltcheck.abstraction.simulation import DISTURBANCE_RULES, SELECTION_RULES
    from tltcheck.tlt.controller import MONITOR_RULES, SELECTIONS, UNTIL_VARIANTS

    for name, p in COMMANDS.items():
        for a in p._actions:
            if "--until" in a.option_strings:
                assert tuple(a.choices) == UNTIL_VARIANTS, name
            if "--selection" in a.option_strings:
                # one vocabulary: every command's --selection chooses which inputs the controller offers
                assert tuple(a.choices) == SELECTIONS, name
            if "--pick" in a.option_strings:  # simulate's pick of the one input it applies
                assert tuple(a.choices) == SELECTION_RULES, name
            if "--disturbance" in a.option_strings:
                assert tuple(a.choices) == DISTURBANCE_RULES, name
            if "--rule" in a.option_strings:
                assert tuple(a.choices) == MONITOR_RULES, name


def test_fixed_value_options_have_choices():
    fixed = {"--until", "--selection", "--engine", "--semantics", "--kind", "--disturbance", "--rule", "--solver"}
    for name, p in COMMANDS.items():
        for a in p._actions:
            if fixed & set(a.option_strings):
                assert a.choices, f"{name} {a.option_strings} has no choices"
