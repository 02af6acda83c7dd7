"""The exactness properties: the controller, its costs, relabelling and the
exact fragment against naive references (docs/semantics.md §5, §6).

The inclusions of :mod:`tltcheck.harness.properties` cannot see a controller
that offers too much or a checker that is too strict: both only shrink
``certified``. These properties compare with naive references written in
:mod:`tltcheck.harness.reference` (never through the code under test) or with
the exact answer. They register in :data:`~tltcheck.harness.properties.PROPERTIES`
like every other property.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..logic import to_tree_form
from ..records import mask_to_list
from ..system import CTS
from .properties import (HOLDS, MAX_PROGRESSION_CONFIGS, SKIPPED, VIOLATED, CaseContext, PropertyResult, _first,
                         _import, _sizes, register_property, exact_combination)

__all__ = ["control_sets_match_reference", "time_optimal_cost_matches_reference",
           "certified_equals_root_on_exact_fragment", "relabel_matches_fresh_builder"]


def _reference(ctx: CaseContext):
    return ctx._get("reference", lambda: _reference_tree(ctx.system))


def _reference_tree(system: CTS):
    from .reference import NaiveTree

    return NaiveTree(system)


def _closed_loop_configurations(ctx: CaseContext, c, limit: int = MAX_PROGRESSION_CONFIGS):
    """The configurations ``(x, task)`` the closed loop of ``c`` reaches from
    every state, breadth first, at most ``limit`` (and whether that cut)."""
    s = ctx.system
    seen: dict[tuple[int, Any], None] = {}
    queue = [(x, c.initial_memory(x)) for x in range(s.n_states)]
    i = 0
    while i < len(queue):
        x, task = queue[i]
        i += 1
        if (x, task) in seen:
            continue
        if len(seen) >= limit:
            return list(seen), True
        seen[(x, task)] = None
        for u in c.control(x, task).tolist():
            for y in s.post(x, int(u)).tolist():
                queue.append((int(y), c.update(task, x, int(u), int(y))))
    return list(seen), False


def _mask_list(m: np.ndarray) -> list[int]:
    return np.flatnonzero(m).tolist()


@register_property("control_sets_match_reference", per_controller=True, paper_only=True)
def control_sets_match_reference(ctx: CaseContext, until: str = "set", selection: str = "any") -> PropertyResult:
    """On every configuration the closed loop reaches, the offered set equals a naive docs/semantics.md §5."""
    name = "control_sets_match_reference"
    c = ctx.controller(until, selection)
    ref = _reference(ctx)
    configs, truncated = _closed_loop_configurations(ctx, c)
    bulk = callable(getattr(c, "offered_mask", None))  # the checker's closed loop reads this path
    priority = tuple(getattr(c, "priority", ()) or ())
    tasks = set()
    for x, task in configs:
        tasks.add(task)
        in_root = bool(c.builder.node(task).set[x])
        want_root = x in ref.root(task)
        cset = _mask_list(c.control_set(x, task))
        want_cset = sorted(ref.control_set(task, x, until))
        offered = c.control(x, task).tolist()
        want_offered = sorted(ref.selected(task, x, until, selection, priority))
        offered_bulk = _mask_list(c.offered_mask(task)[x]) if bulk else offered
        if in_root != want_root or cset != want_cset or offered != want_offered or offered_bulk != want_offered:
            return PropertyResult(name, VIOLATED, until, selection, witness={
                "state": x, "task": str(task), "in_root": in_root, "reference_in_root": want_root,
                "control_set": cset, "reference_control_set": want_cset,
                "offered": offered, "offered_bulk": offered_bulk, "reference_offered": want_offered})
    return PropertyResult(name, HOLDS, until, selection, detail={
        "configurations": len(configs), "tasks": len(tasks), "truncated": truncated})


@register_property("time_optimal_cost_matches_reference", per_controller=True, paper_only=True)
def time_optimal_cost_matches_reference(ctx: CaseContext, until: str = "set", selection: str = "any") -> PropertyResult:
    """The time-optimal costs equal a naive worst-case layer over ``Post(x, u)`` (time-optimal selection only)."""
    name = "time_optimal_cost_matches_reference"
    if selection != "time-optimal":
        return PropertyResult(name, SKIPPED, until, selection, detail={"reason": "the selection uses no cost"})
    c = ctx.controller(until, selection)
    ref = _reference(ctx)
    configs, truncated = _closed_loop_configurations(ctx, c)
    compared = 0
    for x, task in configs:
        for node in c.tree_of(task).subtrees():
            got = [int(v) for v in c.input_costs(node, x).tolist()]
            want = ref.costs(node.formula, x, until)
            compared += 1
            if got != want:
                return PropertyResult(name, VIOLATED, until, selection, witness={
                    "state": x, "task": str(task), "node": str(node.formula), "costs": got, "reference_costs": want})
    return PropertyResult(name, HOLDS, until, selection, detail={
        "configurations": len(configs), "nodes_compared": compared, "truncated": truncated})


@register_property("certified_equals_root_on_exact_fragment", per_controller=True, paper_only=True)
def certified_equals_root_on_exact_fragment(ctx: CaseContext, until: str = "set", selection: str = "any") -> PropertyResult:
    """``certified = root = W`` on exact combinations, for the layered variant or the time-optimal selection."""
    name = "certified_equals_root_on_exact_fragment"
    if until != "layered" and selection != "time-optimal":
        return PropertyResult(name, SKIPPED, until, selection, detail={
            "reason": "the set variant without time-optimal selection need not progress (F a can loop forever)"})
    if not exact_combination(ctx.formula):
        return PropertyResult(name, SKIPPED, until, selection, detail={"reason": "formula outside the exact fragment"})
    cert, root, win = ctx.certified(until, selection), ctx.root, ctx.winning
    det = _sizes(certified=cert, root=root, winning=win)
    if (cert != root).any() or (root != win).any():
        bad = (cert != root) | (root != win)
        return PropertyResult(name, VIOLATED, until, selection, detail=det, witness={
            "state": _first(bad), "root_not_certified": mask_to_list(root & ~cert),
            "certified_not_root": mask_to_list(cert & ~root), "root_not_winning": mask_to_list(root & ~win),
            "winning_not_root": mask_to_list(win & ~root)})
    return PropertyResult(name, HOLDS, until, selection, detail=det)


def _case_rng(ctx: CaseContext) -> np.random.Generator:
    import zlib

    s = ctx.system
    h = zlib.crc32(str(ctx.formula).encode())
    for a in (s.labels, s.indptr, s.succ):
        h = zlib.crc32(np.ascontiguousarray(a).tobytes(), h)
    return np.random.default_rng(h)


def _relabellings(ctx: CaseContext) -> list[tuple[str, np.ndarray]]:
    """New labellings to relabel to: nothing changed, each proposition's
    states permuted (its count kept), one proposition permuted, and random."""
    rng = _case_rng(ctx)
    lab = ctx.system.labels
    n, k = lab.shape
    out = [("identity", lab.copy())]
    perm = lab.copy()
    for j in range(k):
        perm[:, j] = lab[rng.permutation(n), j]
    out.append(("permuted, counts kept", perm))
    if k > 1:
        one = lab.copy()
        j = int(rng.integers(k))
        one[:, j] = np.roll(lab[:, j], 1)
        out.append((f"{ctx.system.ap[j]} rotated, counts kept", one))
    out.append(("random", rng.random((n, k)) < 0.5))
    return out


@register_property("relabel_matches_fresh_builder", per_controller=False)
def relabel_matches_fresh_builder(ctx: CaseContext, until=None, selection=None) -> PropertyResult:
    """After relabelling, every node's set and control set equal those of a fresh builder."""
    tree_mod = _import("tlt.tree")
    ctl_mod = _import("tlt.controller")
    name = "relabel_matches_fresh_builder"
    s = ctx.system
    f = to_tree_form(ctx.formula_copy())
    checked = 0
    rules = _import("tlt.rules").rule_set(ctx.rules)
    untils = rules.PARAMS.get("until", (None,))
    for cls in (tree_mod.TreeBuilder, tree_mod.IncrementalTreeBuilder):
        old = cls(s, rules=rules)
        old.node(f)
        for how, labels in _relabellings(ctx):
            s2 = s.with_labels(labels, s.ap)
            got, fresh = old.relabel(s2), cls(s2, rules=rules)
            fresh_nodes = tree_mod.Tree(fresh, fresh.node(f)).subtrees()
            ctls = {u: (ctl_mod.TreeController(s2, f, until=u, builder=got, rules=rules),
                        ctl_mod.TreeController(s2, f, until=u, builder=fresh, rules=rules)) for u in untils}
            for want in fresh_nodes:
                have = got.node(want.formula)
                checked += 1
                problem = None
                if not np.array_equal(have.set, want.set):
                    problem = {"relabelled": _mask_list(have.set), "fresh": _mask_list(want.set)}
                elif (want.reach is None) != (have.reach is None) or (
                        want.reach is not None and not np.array_equal(have.reach.layer, want.reach.layer)):
                    problem = {"relabelled_layers": None if have.reach is None else have.reach.layer.tolist(),
                               "fresh_layers": None if want.reach is None else want.reach.layer.tolist()}
                elif want is fresh_nodes[0]:
                    # the top's control set recurses through every subtree that holds x
                    for u, (c_got, c_fresh) in ctls.items():
                        for x in range(s.n_states):
                            a, b = c_got.control_set(x, want.formula), c_fresh.control_set(x, want.formula)
                            if not np.array_equal(a, b):
                                problem = {"until": u, "state": x, "relabelled_control_set": _mask_list(a),
                                           "fresh_control_set": _mask_list(b)}
                                break
                        if problem:
                            break
                if problem:
                    return PropertyResult(name, VIOLATED, witness={
                        "builder": cls.__name__, "relabelling": how, "labels": labels.astype(int).tolist(),
                        "node": str(want.formula), "state": problem.get("state", _first(have.set != want.set)),
                        **problem})
    return PropertyResult(name, HOLDS, detail={"nodes_compared": checked})


