"""T–S fuzzy models: membership functions, premises and the blended model, paper (3)–(13)."""

from tsfault.model.membership import (
    GAUSSIAN,
    SIGMOID,
    TRAPEZOID,
    FuzzyPartition,
    MembershipFunction,
    mf_value,
    rule_weights_into,
    triangular_partition,
)
from tsfault.model.premise import Premise, PremiseArrays
from tsfault.model.ts_model import TSModel

__all__ = [
    "GAUSSIAN",
    "SIGMOID",
    "TRAPEZOID",
    "FuzzyPartition",
    "MembershipFunction",
    "Premise",
    "PremiseArrays",
    "TSModel",
    "mf_value",
    "rule_weights_into",
    "triangular_partition",
]
