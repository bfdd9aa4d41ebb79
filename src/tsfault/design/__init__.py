"""Gain design by LMIs (cvxpy + Clarabel), always re-checked in numpy.

* :mod:`tsfault.design.lmi` — blocks, the Clarabel call, numpy re-checks, the PBH test.
* :mod:`tsfault.design.observer_gains` — gains ``K_i`` for the error system (56) of strategy 2
  and the check of given gains.
* :mod:`tsfault.design.smo_gains` — Theorem 1 of strategy 1 (the sliding-mode observer):
  checked for given gains, designed where it can hold, and a relaxed, named alternative.
"""

from tsfault.design.lmi import SOLVER, block_max_eigs, closed_loop_eigs, undetectable_modes
from tsfault.design.observer_gains import (
    DesignResult,
    GainCheck,
    check_gains,
    design_for_inverse,
    design_observer_gains,
)
from tsfault.design.smo_gains import (
    RelaxedDesign,
    Theorem1Check,
    Theorem1Design,
    Theorem1Partition,
    Theorem1Rule,
    check_theorem1,
    design_relaxed,
    design_theorem1,
    theorem1_partition,
)

__all__ = [
    "SOLVER",
    "DesignResult",
    "GainCheck",
    "RelaxedDesign",
    "Theorem1Check",
    "Theorem1Design",
    "Theorem1Partition",
    "Theorem1Rule",
    "block_max_eigs",
    "check_gains",
    "check_theorem1",
    "closed_loop_eigs",
    "design_for_inverse",
    "design_observer_gains",
    "design_relaxed",
    "design_theorem1",
    "theorem1_partition",
    "undetectable_modes",
]
