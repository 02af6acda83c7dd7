"""Witnesses and their independent replay (docs/semantics.md §6).

A *witness* says why one start state is not certified: a finite path to a
stuck configuration (``kind="stuck"``) or a lasso ``prefix · cycle^ω``
(``kind="lasso"``) whose word Spot accepts for ``!φ``. Steps are
``{"state", "input", "memory", "label"}``; memories go through
:func:`memory_to_json`. A witness file is self-contained (system inline,
formula, controller description) and :func:`replay_witness` re-walks it
without the checker that produced it.

Examples
--------
>>> lasso_word_violates(spot.formula("G a"), [["a"]], [[]], ["a"])
True
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import numpy as np
import spot

from ..errors import FormulaError, InvalidArgument, SystemFormatError, WitnessError
from ..logic import canonical_text, parse, translate as translate_safely
from ..protocol import Controller
from ..records import read_data_file, to_jsonable
from ..system import CTS

__all__ = [
    "WITNESS_FORMAT",
    "ReplayResult",
    "Witness",
    "TREE_KINDS",
    "GAME_KINDS",
    "no_controller",
    "describe_controller",
    "lasso_word_violates",
    "memory_to_json",
    "replay_witness",
]

WITNESS_FORMAT = "tltcheck.witness/1"


# ------------------------------------------------------------------ memories
def memory_to_json(memory: Any, controller: Any = None) -> Any:
    """A JSON value standing for a controller memory.

    A controller may define ``memory_to_json(m)`` and it is used first.
    Otherwise: ``None``, booleans, integers (numpy included), floats and
    strings as themselves, a :class:`spot.formula` as its Spot syntax
    (:func:`~tltcheck.logic.canonical_text`, the same in every process),
    tuples, lists and frozensets as lists (frozensets sorted), and anything
    else as its ``repr`` (readable, and still comparable on replay because
    the replaying controller's memory goes through the same function).

    Examples
    --------
    >>> memory_to_json(spot.formula("F a & G b")), memory_to_json(np.int64(3)), memory_to_json((1, None))
    ('Fa & Gb', 3, [1, None])
    """
    hook = getattr(controller, "memory_to_json", None)
    if callable(hook):
        return to_jsonable(hook(memory))
    if memory is None or isinstance(memory, (bool, str, float)):
        return memory
    if isinstance(memory, (int, np.integer)):
        return int(memory)
    if isinstance(memory, spot.formula):
        # canonical: Spot's own text orders the operands of & and | by creation
        return canonical_text(memory)
    if isinstance(memory, (tuple, list)):
        return [memory_to_json(v) for v in memory]
    if isinstance(memory, (set, frozenset)):
        return sorted((memory_to_json(v) for v in memory), key=lambda v: json.dumps(v, sort_keys=True))
    return repr(memory)


def _json_equal(a: Any, b: Any) -> bool:
    # compare through a JSON round trip, so tuples and lists, ints and equal floats agree
    return json.dumps(to_jsonable(a), sort_keys=True) == json.dumps(to_jsonable(b), sort_keys=True)


def _recorded_memory_is(recorded: Any, memory: Any, controller: Any) -> bool:
    """Is the JSON value ``recorded`` (read from a witness) the memory ``memory``?

    Formulas are compared as formulas, not as text: a witness written by
    another process (or by an older tltcheck, which wrote ``str``) may print
    the operands of ``&`` and ``|`` in another order.
    """
    if callable(getattr(controller, "memory_to_json", None)):
        return _json_equal(recorded, memory_to_json(memory, controller))
    if isinstance(memory, spot.formula):
        if not isinstance(recorded, str):
            return False
        try:
            return spot.formula(recorded) == memory
        except SyntaxError:
            return False
    if isinstance(memory, (tuple, list)):
        return (isinstance(recorded, list) and len(recorded) == len(memory)
                and all(_recorded_memory_is(r, m, None) for r, m in zip(recorded, memory)))
    return _json_equal(recorded, memory_to_json(memory, controller))


# --------------------------------------------------------- controller naming
def describe_controller(controller: Any) -> dict:
    """How to rebuild ``controller`` from a witness file.

    Uses the controller's own ``describe()`` when it has one (the tree
    controller and the game strategy do); otherwise ``{"kind": "none",
    "class": ...}``: a user's controller that replay cannot rebuild, so only
    the system and formula parts of its witnesses can be checked (unless the
    controller is passed to :func:`replay_witness`).
    """
    describe = getattr(controller, "describe", None)
    if callable(describe):
        d = to_jsonable(describe())
        if isinstance(d, dict) and "kind" in d:
            return d
    cls = type(controller)
    if cls.__module__ == "tltcheck.exact.game" and cls.__name__ == "AutomatonStrategy":
        # the baseline strategy is a function of (system, formula): re-solving rebuilds it
        return {"kind": "game"}
    return {"kind": "none", "class": f"{cls.__module__}.{cls.__qualname__}"}


#: Description kinds the default factory rebuilds.
TREE_KINDS = ("tlt", "tree")
GAME_KINDS = ("game", "automaton", "strategy", "parity-game")


def no_controller(description: Mapping, system: CTS, formula: spot.formula) -> None:
    """The default ``controller_factory`` of :func:`replay_witness`: rebuild nothing.

    The oracle cannot rebuild a tree controller without importing the method
    under test; :func:`tltcheck.harness.replay.replay_witness` passes a factory
    that can.
    """
    return None


# ---------------------------------------------------------------- witnesses
@dataclass
class Witness:
    """Why one start state is not certified.

    ``prefix`` and ``cycle`` are step records ``{"state", "input", "memory",
    "label"}``: at ``state`` with ``memory`` the loop applied ``input``; the
    next step's state is a successor. For a lasso the last cycle step leads
    back to ``cycle[0]``. For ``stuck`` the cycle is empty and the last
    prefix step is the stuck configuration: its ``input`` is ``None`` when
    nothing is offered, or the offered input whose ``Post`` is empty.
    """

    initial: int
    kind: str
    prefix: list[dict]
    cycle: list[dict]
    reason: str = ""
    offered: list[int] | None = None

    @property
    def prefix_states(self) -> list[int]:
        """The states of the prefix, in order (indices)."""
        return [s["state"] for s in self.prefix]

    @property
    def cycle_states(self) -> list[int]:
        """The states of the cycle, in order (indices; empty for ``stuck``)."""
        return [s["state"] for s in self.cycle]

    def _names(self, steps: list[dict]) -> list[str]:
        return [str(s.get("state_name", s["state"])) for s in steps]

    def __repr__(self) -> str:
        path = " ".join(self._names(self.prefix))
        if self.kind == "lasso":
            path = f"{path} ({' '.join(self._names(self.cycle))})^w".strip()
        else:
            path = f"{path} stuck: {self.reason}"
        if len(path) > 120:
            path = path[:117] + "..."
        return f"Witness({self.kind} from {self.initial}: {path})"

    def _repr_html_(self) -> str:
        from ..drawing import html_card

        rows = [("kind", self.kind), ("initial", str(self.initial)),
                ("prefix", " ".join(self._names(self.prefix)) or "–")]
        rows.append(("cycle", " ".join(self._names(self.cycle)) + " (repeated forever)") if self.kind == "lasso"
                    else ("stuck", self.reason))
        return html_card("Witness", rows)

    def to_dict(self) -> dict:
        """The violation record of the ``check`` command."""
        d: dict[str, Any] = {"initial": self.initial, "kind": self.kind, "prefix": self.prefix, "cycle": self.cycle}
        if self.kind == "stuck":
            d["reason"] = self.reason
            d["offered"] = self.offered
        return to_jsonable(d)


# ------------------------------------------------------------------- replay
@dataclass
class ReplayResult:
    """Verdict of :func:`replay_witness`: a record, never an exception.

    Attributes
    ----------
    ok : bool, the witness replays and shows a violation
    replays : bool, every checked step is a real transition (and, when the
        controller could be rebuilt, offered by it with the recorded memories)
    violates : bool or None, the lasso's word is accepted for ``!φ`` (Spot),
        or the last configuration is stuck; None when that cannot be decided
        without the controller
    controller_checked : bool, the controller was rebuilt and consulted
    problems : list of str, what failed, step by step
    checked : list of str, what was checked, each from which field of the witness
    """

    ok: bool
    replays: bool
    violates: bool | None
    controller_checked: bool
    kind: str
    initial: int
    problems: list[str]
    checked: list[str] = field(default_factory=list)

    def __repr__(self) -> str:
        verdict = "replays and violates" if self.ok else "does not show a violation"
        return (f"ReplayResult({self.kind} from {self.initial}: {verdict}; {len(self.checked)} checks, "
                f"{len(self.problems)} problems)")

    def to_dict(self) -> dict:
        """JSON-ready record: every attribute (``ok``, ``replays``, ``violates``, ``controller_checked``,
        ``kind``, ``initial``, ``problems``, ``checked``)."""
        return to_jsonable(self.__dict__)


@lru_cache(maxsize=256)
def _word_check_automata(formula: spot.formula) -> tuple[spot.twa_graph, spot.twa_graph]:
    # Spot's default translation (not the checker's options): replay should
    # not share a translation setting with the checker it is checking
    # logic.translate: Spot 2.13 rewrites its argument in place (here the cache key)
    return translate_safely(spot.formula.Not(formula)), translate_safely(formula)


def lasso_word_violates(formula: spot.formula, prefix_labels: list[Iterable[str]],
                        cycle_labels: list[Iterable[str]], ap: Iterable[str]) -> bool:
    """True when Spot accepts the word ``prefix · cycle^ω`` for ``!φ``.

    Each letter is a full minterm over ``ap`` (the propositions outside it
    are irrelevant to ``φ``). Both ``translate(!φ)`` and ``translate(φ)``
    are intersected with the word's automaton; they must disagree, and an
    AssertionError says Spot contradicted itself.

    Examples
    --------
    >>> lasso_word_violates(spot.formula("F a"), [[]], [[]], ["a"])
    True
    >>> lasso_word_violates(spot.formula("F a"), [], [["a"]], ["a"])
    False
    """
    if not cycle_labels:
        raise InvalidArgument("a lasso needs a non-empty cycle")
    ap = sorted(set(ap))

    def letter(lab: Iterable[str]) -> str:
        # quoted, so that any proposition name Spot accepts is read back as itself
        lab = set(lab)
        return " & ".join(f'"{a}"' if a in lab else f'!"{a}"' for a in ap) or "1"

    pre = "; ".join(letter(l) for l in prefix_labels)
    cyc = "; ".join(letter(l) for l in cycle_labels)
    text = (pre + "; " if pre else "") + "cycle{" + cyc + "}"
    neg, pos = _word_check_automata(formula)
    word = spot.parse_word(text, neg.get_dict()).as_automaton()
    bad = neg.intersects(word)
    word_pos = spot.parse_word(text, pos.get_dict()).as_automaton()
    good = pos.intersects(word_pos)
    if bad == good:
        raise AssertionError(f"Spot says the word {text} both satisfies and violates {formula}")
    return bool(bad)


def _load_witness(witness: str | Path | Mapping) -> tuple[dict, str]:
    if isinstance(witness, Mapping):
        return dict(witness), "<witness>"
    path = Path(witness)
    data = read_data_file(path, WitnessError, kind="json")
    if not isinstance(data, dict):
        raise WitnessError(f"{path}: the top level must be a JSON object")
    return data, str(path)


#: the keys of a witness's reference to a system file beside it (instead of the system itself)
SYSTEM_REF_KEYS = frozenset({"file", "sha256"})


def is_system_ref(value: Any) -> bool:
    """Whether a witness's ``system`` field refers to a file (``{"file", "sha256"}``)."""
    return isinstance(value, Mapping) and set(value) == SYSTEM_REF_KEYS


