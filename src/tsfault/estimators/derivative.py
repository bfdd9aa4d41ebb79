"""Derivative estimators of the measured outputs: ``d[k, j] ≈ y_j^{(k)}``, ``k = 0 … order``.

:class:`FilterDerivative` is the paper's filter (45): per output a cascade of ``order``
first-order stages ``τ ẇ_k + w_k = w_{k-1}`` with ``w_0 = y``, read as ``y_e^{(k)} = ẇ_k``.
Further estimators (a robust exact differentiator, a high-gain observer) implement the same
:class:`~tsfault.estimators.base.DerivativeEstimator` interface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tsfault.estimators.base import DerivativeEstimator, Dims, Names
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


class FilteredDerivatives:
    """Mixin of the estimators whose fault reconstruction needs ``y^{(1..a)}``: the filter (45)
    of the estimator's ``tau``, of the order ``a`` its ``inverse`` needs."""

    @property
    def order(self) -> int:
        return self.inverse.order

    @property
    def derivative(self) -> FilterDerivative:
        return FilterDerivative(self.tau, self.order)
