"""Example 1 of the paper (§5.1): the two-state plant (57) of Chang and Yeh (2006), strategy 1.

Plant (57), with the actuator fault entering as ``u + mu`` (2)::

    x1' = (-21.96 + 21.96 cos x1) sin x1 + (6.1 - 5.55 cos x1) x2 + (u + mu) / (1.54 - 0.54 cos x1)
    x2' = 3 x1 + 0.11 x2
    y   = 3 x1 + 2 x2

The noise ``omega_1``, ``omega_2`` of (57) is not part of ``f``: the simulator adds it.

Read carefully: the OCR prints ``+ 6.1 - 5.55 cos(x1) · x2``; the published ``A_1[0, 1] = 0.55``
and ``A_2[0, 1] = 5.9063 = 6.1 - 5.55 cos 88°`` show it is ``(6.1 - 5.55 cos x1) x2``.

Two rules, "x1 about 0" and "x1 about ±pi/2", on ``x1 in [-pi/2, pi/2]``. The membership
functions are not given; we use the premise variable ``|x1|`` on ``[0, pi/2]`` with a left
shoulder "about 0" falling from 0 to pi/2 and a right shoulder "about ±pi/2" rising from 0 to
pi/2 (identical to triangles at 0 and ±pi/2 with rule 2 the union of the two outer ones).

Every choice is recorded in docs/paper-notes.md.
"""

from __future__ import annotations

import math
import types
from collections.abc import Mapping

import numpy as np
import sympy as sp

from tsfault.errors import UnknownCaseError
from tsfault.examples._common import frozen
from tsfault.model.local import local_approximation
from tsfault.model.membership import FuzzyPartition, MembershipFunction
from tsfault.model.plant import NonlinearPlant
from tsfault.model.premise import Premise
from tsfault.model.ts_model import TSModel
from tsfault.sim.signals import FaultProfile, FaultTerm

__all__ = [
    "BETA",
    "ETA",
    "FAULTS",
    "NOISE_POWER",
    "OBSERVER_GAINS",
    "PDC_GAINS",
    "RHO",
    "SLIDING_F",
    "TAU",
    "T_FINAL",
    "X0",
    "XHAT0",
    "fault_profile",
    "plant",
    "premise",
    "substitutions",
    "ts_model_derived",
    "ts_model_published",
]


x1, x2, u = sp.symbols("x1 x2 u")

#: PDC state-feedback gains K_i of Chang and Yeh (2006), ``u = sum h_i K_i x_hat``; (L, m, n).
PDC_GAINS = frozen([[[-3.8753, -5.2832]], [[12.1769, -11.7884]]])
#: Observer gains K_1 = K_2 = (0.340, 0.0854)^T "by Theorem 1"; shape (L, n, p) = (2, 2, 1).
OBSERVER_GAINS = frozen([[[0.340], [0.0854]], [[0.340], [0.0854]]])
#: Sliding-surface matrices F_i of (35), ``s_i = F_i C_i e_i``; shape (L, 1, p) = (2, 1, 1).
SLIDING_F = frozen([[[3.31]], [[4.46]]])
#: Exponent beta of Delta_i in (24). Note: the reaching-time argument needs 0 < beta < 1.
BETA = 10.0
#: eta of (24), 0 < eta < 1.
ETA = 0.1
#: rho_i of (24) (the same for both rules).
RHO = 5.0
#: Time constant of the derivative filter (45).
TAU = 0.005
#: "Band-limited white noise with power 0.001" (Simulink block power; sample time not given).
NOISE_POWER = 0.001
#: Initial plant state [x1(0), x2(0)].
X0 = frozen([0.1, 0.5])
#: Initial observer state: NOT given by the paper; our choice (docs/paper-notes.md).
XHAT0 = frozen([0.0, 0.0])
#: Final time of the simulations [s].
T_FINAL = 10.0

#: Fault scenarios: name -> the actuator fault ``mu(t)``.
#: "constant": mu = 0 for 0 <= t < 3, 20 for 3 <= t <= 10.
#: "time-varying": mu = 0 for 0 <= t < 3, 20 sin(pi t) for 3 <= t <= 10 -- LITERALLY
#: ``20 sin(pi t)`` (time origin 0), as printed, not ``20 sin(pi (t - 3))``; since
#: ``sin(3 pi) = 0`` the fault is still continuous at t = 3.
FAULTS: Mapping[str, FaultProfile] = types.MappingProxyType(
    {
        "constant": FaultProfile(1, (FaultTerm("constant", 0, 20.0, t_on=3.0),), "constant"),
        "time-varying": FaultProfile(
            1, (FaultTerm("sine", 0, 20.0, t_on=3.0, t_ref=0.0, omega=math.pi),), "time-varying"
        ),
    }
)


