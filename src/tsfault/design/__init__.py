"""Gain design by LMIs (cvxpy + Clarabel), always re-checked in numpy.

* :mod:`tsfault.design.lmi` — blocks, the Clarabel call, numpy re-checks, the PBH test.
* :mod:`tsfault.design.observer_gains` — gains ``K_i`` for the error system (56) of strategy 2
  and the check of given gains.
"""

from tsfault.design.lmi import SOLVER, block_max_eigs, closed_loop_eigs, undetectable_modes
from tsfault.design.observer_gains import (
    DesignResult,
    GainCheck,
    check_gains,
    design_for_inverse,
    design_observer_gains,
)

__all__ = [
    "SOLVER",
    "DesignResult",
    "GainCheck",
    "block_max_eigs",
    "check_gains",
    "closed_loop_eigs",
    "design_for_inverse",
    "design_observer_gains",
    "undetectable_modes",
]
