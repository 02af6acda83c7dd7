"""Pictures of small systems and trees for Jupyter (``_repr_svg_``).

With Graphviz's ``dot`` on the ``PATH`` (Debian: ``apt-get install graphviz``)
the object's DOT text is laid out by it, as Spot draws its automata. Without
it a plain drawing is made here, in pure Python: states on a circle, or a tree
top-down, with a caption saying that Graphviz would draw it better. Nothing
here decides a verdict.

Examples
--------
>>> text = fallback_svg([("s0", "{a}"), ("s1", "{}")], [(0, 1, "u0"), (1, 1, "u0")], layout="circle")
>>> text.startswith("<svg") and "s0" in text and "u0" in text
True
>>> dot_quote('say "hi"')
'"say \\\\"hi\\\\""'
"""

from __future__ import annotations

import html
import math
import shutil
import subprocess
from typing import Sequence

__all__ = ["dot_quote", "dot_svg", "fallback_svg", "svg", "html_card", "shown_states"]

#: how long ``dot`` may take on a picture before the fallback is drawn instead
DOT_TIMEOUT_S = 10.0


def dot_quote(s: str) -> str:
    """``s`` as a double-quoted DOT string (newlines become DOT's ``\\n``)."""
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def dot_svg(dot: str) -> str | None:
    """SVG from Graphviz's ``dot``, or None when ``dot`` is missing or fails."""
    exe = shutil.which("dot")
    if exe is None:
        return None
    try:
        r = subprocess.run([exe, "-Tsvg"], input=dot.encode(), capture_output=True, timeout=DOT_TIMEOUT_S)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if r.returncode != 0:
        return None
    text = r.stdout.decode("utf-8", "replace")
    return text[text.find("<svg"):] if "<svg" in text else None


def _tree_positions(n: int, edges: Sequence[tuple[int, int, str]]) -> list[tuple[float, float]]:
    """Top-down layout: depth from node 0 (first visit), x by order of leaves."""
    kids: dict[int, list[int]] = {}
    for a, b, _ in edges:
        kids.setdefault(a, []).append(b)
    depth = [0] * n
    x = [0.0] * n
    placed: set[int] = set()
    nxt = [0.0]

    def place(v: int, d: int) -> float:
        placed.add(v)
        depth[v] = d
        cs = [c for c in kids.get(v, []) if c not in placed]
        if not cs:
            x[v] = nxt[0]
            nxt[0] += 1
        else:
            xs = [place(c, d + 1) for c in cs]
            x[v] = sum(xs) / len(xs)
        return x[v]

    stack_roots = [0] + [v for v in range(n)]
    for r in stack_roots:
        if r < n and r not in placed:
            place(r, 0)
    return [(x[i], float(depth[i])) for i in range(n)]


