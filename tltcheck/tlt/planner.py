"""The adaptive task planner ``φ_{k+1} = g(Env_k, φ_k, x_k)`` (paper §3.1).

The planner is made of three parts that compose, applied in this order on
every step ``x_k → x_{k+1}``:

1. **monitor** — progress ``φ_k`` through the label of the state it left,
   ``L(x_k)``, and put the result in canonical form
   (:class:`~tltcheck.tlt.monitor.Monitor`): fulfilled subformulas drop out;
2. **exploration** — every region not yet known whose *sensing set* holds
   ``x_{k+1}`` becomes known: its propositions get their true labels and
   the task gains its conjunct (``G !r`` by default);
3. **operator** — scripted events whose trigger holds at step ``k+1`` (``at
   step n``, or ``when`` a state formula holds at ``x_{k+1}``) add, replace
   or remove a subformula. Each event fires once.

The optional monitor rules of the controller (``commit-fg``) need the tree
and are applied by :class:`~tltcheck.tlt.adaptive.AdaptiveController` after
these three parts.

The planner's state is a :class:`PlanState` ``(task, known, fired, step)``:
hashable and finite (the step counter saturates one past the last ``at``
trigger, canonical tasks form a finite set), so a closed loop with the
planner in the controller memory is a finite graph the exact checker can
explore.

Sensing is a function of the *state* of the finite system (a mask per
region), so the checker and the concrete loop see the same planner; for an
abstraction :func:`sensing_masks` derives the masks from a sensing range
(a cell senses a region when the cell's centre lies within range of it).

Examples
--------
>>> from tltcheck.system import CTS
>>> s = CTS.from_edges(3, 1, [0, 1, 2], [0, 0, 0], [1, 2, 2], {"a": [1], "o": [2]})
>>> p = Planner(Exploration({"o": np.array([False, True, False])}), [Event("e", add="F a", at_step=2)])
>>> m = p.initial(s, parse("X a", s.ap), 0)
>>> str(m.task), sorted(m.known)
('Xa', ['a'])
>>> m = p.step(s, m, 0, 1)          # o is sensed at state 1: the task gains G !o
>>> m.task == parse("a & G !o"), sorted(m.known), m.step   # (Spot orders operands by creation)
(True, ['a', 'o'], 1)
>>> m = p.step(s, m, 1, 2); m.task == parse("G !o & F a"), sorted(m.fired)   # a held; step 2: + F a
(True, ['e'])
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, NamedTuple, Sequence

import numpy as np
import spot

from ..errors import InvalidArgument
from ..logic import canonical_text, parse, to_tree_form
from .monitor import Monitor
from ..system import CTS
from .tree import state_formula_mask

__all__ = ["PlanState", "Exploration", "Event", "Planner", "substitute", "strengthen_untils", "sensing_masks", "EVENT_ACTIONS"]

EVENT_ACTIONS = ("add", "replace", "remove")


class PlanState(NamedTuple):
    """The planner's state, the adaptive controller's memory.

    Attributes
    ----------
    task : spot.formula
        The current task ``φ_k`` (tree form, over the system's propositions).
    known : frozenset of str
        The regions (exploration names) and propositions currently known.
    fired : frozenset of str
        Operator events already applied.
    step : int
        Steps taken, saturated one past the last ``at_step`` trigger.
    """

    task: spot.formula
    known: frozenset
    fired: frozenset
    step: int

    def to_json(self) -> dict:
        # canonical_text: Spot's own text orders & and | operands by creation (differs between processes)
        return {"task": canonical_text(self.task), "known": sorted(self.known), "fired": sorted(self.fired),
                "step": self.step}


def substitute(f: spot.formula, old: spot.formula, new: spot.formula) -> spot.formula:
    """``f`` with every occurrence of the subformula ``old`` replaced by ``new``.

    Examples
    --------
    >>> substitute(spot.formula("F a & G b"), spot.formula("F a"), spot.formula("F c")) == spot.formula("F c & G b")
    True
    """
    if f == old:
        return new
    return f.map(lambda g: substitute(g, old, new))


def strengthen_untils(f: spot.formula, s: spot.formula) -> spot.formula:
    """Every until ``p U q`` of ``f`` (tree form; ``F q`` is ``true U q``)
    becomes ``(p ∧ s) U q``. Equivalent to ``f`` on every word satisfying ``G s``.

    Examples
    --------
    >>> strengthen_untils(spot.formula("a U b | X F b"), spot.formula("!o")) == spot.formula("((a & !o) U b) | X(!o U b)")
    True
    """
    k = f.kind()
    if k == spot.op_U:
        return spot.formula.U(spot.formula.And([strengthen_untils(f[0], s), s]), strengthen_untils(f[1], s))
    if k == spot.op_F:
        return spot.formula.U(s, strengthen_untils(f[0], s))
    if f.is_boolean():
        return f
    return f.map(lambda g: strengthen_untils(g, s))


@dataclass(frozen=True, eq=False)
class Exploration:
    """Regions unknown at the start and where they are sensed.

    Parameters
    ----------
    sensed_at : mapping str -> bool mask over states
        For each region, the states at which it becomes known.
    props : mapping str -> tuple of str, optional
        The propositions each region defines (default: the proposition of
        the same name). Until the region is known their labels read false.
    conjunct : mapping str -> str or spot.formula, optional
        What the task gains when the region is sensed (default ``G !r`` for
        every proposition ``r`` of the region — the paper's ``□¬a_new``).
    strengthen : bool
        Also conjoin ``s`` to the left operand of every until of the task
        when a conjunct ``G s`` (``s`` a state formula) is added:
        ``(p U q) ∧ G s ≡ ((p ∧ s) U q) ∧ G s`` at every position, so the
        task's meaning is unchanged, but the until's tree then avoids the
        region (see ``docs/adaptive.md``: without it the controller may
        wait in front of an obstacle forever).
    """

    sensed_at: Mapping[str, np.ndarray]
    props: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    conjunct: Mapping[str, Any] = field(default_factory=dict)
    strengthen: bool = False

    def props_of(self, region: str) -> tuple[str, ...]:
        return tuple(self.props.get(region, (region,)))

    def hidden_props(self, known: frozenset) -> set[str]:
        return {p for r in self.sensed_at if r not in known for p in self.props_of(r)}


@dataclass(frozen=True)
class Event:
    """A scripted operator event: a trigger and an action.

    Exactly one trigger: ``at_step`` (fires on reaching step ``n``; step 0 is
    the initial state) or ``when`` (a state formula; fires at the first
    state where it holds, on the true labels). Exactly one action: ``add``
    (conjoin a formula), ``remove`` (replace a subformula by ``true``) or
    ``replace`` (with ``by``). Formulas are over the system's propositions.
    """

    name: str
    add: str | None = None
    remove: str | None = None
    replace: str | None = None
    by: str | None = None
    at_step: int | None = None
    when: str | None = None

    def __post_init__(self):
        if (self.at_step is None) == (self.when is None):
            raise InvalidArgument(f"event {self.name!r}: needs exactly one trigger, 'at_step' or 'when'")
        if self.at_step is not None and (isinstance(self.at_step, bool) or not isinstance(self.at_step, int) or self.at_step < 0):
            raise InvalidArgument(f"event {self.name!r}: 'at_step' must be a non-negative integer")
        actions = [a for a in EVENT_ACTIONS if getattr(self, a) is not None]
        if len(actions) != 1:
            raise InvalidArgument(f"event {self.name!r}: needs exactly one action of {EVENT_ACTIONS}")
        if (self.replace is None) != (self.by is None):
            raise InvalidArgument(f"event {self.name!r}: 'replace' needs 'by' (and 'by' needs 'replace')")

    @property
    def action(self) -> str:
        return next(a for a in EVENT_ACTIONS if getattr(self, a) is not None)


class Planner:
    """The composed planner ``g`` (see the module docstring).

    Parameters
    ----------
    exploration : Exploration, optional
    events : sequence of Event
    monitor : Monitor, optional
        Shared with the controllers so every task has one canonical form.
    """

    def __init__(self, exploration: Exploration | None = None, events: Sequence[Event] = (),
                 monitor: Monitor | None = None):
        self.exploration = exploration if exploration is not None else Exploration({})
        self.events = tuple(events)
        names = [e.name for e in self.events]
        if len(set(names)) != len(names):
            raise InvalidArgument(f"operator event names must be distinct: {names}")
        self.monitor = monitor if monitor is not None else Monitor()
        steps = [e.at_step for e in self.events if e.at_step is not None]
        #: the step counter saturates here, so the planner state stays finite
        self.horizon = max(steps) + 1 if steps else 0
        self._parsed: dict[tuple[str, tuple], spot.formula] = {}
        self._when: dict[tuple[str, int], np.ndarray] = {}

    # --------------------------------------------------------------- parts
    def _formula(self, text: str | spot.formula, ap: Sequence[str]) -> spot.formula:
        key = (str(text), tuple(ap))
        got = self._parsed.get(key)
        if got is None:
            got = to_tree_form(parse(text, ap)) if isinstance(text, str) else to_tree_form(text)
            self._parsed[key] = got
        return got

    def conjunct_of(self, region: str, ap: Sequence[str]) -> spot.formula:
        """The formula the task gains when ``region`` is sensed."""
        c = self.exploration.conjunct.get(region)
        if c is None:
            c = " & ".join(f"G !{p}" for p in self.exploration.props_of(region))
        return self._formula(c, ap)

    def explore(self, system: CTS, task: spot.formula, known: frozenset, x: int) -> tuple[spot.formula, frozenset, list[str]]:
        """Sense at ``x``: ``(task, known, newly sensed regions)``."""
        new = [r for r, mask in self.exploration.sensed_at.items() if r not in known and bool(mask[x])]
        if not new:
            return task, known, []
        known = known | frozenset(new) | frozenset(p for r in new for p in self.exploration.props_of(r))
        added = [self.conjunct_of(r, system.ap) for r in new]
        if self.exploration.strengthen:
            for c in added:
                for g in (list(c) if c.kind() == spot.op_And else [c]):
                    if g.kind() == spot.op_G and g[0].is_boolean():
                        task = strengthen_untils(task, g[0])
        task = self.monitor.canonical(spot.formula.And([task] + added))
        return task, known, new

    def operate(self, system: CTS, task: spot.formula, fired: frozenset, step: int, x: int) -> tuple[spot.formula, frozenset, list[str]]:
        """Apply the operator events that trigger at ``step`` and state ``x``."""
        done = []
        for e in self.events:
            if e.name in fired:
                continue
            if e.at_step is not None:
                if step != e.at_step:
                    continue
            elif not self._holds(system, e.when, x):
                continue
            a = e.action
            if a == "add":
                task = spot.formula.And([task, self._formula(e.add, system.ap)])
            elif a == "remove":
                task = substitute(task, self._formula(e.remove, system.ap), spot.formula.tt())
            else:
                task = substitute(task, self._formula(e.replace, system.ap), self._formula(e.by, system.ap))
            done.append(e.name)
        if done:
            task = self.monitor.canonical(task)
            fired = fired | frozenset(done)
        return task, fired, done

    def _holds(self, system: CTS, text: str, x: int) -> bool:
        key = (text, id(system))
        mask = self._when.get(key)
        if mask is None:
            f = parse(text, system.ap)
            if not f.is_boolean():
                raise InvalidArgument(f"an event condition must be a state formula, not {text!r}")
            mask = state_formula_mask(system, spot.negative_normal_form(f))
            self._when[key] = mask
        return bool(mask[x])

    # ---------------------------------------------------------- the step g
    def initial(self, system: CTS, task: spot.formula, x0: int) -> PlanState:
        """The planner state at the start state ``x0`` (sensing and step-0 events applied).

        ``system`` is the true system (labels of every region); ``task`` the
        specification in tree form, kept in the user's syntax unless a part
        changes it.
        """
        known = frozenset(system.ap) - self.exploration.hidden_props(frozenset())
        task, known, _ = self.explore(system, task, known, x0)
        task, fired, _ = self.operate(system, task, frozenset(), 0, x0)
        return PlanState(task, known, fired, 0)

    def step(self, system: CTS, state: PlanState, x: int, x_next: int, letter: Iterable[str] | None = None,
             progressed=None) -> PlanState:
        """``g``: the planner state after the system moved from ``x`` to ``x_next``.

        ``letter`` is the label of ``x`` in the known environment (default:
        the true label without the propositions of regions not yet known —
        the task reads no other). ``progressed``: the task after the step as the
        controller's rule set updates it (its committed progression, docs/rules.md);
        default: the task progressed through ``letter``.
        """
        if progressed is not None:
            task = progressed
        else:
            if letter is None:
                hidden = self.exploration.hidden_props(state.known)
                letter = [a for a in system.label_of(x) if a not in hidden]
            task = self.monitor.progress(state.task, letter)
        task, known, _ = self.explore(system, task, state.known, x_next)
        step = min(state.step + 1, self.horizon)
        task, fired, _ = self.operate(system, task, state.fired, step, x_next)
        return PlanState(task, known, fired, step)

    def events_between(self, system: CTS, before: PlanState, after: PlanState) -> list[dict]:
        """What changed from ``before`` to ``after``, as JSON-ready records."""
        out = []
        for r in sorted(set(self.exploration.sensed_at) & (after.known - before.known)):
            out.append({"kind": "sensed", "region": r})
        for e in sorted(after.fired - before.fired):
            out.append({"kind": "operator", "event": e})
        return out


def sensing_masks(abstraction, regions: Mapping[str, Any], sensing_range: float) -> dict[str, np.ndarray]:
    """For each region, the states of ``abstraction`` that sense it: cells whose
    centre lies within ``sensing_range`` (Euclidean, over the region's
    dimensions) of some point of the region. The outside state senses nothing.

    Only box regions are supported (the paper's obstacles are boxes).

    Examples
    --------
    >>> from tltcheck.abstraction.transitions import Abstraction, Grid, InputSet, Region
    >>> from tltcheck.abstraction.dynamics import get_model
    >>> ab = Abstraction.build(get_model("single_integrator", dim=1), Grid.from_bounds([0], [6], [1]),
    ...                        InputSet(np.array([[1.0]])), measurement_error=0.0)
    >>> sensing_masks(ab, {"o": Region.boxes([[5, 6]])}, 2.0)["o"].astype(int).tolist()
    [0, 0, 0, 1, 1, 1, 0]
    """
    if not (sensing_range >= 0):
        raise InvalidArgument("the sensing range must be a non-negative number")
    grid = abstraction.grid
    centres = grid.centers(np.arange(grid.n_cells))
    out = {}
    for name, reg in regions.items():
        if reg.kind != "boxes":
            raise InvalidArgument(f"region {name!r}: sensing is implemented for box regions only")
        hit = np.zeros(grid.n_cells, dtype=bool)
        for b in reg.members:
            dims = list(reg.dims) if reg.dims is not None else list(range(len(b)))
            c = centres[:, dims]
            gap = np.maximum(0.0, np.maximum(b[:, 0] - c, c - b[:, 1]))  # distance per axis to the box
            hit |= np.sqrt((gap * gap).sum(axis=1)) <= sensing_range + 1e-12
        out[name] = np.append(hit, False)
    return out
