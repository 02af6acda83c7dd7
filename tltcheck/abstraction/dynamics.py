"""Continuous dynamics with bounded disturbance, and how to bound their images (docs/semantics.md §7).

A *model* is a discrete-time map ``x+ = F(x, u, w)`` over one sampling time
(an ODE is integrated inside :meth:`Model.step`) together with a sound
over-approximation of the image of a box, :meth:`Model.image_box`:

    ``{F(x, u, w) : x ∈ [lo, hi], w ∈ [w_lo, w_hi]} ⊆ image_box(lo, hi, u, w_lo, w_hi)``.

Both are vectorised over rows (one row per (cell, input) pair or per
simulated point). :class:`GrowthBoundModel` derives ``image_box`` from the
nominal map at the box centre and a *growth bound* ``β(r, u)`` on how far
two trajectories starting ``r`` apart can drift, the construction of SCOTS;
models whose disturbance enters additively (``x+ = F(x, u) + D·w``) only
write :meth:`GrowthBoundModel.nominal` and :meth:`GrowthBoundModel.growth`.

Models are registered by name (:func:`register_model`, :func:`get_model`)
so that scenario files can name one with its parameters; nothing is ever
executed from a data file. To add a model, subclass :class:`GrowthBoundModel`
(or :class:`Model`), give it a ``name`` and decorate it with
:func:`register_model`.

Examples
--------
>>> import numpy as np
>>> m = get_model("single_integrator", dim=2)
>>> m.step(np.array([[0.0, 0.0]]), np.array([[1.0, 0.5]]), np.array([[0.1, 0.0]])).tolist()
[[1.1, 0.5]]
>>> lo, hi = m.image_box(np.array([[0.0, 0.0]]), np.array([[1.0, 1.0]]), np.array([[1.0, 0.0]]),
...                      np.array([-0.25, -0.25]), np.array([0.25, 0.25]))
>>> lo.tolist(), hi.tolist()
([[0.75, -0.25]], [[2.25, 1.25]])
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..errors import InvalidArgument, PluginError
from ..plugins import claim, entry_point_names, find_entry_point, plugin_of

__all__ = [
    "Model",
    "GrowthBoundModel",
    "SingleIntegrator",
    "DoubleIntegrator",
    "Unicycle",
    "ScotsVehicle",
    "BoostConverter",
    "register_model",
    "get_model",
    "model_names",
    "model_class",
    "model_origins",
]

_MODELS: dict[str, type["Model"]] = {}
_ORIGINS: dict[str, Any] = {}  # name -> the plug-in (or module) that registered it


def register_model(cls: type["Model"]) -> type["Model"]:
    """Class decorator: make ``cls`` available to scenario files under ``cls.name``.

    Exported as :func:`tltcheck.register_model`; a plug-in module uses it
    (docs/extending.md). A name already taken by another class is an error.

    Raises
    ------
    InvalidArgument
        for a class that is not a :class:`Model` or has no ``name``.
    PluginError
        for a name another class holds.
    """
    if not (isinstance(cls, type) and issubclass(cls, Model)):
        raise InvalidArgument(f"register_model: {cls!r} is not a subclass of tltcheck's Model")
    if not isinstance(getattr(cls, "name", None), str) or not cls.name:
        raise InvalidArgument(f"model class {cls.__name__} has no 'name'")
    claim(_MODELS, _ORIGINS, "model", cls.name, cls)
    return cls


def model_names() -> list[str]:
    """Names of the registered models, sorted (with those installed plug-ins provide, not yet loaded)."""
    return sorted(set(_MODELS) | set(entry_point_names("models")))


def model_origins() -> dict[str, Any]:
    """Where each registered model came from (a :class:`~tltcheck.plugins.Plugin`, or a module name)."""
    return dict(_ORIGINS)


def model_class(name: str) -> type["Model"]:
    """The class registered as ``name``, loading the installed plug-in that provides it if needed.

    Raises
    ------
    InvalidArgument
        for an unknown model.
    PluginError
        if the plug-in that provides it fails to load, or does not register it.
    """
    if name not in _MODELS:
        p = find_entry_point("models", name)
        if p is not None and name not in _MODELS:
            raise PluginError(f"plug-in {p.name} ({p.origin}) provides model {name!r} but did not register it "
                              "(decorate the class with tltcheck.register_model)")
    if name not in _MODELS:
        from ..arguments import did_you_mean

        raise InvalidArgument(f"unknown model {name!r}{did_you_mean(name, model_names())}; "
                              f"known: {', '.join(model_names())}")
    return _MODELS[name]


def get_model(name: str, **params: Any) -> "Model":
    """Instantiate the registered model ``name`` with keyword parameters.

    Raises
    ------
    InvalidArgument
        for an unknown model or a parameter the model does not take.

    Examples
    --------
    >>> get_model("unicycle").state_dim
    3
    >>> get_model("rocket")
    Traceback (most recent call last):
    ...
    tltcheck.errors.InvalidArgument: unknown model 'rocket'; known: boost_converter, double_integrator, scots_vehicle, single_integrator, unicycle
    """
    cls = model_class(name)
    allowed = set(cls.parameters)
    bad = sorted(set(params) - allowed)
    if bad:
        raise InvalidArgument(f"model {name!r} takes no parameter {bad[0]!r}; it takes: {', '.join(sorted(allowed)) or 'none'}")
    return cls(**params)


def _rows(a: np.ndarray, width: int, what: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != width:
        raise InvalidArgument(f"{what} must have {width} columns, got shape {a.shape}")
    return a


class Model:
    """Base class of the dynamics models.

    Subclasses set the class attributes and implement :meth:`step` and
    :meth:`image_box`.

    Attributes
    ----------
    name : str
        Registry name, used by scenario files.
    state_dim, input_dim : int
        Dimensions of ``x`` and ``u``; the disturbance has ``state_dim``
        components (a model that needs another shape documents it).
    parameters : tuple of str
        Keyword parameters of the constructor (what a scenario may set).
    invariant_dims : tuple of int
        Dimensions along which the model is translation invariant:
        ``F(x + s·e_k, u, w) = F(x, u, w) + s·e_k`` and the image bound of a
        box shifted along ``e_k`` is shifted likewise. The abstraction uses
        this to bound one representative cell per class and shift the result,
        instead of bounding every cell.
    thread_safe : bool
        :meth:`image_box` may run on several threads at once (it changes no
        state). The fill pass uses threads only for such a model; the
        built-in models are, a user's model says so itself (default ``False``).
    """

    name: ClassVar[str] = ""
    state_dim: ClassVar[int] = 0
    input_dim: ClassVar[int] = 0
    parameters: ClassVar[tuple[str, ...]] = ()
    invariant_dims: tuple[int, ...] = ()
    thread_safe: ClassVar[bool] = False

    def step(self, x: np.ndarray, u: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
        """The true map: successors of the rows of ``x`` under the rows of ``u``
        and disturbances ``w`` (``None``: no disturbance)."""
        raise NotImplementedError

    def image_box(self, lo: np.ndarray, hi: np.ndarray, u: np.ndarray,
                  w_lo: np.ndarray, w_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A box containing the image of every point of ``[lo, hi]`` (row-wise)
        under ``u`` and every disturbance of ``[w_lo, w_hi]`` (one box)."""
        raise NotImplementedError

    def spec(self) -> dict:
        """Name and parameters as a JSON-ready record (hashed into the abstraction key).

        A model from a plug-in also names the plug-in and its version, so that a
        changed plug-in never reads an abstraction the old one built from the cache.
        """
        out = {"name": self.name, "params": {p: _plain(getattr(self, p)) for p in self.parameters}}
        plugin = plugin_of(_ORIGINS, self.name) if _MODELS.get(self.name) is type(self) else None
        if plugin is not None:
            out["plugin"] = [plugin.name, plugin.version]
        return out

    def __repr__(self) -> str:
        args = ", ".join(f"{p}={getattr(self, p)!r}" for p in self.parameters)
        return f"{type(self).__name__}({args})"