def _witness_system(value: Any, source: str, bad: Callable[[str], WitnessError],
                    systems: dict[str, CTS] | None = None) -> CTS:
    """The system of a witness: embedded, or a ``{"file": NAME, "sha256": HEX}`` reference to a
    system file in the witness's own directory, read only if its bytes have that hash. An embedded
    system already parsed from the same JSON text is taken from ``systems``, if given."""
    import hashlib

    if not is_system_ref(value):
        key = json.dumps(value, sort_keys=True, default=repr) if systems is not None else None
        if key is not None and key in systems:
            return systems[key]
        try:
            parsed = CTS.from_dict(value, source=f"{source} (field 'system')")
        except SystemFormatError as exc:
            raise WitnessError(str(exc)) from None
        if key is not None:
            systems[key] = parsed
        return parsed
    name, digest = value["file"], value["sha256"]
    if not isinstance(name, str) or not name or Path(name).name != name or name in (".", ".."):
        raise bad(f"field 'system.file' must be a file name beside the witness, got {name!r}")
    if not isinstance(digest, str):
        raise bad(f"field 'system.sha256' must be a hex string, got {digest!r}")
    if source == "<witness>":
        raise bad(f"field 'system' refers to the file {name!r}: read the witness from its file, beside it")
    path = Path(source).parent / name
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise bad(f"field 'system': cannot read {path}: {exc.strerror or exc}") from None
    got = hashlib.sha256(raw).hexdigest()
    if got != digest:
        raise bad(f"field 'system': {path} is not the system the witness was written for "
                  f"(SHA-256 {got[:16]}..., the witness names {digest[:16]}...)")
    try:
        return CTS.from_dict(json.loads(raw), source=str(path))
    except ValueError as exc:  # SystemFormatError is a ValueError too
        raise WitnessError(str(exc) if isinstance(exc, SystemFormatError) else f"{path}: not JSON: {exc}") from None


