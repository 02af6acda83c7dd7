"""Figures of adaptive runs (matplotlib, Agg backend), after the paper's Figs. 2(b), 5(b), 6(b), 9 and 10.

Every plot function takes an optional ``ax`` (a matplotlib ``Axes``) and
returns it, so figures compose. Inputs are plain data: regions as
:class:`~tltcheck.abstraction.transitions.Region`, runs as the JSON records
written by ``tltcheck run``.

- :func:`plot_workspace` — the working space, its box regions filled and
  labelled (``T``, ``O1``, … or the scenario's names), lane dividers;
- :func:`plot_trajectories` — state trajectories, coloured by task phase
  (φ₀, φ₁, …; Figs. 2(b), 5(b), 6(b)), with the points where regions were
  sensed (Figs. 9(a), 10);
- :func:`plot_inputs` — one input component over time: the synthesised
  control set 𝕌(x_k) *before* selection (cyan), the applied input (blue)
  and the input bounds (dashed) (Fig. 9(b), (c));
- :func:`plot_tasks` — which task φ_k was active at each step;
- :func:`task_key` — the key φ₀ = …, φ₁ = … written under a figure, so
  that no label is ever truncated;
- :func:`figure_page` — a self-contained HTML page of PNG figures (what
  ``tltcheck run`` writes as ``figures.html``).

Colours are Okabe and Ito's (colour-blind safe).

Examples
--------
>>> from tltcheck.abstraction.transitions import Region
>>> ax = plot_workspace({"o": Region.boxes([[1, 2, 0, 1]])}, [0, 0], [4, 2], labels={"o": "O1"})
>>> run = {"states": [[0.5, 0.5], [1.5, 1.5], [3.5, 1.5]], "events": [], "tasks": ["F t", "F t", "G s"]}
>>> ax = plot_trajectories([run], ax=ax)
>>> [t.get_text() for t in ax.texts], len(ax.collections) >= 1
(['O1'], True)
>>> task_order([run])
['F t', 'G s']
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # files only; never opens a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Patch, Rectangle  # noqa: E402

from .fmt import OKABE_ITO, phi_key  # noqa: E402

__all__ = ["plot_workspace", "plot_trajectories", "plot_inputs", "plot_tasks", "task_order", "task_key", "save",
           "figure_page", "case_study_page", "png_bytes", "CASE_STUDY_FIGURES", "PHASE_COLOURS", "CONTROL_SET_COLOUR"]

#: Region fills (Okabe–Ito without the blues, which the trajectories use).
_REGION_COLOURS = [OKABE_ITO[i] for i in (5, 2, 0, 6, 3, 1)] + ["#999999", "#000000"]
#: One colour per task phase φ₀, φ₁, … (blue first: a run with one task looks like the paper's).
PHASE_COLOURS = [OKABE_ITO[i] for i in (4, 0, 2, 6, 5, 1, 7, 3)]
#: The synthesised control set, as in the paper's Fig. 9.
CONTROL_SET_COLOUR = "#7fdfff"


def _ax(ax):
    if ax is None:
        _, ax = plt.subplots(figsize=(8, 3))
    return ax


def plot_workspace(regions: Mapping[str, Any], lower: Sequence[float], upper: Sequence[float], dims=(0, 1),
                   descriptions: Mapping[str, str] | None = None, skip: Sequence[str] = (), ax=None,
                   labels: Mapping[str, str] | None = None, dividers: Sequence[float] = (), aspect: float | None = 1.0):
    """Draw the working space ``[lower, upper]`` (over ``dims``) and every box region, labelled.

    ``labels`` maps region names to the names written on them (default: the
    region's own name); ``descriptions`` go into the legend; ``dividers`` are
    dashed horizontal lines (lane dividers) at these values of ``dims[1]``;
    ``aspect`` is the y/x scale ratio (1: equal; ``None``: free).
    """
    ax = _ax(ax)
    d0, d1 = dims
    ax.add_patch(Rectangle((lower[d0], lower[d1]), upper[d0] - lower[d0], upper[d1] - lower[d1],
                           fill=False, edgecolor="black", lw=1))
    shown = [n for n in sorted(regions) if n not in skip and regions[n].kind == "boxes"]
    for i, name in enumerate(shown):
        reg = regions[name]
        color = _REGION_COLOURS[i % len(_REGION_COLOURS)]
        rdims = list(reg.dims) if reg.dims is not None else list(range(len(reg.members[0])))
        if d0 not in rdims or d1 not in rdims:
            continue
        text = (labels or {}).get(name, name)
        legend = text if text == name else f"{text} ({name})"
        if descriptions and descriptions.get(name):
            legend += f": {descriptions[name]}"
        for j, b in enumerate(reg.members):
            (x0, x1), (y0, y1) = b[rdims.index(d0)], b[rdims.index(d1)]
            x0, x1 = max(x0, lower[d0]), min(x1, upper[d0])
            y0, y1 = max(y0, lower[d1]), min(y1, upper[d1])
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor=color, alpha=0.35, edgecolor=color, lw=1.2,
                                   label=legend if j == 0 else None))
            if j == 0:
                ax.text((x0 + x1) / 2, (y0 + y1) / 2, text, ha="center", va="center", fontsize=10, fontweight="bold",
                        color="black", zorder=5)
    for y in dividers:
        ax.axhline(y, color="0.35", ls=(0, (8, 5)), lw=1.2, zorder=1, label="lane divider" if y == dividers[0] else None)
    ax.set_xlim(lower[d0], upper[d0])
    ax.set_ylim(lower[d1], upper[d1])
    if aspect is not None:
        ax.set_aspect(aspect)
    return ax


def task_order(runs: Sequence[Mapping]) -> list[str]:
    """The distinct tasks of ``runs`` in order of first appearance (the phases φ₀, φ₁, …)."""
    order: list[str] = []
    for r in runs:
        for t in r.get("tasks", []):
            if t not in order:
                order.append(t)
    return order


def plot_trajectories(runs: Sequence[Mapping], dims=(0, 1), ax=None, mark_events: bool = True,
                      phases: Sequence[str] | None = None, legend: bool = True,
                      labels: Mapping[str, str] | None = None, **line_kw):
    """State trajectories of ``runs`` (records with ``states``, optional ``tasks`` and ``events``),
    each segment coloured by the task active when it was taken; sensing events are starred on the first run
    (named by ``labels``, as in :func:`plot_workspace`)."""
    ax = _ax(ax)
    d0, d1 = dims
    phases = list(phases) if phases is not None else task_order(runs)
    lw = line_kw.pop("lw", 1.4 if len(runs) == 1 else 0.8)
    alpha = line_kw.pop("alpha", 1.0 if len(runs) == 1 else 0.5)
    used: set[int] = set()
    for r in runs:
        st = np.asarray(r["states"], dtype=float)
        if len(st) < 2:
            continue
        tasks = r.get("tasks") or []
        idx = np.array([phases.index(tasks[k]) if k < len(tasks) and tasks[k] in phases else 0
                        for k in range(len(st) - 1)])
        used.update(idx.tolist())
        segs = np.stack([st[:-1][:, [d0, d1]], st[1:][:, [d0, d1]]], axis=1)
        cols = [PHASE_COLOURS[i % len(PHASE_COLOURS)] for i in idx]
        ax.add_collection(LineCollection(segs, colors=cols, linewidths=lw, alpha=alpha, **line_kw))
        ax.plot(st[0, d0], st[0, d1], "o", color="black", ms=4, zorder=6)
    if mark_events and runs:
        first = True
        for e in runs[0].get("events", []):
            if e.get("kind") == "sensed" and e.get("state") is not None:
                x, y = e["state"][d0], e["state"][d1]
                ax.plot(x, y, "*", color="black", ms=11, zorder=7, label="region sensed" if first else None)
                name = (labels or {}).get(e["region"], e["region"])
                ax.annotate(f"{name} sensed at ({x:.1f}, {y:.1f})", (x, y), textcoords="offset points",
                            xytext=(-6, 8), ha="right", fontsize=8, zorder=7,
                            bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))
                first = False
    if legend and phases:
        for i in sorted(used):
            ax.plot([], [], color=PHASE_COLOURS[i % len(PHASE_COLOURS)], lw=2, label=f"under {phi_key(i)}")
    return ax


def plot_inputs(run: Mapping, input_points: np.ndarray, component: int, lower: float, upper: float, ax=None,
                label: str | None = None):
    """Input component ``component`` over time, as the paper's Fig. 9(b)(c).

    Cyan: the synthesised control set 𝕌(x_k) at each step, *before* any
    selection (``run["synthesised_control_sets"]``; records without it fall
    back to the offered set ``control_sets``); blue: the applied input
    ``u_k``; dashed: the bounds of U.
    """
    ax = _ax(ax)
    pts = np.asarray(input_points, dtype=float)
    values = np.unique(pts[:, component])
    sets = run.get("synthesised_control_sets") or run["control_sets"]
    grid = np.zeros((len(values), len(sets)), dtype=float)
    for k, cs in enumerate(sets):
        if cs:
            grid[np.searchsorted(values, np.unique(pts[np.asarray(cs), component])), k] = 1.0
    half = np.diff(values).min() / 2 if len(values) > 1 else 0.5
    # one band per sampled value, reaching halfway to its neighbours and clipped to the bounds of U
    ys = np.clip(np.concatenate([values - half, [values[-1] + half]]), min(lower, values[0]), max(upper, values[-1]))
    xs = np.arange(len(sets) + 1) - 0.5
    masked = np.ma.masked_where(grid == 0, grid)
    ax.pcolormesh(xs, ys, masked, cmap=matplotlib.colors.ListedColormap([CONTROL_SET_COLOUR]), vmin=0, vmax=1,
                  shading="flat", zorder=1)
    u = np.asarray(run["input_values"], dtype=float)
    if len(u):
        ax.step(np.arange(len(u)), u[:, component], where="mid", color=OKABE_ITO[4], lw=1.4, zorder=3)
    ax.axhline(lower, ls="--", color="k", lw=0.9)
    ax.axhline(upper, ls="--", color="k", lw=0.9)
    ax.set_ylim(min(lower, ys[0]) - half, max(upper, ys[-1]) + half)  # the dashed bounds stay inside
    ax.set_xlim(-0.5, max(len(sets), 1) - 0.5)
    ax.set_xlabel("step k")
    if label:
        ax.set_ylabel(label)
    handles = [Patch(facecolor=CONTROL_SET_COLOUR, label=r"control set $\mathbb{U}(x_k)$ (before selection)"),
               plt.Line2D([], [], color=OKABE_ITO[4], lw=1.4, label=r"applied input $u_k$"),
               plt.Line2D([], [], color="k", ls="--", lw=0.9, label="input bounds")]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8, frameon=False)
    return ax


def plot_tasks(run: Mapping, ax=None, phases: Sequence[str] | None = None):
    """Which task was active at each step: one row per phase φ₀, φ₁, … (the key: :func:`task_key`)."""
    ax = _ax(ax)
    tasks = run["tasks"]
    order = list(phases) if phases is not None else task_order([run])
    idx = np.array([order.index(t) for t in tasks])
    ax.step(np.arange(len(idx)), idx, where="post", color="0.3", lw=1)
    for i in sorted(set(idx.tolist())):
        ks = np.flatnonzero(idx == i)
        ax.scatter(ks, np.full(len(ks), i), s=10, color=PHASE_COLOURS[i % len(PHASE_COLOURS)], zorder=3)
    ax.set_yticks(range(len(order)))
    ax.set_yticklabels([phi_key(i) for i in range(len(order))], fontsize=11)
    ax.set_ylim(len(order) - 0.5, -0.5)
    ax.set_xlabel("step k")
    ax.set_ylabel("task")
    return ax


def task_key(fig, phases: Sequence[str], width: int = 150, fontsize: float = 8.5) -> None:
    """Write ``φ₀ = …``, ``φ₁ = …`` (wrapped, never cut) under the figure's axes."""
    lines = []
    for i, t in enumerate(phases):
        wrapped = textwrap.wrap(t, width=width, break_long_words=True, break_on_hyphens=False) or [""]
        lines.append(f"{phi_key(i)} = {wrapped[0]}")
        lines += ["      " + w for w in wrapped[1:]]
    fig.text(0.01, 0.0, "\n".join(lines), ha="left", va="top", fontsize=fontsize, family="DejaVu Sans Mono")


def png_bytes(fig_or_ax, dpi: int = 110) -> bytes:
    """The figure of ``fig_or_ax`` as PNG bytes (tight: nothing outside the canvas is cut); closes it."""
    import io

    fig = fig_or_ax.figure if hasattr(fig_or_ax, "figure") and not hasattr(fig_or_ax, "savefig") else fig_or_ax
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight", pad_inches=0.15)
    finally:
        plt.close(fig)
    return buf.getvalue()


def save(fig_or_ax, path: str | Path, dpi: int = 110) -> Path:
    """Write the figure of ``fig_or_ax`` to ``path`` and close it: rendered in memory, then
    written through a temporary file and a rename, never through a symbolic link
    (:func:`~tltcheck.records.write_text_atomic`). A set of figures that belong
    together is written with :func:`png_bytes` and
    :func:`~tltcheck.records.write_files_atomic` instead."""
    from ..records import write_text_atomic

    path = Path(path)
    write_text_atomic(path, png_bytes(fig_or_ax, dpi))
    return path


def figure_page(title: str, figures: Sequence[tuple[str, bytes]], notes: Sequence[str] = ()) -> str:
    """A self-contained HTML page showing PNG ``figures`` (caption, bytes) inline, under the reports' policy.

    >>> page = figure_page("<b>", [("x", b"\\x89PNG")])
    >>> "&lt;b&gt;" in page and "data:image/png;base64," in page
    True
    """
    import base64
    import html

    from .html import CSP

    e = lambda s: html.escape(str(s), quote=True)  # noqa: E731
    body = "".join(f'<figure><img alt="{e(cap)}" src="data:image/png;base64,{base64.b64encode(data).decode()}">'
                   f"<figcaption>{e(cap)}</figcaption></figure>" for cap, data in figures)
    return ('<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
            f'<meta http-equiv="Content-Security-Policy" content="{CSP}"><title>{e(title)}</title>'
            "<style>body{font-family:system-ui,sans-serif;margin:1.5em auto;max-width:1340px;padding:0 1em;color:#222}"
            "figure{margin:1em 0}img{max-width:100%;height:auto;border:1px solid #ddd;box-sizing:border-box}"
            "figcaption{font-size:13px;color:#555}</style></head><body>"
            f"<h1>{e(title)}</h1>" + "".join(f"<p>{e(n)}</p>" for n in notes) + body + "</body></html>\n")


#: The figures ``tltcheck run`` writes, with their captions (in page order).
CASE_STUDY_FIGURES = (
    ("trajectories", "State trajectories of every realization, coloured by task phase (the paper's Fig. 10)."),
    ("realization0", "Realization 0: (a) the states, coloured by task phase, where regions were sensed; (b), (c) each "
                     "input with the synthesised control set U(x_k) before selection and the applied input (Fig. 9)."),
    ("tasks", "The task φ_k along realization 0, with the key of φ₀, φ₁, …"),
)


def case_study_page(title: str, directory: str | Path, notes: Sequence[str] = (),
                    pngs: Mapping[str, bytes] | None = None) -> str:
    """The :func:`figure_page` of the case-study figures: ``pngs`` (name without
    ``.png`` -> bytes) when given, else those in ``directory`` that exist."""
    d = Path(directory)
    if pngs is None:
        pngs = {n: (d / f"{n}.png").read_bytes() for n, _ in CASE_STUDY_FIGURES if (d / f"{n}.png").exists()}
    figs = [(cap, pngs[n]) for n, cap in CASE_STUDY_FIGURES if n in pngs]
    return figure_page(title, figs, notes)
