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

A controller may also implement the optional *bulk* interface
(:class:`BulkController`), which the closed-loop checker uses to build the
closed loop memory by memory with array operations instead of one call per
configuration:

``offered_mask(m) -> ndarray of bool, shape (n_states, n_inputs)``
    row ``x`` is ``control(x, m)`` as a mask, for every state at once;
``update_classes(m) -> (by_state, by_next)``
    two integer arrays over states such that ``update(m, x, u, x')``
    depends only on ``by_state[x]`` and ``by_next[x']`` (not on ``u``): the
    checker calls ``update`` once per class pair it meets.

Optionally, ``initial_classes() -> ndarray of int`` over states says which
start states share their ``initial_memory`` (one call per class).

All must agree with the three methods above (a property test checks it
for the controllers tltcheck ships).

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

__all__ = ["Controller", "BulkController", "MaskController", "is_bulk"]


@runtime_checkable
class Controller(Protocol):
    def initial_memory(self, x0: int) -> Hashable: ...

    def control(self, x: int, memory: Hashable) -> np.ndarray: ...

    def update(self, memory: Hashable, x: int, u: int, x_next: int) -> Hashable: ...


@runtime_checkable
class BulkController(Controller, Protocol):
    def offered_mask(self, memory: Hashable) -> np.ndarray: ...

    def update_classes(self, memory: Hashable) -> tuple[np.ndarray, np.ndarray]: ...


def is_bulk(controller: object) -> bool:
    """Does ``controller`` implement the bulk interface?

    >>> is_bulk(MaskController(np.zeros((1, 1), bool))), is_bulk(object())
    (True, False)
    """
    return callable(getattr(controller, "offered_mask", None)) and callable(getattr(controller, "update_classes", None))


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

    def offered_mask(self, memory: None) -> np.ndarray:
        return self.allowed

    def update_classes(self, memory: None) -> tuple[np.ndarray, np.ndarray]:
        zero = np.zeros(self.allowed.shape[0], dtype=np.int64)
        return zero, zero
