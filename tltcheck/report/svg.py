"""Inline SVG plots of the reports, drawn by hand (no plotting dependency, no script).

- :func:`histogram` — counts over ``[0, 1]`` (or over log-spaced bins with
  ``log=True``), with a labelled y axis;
- :func:`scatter` — log–log scatter of tree against automaton time, one
  Okabe–Ito colour per formula class, with a legend;
- :func:`grid_map` — a 2-D grid system's root, certified or winning set,
  with axes (column and row numbers) and every proposition's region
  outlined and named.

Every text that comes from a record is escaped; every plot has an
``aria-label``.

Examples
--------
>>> s = histogram([0.1, 0.5, 0.55, 1.0], "set/any")
>>> s.startswith("<svg") and s.count("<rect") >= 4
True
>>> "&lt;b&gt;" in grid_map({"layout": {"shape": [2, 1], "cells": 2}, "root": [0], "certified": [0],
...     "winning": [0], "regions": {"<b>": [1]}}, "root")
True
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

from .fmt import OKABE_ITO, VERDICT_COLOUR, e, num

__all__ = ["svg", "histogram", "scatter", "grid_map", "CLASS_COLOUR"]


def svg(w: float, h: float, body: Sequence[str], label: str) -> str:
    """An ``<svg>`` element of size ``w × h`` with the given body and accessible label."""
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0f}" height="{h:.0f}" viewBox="0 0 {w:.0f} {h:.0f}" '
            f'role="img" aria-label="{e(label)}">' + "".join(body) + "</svg>")


def _ticks(top: int) -> list[int]:
    """Up to about five round y ticks from 0 to ``top``."""
    if top <= 0:
        return [0]
    step = 10 ** max(0, int(math.log10(top)))
    for m in (1, 2, 5, 10):
        if top / (step * m) <= 5:
            step *= m
            break
    return list(range(0, top + 1, int(step)))


def histogram(values: Sequence[float], label: str, bins: int = 10, log: bool = False, xlabel: str = "|certified| / |W|") -> str:
    """Counts of ``values`` in ``bins`` bins over [0, 1] (or log-spaced over their range with ``log``)."""
    W, H, L, B, T = 340, 200, 46, 40, 22
    vals = [float(v) for v in values if (v > 0 or not log)]
    if log and vals:
        lo, hi = math.floor(math.log10(min(vals))), math.ceil(math.log10(max(vals)))
        hi = max(hi, lo + 1)
        edges = [10 ** (lo + (hi - lo) * i / bins) for i in range(bins + 1)]
        pos = lambda v: (math.log10(v) - lo) / (hi - lo)  # noqa: E731
    else:
        lo, hi = 0, 1
        edges = [i / bins for i in range(bins + 1)]
        pos = lambda v: v  # noqa: E731
    counts = [0] * bins
    for v in vals:
        counts[min(bins - 1, max(0, int(pos(v) * bins)))] += 1
    ticks = _ticks(max(counts) or 1)
    top = ticks[-1] if ticks[-1] >= max(counts) else max(counts)
    pw, ph = W - L - 10, H - B - T
    bw = pw / bins
    body = [f'<text x="{W / 2:.0f}" y="14" text-anchor="middle" font-size="12">{e(label)} (n = {num(len(vals))})</text>',
            f'<rect x="{L}" y="{T}" width="{pw}" height="{ph}" fill="none" stroke="#bbb"/>']
    for t in ticks:
        y = T + ph - ph * t / top
        body.append(f'<line x1="{L - 3}" y1="{y:.1f}" x2="{L}" y2="{y:.1f}" stroke="#333"/>'
                    f'<text x="{L - 5}" y="{y + 4:.1f}" text-anchor="end" font-size="10">{num(t)}</text>')
    for i, c in enumerate(counts):
        h = ph * c / top
        body.append(f'<rect x="{L + i * bw + 1:.1f}" y="{T + ph - h:.1f}" width="{bw - 2:.1f}" height="{h:.1f}" '
                    f'fill="{OKABE_ITO[4]}"><title>{num(edges[i])}–{num(edges[i + 1])}: {num(c)}</title></rect>')
    for i in (0, bins // 2, bins):
        # the last tick's label ends at the plot's edge: centred, a wide one ("1,000") left the SVG
        x, anchor = (L + pw + 6, "end") if i == bins else (L + i * bw, "middle")
        body.append(f'<text x="{x:.1f}" y="{T + ph + 14}" text-anchor="{anchor}" font-size="10">'
                    f'{num(edges[i], 2)}</text>')
    body.append(f'<text x="{L + pw / 2:.0f}" y="{H - 6}" text-anchor="middle" font-size="11">{e(xlabel)}</text>')
    body.append(f'<text x="12" y="{T + ph / 2:.0f}" text-anchor="middle" font-size="11" '
                f'transform="rotate(-90 12 {T + ph / 2:.0f})">count</text>')
    return svg(W, H, body, f"histogram: {label}")


#: One Okabe–Ito colour per formula class (in :data:`tltcheck.harness.patterns.FORMULA_CLASSES` order).
CLASS_COLOUR = [OKABE_ITO[i] for i in (0, 1, 2, 4, 5, 6, 7, 3)]  # yellow last: faint on white


def scatter(points: Sequence[dict], classes: Sequence[str]) -> str:
    """Log–log scatter of ``tree_s`` against ``game_s``, coloured by ``class``, with the diagonal."""
    W, H, L, B, T = 560, 440, 60, 46, 26
    pts = [(p["game_s"], p["tree_s"], p) for p in points if p["game_s"] > 0 and p["tree_s"] > 0]
    body = [f'<text x="{W / 2:.0f}" y="16" text-anchor="middle" font-size="13">time per pair: tree (root set) '
            "against automaton (W)</text>"]
    if not pts:
        return svg(W, H, body + [f'<text x="{W / 2:.0f}" y="{H / 2:.0f}" text-anchor="middle">no timings</text>'], "scatter")
    lo = math.floor(math.log10(min(min(a, b) for a, b, _ in pts)))
    hi = max(math.ceil(math.log10(max(max(a, b) for a, b, _ in pts))), lo + 1)
    pw, ph = W - L - 150, H - B - T
    sx = lambda v: L + (math.log10(v) - lo) / (hi - lo) * pw  # noqa: E731
    sy = lambda v: T + ph - (math.log10(v) - lo) / (hi - lo) * ph  # noqa: E731
    body.append(f'<rect x="{L}" y="{T}" width="{pw}" height="{ph}" fill="none" stroke="#333"/>')
    for k in range(lo, hi + 1):
        v = 10.0 ** k
        txt = f"10<tspan dy='-5' font-size='8'>{k}</tspan>"
        body.append(f'<text x="{sx(v):.1f}" y="{T + ph + 16}" text-anchor="middle" font-size="11">{txt}</text>')
        body.append(f'<text x="{L - 6}" y="{sy(v) + 4:.1f}" text-anchor="end" font-size="11">{txt}</text>')
    body.append(f'<line x1="{sx(10.0 ** lo):.1f}" y1="{sy(10.0 ** lo):.1f}" x2="{sx(10.0 ** hi):.1f}" '
                f'y2="{sy(10.0 ** hi):.1f}" stroke="#777" stroke-dasharray="4 3"/>')
    body.append(f'<text x="{sx(10.0 ** hi) - 4:.1f}" y="{sy(10.0 ** hi) + 14:.1f}" text-anchor="end" font-size="10" '
                'fill="#555">equal time</text>')
    col = {c: CLASS_COLOUR[i % len(CLASS_COLOUR)] for i, c in enumerate(classes)}
    for a, b, p in pts:
        body.append(f'<circle cx="{sx(a):.1f}" cy="{sy(b):.1f}" r="2.6" fill="{col.get(p["class"], "#000")}" '
                    f'fill-opacity="0.7"><title>{e(p["id"])}: tree {num(b)} s, automaton {num(a)} s</title></circle>')
    body.append(f'<text x="{L + pw / 2:.0f}" y="{H - 8}" text-anchor="middle" font-size="12">automaton: time to W (s, log)</text>')
    body.append(f'<text x="14" y="{T + ph / 2:.0f}" text-anchor="middle" font-size="12" '
                f'transform="rotate(-90 14 {T + ph / 2:.0f})">tree: time to the root set (s, log)</text>')
    body.append(f'<text x="{L + pw + 12}" y="{T + 8}" font-size="11" font-weight="bold">formula class</text>')
    for i, c in enumerate(classes):
        y = T + 26 + 18 * i
        body.append(f'<circle cx="{L + pw + 18}" cy="{y - 4}" r="5" fill="{col[c]}"/>'
                    f'<text x="{L + pw + 28}" y="{y}" font-size="11">{e(c)}</text>')
    return svg(W, H, body, "log-log scatter of tree time against automaton time")


#: Region outlines: neither the set's sky blue nor the over-claims' vermillion.
_OUTLINE = ["#000000", OKABE_ITO[4], OKABE_ITO[6], OKABE_ITO[2], OKABE_ITO[0]]


def _cell_xy(x: int, lay: Mapping) -> tuple[int, int]:
    cols, rows = lay["shape"]
    if lay.get("column_major"):
        c, r = divmod(x, rows)
    else:
        r, c = divmod(x, cols)
    return c, r


def grid_map(m: Mapping, which: str, size: int = 360) -> str:
    """The ``which`` set (root, certified or winning) of a 2-D grid system, with axes and region outlines."""
    lay = m["layout"]
    cols, rows = lay["shape"]
    cell = max(4, min(64, int(size / max(cols, rows))))
    L, T, R, B = 30, 22, 8, 30
    pw, ph = cols * cell, rows * cell
    W, H = L + pw + R, T + ph + B
    sets = {k: set(m.get(k, [])) for k in ("root", "certified", "winning")}
    s = sets[which]
    X = lambda c: L + c * cell  # noqa: E731
    Y = lambda r: T + (rows - 1 - r) * cell  # row 0 at the bottom  # noqa: E731
    body = [f'<text x="{L}" y="14" font-size="12" font-weight="bold">{e(which)}</text>',
            f'<rect x="{L}" y="{T}" width="{pw}" height="{ph}" fill="#fff" stroke="#888"/>']
    n = min(lay["cells"], cols * rows)
    for x in range(n):
        c, r = _cell_xy(x, lay)
        inside = x in s
        if which == "root" and inside and x not in sets["winning"]:
            col = VERDICT_COLOUR["over-claims"]  # claimed but lost: an over-claim
        elif inside:
            col = OKABE_ITO[1]
        elif which != "winning" and x in sets["winning"]:
            col = "#e5e5e5"  # winning, but not in this set: conservatism
        else:
            continue  # the background is white: only cells in some set are drawn
        tip = f"<title>state {x} (column {c}, row {r})</title>" if n <= 400 else ""
        body.append(f'<rect x="{X(c)}" y="{Y(r)}" width="{cell}" height="{cell}" fill="{col}">{tip}</rect>')
    # region outlines: the border between a region's cells and the others
    for i, (name, members) in enumerate(sorted((m.get("regions") or {}).items())):
        mem = {int(v) for v in members if 0 <= int(v) < n}
        if not mem:
            continue
        at = {_cell_xy(x, lay) for x in mem}
        colour = _OUTLINE[i % len(_OUTLINE)]
        segs = []
        for c, r in at:
            x0, y0 = X(c), Y(r)
            if (c, r + 1) not in at:
                segs.append(f"M{x0} {y0}h{cell}")
            if (c, r - 1) not in at:
                segs.append(f"M{x0} {y0 + cell}h{cell}")
            if (c - 1, r) not in at:
                segs.append(f"M{x0} {y0}v{cell}")
            if (c + 1, r) not in at:
                segs.append(f"M{x0 + cell} {y0}v{cell}")
        c0, r0 = min(at, key=lambda p: (-p[1], p[0]))  # the top-left cell carries the name
        body.append(f'<path d="{"".join(segs)}" fill="none" stroke="{colour}" stroke-width="2"/>'
                    f'<text x="{X(c0) + 2}" y="{Y(r0) + min(cell, 14) - 3}" font-size="{max(8, min(11, cell - 2))}" '
                    f'fill="{colour}" font-weight="bold" stroke="#fff" stroke-width="3" paint-order="stroke">{e(name)}</text>')
    step = max(1, math.ceil(max(cols, rows) / 10))
    for c in range(0, cols, step):
        body.append(f'<text x="{X(c) + cell / 2:.1f}" y="{T + ph + 13}" text-anchor="middle" font-size="10">{c}</text>')
    for r in range(0, rows, step):
        body.append(f'<text x="{L - 4}" y="{Y(r) + cell / 2 + 4:.1f}" text-anchor="end" font-size="10">{r}</text>')
    body.append(f'<text x="{L + pw / 2:.0f}" y="{H - 4}" text-anchor="middle" font-size="11">column</text>')
    body.append(f'<text x="10" y="{T + ph / 2:.0f}" text-anchor="middle" font-size="11" '
                f'transform="rotate(-90 10 {T + ph / 2:.0f})">row</text>')
    return svg(W, H, body, f"{which} set map")
