"""Rule sets: the seam where a TLT construction plugs in (docs/rules.md).

A *rule set* is one construction of the tree and of its online controller.
For each operator of the tree form (``leaf``, ``and``, ``or``, ``next``,
``until``, ``always``) it says

- how the node's set is built from its children's sets and from the context
  it needs (``Live``, an enclosing invariant): :meth:`RuleSet.make_node`;
- how the online controller computes the node's control set at one state and
  at every state at once: :meth:`RuleSet.control_at`,
  :meth:`RuleSet.control_all`;
- which approximation of the node's formula its set is guaranteed to be:
  :meth:`RuleSet.approximation` (``exact``, ``under``, ``over`` or ``none``).

A rule set may also take over the task level: what the tree *claims* for a
task (:meth:`RuleSet.claim`), what the controller offers for it and how the
task is updated after a step. The default is the paper's: the claim is the
top node's set, the offer is the top node's control set after the selection,
the update is LTL progression (:mod:`tltcheck.tlt.monitor`).

The testbed judges every rule set the same way (docs/semantics.md §6):
``root ⊆ W``, ``certified ⊆ root``, and for a rule set that declares itself
:attr:`~RuleSet.sound`, ``certified = root``. A rule set never calls the
automaton, the game or the checker.

Rule sets are registered by name (:func:`register_rules`, exported as
:func:`tltcheck.register_rules`); :func:`rule_set` resolves a name (built
in, or an installed plug-in's entry point in the group ``tltcheck.rules``),
a ``module:attribute`` or ``file.py:attribute`` reference (loaded as a
plug-in, docs/extending.md) or an instance.

Examples
--------
>>> rs = rule_set("paper", until="layered")
>>> rs
RuleSet('paper', until='layered', cut_to_live=True)
>>> rs.describe()
{'name': 'paper', 'until': 'layered', 'cut_to_live': True}
>>> sorted(RULE_SETS)[:3]
['guarded', 'paper', 'sound']
>>> rule_set("papr")
Traceback (most recent call last):
...
tltcheck.errors.InvalidArgument: unknown rule set 'papr' (did you mean 'paper'?); known: guarded, paper, sound
"""

from __future__ import annotations

import difflib
import importlib
import sys
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ..errors import InvalidArgument, PluginError
from ..plugins import claim, entry_point_names, find_entry_point
from ..plugins import load as load_plugin

if TYPE_CHECKING:  # pragma: no cover
    import spot

    from .controller import TreeController
    from .tree import Node, TreeBuilder

__all__ = ["RuleSet", "RULE_SETS", "register_rules", "rule_set", "rule_set_origins", "DEFAULT_RULES",
           "APPROXIMATIONS", "rules_label"]

#: The method under test: the default everywhere.
DEFAULT_RULES = "paper"
#: What a node's set is guaranteed to be, relative to the states that can enforce its formula.
APPROXIMATIONS = ("exact", "under", "over", "none")

#: Registered rule sets by name (:func:`register_rules`).
RULE_SETS: dict[str, type["RuleSet"]] = {}
_ORIGINS: dict[str, Any] = {}  # name -> the plug-in (or module) that registered it


