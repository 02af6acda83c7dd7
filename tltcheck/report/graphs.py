"""Witness graphs: a small system drawn with a layered layout, the run on it, the task at each step.

Layout
------
The states are placed in layers by breadth-first distance from the run's
first state (:func:`networkx.bfs_layers`; states the run cannot reach start
layers of their own, after it), left to right, and ordered inside a layer by
the barycentre of their predecessors (one sweep), which keeps most edges
short and uncrossed. A grid world (every state named ``(c,r)``) is drawn on its
grid instead. This is a networkx layout, not graphviz: the report is
written by pure Python on any machine, and small witness systems (at most a
dozen states) need no more. Edges between neighbouring layers are straight;
edges inside a layer or backwards are arcs, self-loops small loops above the
node; every edge carries its inputs as a label (``u0``, ``u0,u1``) on a white
halo, at the middle of its curve.

The run (the closed loop's prefix and cycle) is drawn over it: its edges
thick and numbered by step, its states filled; the over-claimed state (if
any) has a thick vermillion ring. :func:`run_table` lists the steps with the
state, its labels, the task (the controller's memory) and the input.

Examples
--------
>>> sys = {"format": "tltcheck.cts/1", "name": "<b>", "states": 3, "inputs": 2, "ap": ["<p>"],
...        "labels": {"<p>": [1]}, "transitions": [[0, 0, [1]], [0, 1, [2]], [1, 0, [1]], [2, 0, [2]]]}
>>> run = {"initial": 0, "kind": "lasso", "prefix": [{"state": 0, "input": 0, "memory": "F <p>", "label": []}],
...        "cycle": [{"state": 1, "input": 0, "memory": "true", "label": ["<p>"]}]}
>>> g = witness_graph(sys, run, [0])
>>> "&lt;p&gt;" in g and "<p>" not in g and "u0" in g
True
>>> layered_layout(3, [(0, 1), (0, 2), (1, 1)], 0)
{0: (0, 0.0), 1: (1, -0.5), 2: (1, 0.5)}
"""

from __future__ import annotations

import math
import re
from typing import Iterable, Mapping, Sequence

import networkx as nx

from .fmt import OKABE_ITO, VERDICT_COLOUR, e

__all__ = ["layered_layout", "grid_cells", "witness_graph", "run_steps", "run_table"]

_RUN = OKABE_ITO[4]  # blue: the run
_DX, _DY, _R = 170, 96, 16
_GRID = 130  # the cell pitch of a grid world's drawing


def layered_layout(n: int, edges: Iterable[tuple[int, int]], start: int | None) -> dict[int, tuple[int, float]]:
    """``state -> (layer, position in layer)``: BFS layers from ``start``, barycentre order inside a layer."""
    g = nx.DiGraph()
    g.add_nodes_from(range(n))
    g.add_edges_from((a, b) for a, b in edges if a != b)
    layer_of: dict[int, int] = {}
    base = 0
    roots = ([start] if start is not None and 0 <= start < n else []) + list(range(n))
    for r in roots:
        if r in layer_of:
            continue
        reach = [v for v in nx.descendants(g, r) if v not in layer_of] + [r]
        sub = g.subgraph(reach)
        depth = 0
        for depth, layer in enumerate(nx.bfs_layers(sub, [r])):
            for v in layer:
                layer_of[v] = base + depth
        base += depth + 1
    layers: dict[int, list[int]] = {}
    for v in sorted(layer_of):
        layers.setdefault(layer_of[v], []).append(v)
    pos: dict[int, tuple[int, float]] = {}
    for k in sorted(layers):
        vs = layers[k]

        def bary(v: int) -> float:
            ps = [pos[p][1] for p in g.predecessors(v) if p in pos]
            return sum(ps) / len(ps) if ps else float(v)

        vs.sort(key=lambda v: (bary(v), v))
        for i, v in enumerate(vs):
            pos[v] = (k, i - (len(vs) - 1) / 2)
    return {v: pos[v] for v in range(n)}


def grid_cells(names) -> list[tuple[int, int]] | None:
    """``(column, row)`` of every state when all state names are ``"(c,r)"`` (a grid world), else ``None``.

    >>> grid_cells(["(0,0)", "(1,0)"]), grid_cells(["a", "(1,0)"])
    ([(0, 0), (1, 0)], None)
    """
    out = []
    for nm in names:
        m = re.fullmatch(r"\((\d+),\s*(\d+)\)", str(nm))
        if m is None:
            return None
        out.append((int(m.group(1)), int(m.group(2))))
    return out if len(set(out)) == len(out) else None