def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, tuple):
        return list(v)
    return v


class GrowthBoundModel(Model):
    """A model ``x+ = F(x, u) + D·w`` with a growth bound.

    Subclasses implement :meth:`nominal` (``F``, vectorised) and
    :meth:`growth` (``β``: for every ``x, y`` with ``|x - y| ≤ r``
    componentwise, ``|F(x, u) - F(y, u)| ≤ β(r, u)`` componentwise).
    ``D`` is :attr:`disturbance_gain` (a vector; the disturbance enters
    componentwise). Then for the box with centre ``c`` and radius ``r``:

        ``image ⊆ F(c, u) + D·w_c ± (β(r, u) + |D|·w_r)``

    with ``w_c, w_r`` the centre and radius of the disturbance box.
    """

    def disturbance_gain(self) -> np.ndarray:
        """``D``, the gain of the disturbance per state component (default: ones)."""
        return np.ones(self.state_dim)

    def nominal(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``F(x, u)`` row by row (``x``: states x state_dim, ``u``: states x input_dim)."""
        raise NotImplementedError

    def growth(self, r: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``β(r, u)``: a bound on ``|F(x, u) - F(y, u)|`` for ``|x - y| ≤ r``, componentwise."""
        raise NotImplementedError

    def step(self, x: np.ndarray, u: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
        x = _rows(x, self.state_dim, "x")
        u = _rows(u, self.input_dim, "u")
        out = self.nominal(x, u)
        if w is not None:
            out = out + self.disturbance_gain() * _rows(w, self.state_dim, "w")
        return out

    def image_box(self, lo, hi, u, w_lo, w_hi):
        lo = _rows(lo, self.state_dim, "lo")
        hi = _rows(hi, self.state_dim, "hi")
        u = _rows(u, self.input_dim, "u")
        c = 0.5 * (lo + hi)
        r = 0.5 * (hi - lo)
        d = self.disturbance_gain()
        w_lo = np.asarray(w_lo, dtype=np.float64)
        w_hi = np.asarray(w_hi, dtype=np.float64)
        wc = 0.5 * (w_lo + w_hi)
        wr = 0.5 * (w_hi - w_lo)
        center = self.nominal(c, u) + d * wc
        radius = self.growth(r, u) + np.abs(d) * wr
        return center - radius, center + radius


# ---------------------------------------------------------------- the models
@register_model
class SingleIntegrator(GrowthBoundModel):
    """``x+ = x + τ·u + w`` (the paper's §4 lane change has τ = 1).

    The image of a box is computed exactly, as the box
    ``[lo + τu + w_lo, hi + τu + w_hi]``: the abstraction of this model is
    then exactly the set of cells the image meets.

    Parameters
    ----------
    dim : int
        State and input dimension.
    tau : float
        Sampling time (scales the input).
    """

    thread_safe: ClassVar[bool] = True  # a built-in: pure numpy on its arguments

    name = "single_integrator"
    parameters = ("dim", "tau")

    def __init__(self, dim: int = 2, tau: float = 1.0):
        if not (isinstance(dim, int) and dim >= 1):
            raise InvalidArgument(f"dim must be a positive integer, got {dim!r}")
        self.dim = dim
        self.tau = float(tau)
        self.state_dim = self.input_dim = dim  # type: ignore[misc]
        self.invariant_dims = tuple(range(dim))

    def nominal(self, x, u):
        return x + self.tau * u

    def growth(self, r, u):
        return r

    def image_box(self, lo, hi, u, w_lo, w_hi):
        # exact interval image; no centre/radius round trip that could round inward
        lo = _rows(lo, self.dim, "lo")
        hi = _rows(hi, self.dim, "hi")
        tu = self.tau * _rows(u, self.dim, "u")
        return lo + tu + np.asarray(w_lo, float), hi + tu + np.asarray(w_hi, float)


@register_model
class DoubleIntegrator(GrowthBoundModel):
    """Exact zero-order-hold discretisation of ``p̈ = u`` per axis:
    ``p+ = p + τv + τ²/2·u``, ``v+ = v + τu``, plus ``w``.

    The state is ``(p_1..p_d, v_1..v_d)``, the input ``(u_1..u_d)``. The map
    is linear with non-negative coefficients, so ``β(r) = (r_p + τ r_v, r_v)``
    is exact (the image of a box is a parallelotope; this is its bounding box).

    Parameters
    ----------
    axes : int
        Number of axes ``d``.
    tau : float
        Sampling time.
    """

    thread_safe: ClassVar[bool] = True  # a built-in: pure numpy on its arguments

    name = "double_integrator"
    parameters = ("axes", "tau")

    def __init__(self, axes: int = 1, tau: float = 1.0):
        if not (isinstance(axes, int) and axes >= 1):
            raise InvalidArgument(f"axes must be a positive integer, got {axes!r}")
        self.axes = axes
        self.tau = float(tau)
        self.state_dim = 2 * axes  # type: ignore[misc]
        self.input_dim = axes  # type: ignore[misc]
        self.invariant_dims = tuple(range(axes))  # positions

    def nominal(self, x, u):
        d, t = self.axes, self.tau
        p, v = x[:, :d], x[:, d:]
        return np.hstack([p + t * v + 0.5 * t * t * u, v + t * u])

    def growth(self, r, u):
        d = self.axes
        return np.hstack([r[:, :d] + self.tau * r[:, d:], r[:, d:]])


@register_model
class Unicycle(GrowthBoundModel):
    """The paper's Example 1: ``x+ = x + Δ·((v cos θ, v sin θ, σ) + w)``,
    state ``(p_x, p_y, θ)``, input ``(v, σ)``, applied ``steps`` times with
    the input held (one abstraction step spans ``steps·Δ`` seconds; the
    disturbance may change at every sample).

    Growth bound of one sample (mean value theorem, ``|∂(v cos θ)/∂θ| ≤ |v|``):
    ``r_xy += Δ|v|·r_θ``, ``r_θ`` unchanged; the disturbance adds
    ``Δ·w_r`` to every radius at every sample, so the box is propagated
    sample by sample (each sample maps a box into a box).

    Parameters
    ----------
    delta : float
        Sampling period Δ (0.05 s in the paper).
    steps : int
        Samples per abstraction step.
    """

    thread_safe: ClassVar[bool] = True  # a built-in: pure numpy on its arguments

    name = "unicycle"
    state_dim = 3
    input_dim = 2
    parameters = ("delta", "steps")
    invariant_dims = (0, 1)

    def __init__(self, delta: float = 0.05, steps: int = 1):
        if not (isinstance(steps, int) and steps >= 1):
            raise InvalidArgument(f"steps must be a positive integer, got {steps!r}")
        if not delta > 0:
            raise InvalidArgument(f"delta must be positive, got {delta!r}")
        self.delta = float(delta)
        self.steps = steps

    def _one(self, x, u):
        v, s = u[:, 0], u[:, 1]
        th = x[:, 2]
        return np.column_stack([x[:, 0] + self.delta * v * np.cos(th),
                                x[:, 1] + self.delta * v * np.sin(th),
                                th + self.delta * s])

    def nominal(self, x, u):
        for _ in range(self.steps):
            x = self._one(x, u)
        return x

    def step(self, x, u, w=None):
        # the disturbance is sampled once per abstraction step and held over
        # its samples (a valid element of the per-sample disturbance set)
        x = _rows(x, 3, "x")
        u = _rows(u, 2, "u")
        w = None if w is None else _rows(w, 3, "w")
        for _ in range(self.steps):
            x = self._one(x, u)
            if w is not None:
                x = x + self.delta * w
        return x

    def growth(self, r, u):  # one sample, used by image_box
        a = self.delta * np.abs(u[:, 0]) * r[:, 2]
        return np.column_stack([r[:, 0] + a, r[:, 1] + a, r[:, 2]])

    def image_box(self, lo, hi, u, w_lo, w_hi):
        lo = _rows(lo, 3, "lo")
        hi = _rows(hi, 3, "hi")
        u = _rows(u, 2, "u")
        wc = 0.5 * (np.asarray(w_lo, float) + np.asarray(w_hi, float))
        wr = 0.5 * (np.asarray(w_hi, float) - np.asarray(w_lo, float))
        c = 0.5 * (lo + hi)
        r = 0.5 * (hi - lo)
        for _ in range(self.steps):
            c = self._one(c, u) + self.delta * wc
            r = self.growth(r, u) + self.delta * wr
        return c - r, c + r


@register_model
class ScotsVehicle(GrowthBoundModel):
    """SCOTS's vehicle (kinematic bicycle with slip angle), integrated with RK4.

    ``α = atan(tan(u1)/2)``, ``ẋ0 = u0 cos(α + x2)/cos α``,
    ``ẋ1 = u0 sin(α + x2)/cos α``, ``ẋ2 = u0 tan(u1)``, RK4 with
    ``substeps`` steps over τ. Growth bound (SCOTS): ``r0 += c τ r2``,
    ``r1 += c τ r2``, ``r2`` unchanged, ``c = |u0|·√(tan²(u1)/4 + 1)``.

    Why it is sound for the RK4 map too: ``ẋ2`` does not depend on the
    state, so RK4 integrates ``x2`` exactly and the position increments
    are quadratures of ``cos(α + x2(t))/cos α`` with positive weights summing
    to τ; their difference for two starting headings is at most
    ``c·τ·|Δx2|``. A disturbance box ``W`` (zero in SCOTS's example) is
    added to the sampled state.

    Parameters
    ----------
    tau : float
        Sampling time (0.3 s in SCOTS's example).
    substeps : int
        RK4 steps over τ (10 in SCOTS).
    """

    thread_safe: ClassVar[bool] = True  # a built-in: pure numpy on its arguments

    name = "scots_vehicle"
    state_dim = 3
    input_dim = 2
    parameters = ("tau", "substeps")
    invariant_dims = (0, 1)

    def __init__(self, tau: float = 0.3, substeps: int = 10):
        if not (isinstance(substeps, int) and substeps >= 1):
            raise InvalidArgument(f"substeps must be a positive integer, got {substeps!r}")
        if not tau > 0:
            raise InvalidArgument(f"tau must be positive, got {tau!r}")
        self.tau = float(tau)
        self.substeps = substeps

    @staticmethod
    def _rhs(x, u0, u1):
        alpha = np.arctan(np.tan(u1) / 2.0)
        ca = np.cos(alpha)
        return np.column_stack([u0 * np.cos(alpha + x[:, 2]) / ca,
                                u0 * np.sin(alpha + x[:, 2]) / ca,
                                u0 * np.tan(u1)])

    def nominal(self, x, u):
        u0, u1 = u[:, 0], u[:, 1]
        h = self.tau / self.substeps
        x = np.array(x, dtype=np.float64, copy=True)
        for _ in range(self.substeps):
            k1 = self._rhs(x, u0, u1)
            k2 = self._rhs(x + 0.5 * h * k1, u0, u1)
            k3 = self._rhs(x + 0.5 * h * k2, u0, u1)
            k4 = self._rhs(x + h * k3, u0, u1)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return x

    def growth(self, r, u):
        c = np.abs(u[:, 0]) * np.sqrt(np.tan(u[:, 1]) ** 2 / 4.0 + 1.0)
        a = c * self.tau * r[:, 2]
        return np.column_stack([r[:, 0] + a, r[:, 1] + a, r[:, 2]])


@register_model
class BoostConverter(GrowthBoundModel):
    """SCOTS's dcdc example: a boost DC-DC converter switching between 2 modes.

    State ``(i_l, v_c)`` (inductor current, capacitor voltage), input the
    mode ``u ∈ {1, 2}``; each mode is affine, ``ẋ = A_u x + b``, integrated
    by RK4 with ``substeps`` steps over ``τ`` (0.5 s and 5 in SCOTS). The
    growth bound integrates ``ṙ = M_u r`` by the same RK4, where ``M_u`` is
    ``A_u`` with its off-diagonal entries made non-negative (the Metzler
    majorant): for a linear map that is the classical bound
    ``|e^{Aτ}| ≤ e^{Mτ}`` entrywise, and RK4 of a non-negative matrix step
    keeps it (the same construction as SCOTS's).

    The model is *not* translation invariant (the dynamics depend on the
    state), so the abstraction evaluates it for every pair, in chunks. RK4
    of a linear (affine) ODE with a fixed step is itself an affine map, so
    the ``substeps`` RK4 steps are composed once per mode into
    ``x ↦ Φ_u x + c_u`` (and ``r ↦ Ψ_u r``), found by running the RK4 on the
    origin and the unit vectors; evaluating a pair is then one 2×2 product.

    Parameters
    ----------
    tau : float
        Sampling time.
    substeps : int
        RK4 steps over τ.

    Examples
    --------
    >>> m = get_model("boost_converter")
    >>> x = m.step(np.array([[1.2, 5.5], [1.2, 5.5]]), np.array([[1.0], [2.0]]))
    >>> np.round(x, 4).tolist()
    [[1.356, 5.461], [1.1733, 5.5031]]
    """

    thread_safe: ClassVar[bool] = True  # a built-in: pure numpy on its arguments

    name = "boost_converter"
    state_dim = 2
    input_dim = 1
    parameters = ("tau", "substeps")
    invariant_dims = ()

    # SCOTS's circuit constants
    XC, XL, RC, RL, RO, VS = 70.0, 3.0, 0.005, 0.05, 1.0, 1.0

    def __init__(self, tau: float = 0.5, substeps: int = 5):
        if not (isinstance(substeps, int) and substeps >= 1):
            raise InvalidArgument(f"substeps must be a positive integer, got {substeps!r}")
        if not tau > 0:
            raise InvalidArgument(f"tau must be positive, got {tau!r}")
        self.tau = float(tau)
        self.substeps = substeps
        xc, xl, rc, rl, ro, vs = self.XC, self.XL, self.RC, self.RL, self.RO, self.VS
        # rows: mode 1 (switch closed), mode 2 (open); A = [[a00, a01], [a10, a11]], b = (vs/xl, 0)
        self._A = np.array([
            [[-rl / xl, 0.0], [0.0, -1 / (xc * (ro + rc))]],
            [[-(1 / xl) * (rl + ro * rc / (ro + rc)), -(1 / xl) * ro / (5 * (ro + rc))],
             [(1 / xc) * 5 * ro / (ro + rc), -(1 / xc) * (1 / (ro + rc))]],
        ])
        self._M = self._A.copy()
        self._M[:, 0, 1] = np.abs(self._M[:, 0, 1])
        self._M[:, 1, 0] = np.abs(self._M[:, 1, 0])
        self._b = np.array([vs / xl, 0.0])
        # RK4 over tau of an affine ODE = one affine map per mode, composed once
        eye = np.vstack([np.zeros(2), np.eye(2)])
        self._phi, self._c, self._psi = [], [], []
        for k in range(2):
            mats = np.repeat(self._A[k][None], 3, axis=0)
            y = self._rk4(mats, eye, self._b)
            self._c.append(y[0])
            self._phi.append((y[1:] - y[0]).T)
            self._psi.append(self._rk4(np.repeat(self._M[k][None], 2, axis=0), np.eye(2), (0.0, 0.0)).T)
        self._phi, self._c, self._psi = np.array(self._phi), np.array(self._c), np.array(self._psi)

    def _mode(self, u: np.ndarray) -> np.ndarray:
        mode = u[:, 0]
        if not np.all((mode == 1.0) | (mode == 2.0)):
            raise InvalidArgument("boost_converter: the input (mode) must be 1 or 2")
        return (mode == 2.0).astype(np.intp)

    def _rk4(self, mats: np.ndarray, x: np.ndarray, b) -> np.ndarray:
        # ẋ = A x + b with one 2x2 matrix per row; the same RK4 steps as SCOTS
        a00, a01, a10, a11 = mats[:, 0, 0], mats[:, 0, 1], mats[:, 1, 0], mats[:, 1, 1]
        h = self.tau / self.substeps

        def rhs(y0, y1):
            return a00 * y0 + a01 * y1 + b[0], a10 * y0 + a11 * y1 + b[1]

        x0, x1 = x[:, 0].copy(), x[:, 1].copy()
        for _ in range(self.substeps):
            k10, k11 = rhs(x0, x1)
            k20, k21 = rhs(x0 + 0.5 * h * k10, x1 + 0.5 * h * k11)
            k30, k31 = rhs(x0 + 0.5 * h * k20, x1 + 0.5 * h * k21)
            k40, k41 = rhs(x0 + h * k30, x1 + h * k31)
            x0 = x0 + (h / 6.0) * (k10 + 2.0 * k20 + 2.0 * k30 + k40)
            x1 = x1 + (h / 6.0) * (k11 + 2.0 * k21 + 2.0 * k31 + k41)
        return np.column_stack([x0, x1])

    def _affine(self, mats: np.ndarray, x: np.ndarray, c: np.ndarray | None, mode: np.ndarray) -> np.ndarray:
        # y = mats[mode] @ x (+ c[mode]) row by row, written out: each coefficient is
        # taken from its 2-entry table (one per mode), contiguous, then multiply-adds
        x0, x1 = x[:, 0], x[:, 1]
        out = np.empty_like(x)
        out[:, 0] = mats[:, 0, 0].take(mode) * x0 + mats[:, 0, 1].take(mode) * x1
        out[:, 1] = mats[:, 1, 0].take(mode) * x0 + mats[:, 1, 1].take(mode) * x1
        if c is not None:
            out[:, 0] += c[:, 0].take(mode)
            out[:, 1] += c[:, 1].take(mode)
        return out

    def nominal(self, x, u):
        return self._affine(self._phi, x, self._c, self._mode(u))

    def growth(self, r, u):
        return self._affine(self._psi, r, None, self._mode(u))

    def nominal_stepwise(self, x, u):
        """The same map RK4 step by step (a reference for :meth:`nominal`)."""
        return self._rk4(self._A[self._mode(u)], x, self._b)
