"""Figures of adaptive runs (matplotlib, Agg backend): the paper's Fig. 9 and Fig. 10.

Every function takes an optional ``ax`` and returns it, so figures compose.
Inputs are plain data: regions as :class:`~tltcheck.abstraction.transitions.Region`,
runs as the JSON records written by ``tltcheck run``.

- :func:`plot_workspace` — the working space with its regions (boxes);
- :func:`plot_trajectories` — state trajectories over the workspace, with
  the points where regions were sensed (Fig. 9(a), Fig. 10);
- :func:`plot_inputs` — one input component over time with the
  synthesised control set and the input bounds (Fig. 9(b)(c));
- :func:`plot_tasks` — which task was active at each step.

Examples
--------
>>> from tltcheck.abstraction.transitions import Region
>>> ax = plot_workspace({"o": Region.boxes([[1, 2, 0, 1]])}, [0, 0], [4, 2])
>>> ax = plot_trajectories([{"states": [[0.5, 0.5], [3.5, 1.5]], "events": []}], ax=ax)
>>> len(ax.lines)
1
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # files only; never opens a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_workspace", "plot_trajectories", "plot_inputs", "plot_tasks", "save"]

_COLORS = ["tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]


def _ax(ax):
    if ax is None:
        _, ax = plt.subplots(figsize=(8, 3))
    return ax


def plot_workspace(regions: Mapping[str, Any], lower: Sequence[float], upper: Sequence[float], dims=(0, 1),
                   descriptions: Mapping[str, str] | None = None, skip: Sequence[str] = (), ax=None):
    """Draw the working space ``[lower, upper]`` (over ``dims``) and every box region."""
    from matplotlib.patches import Rectangle

    ax = _ax(ax)
    d0, d1 = dims
    ax.add_patch(Rectangle((lower[d0], lower[d1]), upper[d0] - lower[d0], upper[d1] - lower[d1],
                           fill=False, edgecolor="black", lw=1))
    for i, (name, reg) in enumerate(sorted(regions.items())):
        if name in skip or reg.kind != "boxes":
            continue
        color = _COLORS[i % len(_COLORS)]
        rdims = list(reg.dims) if reg.dims is not None else list(range(len(reg.members[0])))
        for j, b in enumerate(reg.members):
            if d0 not in rdims or d1 not in rdims:
                continue
            (x0, x1), (y0, y1) = b[rdims.index(d0)], b[rdims.index(d1)]
            label = name + (f" ({descriptions[name]})" if descriptions and name in descriptions else "") if j == 0 else None
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, alpha=0.3, color=color, label=label))
    ax.set_xlim(lower[d0], upper[d0])
    ax.set_ylim(lower[d1], upper[d1])
    return ax


def plot_trajectories(runs: Sequence[Mapping], dims=(0, 1), ax=None, mark_events: bool = True, **line_kw):
    """State trajectories of ``runs`` (records with ``states`` and ``events``);
    sensing events are marked with a star on the first run that has them."""
    ax = _ax(ax)
    kw = {"lw": 0.8, "color": "tab:blue", "alpha": 0.6 if len(runs) > 1 else 1.0}
    kw.update(line_kw)
    d0, d1 = dims
    for r in runs:
        st = np.asarray(r["states"], dtype=float)
        if len(st):
            ax.plot(st[:, d0], st[:, d1], **kw)
    if mark_events and runs:
        for e in runs[0].get("events", []):
            if e.get("kind") == "sensed" and e.get("state") is not None:
                ax.plot(e["state"][d0], e["state"][d1], "k*", ms=9)
                ax.annotate(f"{e['region']} sensed", (e["state"][d0], e["state"][d1]), textcoords="offset points",
                            xytext=(4, 6), fontsize=7)
    return ax


def plot_inputs(run: Mapping, input_points: np.ndarray, component: int, lower: float, upper: float, ax=None,
                label: str | None = None):
    """Input component ``component`` over time: the applied input (line), the
    values the control set offered at each step (cyan) and the bounds (dashed)."""
    ax = _ax(ax)
    pts = np.asarray(input_points, dtype=float)
    for k, cs in enumerate(run["control_sets"]):
        if cs:
            vals = np.unique(pts[np.asarray(cs), component])
            ax.scatter(np.full(len(vals), k), vals, s=6, color="cyan", marker="s", linewidths=0)
    u = np.asarray(run["input_values"], dtype=float)
    if len(u):
        ax.step(np.arange(len(u)), u[:, component], where="post", color="tab:blue", lw=1)
    ax.axhline(lower, ls="--", color="k", lw=0.8)
    ax.axhline(upper, ls="--", color="k", lw=0.8)
    ax.set_xlabel("step k")
    if label:
        ax.set_ylabel(label)
    return ax


def plot_tasks(run: Mapping, ax=None, width: int = 70):
    """Which task was active at each step (one row per distinct task, in order of appearance)."""
    ax = _ax(ax)
    tasks = run["tasks"]
    order: list[str] = []
    for t in tasks:
        if t not in order:
            order.append(t)
    idx = [order.index(t) for t in tasks]
    ax.step(np.arange(len(idx)), idx, where="post", color="tab:blue")
    ax.set_yticks(range(len(order)))
    ax.set_yticklabels([t if len(t) <= width else t[: width - 1] + "…" for t in order], fontsize=6)
    ax.invert_yaxis()
    ax.set_xlabel("step k")
    return ax


def save(fig_or_ax, path: str | Path, dpi: int = 110) -> Path:
    """Write the figure of ``fig_or_ax`` to ``path`` and close it."""
    fig = fig_or_ax.figure if hasattr(fig_or_ax, "figure") and not hasattr(fig_or_ax, "savefig") else fig_or_ax
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
