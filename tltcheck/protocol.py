"""The controller protocol every closed loop in tltcheck runs.

A *controller* is anything with these three methods (a structural
:class:`typing.Protocol`, no base class needed):

``initial_memory(x0) -> m``
    the memory at the start state ``x0``;
``control(x, m) -> ndarray of int``
    the sorted inputs the controller offers at state ``x`` with memory ``m``
    (an empty array means the controller is *stuck*);
``update(m, x, u, x_next) -> m'``
    the memory after the system moved from ``x`` under ``u`` to ``x_next``.

Memories must be hashable and comparable with ``==`` (the closed-loop
checker identifies configurations ``(x, m)``), and ``control``/``update``
must be deterministic functions of their arguments. The TLT controller's
memory is the current task (a formula); the automaton baseline's memory is
the automaton state.

Examples
--------
A memoryless controller that always offers input 0:

>>> import numpy as np
>>> class Always0:
...     def initial_memory(self, x0): return None
...     def control(self, x, m): return np.array([0])
...     def update(self, m, x, u, x_next): return None
>>> isinstance(Always0(), Controller)
True
"""

from __future__ import annotations

from typing import Hashable, Protocol, runtime_checkable

import numpy as np

__all__ = ["Controller", "MaskController"]


@runtime_checkable
class Controller(Protocol):
    def initial_memory(self, x0: int) -> Hashable: ...

    def control(self, x: int, memory: Hashable) -> np.ndarray: ...

    def update(self, memory: Hashable, x: int, u: int, x_next: int) -> Hashable: ...


class MaskController:
    """A memoryless controller given by a boolean matrix (states × inputs).

    Examples
    --------
    >>> c = MaskController(np.array([[True, False], [False, False]]))
    >>> c.control(0, None).tolist(), c.control(1, None).tolist()
    ([0], [])
    """

    def __init__(self, allowed: np.ndarray):
        self.allowed = np.asarray(allowed, dtype=bool)

    def initial_memory(self, x0: int) -> None:
        return None

    def control(self, x: int, memory: None) -> np.ndarray:
        return np.flatnonzero(self.allowed[x])

    def update(self, memory: None, x: int, u: int, x_next: int) -> None:
        return None
