"""A tltcheck plug-in: a damped 2-D integrator with bounded disturbance (docs/extending.md).

    x+ = a·x + τ·u + w,   a = exp(-damping·τ),   w ∈ [w_lo, w_hi] (the scenario's disturbance)

Two trajectories that start r apart end a·r apart, so β(r, u) = a·r is a
growth bound (exact: the map is linear), and GrowthBoundModel turns it into
a sound image of every cell. Load it with ``--plugin examples/plugins/damped2d.py``
or ``plugins = ["damped2d.py"]`` in a scenario file.
"""

import math

import numpy as np

import tltcheck


@tltcheck.register_model
class Damped2D(tltcheck.GrowthBoundModel):
    name = "damped2d"
    state_dim = 2
    input_dim = 2
    parameters = ("damping", "tau")
    thread_safe = True  # nominal and growth are pure numpy on their arguments: the fill may use threads

    def __init__(self, damping: float = 0.2, tau: float = 0.5):
        if not (damping >= 0 and tau > 0):
            raise tltcheck.TltcheckError(f"damped2d: damping must be >= 0 and tau > 0, got {damping}, {tau}")
        self.damping, self.tau = float(damping), float(tau)
        self.a = math.exp(-self.damping * self.tau)

    def nominal(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return self.a * x + self.tau * u

    def growth(self, r: np.ndarray, u: np.ndarray) -> np.ndarray:
        return self.a * r