class RuleSet:
    """One TLT construction: node sets, control sets, approximation directions.

    Subclasses set :attr:`name`, :attr:`PARAMS` (parameter name → allowed
    values, the first the default; ``None`` for a free parameter) and
    override the hooks they change. The base class's hooks are abstract
    for the node level; :class:`~tltcheck.tlt.paper.PaperRules` is the
    reference implementation.

    Parameters
    ----------
    **params
        Values for :attr:`PARAMS`; unknown names and values are errors.
    """

    #: the registered name (``--rules NAME``)
    name: ClassVar[str] = ""
    #: parameter name -> allowed values (first = default), or None for any JSON value with ``DEFAULTS``
    PARAMS: ClassVar[dict[str, tuple | None]] = {}
    DEFAULTS: ClassVar[dict[str, Any]] = {}
    #: parameters that change the tree's sets (the rest change only the controller):
    #: controllers whose rule sets agree on these may share one tree builder
    TREE_PARAMS: ClassVar[tuple[str, ...]] = ()
    #: does the rule set declare ``certified = root`` for every formula (judged by the checker)?
    sound: ClassVar[bool] = False
    #: the selections the rule set's controller supports
    SELECTIONS: ClassVar[tuple[str, ...]] = ("any", "time-optimal", "first", "lexicographic")
    #: ``G s`` (``s`` a state formula) is ``RCI(⟦s⟧ ∩ Live)``: the incremental builder may
    #: compute it by removal from ``Live``
    rci_of_state_formula: ClassVar[bool] = True

    def __init__(self, **params: Any):
        """The rule set with ``params`` checked against :attr:`PARAMS` (defaults for the others)."""
        out: dict[str, Any] = {}
        for key, allowed in self.PARAMS.items():
            default = self.DEFAULTS[key] if key in self.DEFAULTS else (allowed[0] if allowed else None)
            value = params.pop(key, default)
            if allowed is not None and value not in allowed:
                raise InvalidArgument(f"rule set {self.name!r}: {key} must be one of "
                                      f"{', '.join(map(repr, allowed))}, not {value!r}")
            out[key] = value
        if params:
            raise InvalidArgument(f"rule set {self.name!r} has no parameter {sorted(params)[0]!r}; "
                                  f"its parameters: {', '.join(self.PARAMS) or 'none'}")
        self.params = out

    # ---------------------------------------------------------------- identity
    def describe(self) -> dict:
        """The record of this rule set: its name and every parameter (JSON-ready)."""
        return {"name": self.name, **self.params}

    def tree_key(self) -> tuple:
        """What decides the tree's sets: builders are shared only between equal keys."""
        return (self.name, *((k, self.params[k]) for k in self.TREE_PARAMS))

    def variants(self, until, selection) -> list[tuple[str | None, str]]:
        """The (until, selection) pairs of the axes ``until`` × ``selection`` this rule set
        runs: its own until variants (``None`` for a rule set without one) and the
        selections it supports.

        >>> rule_set("sound").variants(["set", "layered"], ["any", "time-optimal"])
        [('layered', 'any'), ('layered', 'time-optimal')]
        """
        allowed = self.PARAMS.get("until")
        us: list[str | None] = [u for u in until if u in allowed] if allowed else [None]
        return [(u, s) for u in us for s in selection if s in self.SELECTIONS]

    def with_params(self, **params: Any) -> "RuleSet":
        """A copy with some parameters changed."""
        return type(self)(**{**self.params, **params})

    def __eq__(self, other: object) -> bool:
        return isinstance(other, RuleSet) and self.describe() == other.describe()

    def __hash__(self) -> int:
        return hash((self.name, tuple(sorted((k, repr(v)) for k, v in self.params.items()))))

    def __repr__(self) -> str:
        args = "".join(f", {k}={v!r}" for k, v in self.params.items())
        return f"RuleSet({self.name!r}{args})"

    # -------------------------------------------------------------- tree level
    def make_node(self, builder: "TreeBuilder", f: "spot.formula") -> "Node":
        """The node of ``f`` (in tree form); children through ``builder.node``."""
        raise NotImplementedError

    def approximation(self, node: "Node") -> str:
        """What ``node.set`` is guaranteed to be (one of :data:`APPROXIMATIONS`)."""
        return "none"

    def claim(self, builder: "TreeBuilder", node: "Node", monitor=None) -> np.ndarray:
        """The root set this rule set claims for the task ``node.formula`` (``monitor``: the
        controller's, for rule sets whose claim depends on the tasks' canonical form)."""
        return node.set

    # -------------------------------------------------------- controller level
    def control_at(self, ctl: "TreeController", node: "Node", x: int) -> np.ndarray:
        """The node's control set at ``x`` (mask over inputs, before the selection)."""
        raise NotImplementedError

    def control_all(self, ctl: "TreeController", node: "Node") -> np.ndarray:
        """The node's control set at every state (states × inputs, before the selection)."""
        raise NotImplementedError

    def control_set_at(self, ctl: "TreeController", task: "spot.formula", x: int) -> np.ndarray:
        """The task's control set at ``x`` (before the selection)."""
        return ctl._cset(ctl.builder.node(task), x)

    def offered_at(self, ctl: "TreeController", task: "spot.formula", x: int) -> np.ndarray:
        """What the controller offers at ``x`` for ``task`` (after the selection)."""
        return ctl._selected(ctl.builder.node(task), x)

    def offered_all(self, ctl: "TreeController", task: "spot.formula") -> np.ndarray:
        """:meth:`offered_at` at every state at once."""
        return ctl._selected_all(ctl.builder.node(task))

    def next_task(self, ctl: "TreeController", task: "spot.formula", x: int, u: int, x_next: int) -> "spot.formula":
        """The task after the system moved from ``x`` under ``u`` to ``x_next``."""
        return ctl.apply_rules(ctl.monitor.progress(task, ctl.system.label_of(x)), x_next)

    def shared_monitor(self, builder: "TreeBuilder"):
        """A monitor the controller must use (``None``: its own), for rule sets whose claim
        depends on the canonical form of the tasks."""
        return None

    #: does :meth:`next_task` differ from the paper's progression (the planner then asks the rule set)?
    own_update: ClassVar[bool] = False

    def update_classes(self, ctl: "TreeController", task: "spot.formula") -> tuple[np.ndarray, np.ndarray] | None:
        """Classes of states such that :meth:`next_task` depends only on the class of
        ``x`` and of ``x_next`` (``None``: the controller's default, the label classes)."""
        return None