#: Units of the declared names: the paper gives Example 1 none, so every quantity is
#: dimensionless ("–", printed as ``[–]``).
UNITS = {"x1": "–", "x2": "–", "u": "–", "y": "–"}


def fault_profile(name: str) -> FaultProfile:
    """The fault scenario ``name`` of :data:`FAULTS` as a simulator signal."""
    if name not in FAULTS:
        raise UnknownCaseError(
            f"Example 1 fault scenario {name!r} does not exist; expected one of {list(FAULTS)}"
        )
    return FAULTS[name]


def plant() -> NonlinearPlant:
    """Plant (57) without the noise terms; states (x1, x2), input u, output y = 3 x1 + 2 x2.

    The decimal constants are exact sympy Rationals (21.96 = 549/25, ...), so that symbolic
    manipulations (local approximation, inverse system) carry no binary rounding.
    """
    c1 = sp.cos(x1)
    d = sp.Rational  # exact decimals: rule 1 then gives A_1 = [[0, 0.55], [3, 0.11]] exactly
    f1 = (
        (-d("21.96") + d("21.96") * c1) * sp.sin(x1)
        + (d("6.1") - d("5.55") * c1) * x2
        + u / (d("1.54") - d("0.54") * c1)
    )
    f2 = 3 * x1 + d("0.11") * x2
    h = 3 * x1 + 2 * x2
    return NonlinearPlant(
        name="paper example 1 (57)",
        states=(x1, x2),
        inputs=(u,),
        f=(f1, f2),
        h=(h,),
        params={},
        bounds=((-math.pi / 2, math.pi / 2), (-math.inf, math.inf)),
        output_names=("y",),
    )


def premise() -> Premise:
    """Two rules on ``|x1| in [0, pi/2]``: rule 1 "x1 about 0", rule 2 "x1 about ±pi/2".

    Rule 1: left shoulder, 1 at ``|x1| = 0`` falling linearly to 0 at ``pi/2``; rule 2: right
    shoulder rising from 0 to 1 on the same interval. ``h_1 + h_2 = 1`` (8).
    """
    half_pi = math.pi / 2
    part = FuzzyPartition(
        "|x1|",
        0.0,
        half_pi,
        (
            MembershipFunction.left_shoulder(0.0, half_pi, label="about 0"),
            MembershipFunction.right_shoulder(0.0, half_pi, label="about ±pi/2"),
        ),
    )
    return Premise(("Abs(x1)",), (part,), np.array([[0], [1]], dtype=np.int64))


def substitutions() -> tuple[dict[sp.Expr, sp.Expr], dict[sp.Expr, sp.Expr]]:
    """The paper's local approximations (§5.1), one dict per rule.

    Rule 1 (x1 -> 0): ``sin x1 -> x1``, ``cos x1 -> 1``. Rule 2 (x1 -> ±pi/2):
    ``sin x1 -> (2/pi) x1``, ``cos x1 -> cos(88°)``.
    """
    return (
        {sp.sin(x1): x1, sp.cos(x1): sp.Integer(1)},
        {sp.sin(x1): 2 / sp.pi * x1, sp.cos(x1): sp.cos(88 * sp.pi / 180)},
    )


def ts_model_published() -> TSModel:
    """The paper's two-rule model as printed: A_i (2, 2, 2), B_i (2, 2, 1), C (2, 1, 2).

    ``A_2[0, 0] = -13.98 = -21.96 (2/pi)`` drops the ``21.96 cos(x1) sin(x1)`` term (with the
    paper's own substitutions it is -13.49, see :func:`ts_model_derived`); ``B_2 = 0.65`` is
    ``1 / (1.54 - 0.54 cos 88°) = 0.6574`` rounded.
    """
    a = np.array([[[0.0, 0.55], [3.0, 0.11]], [[-13.98, 5.9063], [3.0, 0.11]]])
    b = np.array([[[1.0], [0.0]], [[0.65], [0.0]]])
    c = np.array([[[3.0, 2.0]], [[3.0, 2.0]]])
    return TSModel(
        a,
        b,
        c,
        premise(),
        name="paper example 1 (published)",
        state_names=("x1", "x2"),
        input_names=("u",),
        output_names=("y",),
    )


def ts_model_derived() -> TSModel:
    """The two-rule model by :func:`~tsfault.model.local.local_approximation` of (57).

    Uses :func:`substitutions`. Gives ``A_1``, ``B_1`` as published and
    ``A_2 = [[-13.4921, 5.9063], [3, 0.11]]``, ``B_2 = [0.6574, 0]^T``.
    """
    return local_approximation(
        plant(), premise(), substitutions(), name="paper example 1 (local approximation)"
    )