def _validate(data: dict, source: str,
              systems: dict[str, CTS] | None = None) -> tuple[CTS, spot.formula, list[dict], list[dict]]:
    def bad(msg: str) -> WitnessError:
        return WitnessError(f"{source}: {msg}")

    if data.get("format") != WITNESS_FORMAT:
        raise bad(f"field 'format' must be {WITNESS_FORMAT!r}, got {data.get('format')!r}")
    for key in ("system", "formula", "controller", "kind", "initial", "prefix", "cycle"):
        if key not in data:
            raise bad(f"missing required field {key!r}")
    system = _witness_system(data["system"], source, bad, systems)
    if not isinstance(data["formula"], str):
        raise bad("field 'formula' must be a string")
    try:
        f = parse(data["formula"], system.ap)
    except FormulaError as exc:
        raise bad(f"field 'formula': {exc}") from None
    if not isinstance(data["controller"], dict) or "kind" not in data["controller"]:
        raise bad("field 'controller' must be an object with a 'kind'")
    if data["kind"] not in ("lasso", "stuck"):
        raise bad(f"field 'kind' must be 'lasso' or 'stuck', got {data['kind']!r}")
    x0 = data["initial"]
    if not isinstance(x0, int) or isinstance(x0, bool) or not 0 <= x0 < system.n_states:
        raise bad(f"field 'initial' must be a state index in [0, {system.n_states}), got {x0!r}")
    steps = {}
    for key in ("prefix", "cycle"):
        if not isinstance(data[key], list):
            raise bad(f"field {key!r} must be a list of steps")
        for i, s in enumerate(data[key]):
            where = f"{key}[{i}]"
            if not isinstance(s, dict) or "state" not in s or "input" not in s:
                raise bad(f"{where} must be an object with 'state' and 'input'")
            x, u = s["state"], s["input"]
            if not isinstance(x, int) or isinstance(x, bool) or not 0 <= x < system.n_states:
                raise bad(f"{where}: 'state' must be a state index in [0, {system.n_states}), got {x!r}")
            if not (u is None or (isinstance(u, int) and not isinstance(u, bool))):
                raise bad(f"{where}: 'input' must be an integer or null, got {u!r}")
            if "label" in s and not (isinstance(s["label"], list) and all(isinstance(a, str) for a in s["label"])):
                raise bad(f"{where}: 'label' must be a list of proposition names, got {s['label']!r}")
        steps[key] = data[key]
    if data["kind"] == "lasso" and not steps["cycle"]:
        raise bad("a lasso witness needs a non-empty 'cycle'")
    if data["kind"] == "stuck" and (steps["cycle"] or not steps["prefix"]):
        raise bad("a stuck witness has a non-empty 'prefix' and an empty 'cycle'")
    return system, f, steps["prefix"], steps["cycle"]


