"""Soundness properties as reusable checks (docs/semantics.md §6).

Each property takes a :class:`CaseContext` (a system and a formula, with
the expensive objects — tree, game, closed-loop checks — computed once and
shared between properties) and, for the properties that depend on the
controller, an until variant and a selection. It returns a
:class:`PropertyResult`: a JSON-ready record that the property *holds*, is
*violated* (with a witness that names the offending state, task or witness
file), was *skipped* (it does not apply to this formula), or could not run
because a module it needs is *unavailable*.

Properties are registered by name in :data:`PROPERTIES`, so a campaign
configuration, a pytest test and the shrinker all refer to the same check.

=================================  ==========  =============================================
name                               controller  checks
=================================  ==========  =============================================
``root_subset_winning``            no          ``root(φ) ⊆ W``
``certified_subset_root_winning``  yes         ``certified(φ) ⊆ root(φ) ∩ W``
``root_equals_winning_exact``      no          ``root(φ) = W`` on the exact fragment
``progression_matches_rebuild``    yes         tree of every reachable task (shared,
                                               memoised builder) = tree rebuilt from scratch
``witnesses_replay``               yes         every closed-loop witness replays
``universal_mc_existential``       no          universal tree ⊆ model-checking set ⊆
                                               existential tree
``control_sets_match_reference``   yes         on every reachable configuration, ``C_ψ(x)``
                                               and the selected inputs equal a naive
                                               docs/semantics.md §5
``certified_equals_root_on_exact`` yes         ``certified = root = W`` on exact
``_fragment``                                  combinations (layered, or time-optimal)
``relabel_matches_fresh_builder``  no          after relabelling (counts kept, or not),
                                               every node's set and control set equal a
                                               fresh builder's
``time_optimal_cost_matches_``     yes         time-optimal costs = naive worst-case
``reference``                                  layer over ``Post(x, u)``
=================================  ==========  =============================================

The last four are *exactness* properties: the inclusions above cannot see
a controller that offers too much or a checker that is too strict (both
only shrink ``certified``), so these compare with naive references
(:mod:`tltcheck.harness.reference`) or with the exact answer; they live in
:mod:`tltcheck.harness.exactness` and register here on import.

Examples
--------
>>> from tltcheck.system import CTS
>>> s = CTS.from_edges(2, 1, [0, 1], [0, 0], [1, 1], {"a": [1]})
>>> ctx = CaseContext(s, "F a")
>>> r = run_property("root_equals_winning_exact", ctx)
>>> r.status in ("holds", "unavailable")
True
>>> exact_fragment("a U (b | !a)"), exact_fragment("F G a")
(True, False)
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Callable, Hashable

import numpy as np
import spot

from ..errors import InvalidArgument, PluginError
from ..plugins import claim, entry_point_names, find_entry_point, plugin_of
from ..logic import parse, to_tree_form
from ..records import mask_to_list, to_jsonable
from ..system import CTS

__all__ = [
    "PropertyResult",
    "CaseContext",
    "PropertySpec",
    "PROPERTIES",
    "property_names",
    "builtin_property_names",
    "property_origins",
    "get_property",
    "register_property",
    "run_property",
    "exact_fragment",
    "exact_combination",
    "HOLDS",
    "VIOLATED",
    "SKIPPED",
    "UNAVAILABLE",
]

HOLDS, VIOLATED, SKIPPED, UNAVAILABLE = "holds", "violated", "skipped", "unavailable"


@dataclass
class PropertyResult:
    """The verdict of one property on one case (a record, never an exception).

    Attributes
    ----------
    property : str
    status : {"holds", "violated", "skipped", "unavailable"}
    until, selection : str or None
        The controller variant, for properties that depend on it.
    witness : dict or None
        For a violation: what shows it (JSON-ready).
    detail : dict
        Sizes and other context (JSON-ready).
    """

    property: str
    status: str
    until: str | None = None
    selection: str | None = None
    witness: dict | None = None
    detail: dict = field(default_factory=dict)

    @property
    def violated(self) -> bool:
        """Whether the status is ``violated`` (a soundness failure)."""
        return self.status == VIOLATED

    def to_dict(self) -> dict:
        """JSON-ready record: ``property``, ``status``, and ``until``/``selection``,
        ``witness``, ``detail`` where they are set."""
        out: dict[str, Any] = {"property": self.property, "status": self.status}
        if self.until is not None:
            out["until"] = self.until
            out["selection"] = self.selection
        if self.witness is not None:
            out["witness"] = to_jsonable(self.witness)
        if self.detail:
            out["detail"] = to_jsonable(self.detail)
        return out


class _Unavailable(Exception):
    """A module a property needs is not installed in this checkout."""


def _import(name: str):
    import importlib

    try:
        return importlib.import_module(f"tltcheck.{name}")
    except ImportError as exc:  # the pipeline is still being written
        raise _Unavailable(f"tltcheck.{name}: {exc}") from None


class CaseContext:
    """A system and a formula, with the objects properties share, built lazily.

    Parameters
    ----------
    system : CTS
    formula : str or spot.formula
        Any LTL formula over the system's propositions.

    Examples
    --------
    >>> from tltcheck.system import CTS
    >>> ctx = CaseContext(CTS.from_edges(1, 1, [0], [0], [0], {"a": [0]}), "G a")
    >>> ctx.root.tolist()
    [True]
    """

    def __init__(self, system: CTS, formula: str | spot.formula, rules: Any = None):
        """The case (the parameters are the class's; ``rules`` names the rule set under test,
        ``None`` the method under test, ``paper``)."""
        self.system = system
        self.formula = parse(formula, system.ap)
        self._cache: dict[Hashable, Any] = {}
        #: the rule set under test (docs/rules.md); ``None`` is the method under test, ``paper``
        self.rules = None if rules is None else _import("tlt.rules").rule_set(rules)

    @property
    def rules_name(self) -> str:
        """The rule set's name (``paper`` when none was given)."""
        return "paper" if self.rules is None else self.rules.name

    def with_rules(self, rules: Any) -> "CaseContext":
        """The same case under another rule set, sharing what does not depend on it (``W``)."""
        other = CaseContext.__new__(CaseContext)
        other.system, other.formula = self.system, self.formula
        other.rules = None if rules is None else _import("tlt.rules").rule_set(rules)
        other._cache = {k: v for k, v in self._cache.items() if k == "winning"}
        other._shared = self
        return other

    def _get(self, key: Hashable, make: Callable[[], Any]) -> Any:
        if key == "winning" and getattr(self, "_shared", None) is not None:
            # the exact answer does not depend on the rule set: solved once per case
            return self._shared._get(key, make)
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    @property
    def tree(self):
        """The tree of the formula, built from scratch."""
        return self._get("tree", lambda: _import("tlt.tree").build_tree(self.system, self.formula_copy(), rules=self.rules))

    @property
    def root(self) -> np.ndarray:
        """The root set: what the method claims."""
        return self.tree.root

    def formula_copy(self) -> spot.formula:
        """A new wrapper of the formula, for callees that may rebind it.

        ``spot.translate(f)`` (Spot 2.13) simplifies ``f`` *in place*: the
        Python object then holds the simplified formula. Handing a copy to
        every pipeline stage keeps :attr:`formula` the formula as written,
        which the tree depends on (its syntax, not only its meaning).
        """
        return spot.formula(str(self.formula))

    @property
    def winning(self) -> np.ndarray:
        """The exact winning set ``W`` (automaton baseline)."""
        return self._get("winning", lambda: np.asarray(
            _import("exact.game").solve_game(self.system, self.formula_copy()).winning, dtype=bool))

    def controller(self, until: str, selection: str):
        """The TLT controller of the formula for a variant and a selection."""
        def make():
            ctl = _import("tlt.controller")
            return ctl.TreeController(self.system, self.formula_copy(), until=until, selection=selection,
                                      rules=self.rules)
        return self._get(("controller", until, selection), make)

    def check(self, until: str, selection: str):
        """The exact closed-loop check of that controller."""
        return self._get(("check", until, selection), lambda: _import("exact.checker").check_closed_loop(
            self.system, self.formula_copy(), self.controller(until, selection)))

    def certified(self, until: str, selection: str) -> np.ndarray:
        """Start states the closed loop certifies (docs/semantics.md §6)."""
        return _certified_mask(self.check(until, selection), self.system.n_states)


