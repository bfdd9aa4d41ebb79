"""Derivative estimators of the measured outputs: ``d[k, j] ≈ y_j^{(k)}``, ``k = 0 … order``.

:class:`FilterDerivative` is the paper's filter (45): per output a cascade of ``order``
first-order stages ``τ ẇ_k + w_k = w_{k-1}`` with ``w_0 = y``, read as ``y_e^{(k)} = ẇ_k``.
:class:`~tsfault.estimators.levant.LevantDerivative` (``derivative = "levant"``) is Levant's
robust exact differentiator, :class:`~tsfault.estimators.hgo.HighGainDerivative`
(``derivative = "hgo"``) a high-gain observer; all three implement
:class:`~tsfault.estimators.base.DerivativeEstimator`. Their explicit-step limits are checked by
:func:`check_derivative_step` (docs/methods/derivatives.md).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cached_property
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from tsfault.errors import InvalidValueError
from tsfault.estimators.base import (
    DerivativeEstimator,
    Dims,
    Names,
    Param,
    StepCheck,
    StepWarning,
    enforce_step_check,
)
from tsfault.estimators.hgo import STABILITY_LIMIT, HighGainDerivative
from tsfault.estimators.levant import DEFAULT_L as LEVANT_DEFAULT_L
from tsfault.estimators.levant import LevantDerivative
from tsfault.model.codegen import CodeWriter


@dataclass(frozen=True)
class FilterDerivative(DerivativeEstimator):
    """Filter (45) of time constant ``tau`` and ``order`` stages per output.

    States ``xd[j · order + k]`` = ``w_{k+1}`` of output ``j``; ``d[k + 1, j] = (d[k, j] −
    w_{k+1}) / τ`` is both the estimate of ``y_j^{(k+1)}`` and ``ẇ_{k+1}``.
    """

    tau: float
    order: int
    kind = "filter"

    def n_states(self, p: int) -> int:
        return p * self.order

    def state_name(self, k: int, p: int) -> str:
        return f"derivative filter stage {k % self.order + 1} of output {k // self.order + 1}"

    def initial_state(self, y0: np.ndarray) -> np.ndarray:
        """At rest on the first output: ``w_1 = y(0)``, higher stages 0."""
        y0 = np.asarray(y0, dtype=float)
        w0 = np.zeros(y0.shape[0] * self.order)
        w0[:: self.order] = y0
        return w0

    def lag(self) -> float:
        """``order · τ``: the cascade's lag."""
        return self.tau * self.order

    def check_step(self, dt: float, method: str) -> StepCheck:
        """``(refusal, None)``: the stages' poles at ``−1/τ`` are unstable under explicit
        ``method`` for ``dt ≥ 2τ`` (Euler) / ``2.785τ`` (RK4)."""
        if method in STABILITY_LIMIT and dt >= STABILITY_LIMIT[method] * self.tau:
            return (
                f"derivative = 'filter' with tau = {self.tau:g} s and dt = {dt:g} s ({method}): "
                f"the filter (45) is unstable under explicit {method} for dt >= "
                f"{STABILITY_LIMIT[method]:.4g} tau; raise tau or lower dt",
                None,
            )
        return None, None

    def emit(self, w: CodeWriter, dims: Dims) -> None:
        tau = w.at(w.param("filt_tau", [self.tau]), 0)
        o = self.order
        d, xd, dxd = Names.d, Names.ds_states, Names.dds
        w.comment("derivative filter (45): tau w_k' + w_k = w_{k-1}, w_0 = y, y_e^(k) = w_k'")
        for j in range(dims.p):
            for k in range(o):
                w.line(f"{w.at(d, k + 1, j)} = ({w.at(d, k, j)} - {w.at(xd, j * o + k)}) / {tau}")
                w.line(f"{w.at(dxd, j * o + k)} = {w.at(d, k + 1, j)}")


#: Parameters (TOML keys) of each derivative kind besides ``derivative``.
KIND_PARAMS = {"filter": (), "levant": ("levant_L",), "hgo": ("hgo_eps",)}


def _own(kind: str, params: Mapping[str, float]) -> Mapping[str, float]:
    """``params``, refusing the keys of another derivative kind."""
    alien = sorted(set(params) - set(KIND_PARAMS[kind]))
    if alien:
        owners = {k: o for o, keys in KIND_PARAMS.items() for k in keys}
        said = ", ".join(f"{k} (derivative = {owners[k]!r})" if k in owners else k for k in alien)
        raise InvalidValueError(
            f"derivative = {kind!r} takes {list(KIND_PARAMS[kind]) or 'no parameters'}; got {said}"
        )
    return params


def _filter(tau: float, order: int, params: Mapping[str, float]) -> DerivativeEstimator:
    _own("filter", params)
    return FilterDerivative(tau, order)