def register_rules(cls: type[RuleSet]) -> type[RuleSet]:
    """Register a :class:`RuleSet` subclass under its :attr:`~RuleSet.name` (a class decorator).

    Exported as :func:`tltcheck.register_rules`; a plug-in module uses it
    (docs/extending.md). Two rule sets may not claim one name (registering
    the same class again is a no-op).

    Examples
    --------
    >>> class Mine(RuleSet):
    ...     name = "doc-example"
    >>> _ = register_rules(Mine); "doc-example" in RULE_SETS
    True
    >>> class Other(RuleSet):
    ...     name = "doc-example"
    >>> register_rules(Other)
    Traceback (most recent call last):
    ...
    tltcheck.errors.PluginError: tltcheck (built in): rule set 'doc-example' is already registered by tltcheck (built in)
    >>> del RULE_SETS["doc-example"], _ORIGINS["doc-example"]
    """
    if not (isinstance(cls, type) and issubclass(cls, RuleSet)):
        raise InvalidArgument(f"register_rules takes a RuleSet subclass, not {cls!r}")
    if not cls.name or not isinstance(cls.name, str):
        raise InvalidArgument(f"rule set class {cls.__qualname__} has no name")
    claim(RULE_SETS, _ORIGINS, "rule set", cls.name, cls)
    return cls


def rule_set_origins() -> dict[str, Any]:
    """Where each registered rule set came from (a :class:`~tltcheck.plugins.Plugin`, or a module name)."""
    _load_builtin()
    return dict(_ORIGINS)


def _load_builtin() -> None:
    # the built-in rule sets register on import; imported here, lazily, because
    # they import the tree and the controller, which import this module
    from . import guarded, paper, sound  # noqa: F401


def rule_set(spec: "str | RuleSet | None" = None, **params: Any) -> RuleSet:
    """Resolve a rule set: a registered name, ``module:attribute`` (a RuleSet
    subclass or instance), or an instance (returned as is, or with ``params`` applied).

    ``None`` is the default, :data:`DEFAULT_RULES`. Parameters a rule set does
    not have are an error, except ``until``, which only rule sets with an
    until parameter take (for the others it must be ``None``).
    """
    if spec is None:
        spec = DEFAULT_RULES
    if isinstance(spec, RuleSet):
        return spec.with_params(**_own(type(spec), params)) if params else spec
    if isinstance(spec, type) and issubclass(spec, RuleSet):
        return spec(**_own(spec, params))
    if not isinstance(spec, str) or not spec:
        raise InvalidArgument(f"a rule set is a name, 'module:attribute' or a RuleSet, not {spec!r}")
    _load_builtin()
    if ":" in spec:
        mod, _, attr = spec.rpartition(":")
        try:
            if mod == "tltcheck" or mod.startswith("tltcheck."):
                module = importlib.import_module(mod)
            else:  # one's own module or .py file: a plug-in, loaded (and versioned) as every other
                module = sys.modules[load_plugin(mod).module]
            obj = getattr(module, attr)
        except (ImportError, AttributeError) as exc:
            raise InvalidArgument(f"rule set {spec!r} cannot be loaded: {exc}") from None
        if isinstance(obj, type) and issubclass(obj, RuleSet):
            register_rules(obj)
            return obj(**_own(obj, params))
        if isinstance(obj, RuleSet):
            register_rules(type(obj))
            return obj.with_params(**_own(type(obj), params)) if params else obj
        raise InvalidArgument(f"rule set {spec!r} is neither a RuleSet subclass nor an instance")
    cls = RULE_SETS.get(spec)
    if cls is None:  # an installed plug-in's entry point may provide it
        p = find_entry_point("rules", spec)
        cls = RULE_SETS.get(spec)
        if p is not None and cls is None:
            raise PluginError(f"plug-in {p.name} ({p.origin}) provides rule set {spec!r} but did not register it "
                              "(decorate the class with tltcheck.register_rules)")
    if cls is None:
        known = sorted(set(RULE_SETS) | set(entry_point_names("rules")))
        near = difflib.get_close_matches(spec, known, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise InvalidArgument(f"unknown rule set {spec!r}{hint}; known: {', '.join(known)}")
    return cls(**_own(cls, params))


def _own(cls: type[RuleSet], params: dict) -> dict:
    """``params`` without an ``until`` the rule set does not take (``None`` only)."""
    if "until" in params and "until" not in cls.PARAMS:
        if params["until"] is not None:
            raise InvalidArgument(f"rule set {cls.name!r} has no until variant (it is fixed by the rule set)")
        params = {k: v for k, v in params.items() if k != "until"}
    return params


def rules_label(rules: "RuleSet | dict | None") -> str:
    """The short name of a rule set in variant labels: its name, with the
    parameters that differ from their defaults (``until`` excepted: it has its own column).

    >>> rules_label(None), rules_label(rule_set("paper", cut_to_live=False))
    ('paper', 'paper[cut_to_live=False]')
    """
    if rules is None:
        return DEFAULT_RULES
    d = rules.describe() if isinstance(rules, RuleSet) else dict(rules)
    name = d.pop("name")
    cls = RULE_SETS.get(name)
    extra = []
    for k, v in d.items():
        if k == "until":
            continue
        if cls is not None and k in cls.PARAMS:
            allowed = cls.PARAMS[k]
            default = cls.DEFAULTS[k] if k in cls.DEFAULTS else (allowed[0] if allowed else None)
            if v == default:
                continue
        extra.append(f"{k}={v}")
    return name + (f"[{','.join(extra)}]" if extra else "")