def _certified_mask(result: Any, n: int) -> np.ndarray:
    # the checker's record may hold the set as a mask or as a list of states
    for name in ("certified", "certified_mask", "certified_starts"):
        if hasattr(result, name):
            v = np.asarray(getattr(result, name))
            if v.dtype == bool and v.shape == (n,):
                return v
            mask = np.zeros(n, dtype=bool)
            mask[v.astype(np.int64)] = True
            return mask
    raise _Unavailable(f"the check result {type(result).__name__} has no certified set")


# ------------------------------------------------------------------ helpers
def exact_fragment(formula: str | spot.formula) -> bool:
    """Whether the tree is exact for ``formula`` (docs/semantics.md §6).

    True for ``p U q``, ``F p``, ``G p`` and ``X p`` with state formulas
    ``p`` and ``q`` (after negation normal form), and for state formulas
    themselves (the leaf is ``⟦p⟧ ∩ Live``, exactly the states from which
    some run exists and starts in ``p``).
    """
    f = parse(formula) if isinstance(formula, str) else formula
    g = to_tree_form(f)
    return g.is_boolean() or _exact_shape(g)


def _exact_shape(g: spot.formula) -> bool:
    k = g.kind()
    if k in (spot.op_F, spot.op_G, spot.op_X):
        return g[0].is_boolean()
    if k == spot.op_U:
        return g[0].is_boolean() and g[1].is_boolean()
    return False