def replay_witness(
    witness: str | Path | Mapping,
    controller_factory: Callable[[Mapping, CTS, spot.formula], Controller | None] = no_controller,
    *,
    controller: Controller | None = None,
    systems: dict[str, CTS] | None = None,
) -> ReplayResult:
    """Re-walk a witness on its own system and check that it shows a violation.

    Independent of :func:`check_closed_loop`: it reads only the file. Every
    step must be a real transition ``x' ∈ Post(x, u)``; when the controller
    can be had (``controller``, or rebuilt by ``controller_factory`` from
    the recorded description) every input must be offered, every recorded
    memory must be the controller's, and a lasso's last step must return to
    the configuration (state *and* memory) of ``cycle[0]``. A lasso's word
    must be accepted for ``!φ`` (Spot); a stuck witness's last configuration
    must offer nothing or an input with no successor.

    ``systems``, a dict the caller keeps across calls, holds the embedded
    systems parsed so far, by their JSON text: the witnesses of one check
    embed the same system, which is then parsed once (the same text parses
    to the same system).

    Raises
    ------
    WitnessError
        only for a malformed file; a witness that does not replay is a
        verdict (``ok=False`` with the reasons in ``problems``).
    """
    data, source = _load_witness(witness)
    system, f, prefix, cycle = _validate(data, source, systems)
    kind, x0 = data["kind"], data["initial"]
    problems: list[str] = []
    desc = data["controller"]
    checked = [f"system: {system.n_states} states, {system.n_inputs} inputs, {system.n_transitions} transitions "
               "(field 'system')",
               f"formula: {canonical_text(f)} (field 'formula')"]
    if controller is None:
        try:
            controller = controller_factory(desc, system, f)
        except WitnessError as exc:
            raise WitnessError(f"{source}: {exc}") from None
        if controller is not None:
            opts = ", ".join(f"{k}={desc[k]}" for k in ("until", "selection", "rules") if k in desc)
            checked.append(f"controller: {desc.get('kind')} ({opts or 'default options'}) rebuilt from field "
                           f"'controller' for the witness's formula")
            # everything confirmed is derived from the witness's own fields: the controller is
            # rebuilt for field 'formula', and must be the controller the witness describes
            again = describe_controller(controller).get("formula")
            if "formula" in desc and again is not None and again != desc["formula"]:
                problems.append(f"the controller rebuilt for the witness's formula (field 'formula') has formula "
                                f"{again!r}, but field 'controller.formula' says {desc['formula']!r}: the "
                                "witness does not describe one run of one controller")
        else:
            checked.append("controller: not rebuilt (field 'controller' is of kind 'none'): steps checked against "
                           "the system only")
    else:
        checked.append("controller: the one given by the caller")
    path = prefix + cycle
    m_in = system.n_inputs
    if path[0]["state"] != x0:
        problems.append(f"the first step is at state {path[0]['state']}, not at the initial state {x0}")
    mem = controller.initial_memory(x0) if controller is not None else None
    mems: list = []
    empty_offer_seen = False
    for i, s in enumerate(path):
        where = f"prefix[{i}]" if i < len(prefix) else f"cycle[{i - len(prefix)}]"
        x, u = s["state"], s["input"]
        if "label" in s and sorted(s["label"]) != sorted(system.label_of(x)):
            problems.append(f"{where}: recorded label {s['label']} is not L({x}) = {sorted(system.label_of(x))}")
        last_stuck = kind == "stuck" and i == len(path) - 1
        if controller is not None:
            mems.append(mem)
            if "memory" in s and not _recorded_memory_is(s["memory"], mem, controller):
                problems.append(f"{where}: recorded memory {s['memory']!r} is not the controller's "
                                f"{memory_to_json(mem, controller)!r}")
            offered = [int(v) for v in np.asarray(controller.control(x, mem)).ravel().tolist()]
            if u is not None and u not in offered:
                problems.append(f"{where}: input {u} is not offered at state {x} (offered: {offered})")
            if last_stuck and u is None:
                if offered:
                    problems.append(f"{where}: the configuration is not stuck: it offers {offered}")
                else:
                    empty_offer_seen = True
        if last_stuck:
            break
        if u is None:
            problems.append(f"{where}: a step that moves needs an input")
            break
        nxt = path[i + 1] if i + 1 < len(path) else cycle[0]
        ok_pair = 0 <= u < m_in and system.pair_nonempty[x * m_in + u]
        if not ok_pair or nxt["state"] not in system.post(x, u).tolist():
            problems.append(f"{where}: {nxt['state']} is not a successor of state {x} under input {u}")
        if controller is not None:
            mem = controller.update(mem, x, u, nxt["state"])
    else:
        if kind == "lasso" and controller is not None and mems:
            back = mems[len(prefix)]
            if not (mem == back and _json_equal(memory_to_json(mem, controller), memory_to_json(back, controller))):
                problems.append(f"the cycle does not close: memory {memory_to_json(mem, controller)!r} after the "
                                f"last step, {memory_to_json(back, controller)!r} at cycle[0]")
    checked.append(f"{len(path)} steps from state {x0}: each x' in Post(x, u) of the system"
                   + (", each input offered by the controller with the recorded memory" if controller is not None
                      else ""))
    if kind == "lasso" and controller is not None:
        checked.append("the cycle closes in state and controller memory")
    replays = not problems
    violates: bool | None
    if kind == "lasso":
        checked.append(f"Spot accepts the lasso's word (labels from field 'system') for !({canonical_text(f)})")
        violates = lasso_word_violates(f, [system.label_of(s["state"]) for s in prefix],
                                       [system.label_of(s["state"]) for s in cycle], system.ap)
        if not violates:
            problems.append(f"Spot does not accept the lasso's word for !({f}): the word satisfies the formula")
    else:
        checked.append("the last configuration is stuck (a deadlock, a blocked input or an empty offer)")
        x, u = path[-1]["state"], path[-1]["input"]
        blocked = u is not None and not (0 <= u < m_in and system.pair_nonempty[x * m_in + u])
        if u is not None and not blocked:
            problems.append(f"the last step's input {u} has successors at state {x}: not stuck")
            violates = False
        elif blocked or empty_offer_seen or not system.admissible[x].any():
            # a blocked input and a deadlock are facts of the system; an empty
            # offer was asked of the controller above
            violates = True
        elif controller is not None:
            violates = False
        else:
            violates = None
            problems.append("the controller could not be rebuilt, so an empty offer cannot be confirmed")
    return ReplayResult(ok=bool(replays and violates), replays=replays, violates=violates,
                        controller_checked=controller is not None, kind=kind, initial=x0, problems=problems,
                        checked=checked)
