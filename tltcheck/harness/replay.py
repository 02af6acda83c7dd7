"""Replaying a witness with its controller rebuilt from the witness's own description.

The exact side (:mod:`tltcheck.exact.checker`) replays a witness on its own
system and formula; rebuilding a *tree* controller needs the method under
test, which the oracle never imports. This module sits above both and joins
them: :func:`controller_from_description` rebuilds tree controllers (from
:mod:`tltcheck.tlt`) and game strategies (from :mod:`tltcheck.exact`), and
:func:`replay_witness` is the checker's replay with that factory.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import spot

from ..errors import FormulaError, InvalidArgument, WitnessError
from ..exact.checker import GAME_KINDS, TREE_KINDS, ReplayResult
from ..exact.checker import replay_witness as _replay
from ..protocol import Controller
from ..system import CTS

__all__ = ["controller_from_description", "replay_witness", "replay_failure"]


def controller_from_description(description: Mapping, system: CTS, formula: spot.formula) -> Controller | None:
    """The ``controller_factory`` of :func:`replay_witness`.

    ``tlt``/``tree`` descriptions rebuild a
    :class:`~tltcheck.tlt.controller.TreeController` with the recorded options;
    game descriptions re-solve the game and take its strategy; ``none``
    returns ``None`` (nothing to rebuild).

    Raises
    ------
    WitnessError
        for a kind it does not know.
    """
    kind = description.get("kind")
    if kind == "none":
        return None
    if kind in TREE_KINDS:
        from ..tlt.controller import TreeController
        from ..tlt.rules import rule_set

        opts = {k: description[k] for k in ("until", "selection", "simplify", "rules", "priority") if k in description}
        if isinstance(description.get("options"), Mapping):
            opts.update(description["options"])
        for k, v in opts.items():
            listy = k in ("rules", "priority")
            ok = (isinstance(v, list) and all(isinstance(r, str) for r in v)) if listy else isinstance(v, str)
            if not ok:
                raise WitnessError(f"field 'controller.{k}' must be {'a list of strings' if listy else 'a string'}, got {v!r}")
        if "rules" in opts:
            opts["monitor_rules"] = opts.pop("rules")
        if "rule_set" in description:
            rs = description["rule_set"]
            if not isinstance(rs, Mapping) or not isinstance(rs.get("name"), str):
                raise WitnessError(f"field 'controller.rule_set' must be a table with a name, got {rs!r}")
            try:
                opts["rules"] = rule_set(rs["name"], **{k: v for k, v in rs.items() if k != "name"})
            except InvalidArgument as exc:
                raise WitnessError(f"field 'controller.rule_set': {exc}") from None
        try:
            # the witness's own formula: a description made for another one is reported by the replay
            return TreeController(system, formula, **opts)
        except (InvalidArgument, FormulaError, TypeError) as exc:
            raise WitnessError(f"field 'controller': cannot rebuild the tree controller: {exc}") from None
    if kind in GAME_KINDS:
        from ..exact.game import solve_game

        opts = dict(description.get("options", {})) if isinstance(description.get("options"), Mapping) else {}
        return solve_game(system, formula, **opts).strategy()
    raise WitnessError(f"unknown controller kind {kind!r} in the witness (known: none, {', '.join(TREE_KINDS + GAME_KINDS)})")


def replay_witness(witness: str | Path | Mapping, *, controller: Controller | None = None,
                   systems: dict | None = None) -> ReplayResult:
    """:func:`tltcheck.exact.checker.replay_witness` with the controller rebuilt
    from the witness's description (:func:`controller_from_description`)
    unless one is given; ``systems`` as there."""
    return _replay(witness, controller_from_description, controller=controller, systems=systems)


def _load_recorded_plugins(recs, path: Path) -> None:
    """Load the plug-ins a failure file was recorded with; a version that differs now is a
    warning naming the plug-in (the replay says what the code does now)."""
    import warnings

    from ..errors import ScenarioError, TltcheckWarning
    from ..plugins import load

    if not isinstance(recs, list) or not all(isinstance(r, dict) and isinstance(r.get("spec"), str) for r in recs):
        raise ScenarioError(f"{path}: field 'plugins': must be a list of plug-in records")
    for rec in recs:
        if rec.get("kind") == "entry point":
            continue  # found again by name when its property or rule set is asked for
        p = load(rec["spec"])
        if p.version != rec.get("version"):
            warnings.warn(f"{path}: plug-in {p.name} changed since the failure was recorded "
                          f"(version {rec.get('version')}, now {p.version})", TltcheckWarning, stacklevel=2)


def replay_failure(path: str | Path) -> dict:
    """Re-run the property of a campaign's stored failing case (``tltcheck.campaign-case/1``)
    on the case's own system and formula; returns the new verdict record.

    Raises
    ------
    ScenarioError
        if the file is not a readable ``tltcheck.campaign-case/1`` record.
    """
    from ..errors import ScenarioError
    from ..logic import parse
    from ..records import read_data_file
    from .campaign import CASE_FORMAT
    from .properties import CaseContext, get_property, run_property

    path = Path(path)
    data = read_data_file(path, ScenarioError, kind="json")
    if not isinstance(data, dict) or data.get("format") != CASE_FORMAT:
        raise ScenarioError(f"{path}: field 'format': expected {CASE_FORMAT!r}")
    for k in ("property", "formula", "system"):
        if k not in data:
            raise ScenarioError(f"{path}: field {k!r}: missing required field")
    _load_recorded_plugins(data.get("plugins", []), path)
    try:
        get_property(str(data["property"]))
    except InvalidArgument:
        raise ScenarioError(f"{path}: field 'property': unknown property {data['property']!r}") from None
    system = CTS.from_dict(data["system"], f"{path} (system)")
    formula = parse(data["formula"], system.ap)
    rules = data.get("rules")
    if rules is not None and not isinstance(rules, str):
        raise ScenarioError(f"{path}: field 'rules': must be a rule-set name, got {rules!r}")
    try:
        ctx = CaseContext(system, formula, rules=rules)
    except InvalidArgument as exc:
        raise ScenarioError(f"{path}: field 'rules': {exc}") from None
    res = run_property(data["property"], ctx, data.get("until"), data.get("selection"))
    return {"file": str(path), "property": data["property"], "until": data.get("until"),
            **({"rules": rules} if rules is not None else {}),
            "selection": data.get("selection"), "formula": data["formula"], "states": system.n_states,
            "recorded": data.get("result", {}).get("status"), "result": res.to_dict()}