def exact_combination(formula: str | spot.formula) -> bool:
    """Whether ``certified = root = W`` is a theorem for ``formula`` under the
    ``layered`` variant, or the ``set`` variant with the ``time-optimal``
    selection (tltcheck docs testing, "Where certified = root = W is a theorem").

    True when the tree form is a ``&``/``|`` combination of state formulas
    and of *one* temporal subformula (possibly repeated) of the shapes
    ``X p``, ``F p``, ``G p``, ``p U q`` with state formulas ``p``, ``q``.
    At a start state the state formulas are decided by its label, so the
    combination is ``true``, ``false`` or that one subformula, on which the
    rules are exact; two different temporal subformulas are not
    (``F a & F b``, ``F a | G b``, ``G a & G b`` all have ``root ≠ W`` cases).

    Examples
    --------
    >>> [exact_combination(f) for f in ("a U b", "a & (b | F a)", "(a & X b) | (!a & X b)", "F a | G b", "F a & F b")]
    [True, True, True, False, False]
    """
    f = parse(formula) if isinstance(formula, str) else formula
    temporal: set[spot.formula] = set()

    def walk(g: spot.formula) -> bool:
        if g.is_boolean():
            return True
        if g.kind() in (spot.op_And, spot.op_Or):
            return all(walk(h) for h in g)
        temporal.add(g)
        return _exact_shape(g)

    return walk(to_tree_form(f)) and len(temporal) <= 1


def _first(mask: np.ndarray) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if len(idx) else None


def _sizes(**masks: np.ndarray) -> dict:
    return {k: int(np.count_nonzero(v)) for k, v in masks.items()}


# --------------------------------------------------------------- properties
@dataclass(frozen=True)
class PropertySpec:
    """A registered property: its check and whether it depends on the controller."""

    name: str
    check: Callable[..., PropertyResult]
    per_controller: bool
    doc: str
    #: compares the paper's rules with a naive reference of them: skipped under other rule sets
    paper_only: bool = False