def fallback_svg(nodes: Sequence[tuple[str, str]], edges: Sequence[tuple[int, int, str]], layout: str = "circle",
                 note: str = "drawn without Graphviz (install graphviz for dot's layout)") -> str:
    """A plain SVG: ``nodes`` are (title, subtitle), ``edges`` (source, target, label).

    ``layout`` is ``circle`` (states evenly on a circle) or ``tree`` (node 0 on
    top, children below their parent).
    """
    n = len(nodes)
    r_node = 26.0
    if layout == "tree":
        pos = _tree_positions(n, edges)
        cols = max((p[0] for p in pos), default=0) + 1
        rows = max((p[1] for p in pos), default=0) + 1
        w, h = max(160.0, 130.0 * cols), 90.0 * rows + 40
        pts = [(65.0 + 130.0 * px, 40.0 + 90.0 * py) for px, py in pos]
    else:
        radius = max(60.0, n * 70.0 / (2 * math.pi))
        w = h = 2 * radius + 4 * r_node + 20
        c = w / 2
        pts = [(c + radius * math.cos(2 * math.pi * i / max(n, 1) - math.pi / 2),
                c + radius * math.sin(2 * math.pi * i / max(n, 1) - math.pi / 2)) for i in range(n)]
    e = html.escape
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0f}" height="{h + 20:.0f}" '
           f'viewBox="0 0 {w:.0f} {h + 20:.0f}" font-family="Helvetica, sans-serif" font-size="11">',
           '<defs><marker id="arr" viewBox="0 0 10 10" refX="10" refY="5" markerWidth="7" markerHeight="7" '
           'orient="auto-start-reverse"><path d="M 0 0 L 10 5 L 0 10 z"/></marker></defs>']
    grouped: dict[tuple[int, int], list[str]] = {}
    for a, b, lab in edges:
        grouped.setdefault((a, b), []).append(lab)
    for (a, b), labs in grouped.items():
        label = e(",".join(dict.fromkeys(labs)))
        (x1, y1), (x2, y2) = pts[a], pts[b]
        if a == b:  # a self-loop above the node
            out.append(f'<path d="M {x1 - 10:.1f} {y1 - r_node + 3:.1f} C {x1 - 30:.1f} {y1 - r_node - 35:.1f} '
                       f'{x1 + 30:.1f} {y1 - r_node - 35:.1f} {x1 + 10:.1f} {y1 - r_node + 3:.1f}" fill="none" '
                       f'stroke="black" marker-end="url(#arr)"/>')
            out.append(f'<text x="{x1:.1f}" y="{y1 - r_node - 30:.1f}" text-anchor="middle">{label}</text>')
            continue
        d = math.hypot(x2 - x1, y2 - y1) or 1.0
        ux, uy = (x2 - x1) / d, (y2 - y1) / d
        bend = 0.0 if layout == "tree" or (b, a) not in grouped else 10.0  # two-way edges side by side
        sx, sy = x1 + ux * r_node - uy * bend, y1 + uy * r_node + ux * bend
        tx, ty = x2 - ux * r_node - uy * bend, y2 - uy * r_node + ux * bend
        out.append(f'<line x1="{sx:.1f}" y1="{sy:.1f}" x2="{tx:.1f}" y2="{ty:.1f}" stroke="black" marker-end="url(#arr)"/>')
        if label:
            out.append(f'<text x="{(sx + tx) / 2 - uy * 8:.1f}" y="{(sy + ty) / 2 + ux * 8:.1f}" '
                       f'text-anchor="middle" fill="#333">{label}</text>')
    for (title, sub), (x, y) in zip(nodes, pts):
        out.append(f'<ellipse cx="{x:.1f}" cy="{y:.1f}" rx="{r_node * (1.8 if layout == "tree" else 1):.1f}" '
                   f'ry="{r_node:.1f}" fill="white" stroke="black"/>')
        out.append(f'<text x="{x:.1f}" y="{y - 2:.1f}" text-anchor="middle">{e(title)}</text>')
        if sub:
            out.append(f'<text x="{x:.1f}" y="{y + 12:.1f}" text-anchor="middle" fill="#555">{e(sub)}</text>')
    out.append(f'<text x="4" y="{h + 14:.0f}" fill="#888" font-size="9">{e(note)}</text>')
    out.append("</svg>")
    return "\n".join(out)


def svg(dot: str, nodes: Sequence[tuple[str, str]], edges: Sequence[tuple[int, int, str]], layout: str = "circle") -> str:
    """Graphviz's picture of ``dot`` if ``dot`` is installed, else :func:`fallback_svg`."""
    return dot_svg(dot) or fallback_svg(nodes, edges, layout)


#: states an HTML card lists before it says how many more there are
CARD_STATES = 24


def shown_states(names: Sequence[str]) -> str:
    """Names for a card: the first :data:`CARD_STATES`, then how many more.

    >>> shown_states(["a", "b"])
    'a b'
    >>> shown_states([str(i) for i in range(30)]).endswith("… and 6 more")
    True
    """
    names = [str(n) for n in names]
    head = " ".join(names[:CARD_STATES])
    return head + (f" … and {len(names) - CARD_STATES} more" if len(names) > CARD_STATES else "") or "–"


def html_card(title: str, rows: Sequence[tuple[str, str]]) -> str:
    """A small HTML table for Jupyter's ``_repr_html_``: a title and (label, value) rows, escaped.

    >>> html_card("CheckResult", [("formula", "a <-> b")])
    '<table><caption><b>CheckResult</b></caption><tr><th style="text-align:left">formula</th><td style="text-align:left">a &lt;-&gt; b</td></tr></table>'
    """
    body = "".join(f'<tr><th style="text-align:left">{html.escape(k)}</th>'
                   f'<td style="text-align:left">{html.escape(v)}</td></tr>' for k, v in rows)
    return f"<table><caption><b>{html.escape(title)}</b></caption>{body}</table>"