def run_steps(run: Mapping | None) -> list[tuple[int, int | None, int | None, dict]]:
    """``(state, input, next state, step record)`` along a run; the cycle closes on its first state."""
    if not run:
        return []
    steps = list(run.get("prefix", [])) + list(run.get("cycle", []))
    cyc0 = run["cycle"][0]["state"] if run.get("cycle") else None
    out = []
    for i, st in enumerate(steps):
        nxt = steps[i + 1]["state"] if i + 1 < len(steps) else cyc0
        out.append((st.get("state"), st.get("input"), nxt, st))
    return out


def witness_graph(system: Mapping, run: Mapping | None = None, highlight: Sequence[int] = ()) -> str:
    """The SVG of a small system (``tltcheck.cts/1`` dict) with ``run`` drawn on it; ``""`` if unreadable."""
    from ..errors import SystemFormatError
    from ..system import CTS

    try:  # the stored system file, read by the system's own reader (states may be names)
        cts = CTS.from_dict(system, "<witness system>")
    except SystemFormatError:
        return ""
    n = cts.n_states
    if not n:
        return ""
    inputs: dict[tuple[int, int], list[int]] = {}
    for x in range(n):
        for u in range(cts.n_inputs):
            for y in cts.post(x, u).tolist():
                inputs.setdefault((x, int(y)), []).append(u)
    steps = run_steps(run)
    start = steps[0][0] if steps else (highlight[0] if highlight else 0)
    cells = grid_cells(cts.state_names) if cts.state_names else None
    if cells is not None:  # a grid world: its states where they are (row 0 at the bottom)
        lay = {v: (c, -r) for v, (c, r) in enumerate(cells)}
        P = {v: (k * _GRID, i * _GRID) for v, (k, i) in lay.items()}
    else:
        lay = layered_layout(n, inputs, start)
        P = {v: (k * _DX, i * _DY) for v, (k, i) in lay.items()}
    extent: list[tuple[float, float, float]] = []  # (x, y, half width) of everything drawn: the view box
    on_run: dict[tuple[int, int], list[int]] = {}
    for k, (x, u, y, _) in enumerate(steps):
        if y is not None:
            on_run.setdefault((x, y), []).append(k)
    visited = {s[0] for s in steps}
    hi = set(highlight)
    body = ['<defs>'
            '<marker id="ah" viewBox="0 0 10 10" refX="9" refY="5" markerWidth="7" markerHeight="7" orient="auto">'
            '<path d="M0 0 L10 5 L0 10 z" fill="#777"/></marker>'
            f'<marker id="ahr" viewBox="0 0 10 10" refX="9" refY="5" markerWidth="5" markerHeight="5" orient="auto">'
            f'<path d="M0 0 L10 5 L0 10 z" fill="{_RUN}"/></marker></defs>']
    labels = []
    for (x, y), us in sorted(inputs.items()):
        taken = (x, y) in on_run
        colour, width, marker = (_RUN, 3, "ahr") if taken else ("#777", 1.2, "ah")
        text = ",".join(str(cts.input_names[u]) if cts.input_names else f"u{u}" for u in us)
        steps_txt = ("step " if len(on_run.get((x, y), [])) == 1 else "steps ") + ",".join(str(k) for k in on_run.get((x, y), []))
        (x1, y1), (x2, y2) = P[x], P[y]
        if x == y:  # a loop above the node
            # above the node; on a grid towards the upper right, where no edge runs
            th = -math.pi / 4 if cells is not None else -math.pi / 2
            pt = lambda a, r: (x1 + r * math.cos(th + a), y1 + r * math.sin(th + a))  # noqa: E731
            (ax_, ay_), (bx_, by_) = pt(-0.5, _R - 1), pt(0.5, _R - 1)
            (c1x, c1y), (c2x, c2y) = pt(-0.75, _R + 42), pt(0.75, _R + 42)
            path = f"M{ax_:.1f} {ay_:.1f} C{c1x:.1f} {c1y:.1f} {c2x:.1f} {c2y:.1f} {bx_:.1f} {by_:.1f}"
            lx, ly = pt(0, _R + 44)
            if cells is not None:
                lx += 3.5 * len(text) - 4  # the label starts beside the loop, not across it
        else:
            dx, dy = x2 - x1, y2 - y1
            d = math.hypot(dx, dy) or 1
            forward = cells is not None or lay[y][0] == lay[x][0] + 1
            bend = 0.0 if forward else 0.35 * d * (1 if lay[y][0] <= lay[x][0] else -1)
            if (y, x) in inputs and forward:
                bend = 0.12 * d  # a pair of opposite edges parts
            cx, cy = (x1 + x2) / 2 - dy / d * bend, (y1 + y2) / 2 + dx / d * bend
            # end on the circles, not at the centres
            sx, sy = x1 + (cx - x1) / (math.hypot(cx - x1, cy - y1) or 1) * _R, y1 + (cy - y1) / (math.hypot(cx - x1, cy - y1) or 1) * _R
            ex, ey = x2 + (cx - x2) / (math.hypot(cx - x2, cy - y2) or 1) * (_R + 2), y2 + (cy - y2) / (math.hypot(cx - x2, cy - y2) or 1) * (_R + 2)
            path = f"M{sx:.1f} {sy:.1f} Q{cx:.1f} {cy:.1f} {ex:.1f} {ey:.1f}"
            lx, ly = 0.25 * sx + 0.5 * cx + 0.25 * ex, 0.25 * sy + 0.5 * cy + 0.25 * ey
        body.append(f'<path d="{path}" fill="none" stroke="{colour}" stroke-width="{width}" marker-end="url(#{marker})">'
                    f'<title>{x} → {y} under {e(text)}{" (run: " + steps_txt + ")" if taken else ""}</title></path>')
        extent += [(lx, ly - 8, 3.5 * len(text) + 4), (lx, ly + (18 if taken else 6), 3.5 * len(steps_txt) + 4),
                   (cx, cy, 0) if x != y else (lx, ly, 0)]
        labels.append(f'<text x="{lx:.1f}" y="{ly + 4:.1f}" text-anchor="middle" font-size="11" fill="{colour}" '
                      f'stroke="#fff" stroke-width="4" paint-order="stroke"'
                      f'{" font-weight=" + chr(34) + "bold" + chr(34) if taken else ""}>{e(text)}'
                      + (f'<tspan x="{lx:.1f}" dy="13" font-size="10">{steps_txt}</tspan>' if taken else "") + "</text>")
    for v, (x, y) in P.items():
        fill = "#cfe3f3" if v in visited else "#fff"
        ring = f'<circle cx="{x:.1f}" cy="{y:.1f}" r="{_R + 4}" fill="none" stroke="{VERDICT_COLOUR["over-claims"]}" ' \
               f'stroke-width="3"/>' if v in hi else ""
        props = ", ".join(sorted(cts.label_of(v))) or "∅"
        if cts.state_names:
            props = f"{cts.state_names[v]} {{{props}}}"
        else:
            props = f"{{{props}}}"
        body.append(f'{ring}<circle cx="{x:.1f}" cy="{y:.1f}" r="{_R}" fill="{fill}" stroke="#333" stroke-width="1.5"/>'
                    f'<text x="{x:.1f}" y="{y + 4:.1f}" text-anchor="middle" font-size="12" font-weight="bold">{v}</text>')
        extent += [(x, y - _R - 5, _R + 5), (x, y + _R + 20, 3.3 * len(props) + 4)]
        labels.append(f'<text x="{x:.1f}" y="{y + _R + 15:.1f}" text-anchor="middle" font-size="11" fill="#333" '
                      f'stroke="#fff" stroke-width="4" paint-order="stroke">{e(props)}</text>')
    body += labels  # labels last: on top of every edge
    m = 8
    x0 = min(x - w for x, _, w in extent) - m
    y0 = min(y for _, y, _ in extent) - m
    W = max(x + w for x, _, w in extent) + m - x0
    H = max(y for _, y, _ in extent) + m - y0
    label = f"system {system.get('name', '')} with the witness run"
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{W:.0f}" height="{H:.0f}" '
            f'viewBox="{x0:.0f} {y0:.0f} {W:.0f} {H:.0f}" role="img" aria-label="{e(label)}">' + "".join(body) + "</svg>")