PROPERTIES: dict[str, PropertySpec] = {}
_ORIGINS: dict[str, Any] = {}  # name -> the plug-in (or module) that registered it
_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def register_property(name: str, *, per_controller: bool, paper_only: bool = False) -> Callable[[Callable[..., PropertyResult]], Callable[..., PropertyResult]]:
    """Decorator: register a check as the campaign property ``name``.

    Exported as :func:`tltcheck.register_property` (docs/extending.md). The
    check takes a :class:`CaseContext` and, when ``per_controller``, the until
    variant and the selection (``check(ctx, until, selection)``; otherwise
    ``check(ctx)``), and returns a :class:`PropertyResult`. A campaign names
    it in ``[check].properties``. A name already taken is an error.
    ``paper_only`` marks a property that compares the paper's rules with a
    naive reference of them: it is skipped under another rule set.

    Raises
    ------
    InvalidArgument
        for a name that is not ``[A-Za-z][A-Za-z0-9_]*``.
    PluginError
        for a name another check holds.

    Examples
    --------
    >>> @register_property("doc_always_holds", per_controller=False)
    ... def doc_always_holds(ctx):
    ...     \"\"\"A property that holds on every case.\"\"\"
    ...     return PropertyResult("doc_always_holds", HOLDS)
    >>> PROPERTIES["doc_always_holds"].doc
    'A property that holds on every case.'
    >>> _ = PROPERTIES.pop("doc_always_holds"), _ORIGINS.pop("doc_always_holds")
    """
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise InvalidArgument(f"register_property: {name!r} is not a property name ([A-Za-z][A-Za-z0-9_]*)")
    if not isinstance(per_controller, bool):
        raise InvalidArgument(f"register_property({name!r}): per_controller must be True or False")

    def deco(fn: Callable[..., PropertyResult]) -> Callable[..., PropertyResult]:
        if not callable(fn):
            raise InvalidArgument(f"register_property({name!r}): {fn!r} is not callable")
        doc = (fn.__doc__ or "").strip().splitlines()
        spec = PropertySpec(name, fn, per_controller, doc[0] if doc else "", bool(paper_only))
        claim(_BY_FUNCTION, _ORIGINS, "property", name, fn)
        PROPERTIES[name] = spec
        return fn
    return deco


_BY_FUNCTION: dict[str, Callable] = {}  # the registered checks, by name (what claim compares)


def property_names() -> list[str]:
    """Names of the registered properties, in registration order."""
    return list(PROPERTIES)


def builtin_property_names() -> list[str]:
    """The properties tltcheck itself registers, in registration order (a campaign's default)."""
    return [n for n in PROPERTIES if plugin_of(_ORIGINS, n) is None and str(_ORIGINS.get(n, "")).startswith("tltcheck.")]


def property_origins() -> dict[str, Any]:
    """Where each registered property came from (a :class:`~tltcheck.plugins.Plugin`, or a module name)."""
    return dict(_ORIGINS)


def get_property(name: str) -> PropertySpec:
    """The property ``name``, loading the installed plug-in that provides it if needed.

    Raises
    ------
    InvalidArgument
        for an unknown property.
    PluginError
        if the plug-in that provides it fails to load, or does not register it.
    """
    if name not in PROPERTIES:
        p = find_entry_point("properties", name)
        if p is not None and name not in PROPERTIES:
            raise PluginError(f"plug-in {p.name} ({p.origin}) provides property {name!r} but did not register it "
                              "(decorate the check with tltcheck.register_property)")
    if name not in PROPERTIES:
        known = list(PROPERTIES) + [n for n in entry_point_names("properties") if n not in PROPERTIES]
        from ..arguments import did_you_mean

        raise InvalidArgument(f"unknown property {name!r}{did_you_mean(name, known)}; known: {', '.join(known)}")
    return PROPERTIES[name]


@register_property("root_subset_winning", per_controller=False)
def root_subset_winning(ctx: CaseContext, until=None, selection=None) -> PropertyResult:
    """``root(φ) ⊆ W``: the tree claims no state the exact solution loses."""
    root, win = ctx.root, ctx.winning
    bad = root & ~win
    det = _sizes(root=root, winning=win)
    if bad.any():
        return PropertyResult("root_subset_winning", VIOLATED, witness={"state": _first(bad), "states": mask_to_list(bad)}, detail=det)
    return PropertyResult("root_subset_winning", HOLDS, detail=det)


