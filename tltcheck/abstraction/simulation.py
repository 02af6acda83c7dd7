"""The concrete closed loop: a controller of the abstraction driving the true dynamics.

At every step the continuous state is quantised to its cell, the controller
(any object of the :class:`~tltcheck.protocol.Controller` protocol) offers its
control set for that cell and its memory, a *selection rule* picks one input
of the set, and the model's true map moves the state under a sampled
disturbance. The run records states, cells, inputs, control sets and why it
stopped. Because the abstraction is sound, the next cell is always in
``Post(cell, u)``; the loop checks that at every step and records any
violation (which would be a bug of the abstraction, never expected).

Examples
--------
>>> from tltcheck.abstraction.transitions import Abstraction, Grid, InputSet
>>> from tltcheck.abstraction.dynamics import get_model
>>> from tltcheck.protocol import MaskController
>>> ab = Abstraction.build(get_model("single_integrator", dim=1), Grid.from_bounds([0], [4], [1]),
...                        InputSet(np.array([[1.0]])), measurement_error=0.0)
>>> always = MaskController(np.ones((ab.n_cells + 1, 1), bool))
>>> run = simulate(ab, always, [0.5], steps=10, seed=1)
>>> run.cells, run.stop
([0, 1, 2, 3, 4], 'left the working space')
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from .store import Abstraction
from .. import arguments as A
from ..errors import InvalidArgument

__all__ = ["Run", "simulate", "simulate_many", "SELECTION_RULES", "DISTURBANCE_RULES"]

#: How an input is chosen from the offered set: uniformly at random (seeded),
#: the smallest index, or the largest index.
SELECTION_RULES = ("random", "first", "last")
#: How the disturbance is sampled: uniform in the box, a random vertex, or zero.
DISTURBANCE_RULES = ("uniform", "vertices", "zero")


@dataclass
class Run:
    """One closed-loop trajectory (JSON-ready via :meth:`to_dict`).

    ``states[k]`` is the continuous state at step k, ``cells[k]`` its cell,
    ``inputs[k]`` the input index applied there and ``control_sets[k]`` the
    set offered. ``stop`` says why the run ended: ``"steps"`` (the budget),
    ``"stuck"`` (empty control set), ``"left the working space"``, or
    ``"goal"`` (the ``until`` predicate held).
    """

    states: list[list[float]] = field(default_factory=list)
    cells: list[int] = field(default_factory=list)
    inputs: list[int] = field(default_factory=list)
    input_values: list[list[float]] = field(default_factory=list)
    control_sets: list[list[int]] = field(default_factory=list)
    disturbances: list[list[float]] = field(default_factory=list)
    stop: str = "steps"
    abstraction_violations: list[int] = field(default_factory=list)
    memories: list[str] = field(default_factory=list)
    #: with ``record_timing``: per step, the seconds of the control query (``query``) and of
    #: the controller's update (``update``; an adaptive controller's split into its planner
    #: step and its tree update, ``planner`` and ``tree``); the dynamics are not timed
    timings: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def _select(rule: str | Callable, cset: np.ndarray, rng: np.random.Generator) -> int:
    if callable(rule):
        u = int(rule(cset, rng))
        if u not in set(cset.tolist()):
            raise InvalidArgument(f"the selection rule chose input {u}, which is not in the control set")
        return u
    if rule == "random":
        return int(cset[rng.integers(len(cset))])
    if rule == "first":
        return int(cset[0])
    if rule == "last":
        return int(cset[-1])
    raise InvalidArgument(f"selection must be one of {SELECTION_RULES} or a callable, not {rule!r}")


def _disturbance(rule: str, lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    if rule == "uniform":
        return lo + (hi - lo) * rng.random(len(lo))
    if rule == "vertices":
        return np.where(rng.random(len(lo)) < 0.5, lo, hi)
    if rule == "zero":
        return np.zeros(len(lo))
    raise InvalidArgument(f"disturbance must be one of {DISTURBANCE_RULES}, not {rule!r}")


def simulate(abstraction: Abstraction, controller: Any, x0: Sequence[float], steps: int = 100,
             seed: int | None = 0, selection: str | Callable = "random", disturbance: str = "uniform",
             until: Callable[[int], bool] | None = None, record_memory: bool = False,
             record_timing: bool = False) -> Run:
    """Run the concrete closed loop from the continuous state ``x0``.

    Parameters
    ----------
    abstraction : Abstraction
    controller : Controller
        Asked at each cell for its control set (``control(cell, memory)``).
    x0 : sequence of float
    steps : int
        Step budget.
    seed : int, optional
        Seeds the input selection and the disturbance (a fresh generator).
    selection : {"random", "first", "last"} or callable
        Which input of the offered set is applied; a callable gets the set and
        the generator and returns an input of the set.
    disturbance : {"uniform", "vertices", "zero"}
    until : callable, optional
        Stop with ``"goal"`` once ``until(cell)`` holds (checked before acting).
    record_memory : bool
        Keep ``str(memory)`` of every step.
    record_timing : bool
        Time the controller at every step (:attr:`Run.timings`; wall clock, for the
        latency report of ``tltcheck run`` and ``bench adaptive-update``).
    """
    # every argument is checked before the first step: a run that happens to get
    # stuck at once must not hide a misspelt rule
    if not isinstance(abstraction, Abstraction):
        raise A.type_error("abstraction", abstraction, "an Abstraction (a scenario's .abstraction() gives one)")
    A.controller(controller, abstraction.system)
    if not callable(selection) and not isinstance(selection, str):
        raise A.type_error("selection", selection, f"one of {SELECTION_RULES} or a callable")
    if not callable(selection) and selection not in SELECTION_RULES:
        raise InvalidArgument(f"selection must be one of {SELECTION_RULES} or a callable, not {selection!r}")
    A.choice("disturbance", disturbance, DISTURBANCE_RULES)
    A.count("steps", steps)
    if seed is not None:
        A.count("seed", seed)
    if until is not None and not callable(until):
        raise A.type_error("until", until, "a callable of a cell, or None")
    A.flag("record_memory", record_memory)
    A.flag("record_timing", record_timing)
    clock = time.perf_counter
    rng = np.random.default_rng(seed)
    ab = abstraction
    d = ab.grid.dim
    if isinstance(x0, (str, bytes, dict)) or np.isscalar(x0) or x0 is None:
        raise A.type_error("x0", x0, f"a point of {d} numbers")
    try:
        x = np.asarray(x0, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise A.type_error("x0", x0, f"a point of {d} numbers") from None
    if x.shape != (d,):
        raise InvalidArgument(f"x0 must have {d} components, got {len(x)}")
    if not np.all(np.isfinite(x)):
        raise InvalidArgument(f"x0 must be finite, got {x.tolist()}")
    if ab.disturbance is None:
        w_lo = w_hi = np.zeros(d)
    else:
        w_lo, w_hi = np.asarray(ab.disturbance[0], float), np.asarray(ab.disturbance[1], float)
    run = Run()
    cell = int(ab.quantize(x[None])[0])
    memory = controller.initial_memory(cell)
    for k in range(steps + 1):
        run.states.append(x.tolist())
        run.cells.append(cell)
        if record_memory:
            run.memories.append(str(memory))
        if cell == ab.outside:
            run.stop = "left the working space"
            return run
        if until is not None and until(cell):
            run.stop = "goal"
            return run
        if k == steps:
            break
        t0 = clock() if record_timing else 0.0
        cset = np.asarray(controller.control(cell, memory), dtype=np.int64)
        t_query = clock() - t0 if record_timing else 0.0
        run.control_sets.append(cset.tolist())
        if len(cset) == 0:
            if record_timing:
                run.timings.append({"query": t_query, "update": 0.0})
            run.stop = "stuck"
            return run
        u = _select(selection, cset, rng)
        w = _disturbance(disturbance, w_lo, w_hi, rng)
        x_next = ab.model.step(x[None], ab.inputs.points[u][None], w[None])[0]
        nxt = int(ab.quantize(x_next[None])[0])
        post = ab.post(cell, u)
        if not np.any(post == nxt):  # soundness of the abstraction, checked on the fly
            run.abstraction_violations.append(k)
        run.inputs.append(u)
        run.input_values.append(ab.inputs.points[u].tolist())
        run.disturbances.append(w.tolist())
        t0 = clock() if record_timing else 0.0
        memory = controller.update(memory, cell, u, nxt)
        if record_timing:
            t = {"query": t_query, "update": clock() - t0}
            split = getattr(controller, "last_update_seconds", None)
            if isinstance(split, dict):
                t.update({k: float(split[k]) for k in ("planner", "tree") if k in split})
            run.timings.append(t)
        x, cell = x_next, nxt
    run.stop = "steps"
    return run


def simulate_many(abstraction: Abstraction, controller: Any, x0: Sequence[float], realizations: int = 10,
                  seed: int = 0, **kw) -> list[Run]:
    """``realizations`` runs with seeds ``seed, seed+1, ...`` (reproducible one by one)."""
    if realizations < 1:
        raise InvalidArgument("realizations must be at least 1")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidArgument(f"seed must be a non-negative integer, not {seed!r}")
    return [simulate(abstraction, controller, x0, seed=seed + i, **kw) for i in range(realizations)]
