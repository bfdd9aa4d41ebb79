"""Symbolic nonlinear plant with an additive actuator fault, paper (1)–(2).

The paper writes the faulty plant as (2)::

    x' = f(x, u + mu),    y = h(x),

where ``mu`` lumps the actuator fault, disturbances and unmodelled dynamics (the "input
equivalent disturbance" of (1)). :class:`NonlinearPlant` stores ``f`` and ``h`` as sympy
expressions of the state and input symbols, plus named parameter values. The fault never appears
in ``f`` itself: every evaluation uses ``v = u + mu`` in place of ``u``, which is exactly (2).
Process noise (the ``omega`` of the paper's examples) is not part of ``f`` either; the simulator
adds it on chosen channels.

Numeric evaluation here (:meth:`NonlinearPlant.rhs`, :meth:`NonlinearPlant.output`,
:meth:`NonlinearPlant.jacobians`) is for Python-side use (tests, model construction, checks):
``sympy.lambdify(..., modules="math")`` on scalars, built once per instance and cached. The
compiled time loop inlines the tapes of :meth:`NonlinearPlant.f_tape` and
:meth:`NonlinearPlant.h_tape` (:mod:`tsfault.sim.specialise`).
"""

from __future__ import annotations

import math
import types
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy as sp
from sympy.core.function import AppliedUndef

from tsfault.errors import ExpressionError, InvalidValueError, ShapeError
from tsfault.model.tape import Tape, compile_tape

__all__ = ["NonlinearPlant", "not_a_plant"]


def _as_expr(value: Any, what: str) -> sp.Expr:
    """A sympy expression from a sympy object or a plain number; strings are refused.

    Strings are not parsed here: user equations go through the ``ast`` whitelist of the io layer
    (``sympify`` on a raw string executes code).
    """
    if isinstance(value, sp.Basic):
        if not isinstance(value, sp.Expr):
            raise ExpressionError(
                f"{what} is a {type(value).__name__} ({value}); expected a scalar sympy expression"
            )
        return value
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ExpressionError(
            f"{what} is {type(value).__name__} {value!r}; expected a sympy expression or a number"
            " (strings are parsed by tsfault.io.trajectory, not here)"
        )
    if not math.isfinite(float(value)):
        raise ExpressionError(f"{what} is {value!r}; expected a finite number")
    return sp.Integer(int(value)) if isinstance(value, int | np.integer) else sp.Float(value)


def _split_disturbances(
    name: str, f: tuple[sp.Expr, ...], dist: tuple[sp.Symbol, ...], given, nominal=None
) -> tuple[tuple[sp.Expr, ...], tuple[sp.Expr, ...] | None]:
    """``(f(x, v, d0), f(x, v, d))``: the model at the nominal disturbances ``d0`` (0 unless
    given) and the whole plant.

    ``f`` using ``dist`` is the whole plant; ``given`` whole equations (with ``f`` free of
    ``dist``, as :func:`dataclasses.replace` passes them back) must give ``f`` at ``d = d0``."""
    if not dist:
        if given is not None:
            raise InvalidValueError(f"NonlinearPlant {name!r} has f_disturbed but no disturbances")
        return f, None
    values = (0.0,) * len(dist) if nominal is None else nominal
    zero = {
        s: sp.Integer(0) if v == 0 else sp.Float(v) for s, v in zip(dist, values, strict=True)
    }
    nominal = tuple(e.xreplace(zero) for e in f)
    if given is None:
        return nominal, f
    whole = tuple(_as_expr(e, f"NonlinearPlant {name!r} f_disturbed") for e in given)
    if len(whole) != len(f) or any(e.xreplace(zero) != e0 for e, e0 in zip(whole, f, strict=True)):
        raise InvalidValueError(
            f"NonlinearPlant {name!r}: f must be f_disturbed at d = 0 (give f with the "
            "disturbances in it, or both consistent)"
        )
    return f, whole


def _as_symbols(values: Any, what: str) -> tuple[sp.Symbol, ...]:
    try:
        items = tuple(values)
    except TypeError:
        raise InvalidValueError(
            f"{what} is {type(values).__name__}; expected a sequence of sympy Symbols"
        ) from None
    for k, s in enumerate(items):
        if not isinstance(s, sp.Symbol):
            raise InvalidValueError(
                f"{what}[{k}] is {type(s).__name__} {s!r}; expected a sympy Symbol"
            )
    return items