@register_property("certified_subset_root_winning", per_controller=True)
def certified_subset_root_winning(ctx: CaseContext, until: str = "set", selection: str = "any") -> PropertyResult:
    """``certified(φ) ⊆ root(φ) ∩ W``: the closed loop certifies nothing the tree or the game rejects."""
    cert, root, win = ctx.certified(until, selection), ctx.root, ctx.winning
    out_root, out_win = cert & ~root, cert & ~win
    det = _sizes(certified=cert, root=root, winning=win)
    det["not_certified_in_root"] = int(np.count_nonzero(root & ~cert))
    name = "certified_subset_root_winning"
    if out_root.any() or out_win.any():
        bad = out_root | out_win
        x = _first(bad)
        return PropertyResult(name, VIOLATED, until, selection, detail=det, witness={
            "state": x, "outside_root": mask_to_list(out_root), "outside_winning": mask_to_list(out_win)})
    return PropertyResult(name, HOLDS, until, selection, detail=det)


@register_property("certified_equals_root", per_controller=True)
def certified_equals_root(ctx: CaseContext, until: str = "set", selection: str = "any") -> PropertyResult:
    """``certified(φ) = root(φ)`` for a rule set that declares itself sound (skipped for the others)."""
    name = "certified_equals_root"
    if ctx.rules is None or not ctx.rules.sound:
        return PropertyResult(name, SKIPPED, until, selection,
                              detail={"reason": f"rule set {ctx.rules_name!r} does not declare itself sound"})
    cert, root = ctx.certified(until, selection), ctx.root
    det = _sizes(certified=cert, root=root)
    missing = root & ~cert
    if missing.any() or (cert & ~root).any():
        return PropertyResult(name, VIOLATED, until, selection, detail=det, witness={
            "state": _first(missing | (cert & ~root)), "root_not_certified": mask_to_list(missing),
            "certified_outside_root": mask_to_list(cert & ~root)})
    return PropertyResult(name, HOLDS, until, selection, detail=det)


@register_property("root_equals_winning_exact", per_controller=False)
def root_equals_winning_exact(ctx: CaseContext, until=None, selection=None) -> PropertyResult:
    """``root(φ) = W`` when ``φ`` is in the exact fragment (skipped otherwise)."""
    name = "root_equals_winning_exact"
    if not exact_fragment(ctx.formula):
        return PropertyResult(name, SKIPPED, detail={"reason": "formula outside the exact fragment"})
    root, win = ctx.root, ctx.winning
    det = _sizes(root=root, winning=win)
    if (root != win).any():
        only_root, only_win = root & ~win, win & ~root
        return PropertyResult(name, VIOLATED, detail=det, witness={
            "state": _first(only_root | only_win), "root_only": mask_to_list(only_root), "winning_only": mask_to_list(only_win)})
    return PropertyResult(name, HOLDS, detail=det)


#: Bound on the number of closed-loop configurations the progression check visits.
MAX_PROGRESSION_CONFIGS = 2000


def _node_sets(tree) -> dict[str, tuple]:
    out = {}
    for n in tree.subtrees():
        layers = tuple(n.reach.layer.tolist()) if n.reach is not None else None
        out[str(n.formula)] = (tuple(np.flatnonzero(n.set).tolist()), layers)
    return out


