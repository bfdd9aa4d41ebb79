"""python-control and scipy bridges (extra ``[control]`` for python-control).

- :func:`plant_from_statespace`: a continuous-time ``control.StateSpace`` or
  ``scipy.signal.StateSpace`` (no feed-through) as a :class:`~tsfault.model.plant.NonlinearPlant`
  ``x' = A x + B (u + μ)``, ``y = C x``, which every tsfault tool (simulate, T–S construction by
  :func:`tsfault.model.local.jacobian_linearisation`, design) accepts; and
  :func:`ts_model_from_statespace`, its exact one-rule T–S model.
- :func:`to_time_response`: a :class:`~tsfault.sim.result.SimulationResult` as a
  ``control.TimeResponseData`` (y, x̂, u, μ and μ̂ as named outputs), with python-control's
  convention of time on the LAST axis (tsfault's arrays are time-first).

A ``control.NonlinearIOSystem`` is not a plant here: its right-hand side is Python code, which
the compiled loop cannot run. :mod:`tsfault.interop.nlsys` builds its Jacobian T–S model by
numerical differences, simulates it with python-control and estimates from the log; or
describe the plant by its equations (a TOML configuration or
:class:`~tsfault.model.plant.NonlinearPlant`).
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from tsfault.errors import InvalidValueError, ShapeError
from tsfault.interop._optional import require
from tsfault.model.plant import NonlinearPlant
from tsfault.model.ts_model import TSModel
from tsfault.sim.columns import result_columns
from tsfault.sim.result import SimulationResult

__all__ = [
    "plant_from_statespace",
    "signal_names",
    "to_time_response",
    "ts_model_from_statespace",
]


def _matrix(sys, name: str) -> np.ndarray:
    try:
        value = np.atleast_2d(np.asarray(getattr(sys, name), dtype=float))
    except AttributeError:
        raise InvalidValueError(
            f"{type(sys).__name__} has no matrix {name}; expected a state-space system "
            "(control.StateSpace or scipy.signal.StateSpace)"
        ) from None
    if not np.all(np.isfinite(value)):
        raise InvalidValueError(f"state-space matrix {name} has non-finite entries")
    return value


def _is_discrete(sys) -> bool:
    dt = getattr(sys, "dt", None)
    if dt is None or dt is False:
        return False  # scipy: None is continuous
    return bool(dt) and not (isinstance(dt, float | int) and dt == 0)


def _statespace(sys) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C)`` of a continuous-time state-space system without feed-through."""
    if _is_discrete(sys):
        raise InvalidValueError(
            f"{type(sys).__name__} is discrete-time (dt = {sys.dt}); expected a continuous-time "
            "system (dt = 0 in python-control, None in scipy)"
        )
    A, B, C, D = (_matrix(sys, k) for k in ("A", "B", "C", "D"))
    n = A.shape[0]
    if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n:
        raise ShapeError(
            f"state-space shapes A {A.shape}, B {B.shape}, C {C.shape}; expected A (n, n), "
            "B (n, m), C (p, n)"
        )
    if D.size and np.any(D != 0):
        raise InvalidValueError(
            f"state-space D has shape {D.shape} and nonzero entries (max |D| = "
            f"{np.max(np.abs(D)):.3g}); tsfault plants have no feed-through (y = h(x)): "
            "expected D = 0"
        )
    return A, B, C


def _labels(sys, A, B, C, state_names, input_names, output_names):
    return (
        signal_names(state_names, getattr(sys, "state_labels", None), "x", A.shape[0]),
        signal_names(input_names, getattr(sys, "input_labels", None), "u", B.shape[1]),
        signal_names(output_names, getattr(sys, "output_labels", None), "y", C.shape[0]),
    )


