"""Derivative estimators of the measured outputs: ``d[k, j] ≈ y_j^{(k)}``, ``k = 0 … order``.

:class:`FilterDerivative` is the paper's filter (45): per output a cascade of ``order``
first-order stages ``τ ẇ_k + w_k = w_{k-1}`` with ``w_0 = y``, read as ``y_e^{(k)} = ẇ_k``.
Further estimators (a robust exact differentiator, a high-gain observer) implement the same
:class:`~tsfault.estimators.base.DerivativeEstimator` interface.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from tsfault.errors import InvalidValueError
from tsfault.estimators.base import DerivativeEstimator, Dims, Names, Param
from tsfault.model.codegen import CodeWriter


@dataclass(frozen=True)
class FilterDerivative(DerivativeEstimator):
    """Filter (45) of time constant ``tau`` and ``order`` stages per output.

    States ``xd[j · order + k]`` = ``w_{k+1}`` of output ``j``; ``d[k + 1, j] = (d[k, j] −
    w_{k+1}) / τ`` is both the estimate of ``y_j^{(k+1)}`` and ``ẇ_{k+1}``.
    """

    tau: float
    order: int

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

    def emit(self, w: CodeWriter, dims: Dims) -> None:
        tau = w.at(w.param("filt_tau", [self.tau]), 0)
        o = self.order
        d, xd, dxd = Names.d, Names.ds_states, Names.dds
        w.comment("derivative filter (45): tau w_k' + w_k = w_{k-1}, w_0 = y, y_e^(k) = w_k'")
        for j in range(dims.p):
            for k in range(o):
                w.line(f"{w.at(d, k + 1, j)} = ({w.at(d, k, j)} - {w.at(xd, j * o + k)}) / {tau}")
                w.line(f"{w.at(dxd, j * o + k)} = {w.at(d, k + 1, j)}")


#: The derivative estimators an inverse-based estimator can use, by the name of its
#: ``derivative`` field / TOML key: ``kind -> factory(tau, order, params)``.
DERIVATIVES: dict[str, Callable[[float, int, Mapping[str, float]], DerivativeEstimator]] = {
    "filter": lambda tau, order, params: FilterDerivative(tau, order),
}
#: TOML keys of the derivative estimators (``derivative`` and each kind's parameters).
DERIVATIVE_PARAMS = MappingProxyType(
    {"derivative": Param("choice", "filter", choices=tuple(DERIVATIVES))}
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


class FilteredDerivatives:
    """Mixin of the estimators whose fault reconstruction needs ``y^{(1..a)}``: the derivative
    estimator ``derivative_kind`` (default the filter (45) of the estimator's ``tau``), of the
    order ``a`` its ``inverse`` needs, with ``derivative_params``."""

    def check_derivative(self) -> None:
        if self.derivative_kind not in DERIVATIVES:
            raise InvalidValueError(
                f"derivative = {self.derivative_kind!r}; expected one of {sorted(DERIVATIVES)}"
            )

    @property
    def order(self) -> int:
        return self.inverse.order

    @property
    def derivative(self) -> DerivativeEstimator:
        factory = DERIVATIVES[self.derivative_kind]
        return factory(self.tau, self.order, dict(self.derivative_params))