@register_property("progression_matches_rebuild", per_controller=True)
def progression_matches_rebuild(ctx: CaseContext, until: str = "set", selection: str = "any") -> PropertyResult:
    """The tree the controller uses for every reachable task equals the tree rebuilt from scratch for that task."""
    tree_mod = _import("tlt.tree")
    name = "progression_matches_rebuild"
    c = ctx.controller(until, selection)
    s = ctx.system
    # the initial task's tree (after the canonical form) must have the root of φ's own tree
    if (c.root != ctx.root).any():
        return PropertyResult(name, VIOLATED, until, selection, witness={
            "task": str(c.formula), "state": _first(c.root != ctx.root), "node": str(c.formula),
            "reason": "canonical initial task has another root set than the formula"})
    fresh: dict[spot.formula, dict] = {}
    # a task's tree from scratch depends on the task and the rule set, not on the variant or the
    # selection: built once per case for all four controllers
    rebuilt_of: dict[str, dict] = ctx._get("rebuilt_node_sets", dict)
    seen: set = set()
    stack = [(int(x), c.initial_memory(int(x))) for x in np.flatnonzero(ctx.root)]
    truncated = False
    while stack:
        x, task = stack.pop()
        if (x, task) in seen:
            continue
        if len(seen) >= MAX_PROGRESSION_CONFIGS:
            truncated = True
            break
        seen.add((x, task))
        if task not in fresh:
            # compare every subtree the shared builder holds for this task
            text = str(task)
            if text not in rebuilt_of:
                rebuilt_of[text] = _node_sets(tree_mod.build_tree(s, spot.formula(text), rules=ctx.rules))
            rebuilt = rebuilt_of[text]
            used = _node_sets(c.tree_of(task))
            for key, val in rebuilt.items():
                if used.get(key) != val:
                    return PropertyResult(name, VIOLATED, until, selection, witness={
                        "task": str(task), "state": x, "node": key,
                        "rebuilt": list(val[0]), "used": list(used[key][0]) if key in used else None})
            fresh[task] = rebuilt
        for u in c.control(x, task).tolist():
            for y in s.post(x, u).tolist():
                stack.append((int(y), c.update(task, x, int(u), int(y))))
    return PropertyResult(name, HOLDS, until, selection, detail={
        "tasks": len(fresh), "configurations": len(seen), "truncated": truncated})


@register_property("witnesses_replay", per_controller=True)
def witnesses_replay(ctx: CaseContext, until: str = "set", selection: str = "any") -> PropertyResult:
    """Every witness the closed-loop checker returns replays on its own."""
    checker = _import("exact.checker")
    from .replay import controller_from_description

    name = "witnesses_replay"
    res = ctx.check(until, selection)
    rebuilt: dict = {}
    systems: dict = {}  # every witness of the check embeds the case's system: parsed once

    def factory(description, system, formula):
        # rebuilt from the file's description (not the checker's object),
        # once per check: every witness of one check names the same controller
        key = repr(sorted(description.items()))
        if key not in rebuilt:
            rebuilt[key] = controller_from_description(description, system, formula)
        return rebuilt[key]

    for w in res.witnesses:
        verdict = checker.replay_witness(res.witness_record(w), factory, systems=systems)
        if not verdict.ok:
            return PropertyResult(name, VIOLATED, until, selection, witness={
                "state": int(w.initial), "witness": w.to_dict(), "problems": list(verdict.problems)})
    return PropertyResult(name, HOLDS, until, selection, detail={"witnesses": len(res.witnesses)})


@register_property("bulk_matches_per_configuration", per_controller=True)
def bulk_matches_per_configuration(ctx: CaseContext, until: str = "set", selection: str = "any") -> PropertyResult:
    """The checker's bulk closed loop (memory by memory, arrays) is the per-configuration one:
    the same configurations, edges and stuck records, the same verdicts and witnesses."""
    checker = _import("exact.checker")
    name = "bulk_matches_per_configuration"
    bulk = ctx.controller(until, selection)
    # a second controller for the per-configuration path: no cache shared with the bulk one
    plain = _import("tlt.controller").TreeController(ctx.system, ctx.formula_copy(), until=until, selection=selection,
                                                     rules=ctx.rules)
    starts = np.arange(ctx.system.n_states)
    a = checker.build_closed_loop_bulk(ctx.system, bulk, starts)
    b = checker.build_closed_loop(ctx.system, plain, starts)
    det = {"configurations": a.n_configs, "edges": int(len(a.src)), "stuck": len(a.stuck)}
    if not a.same_as(b):
        return PropertyResult(name, VIOLATED, until, selection, detail=det, witness={
            "bulk": {"configurations": a.n_configs, "edges": int(len(a.src)), "stuck": len(a.stuck)},
            "per_configuration": {"configurations": b.n_configs, "edges": int(len(b.src)), "stuck": len(b.stuck)}})
    ra = ctx.check(until, selection).to_dict()
    rb = checker.check_closed_loop(ctx.system, ctx.formula_copy(), plain, closed_loop="per-configuration").to_dict()
    for r in (ra, rb):
        r["stats"] = {k: v for k, v in r["stats"].items() if not k.startswith("time_") and k != "closed_loop_build"}
    if ra != rb:
        diff = [k for k in ra if ra[k] != rb.get(k)]
        return PropertyResult(name, VIOLATED, until, selection, detail=det, witness={"fields_differ": diff})
    return PropertyResult(name, HOLDS, until, selection, detail=det)


