"""Inverse systems: relative degree, decoupling matrix and the inverse maps.

* :mod:`tsfault.inverse.linear` — the T–S inverse (47)-(51) and ``Ā_i`` of (56).
* :mod:`tsfault.inverse.nonlinear` — the nonlinear inverse (37)-(40), Remark 4, and the
  rank test of Assumption 1 (strategy 1).
"""

from tsfault.inverse.linear import TSInverse, decoupling, relative_degree, ts_inverse
from tsfault.inverse.nonlinear import (
    NonlinearInverse,
    derivative_symbol,
    nonlinear_inverse,
    rank_CB,
    sample_region,
)

__all__ = [
    "NonlinearInverse",
    "TSInverse",
    "decoupling",
    "derivative_symbol",
    "nonlinear_inverse",
    "rank_CB",
    "relative_degree",
    "sample_region",
    "ts_inverse",
]