def _levant(tau: float, order: int, params: Mapping[str, float]) -> DerivativeEstimator:
    L = _own("levant", params).get("levant_L", LEVANT_DEFAULT_L)
    return LevantDerivative(L, order, tau)


def _hgo(tau: float, order: int, params: Mapping[str, float]) -> DerivativeEstimator:
    return HighGainDerivative(_own("hgo", params).get("hgo_eps", tau), order)


#: The derivative estimators an inverse-based estimator can use, by the name of its
#: ``derivative`` field / TOML key: ``kind -> factory(tau, order, params)``.
DERIVATIVES: dict[str, Callable[[float, int, Mapping[str, float]], DerivativeEstimator]] = {
    "filter": _filter,
    "levant": _levant,
    "hgo": _hgo,
}
#: TOML keys of the derivative estimators (``derivative`` and each kind's parameters).
DERIVATIVE_PARAMS = MappingProxyType(
    {
        "derivative": Param(
            "choice",
            "filter",
            choices=tuple(DERIVATIVES),
            help="output-derivative estimator: filter (45), levant or hgo",
        ),
        "levant_L": Param(
            "number",
            positive=True,
            help=f"Levant: bound L of |y^(r+1)|; default {LEVANT_DEFAULT_L:g}",
        ),
        "hgo_eps": Param(
            "number", positive=True, help="high-gain observer epsilon, s; default tau"
        ),
    }
)


def derivative_fields(params: dict[str, Any]) -> dict[str, Any]:
    """Move the derivative-estimator keys of configuration ``params`` into the estimator
    fields ``derivative_kind`` and ``derivative_params`` (in place; returns ``params``)."""
    kind = params.pop("derivative", "filter")
    extra = tuple(sorted((k, float(params.pop(k))) for k in list(params) if k in
                         DERIVATIVE_PARAMS and k != "derivative"))  # fmt: skip
    params["derivative_kind"] = kind
    params["derivative_params"] = extra
    return params


class DerivativeStepWarning(StepWarning):
    """A derivative estimator is integrated with a step that degrades it (not unstable)."""


def check_derivative_step(derivative: DerivativeEstimator | None, dt: float, method: str) -> None:
    """Refuse (InvalidValueError) a fixed step ``dt`` of ``method`` at which ``derivative``'s
    explicit integration is unstable; warn (:class:`DerivativeStepWarning`) where it is stable
    but degraded (its :meth:`~DerivativeEstimator.check_step`)."""
    if derivative is not None:
        enforce_step_check(derivative.check_step(float(dt), method), DerivativeStepWarning)


class FilteredDerivatives:
    """Mixin of the estimators whose fault reconstruction needs ``y^{(1..a)}``: the derivative
    estimator ``derivative_kind`` (default the filter (45) of the estimator's ``tau``), of the
    order ``a`` its ``inverse`` needs, with ``derivative_params``."""

    if TYPE_CHECKING:  # what the estimators that use the mixin declare (their fields)
        derivative_kind: str
        derivative_params: tuple[tuple[str, float], ...]
        tau: float
        inverse: Any

    def check_derivative(self) -> None:
        """Refuse an unknown kind, a parameter of another kind or a bad value (by building the
        derivative estimator); ``derivative_params`` is stored as sorted ``(key, float)``
        pairs (a dict is accepted)."""
        if self.derivative_kind not in DERIVATIVES:
            raise InvalidValueError(
                f"derivative = {self.derivative_kind!r}; expected one of {sorted(DERIVATIVES)}"
            )
        raw: Any = self.derivative_params  # a dict is accepted too
        try:
            given = dict(raw.items() if isinstance(raw, Mapping) else raw)
            pairs = tuple(sorted((str(k), float(v)) for k, v in given.items()))
        except (TypeError, ValueError):
            raise InvalidValueError(
                f"derivative_params = {raw!r}; expected (key, number) pairs, e.g. "
                "(('levant_L', 1000.0),)"
            ) from None
        object.__setattr__(self, "derivative_params", pairs)
        # build it once to check keys and values (order 1: the inverse is not known yet)
        DERIVATIVES[self.derivative_kind](self.tau, 1, dict(pairs))

    def check_step(self, dt: float, method: str) -> StepCheck:
        """The ``check_step`` of this estimator's derivative estimator."""
        return self.derivative.check_step(float(dt), method)

    @property
    def order(self) -> int:
        return self.inverse.order

    @cached_property
    def derivative(self) -> DerivativeEstimator:
        """Built on first use, then kept (the estimator is immutable)."""
        factory = DERIVATIVES[self.derivative_kind]
        return factory(self.tau, self.order, dict(self.derivative_params))