@register_property("universal_mc_existential", per_controller=False)
def universal_mc_existential(ctx: CaseContext, until=None, selection=None) -> PropertyResult:
    """Universal tree ⊆ model-checking set ⊆ existential tree (TLT paper, model checking)."""
    mc = _import("exact.modelcheck")
    name = "universal_mc_existential"
    sets = _modelcheck_sets(mc, ctx)
    if sets is None:
        return PropertyResult(name, UNAVAILABLE, detail={"reason": "tltcheck.exact.modelcheck has no known entry point"})
    results = []
    for mode, (uni, exact, exi) in sets.items():
        det = _sizes(universal_tree=uni, exact=exact, existential_tree=exi)
        lo, hi = uni & ~exact, exact & ~exi
        if lo.any() or hi.any():
            return PropertyResult(name, VIOLATED, detail={"mode": mode, **det}, witness={
                "mode": mode, "state": _first(lo | hi),
                "universal_not_exact": mask_to_list(lo), "exact_not_existential": mask_to_list(hi)})
        results.append({"mode": mode, **det})
    return PropertyResult(name, HOLDS, detail={"modes": results})


def _modelcheck_sets(mc, ctx: CaseContext):
    """``{mode: (universal tree, exact set, existential tree)}`` from :mod:`tltcheck.exact.modelcheck`."""
    needed = ("universal_set", "all_paths_set", "existential_set")
    if not all(hasattr(mc, n) for n in needed):
        return None
    s, f = ctx.system, ctx.formula_copy
    # inputs forgotten: the exact set is "every maximal path is infinite and satisfies φ"
    return {"all-paths": (np.asarray(mc.universal_set(s, f()), bool), np.asarray(mc.all_paths_set(s, f()), bool),
                          np.asarray(mc.existential_set(s, f()), bool))}


# ---------------------------------------------------------------- running
def run_property(name: str, ctx: CaseContext, until: str | None = None, selection: str | None = None) -> PropertyResult:
    """Run the property ``name`` on ``ctx``.

    Parameters
    ----------
    name : str
        A key of :data:`PROPERTIES`.
    ctx : CaseContext
    until, selection : str, optional
        Needed by the properties that depend on the controller (default
        ``"set"`` and ``"any"``); ignored by the others.

    Returns
    -------
    PropertyResult
        ``unavailable`` when a module the property needs is missing.

    Raises
    ------
    InvalidArgument
        for an unknown property name.
    """
    spec = get_property(name)
    if spec.paper_only and ctx.rules_name != "paper":
        u, sel = (until or "set", selection or "any") if spec.per_controller else (None, None)
        return PropertyResult(name, SKIPPED, u, sel, detail={
            "reason": f"compares the paper's rules with their naive reference; the rule set is {ctx.rules_name!r}"})
    try:
        if spec.per_controller:
            return spec.check(ctx, until or "set", selection or "any")
        return spec.check(ctx)
    except _Unavailable as exc:
        u, sel = (until or "set", selection or "any") if spec.per_controller else (None, None)
        return PropertyResult(name, UNAVAILABLE, u, sel, detail={"reason": str(exc)})


# the exactness properties register themselves in PROPERTIES on import
from . import exactness as _exactness  # noqa: E402,F401