def run_table(run: Mapping | None) -> str:
    """An HTML table of the run: step, state, labels, task (memory) and input; the cycle marked."""
    steps = run_steps(run)
    if not steps:
        return ""
    n_pre = len(run.get("prefix", []))
    rows = ['<table class="run"><thead><tr><th>step</th><th>state</th><th>labels</th><th>task (memory)</th>'
            "<th>input</th><th>next</th></tr></thead><tbody>"]
    for k, (x, u, y, st) in enumerate(steps):
        lab = st.get("label")
        lab = ", ".join(lab) if isinstance(lab, list) else ("" if lab is None else str(lab))
        mem = st.get("memory")
        mem = mem if isinstance(mem, str) else ("" if mem is None else ", ".join(f"{a}: {b}" for a, b in mem.items())
                                                if isinstance(mem, dict) else str(mem))
        where = "cycle" if k >= n_pre else "prefix"
        rows.append(f'<tr class="{where}"><td>{k}{" ↺" if k == n_pre and run.get("cycle") else ""}</td><td>{e(x)}</td>'
                    f"<td>{{{e(lab) or '∅'}}}</td><td><code>{e(mem)}</code></td><td>{'' if u is None else 'u' + e(u)}</td>"
                    f"<td>{'' if y is None else e(y)}</td></tr>")
    end = ("the cycle repeats from step " + str(n_pre) + " for ever" if run.get("cycle")
           else "stuck: " + e(run.get("reason", "no input is offered")))
    rows.append(f'</tbody></table><p class="small">{end}.</p>')
    return "".join(rows)