def plant_from_statespace(
    sys,
    *,
    name: str = "statespace",
    state_names=None,
    input_names=None,
    output_names=None,
) -> NonlinearPlant:
    """The plant ``x' = A x + B (u + μ)``, ``y = C x`` of a continuous-time state-space system.

    ``sys``: a ``control.StateSpace`` (its state, input and output labels are used unless
    names are given) or a ``scipy.signal.StateSpace`` (names ``x1..``, ``u1..``, ``y1..``).
    The fault enters with the input (paper (2)). Raises
    :class:`~tsfault.errors.InvalidValueError` for a discrete-time system or a nonzero ``D``
    (tsfault plants have no feed-through), :class:`~tsfault.errors.ShapeError` for
    inconsistent matrix shapes.
    """
    A, B, C = _statespace(sys)
    (n, m), p = B.shape, C.shape[0]
    states, inputs, outputs = _labels(sys, A, B, C, state_names, input_names, output_names)
    xs = sp.symbols(states, real=True)
    us = sp.symbols(inputs, real=True)
    xs = (xs,) if isinstance(xs, sp.Symbol) else tuple(xs)
    us = (us,) if isinstance(us, sp.Symbol) else tuple(us)
    f = tuple(
        sum((sp.Float(A[i, j]) * xs[j] for j in range(n) if A[i, j]), sp.Integer(0))
        + sum((sp.Float(B[i, k]) * us[k] for k in range(m) if B[i, k]), sp.Integer(0))
        for i in range(n)
    )
    h = tuple(
        sum((sp.Float(C[i, j]) * xs[j] for j in range(n) if C[i, j]), sp.Integer(0))
        for i in range(p)
    )
    return NonlinearPlant(name, xs, us, f, h, output_names=tuple(outputs))


def ts_model_from_statespace(
    sys,
    *,
    name: str = "statespace",
    state_names=None,
    input_names=None,
    output_names=None,
) -> TSModel:
    """The one-rule T–S model ``x' = A x + B (u + μ)``, ``y = C x`` of the same system as
    :func:`plant_from_statespace` (same checks, same names): exact, premise ``"1"``
    (:meth:`~tsfault.model.ts_model.TSModel.linear`); the model a TOML file of the same
    linear plant gets (:func:`tsfault.model.linear_model.one_rule_model`)."""
    A, B, C = _statespace(sys)
    states, inputs, outputs = _labels(sys, A, B, C, state_names, input_names, output_names)
    return TSModel.linear(
        A,
        B,
        C,
        name=f"{name} (linear, one rule)",
        state_names=states,
        input_names=inputs,
        output_names=outputs,
    )


def signal_names(given, labels, prefix: str, count: int) -> tuple[str, ...]:
    """The names of ``count`` signals: ``given``, else python-control's ``labels`` when they
    are all identifiers (``"theta"``, not ``"x[0]"``), else ``prefix1 .. prefix<count>``;
    ShapeError when ``given`` has another length."""
    if given is not None:
        names = tuple(str(s) for s in given)
    elif labels is not None and all(str(s).isidentifier() for s in labels):
        names = tuple(str(s) for s in labels)
    else:
        names = tuple(f"{prefix}{i + 1}" for i in range(count))
    if len(names) != count:
        raise ShapeError(f"{len(names)} {prefix}-names {list(names)}; expected {count}")
    return names


def to_time_response(result: SimulationResult, *, title: str = ""):
    """``control.TimeResponseData`` of ``result``, with python-control's convention of time on
    the last axis: time ``t`` (n_t,); states ``x`` (n, n_t); as inputs, the input the plant
    receives, ``u + μ`` (m, n_t) (paper (2)), labelled ``v1..``; as outputs, every other signal
    of the run, each a named row: the measured outputs ``y`` first, then the state estimate
    ``x̂``, the controller's input ``u``, the fault ``μ`` and its estimate ``μ̂``, labelled as
    the columns of ``trajectory.csv`` (``q1, q2, xhat1.., tau1, tau2, mu_tau1.., muhat_tau1..``
    for the robot; ``resp.to_pandas()`` has them as columns). A run without a state estimate
    has no ``x̂`` rows. A diverged run is marked ``success = False`` with its message. Needs the
    extra ``tsfault[control]``."""
    control = require("control", "control", "to_time_response()")
    v = np.asarray(result.u) + np.nan_to_num(np.asarray(result.mu))
    names = result_columns(result)
    blocks = [("y", result.y), ("xhat", result.xhat), ("u", result.u), ("mu", result.mu),
              ("muhat", result.muhat)]  # fmt: skip
    rows, labels = [], []
    for key, values in blocks:
        values = np.asarray(values)
        if values.ndim == 2 and values.shape[1] == len(names[key]) and values.shape[1]:
            rows.append(values.T)
            labels.extend(names[key])
    return control.TimeResponseData(
        np.asarray(result.t).copy(),
        np.vstack(rows).copy(),
        states=np.asarray(result.x).T.copy(),
        inputs=v.T.copy(),
        output_labels=labels,
        state_labels=list(names["x"]),
        input_labels=[f"v{i + 1}" for i in range(v.shape[1])],
        title=title or None,
        success=not result.diverged,
        message=result.message or None,
        squeeze=False,
    )