@dataclass(frozen=True)
class NonlinearPlant:
    """Nonlinear plant ``x' = f(x, u + mu)``, ``y = h(x)``, paper (1)–(2).

    Parameters
    ----------
    name : str
        Name used in messages and reports.
    states : tuple of sympy.Symbol, length n
        State symbols ``x``.
    inputs : tuple of sympy.Symbol, length m
        Input symbols ``u``; the actuator fault enters additively, ``f`` is evaluated at
        ``v = u + mu`` (2).
    f : tuple of sympy.Expr, length n
        Right-hand side; free symbols within ``states``, ``inputs`` and the names in ``params``.
    h : tuple of sympy.Expr, length p
        Output map; free symbols within ``states`` and the names in ``params`` (no
        feed-through).
    params : Mapping[str, float]
        Parameter values by symbol name (e.g. ``{"m1": 1.0, "g": 9.8}``); substituted by
        :meth:`f_numeric` and :meth:`h_numeric`. Stored as a read-only mapping.
    bounds : tuple of (lo, hi) per state, or None
        Declared range of each state (``±inf`` allowed), used for divergence checks and for
        checking properties (e.g. the decoupling matrix ``D(x)``) on the region.
    output_names : tuple of str, or None
        Output names; default ``("y1", ..., "yp")``.
    disturbances : tuple of sympy.Symbol, length q
        Disturbance inputs ``d``: signals that enter the dynamics but are neither actuated nor
        faulted (a load torque, an inflow). ``f`` may use them; then :attr:`f_disturbed` keeps
        the given ``f(x, v, d)``, the plant the simulator integrates (:meth:`f_disturbed_tape`),
        and ``f`` becomes ``f(x, v, 0)``, the model every estimator and T–S construction sees
        (``d`` is unknown to them, modelled as 0). Default none.
    f_disturbed : tuple of sympy.Expr, length n, or None
        ``f(x, v, d)``; set by the split above (given directly, ``f`` must equal it at
        ``d = 0``); ``None`` without disturbances.
    disturbance_nominal : tuple of float, length q, or None
        The value of each disturbance input in the model ``f`` (default all 0): a known
        time-varying signal (a wind speed) is modelled at its nominal value, a parametric
        fault's deviation at 0.
    n_signals : int
        The last ``n_signals`` disturbance inputs are known signals ``s(t)`` (``[[signal]]``),
        read by the simulator from a sampled table (:class:`~tsfault.sim.signals.SignalTable`),
        not from fault-shaped terms. Default 0.
    parameter_faults : tuple of str
        Parameters with a parametric fault: the disturbance inputs just before the signals
        are their deviations ``δθ`` (``f`` uses ``θ + δθ``), in this order. Default none.

    Raises
    ------
    ExpressionError
        ``f`` or ``h`` contains a symbol that is neither a state, an input (``f`` only) nor a
        parameter, an undefined function, or is not a scalar expression.
    ShapeError
        ``len(f) != len(states)``, or ``bounds``/``output_names`` of the wrong length.
    InvalidValueError
        Repeated or clashing symbol names, non-finite parameters, ``lo >= hi``.
    """

    name: str
    states: tuple[sp.Symbol, ...]
    inputs: tuple[sp.Symbol, ...]
    f: tuple[sp.Expr, ...]
    h: tuple[sp.Expr, ...]
    params: Mapping[str, float] = field(default_factory=dict)
    bounds: tuple[tuple[float, float], ...] | None = None
    output_names: tuple[str, ...] | None = None
    disturbances: tuple[sp.Symbol, ...] = ()
    f_disturbed: tuple[sp.Expr, ...] | None = None
    disturbance_nominal: tuple[float, ...] | None = None
    n_signals: int = 0
    parameter_faults: tuple[str, ...] = ()
    _cache: dict[str, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    # construction and validation ----------------------------------------------------------
    def __post_init__(self) -> None:
        name = str(self.name)
        states = _as_symbols(self.states, f"NonlinearPlant {name!r} states")
        inputs = _as_symbols(self.inputs, f"NonlinearPlant {name!r} inputs")
        if not states:
            raise InvalidValueError(f"NonlinearPlant {name!r} has no states; expected >= 1")
        try:
            f = tuple(self.f)
            h = tuple(self.h)
        except TypeError:
            raise ExpressionError(
                f"NonlinearPlant {name!r}: f and h must be sequences of expressions"
            ) from None
        f = tuple(_as_expr(e, f"NonlinearPlant {name!r} f[{k}]") for k, e in enumerate(f))
        h = tuple(_as_expr(e, f"NonlinearPlant {name!r} h[{k}]") for k, e in enumerate(h))
        if len(f) != len(states):
            raise ShapeError(
                f"NonlinearPlant {name!r} f has {len(f)} components; expected {len(states)} "
                f"(one per state {tuple(s.name for s in states)})"
            )
        if not h:
            raise ShapeError(f"NonlinearPlant {name!r} h has 0 components; expected >= 1")

        try:
            raw_params = dict(self.params)
        except (TypeError, ValueError):
            raise InvalidValueError(
                f"NonlinearPlant {name!r} params is {type(self.params).__name__}; "
                "expected a mapping name -> float"
            ) from None
        params: dict[str, float] = {}
        for key, val in raw_params.items():
            if not isinstance(key, str):
                raise InvalidValueError(
                    f"NonlinearPlant {name!r} parameter key {key!r} is "
                    f"{type(key).__name__}; expected str"
                )
            try:
                fval = float(val)
            except (TypeError, ValueError):
                raise InvalidValueError(
                    f"NonlinearPlant {name!r} parameter {key!r} is {val!r}; expected a number"
                ) from None
            if not math.isfinite(fval):
                raise InvalidValueError(
                    f"NonlinearPlant {name!r} parameter {key!r} is {fval}; expected finite"
                )
            params[key] = fval

        # names must be unique across states, inputs and parameters
        seen: dict[str, str] = {}
        for kind, names in (
            ("state", [s.name for s in states]),
            ("input", [s.name for s in inputs]),
            ("parameter", list(params)),
        ):
            for nm in names:
                if nm in seen:
                    raise InvalidValueError(
                        f"NonlinearPlant {name!r}: name {nm!r} is used by a {seen[nm]} and a "
                        f"{kind}; expected unique names"
                    )
                seen[nm] = kind

        dist = _as_symbols(self.disturbances, f"NonlinearPlant {name!r} disturbances")
        nominal = None
        if self.disturbance_nominal is not None:
            nominal = tuple(float(v) for v in self.disturbance_nominal)
            if len(nominal) != len(dist) or not all(math.isfinite(v) for v in nominal):
                raise InvalidValueError(
                    f"NonlinearPlant {name!r} disturbance_nominal = {nominal}; expected "
                    f"{len(dist)} finite value(s), one per disturbance input"
                )
        if not 0 <= int(self.n_signals) <= len(dist):
            raise InvalidValueError(
                f"NonlinearPlant {name!r} n_signals = {self.n_signals}; expected 0..{len(dist)}"
            )
        pfaults = tuple(str(p) for p in self.parameter_faults)
        if len(pfaults) + int(self.n_signals) > len(dist) or not set(pfaults) <= set(params):
            raise InvalidValueError(
                f"NonlinearPlant {name!r} parameter_faults = {pfaults}: expected parameters, "
                "each with a deviation input among the disturbances"
            )
        f, f_dist = _split_disturbances(name, f, dist, self.f_disturbed, nominal)
        for nm in (s.name for s in dist):
            if nm in seen:
                raise InvalidValueError(
                    f"NonlinearPlant {name!r}: name {nm!r} is used by a {seen[nm]} and a "
                    "disturbance; expected unique names"
                )
            seen[nm] = "disturbance"
        self._check_symbols(name, "f", f, set(states) | set(inputs), params)
        self._check_symbols(name, "h", h, set(states), params)
        if f_dist is not None:
            allowed = set(states) | set(inputs) | set(dist)
            self._check_symbols(name, "f_disturbed", f_dist, allowed, params)

        bounds = None
        if self.bounds is not None:
            try:
                bounds = tuple((float(lo), float(hi)) for lo, hi in self.bounds)
            except (TypeError, ValueError):
                raise InvalidValueError(
                    f"NonlinearPlant {name!r} bounds is {self.bounds!r}; expected one "
                    "(lo, hi) pair of numbers per state"
                ) from None
            if len(bounds) != len(states):
                raise ShapeError(
                    f"NonlinearPlant {name!r} bounds has shape ({len(bounds)}, 2); "
                    f"expected ({len(states)}, 2)"
                )
            for s, (lo, hi) in zip(states, bounds, strict=True):
                if math.isnan(lo) or math.isnan(hi) or not lo < hi:
                    raise InvalidValueError(
                        f"NonlinearPlant {name!r} bounds of {s.name} are [{lo}, {hi}]; "
                        "expected lo < hi"
                    )

        if self.output_names is None:
            output_names = tuple(f"y{k + 1}" for k in range(len(h)))
        else:
            output_names = tuple(str(s) for s in self.output_names)
            if len(output_names) != len(h):
                raise ShapeError(
                    f"NonlinearPlant {name!r} output_names has length {len(output_names)}; "
                    f"expected {len(h)} (one per component of h)"
                )

        object.__setattr__(self, "name", name)
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "inputs", inputs)
        object.__setattr__(self, "f", f)
        object.__setattr__(self, "h", h)
        object.__setattr__(self, "params", types.MappingProxyType(params))
        object.__setattr__(self, "bounds", bounds)
        object.__setattr__(self, "output_names", output_names)
        object.__setattr__(self, "disturbances", dist)
        object.__setattr__(self, "f_disturbed", f_dist)
        object.__setattr__(self, "disturbance_nominal", nominal)
        object.__setattr__(self, "n_signals", int(self.n_signals))
        object.__setattr__(self, "parameter_faults", pfaults)

    @staticmethod
    def _check_symbols(
        name: str,
        label: str,
        exprs: tuple[sp.Expr, ...],
        allowed: set[sp.Symbol],
        params: Mapping[str, float],
    ) -> None:
        allowed_names = {s.name: s for s in allowed}
        for k, e in enumerate(exprs):
            undef = sorted(str(a) for a in e.atoms(AppliedUndef))
            if undef:
                raise ExpressionError(
                    f"NonlinearPlant {name!r} {label}[{k}] = {e} calls undefined function(s) "
                    f"{', '.join(undef)}; expected only known functions (sin, cos, exp, ...)"
                )
            for s in sorted(e.free_symbols, key=str):
                if s in allowed or (s.name in params and s.name not in allowed_names):
                    continue
                if s.name in allowed_names:
                    raise ExpressionError(
                        f"NonlinearPlant {name!r} {label}[{k}] uses symbol {s.name!r} with "
                        f"assumptions {s.assumptions0} that differ from the declared "
                        f"{s.name!r} {allowed_names[s.name].assumptions0}; expected the same "
                        "Symbol object"
                    )
                expected = sorted(allowed_names) + sorted(params)
                raise ExpressionError(
                    f"NonlinearPlant {name!r} {label}[{k}] = {e} contains unknown symbol "
                    f"{s.name!r}; expected only {expected}"
                )

    # value semantics (params is a read-only mapping) -----------------------------------------
    def __hash__(self) -> int:
        return hash(
            (
                self.name,
                self.states,
                self.inputs,
                self.f,
                self.h,
                tuple(sorted(self.params.items())),
                self.bounds,
                self.output_names,
                self.disturbances,
                self.f_disturbed,
                self.disturbance_nominal,
                self.n_signals,
                self.parameter_faults,
            )
        )

    # structure ----------------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Number of states ``n``."""
        return len(self.states)

    @property
    def n_inputs(self) -> int:
        """Number of inputs ``m``."""
        return len(self.inputs)

    @property
    def n_outputs(self) -> int:
        """Number of outputs ``p``."""
        return len(self.h)

    @property
    def n_disturbances(self) -> int:
        """Number of disturbance inputs ``q`` (0 without)."""
        return len(self.disturbances)

    @property
    def disturbance_names(self) -> tuple[str, ...]:
        """Names of the disturbance symbols."""
        return tuple(s.name for s in self.disturbances)

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the state symbols."""
        return tuple(s.name for s in self.states)

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the input symbols."""
        return tuple(s.name for s in self.inputs)

    # symbolic views -----------------------------------------------------------------------
    def _param_map(self) -> dict[sp.Symbol, sp.Float]:
        """``{symbol: Float(value)}`` for every parameter symbol occurring in ``f`` or ``h``."""
        if "param_map" not in self._cache:
            symbols: set[sp.Symbol] = set()
            for e in (*self.f, *self.h, *(self.f_disturbed or ())):
                symbols |= e.free_symbols
            declared = set(self.states) | set(self.inputs) | set(self.disturbances)
            self._cache["param_map"] = {
                s: sp.Float(self.params[s.name])
                for s in symbols
                if s not in declared and s.name in self.params
            }
        return self._cache["param_map"]

    def f_numeric(self) -> tuple[sp.Expr, ...]:
        """``f`` with every parameter replaced by its float value; length n."""
        if "f_numeric" not in self._cache:
            pm = self._param_map()
            self._cache["f_numeric"] = tuple(e.xreplace(pm) for e in self.f)
        return self._cache["f_numeric"]

    def h_numeric(self) -> tuple[sp.Expr, ...]:
        """``h`` with every parameter replaced by its float value; length p."""
        if "h_numeric" not in self._cache:
            pm = self._param_map()
            self._cache["h_numeric"] = tuple(e.xreplace(pm) for e in self.h)
        return self._cache["h_numeric"]

    def jacobian_exprs(self) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
        """Symbolic ``(df/dx (n, n), df/du (n, m), dh/dx (p, n))`` with parameters substituted.

        These are the linearisation matrices of (2) around any point; ``df/du`` is also
        ``df/dv`` for ``v = u + mu``.
        """
        if "jacobian_exprs" not in self._cache:
            f = sp.Matrix(self.f_numeric())
            h = sp.Matrix(self.h_numeric())
            x = sp.Matrix(self.states)
            fx = f.jacobian(x)
            fu = f.jacobian(sp.Matrix(self.inputs)) if self.inputs else sp.zeros(self.n_states, 0)
            hx = h.jacobian(x)
            self._cache["jacobian_exprs"] = (fx, fu, hx)
        return self._cache["jacobian_exprs"]

    # numeric evaluation -------------------------------------------------------------------
    def _tape(self, key: str) -> Tape:
        if key not in self._cache:
            xu = (*self.states, *self.inputs)
            if key == "rhs":
                tape = compile_tape(self.f_numeric(), xu)
            elif key == "output":
                tape = compile_tape(self.h_numeric(), self.states)
            elif key in ("rhs_d", "rhs_k"):
                pm = self._param_map()
                whole: Sequence[Any] = (
                    self.f_disturbed or self.f if key == "rhs_d" else self.f_known
                )
                whole = [e.xreplace(pm) for e in whole]
                tape = compile_tape(whole, (*xu, *self.disturbances))
            else:  # "jacobians", row-major blocks df/dx, df/du, dh/dx
                fx, fu, hx = self.jacobian_exprs()
                tape = compile_tape([*fx, *fu, *hx], xu)
            self._cache[key] = tape
        return self._cache[key]

    def f_tape(self) -> Tape:
        """``f`` compiled over ``[x, v]`` with ``v = u + mu`` (2): what the simulator runs."""
        return self._tape("rhs")

    def f_disturbed_tape(self) -> Tape:
        """:attr:`f_disturbed` compiled over ``[x, v, d]``: the plant with its disturbance
        inputs, what the simulator runs when the plant has some (:attr:`disturbances`)."""
        return self._tape("rhs_d")

    @property
    def f_known(self) -> tuple[sp.Expr, ...]:
        """``f(x, v, d)`` with the parametric faults' deviations at 0: the equations of an
        estimator that reads the known disturbance inputs and signals (a parametric fault is
        never known to it)."""
        whole = self.f_disturbed or self.f
        k = self.n_disturbances - self.n_signals - len(self.parameter_faults)
        zero = {s: sp.Integer(0) for s in self.disturbances[k : k + len(self.parameter_faults)]}
        return tuple(e.xreplace(zero) for e in whole) if zero else tuple(whole)

    def f_known_tape(self) -> Tape:
        """:attr:`f_known` compiled over ``[x, v, d]`` (the deviations are read and unused)."""
        return self._tape("rhs_k")

    def h_tape(self) -> Tape:
        """``h`` compiled over ``[x]``."""
        return self._tape("output")

    def _vector(self, value: Any, size: int, what: str) -> np.ndarray:
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidValueError(
                f"{what} of plant {self.name!r} is {value!r}; expected numbers"
            ) from None
        if arr.shape != (size,):
            raise ShapeError(
                f"{what} of plant {self.name!r} has shape {arr.shape}; expected ({size},)"
            )
        return arr

    def rhs(self, x: Any, u: Any, mu: Any = None, d: Any = None) -> np.ndarray:
        """``f(x, u + mu)``, paper (2), or ``f(x, u + mu, d)`` (:attr:`f_disturbed`) if ``d`` is
        given; shape (n,).

        ``x`` has shape (n,), ``u`` and ``mu`` (default zero) shape (m,), ``d`` (q,).
        """
        xv = self._vector(x, self.n_states, "x")
        v = self._vector(u, self.n_inputs, "u")
        if mu is not None:
            v = v + self._vector(mu, self.n_inputs, "mu")
        if d is None:
            return self._tape("rhs")(np.concatenate([xv, v]))
        dv = self._vector(d, self.n_disturbances, "d")
        return self._tape("rhs_d")(np.concatenate([xv, v, dv]))

    def output(self, x: Any) -> np.ndarray:
        """``h(x)``, paper (2); ``x`` shape (n,), result shape (p,)."""
        xv = self._vector(x, self.n_states, "x")
        return self._tape("output")(xv)

    def jacobians(self, x0: Any, u0: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Numeric ``(df/dx (n, n), df/du (n, m), dh/dx (p, n))`` at ``(x0, u0)``.

        ``x0`` has shape (n,), ``u0`` shape (m,) (for a faulty plant pass ``u0 + mu0``).
        """
        xv = self._vector(x0, self.n_states, "x0")
        uv = self._vector(u0, self.n_inputs, "u0")
        n, m, p = self.n_states, self.n_inputs, self.n_outputs
        flat = self._tape("jacobians")(np.concatenate([xv, uv]))
        return (
            flat[: n * n].reshape(n, n),
            flat[n * n : n * n + n * m].reshape(n, m),
            flat[n * n + n * m :].reshape(p, n),
        )

    def in_bounds(self, x: Any) -> bool:
        """True if ``x`` (n,) lies within :attr:`bounds` (always True without bounds)."""
        xv = self._vector(x, self.n_states, "x")
        if self.bounds is None:
            return bool(np.all(np.isfinite(xv)))
        lo = np.array([b[0] for b in self.bounds])
        hi = np.array([b[1] for b in self.bounds])
        return bool(np.all((xv >= lo) & (xv <= hi)))


def not_a_plant(obj) -> str:
    """Why ``obj`` is not a :class:`NonlinearPlant`, and what to use instead (the message
    :func:`tsfault.sim.simulate.simulate` raises): a python-control nonlinear system has no
    equations the compiled loop can run (:mod:`tsfault.interop.nlsys`), a state-space system
    converts (:mod:`tsfault.interop.control`)."""
    kind = type(obj).__name__
    where = type(obj).__module__.split(".")[0]
    if where == "control" and kind in ("NonlinearIOSystem", "InterconnectedSystem"):
        return (
            f"plant is a control.{kind}, whose right-hand side is Python code the compiled loop "
            "cannot run: tsfault.interop.nlsys (ts_model_from_nlsys, simulate_nlsys, "
            "estimate_nlsys) simulates it with python-control and estimates from the log"
        )
    if kind == "StateSpace":
        return (
            f"plant is a {where} StateSpace: convert it with "
            "tsfault.interop.control.plant_from_statespace (and ts_model_from_statespace)"
        )
    return f"plant is {kind}; expected a tsfault NonlinearPlant"
