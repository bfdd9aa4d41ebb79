"""Example 2 of the paper (§5.2, Appendix): the two-link planar robot (58), strategy 2.

Robot (58), ``M(q) q'' + C(q, q') q' + G(q) = tau`` with Table 1 (``m1 = m2 = 1`` kg,
``l1 = l2 = 1`` m, ``g = 9.8`` m/s²), angles measured from the upright::

    M(q)     = [[(m1 + m2) l1²,           m2 l1 l2 cos(q1 - q2)],
                [m2 l1 l2 cos(q1 - q2),   m2 l2²              ]]     (s1 s2 + c1 c2 = cos(q1 - q2))
    C(q, q') = m2 l1 l2 sin(q2 - q1) [[0, q2'], [-q1', 0]]          (c1 s2 - s1 c2 = sin(q2 - q1))
    G(q)     = [-(m1 + m2) l1 g sin q1, -m2 l2 g sin q2]

States ``x = (q1, q2, q1', q2')`` (symbols ``x1 .. x4``), inputs ``(tau1, tau2)`` with the
actuator fault entering as ``tau + mu`` (2), outputs ``y = (q1, q2)``.

The Appendix is damaged in the OCR; :func:`ts_model_published` keeps the printed numbers where
readable and lists every reconstruction in :data:`RECONSTRUCTIONS`. :func:`ts_model_derived`
builds the nine-rule model from the robot's equations (Jacobian linearisation at the rule
centres). The published ``A_i`` are NOT Jacobians at the rule centres (see
:data:`PUBLISHED_VS_DERIVED` and docs/paper-notes.md).
"""

from __future__ import annotations

import math
import types
from collections.abc import Mapping

import numpy as np
import sympy as sp

from tsfault.control.backstepping import backstepping_tracking_law
from tsfault.errors import InvalidValueError, UnknownCaseError
from tsfault.examples._common import frozen
from tsfault.model.local import LinearisationInfo, jacobian_linearisation
from tsfault.model.membership import triangular_partition
from tsfault.model.plant import NonlinearPlant
from tsfault.model.premise import Premise
from tsfault.model.ts_model import TSModel
from tsfault.sim.signals import FaultProfile, FaultTerm

__all__ = [
    "BACKSTEPPING_GAINS",
    "FAULTS",
    "NOISE_POWER",
    "PAPER_OBSERVER_GAINS",
    "PARAMS",
    "PUBLISHED_VS_DERIVED",
    "RECONSTRUCTIONS",
    "REFERENCE",
    "RULE_CENTRES",
    "T_FINAL",
    "X0",
    "XHAT0",
    "T",
    "backstepping_controller",
    "derived_linearisation",
    "fault_profile",
    "mechanics",
    "plant",
    "premise",
    "published_a",
    "ts_model_derived",
    "ts_model_published",
]


x1, x2, x3, x4 = sp.symbols("x1 x2 x3 x4")
tau1, tau2 = sp.symbols("tau1 tau2")
m1, m2, l1, l2, g = sp.symbols("m1 m2 l1 l2 g")
#: Time symbol of :data:`REFERENCE` and of :func:`backstepping_controller`.
T = sp.Symbol("t")

#: Table 1 and g.
PARAMS: Mapping[str, float] = types.MappingProxyType(
    {"m1": 1.0, "m2": 1.0, "l1": 1.0, "l2": 1.0, "g": 9.8}
)
#: Initial plant state x(0) = [1, 1, 0, 0].
X0 = frozen([1.0, 1.0, 0.0, 0.0])
#: Initial observer state x_hat(0) = [0, 0, 0, 0].
XHAT0 = frozen([0.0, 0.0, 0.0, 0.0])
#: "Band-limited white noise with power 0.001".
NOISE_POWER = 0.001
#: Final time [s].
T_FINAL = 10.0
#: Desired outputs y_d(t) = (sin(0.5 t), sin(0.5 t)).
REFERENCE = (sp.sin(T / 2), sp.sin(T / 2))

#: Rule centres (q1, q2) in rule order (first premise slowest), shape (9, 2).
_C = (-math.pi / 2, 0.0, math.pi / 2)
RULE_CENTRES = frozen([[a, b] for a in _C for b in _C])

#: Fault scenarios: name -> the actuator faults ``mu(t)``.
#: "paper": mu1 = 50 sin(2 (t - 3)), mu2 = 50 (1 - exp(-4 (t - 3))), both for t >= 3, zero before.
FAULTS: Mapping[str, FaultProfile] = types.MappingProxyType(
    {
        "paper": FaultProfile(
            2,
            (
                FaultTerm("sine", 0, 50.0, t_on=3.0, t_ref=3.0, omega=2.0),
                FaultTerm("exp_rise", 1, 50.0, t_on=3.0, t_ref=3.0, rate=4.0),
            ),
            "paper",
        ),
    }
)


#: Units of the declared names (SI; the joint torques in N·m), as in
#: ``examples/paper_example2_s2.toml``: metrics.json, the summaries and the figures carry them.
UNITS = {
    "x1": "rad", "x2": "rad", "x3": "rad/s", "x4": "rad/s",
    "tau1": "N·m", "tau2": "N·m", "q1": "rad", "q2": "rad",
}  # fmt: skip


def fault_profile(name: str) -> FaultProfile:
    """The fault scenario ``name`` of :data:`FAULTS` as a simulator signal."""
    if name not in FAULTS:
        raise UnknownCaseError(
            f"Example 2 fault scenario {name!r} does not exist; expected one of {list(FAULTS)}"
        )
    return FAULTS[name]


# --------------------------------------------------------------------------------------------
# The robot
# --------------------------------------------------------------------------------------------


def _mechanics_symbolic() -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """M(q), C(q, q'), G(q) of (58) with symbolic m1, m2, l1, l2, g."""
    c12 = sp.cos(x1 - x2)  # = s1 s2 + c1 c2
    s21 = sp.sin(x2 - x1)  # = c1 s2 - s1 c2
    mass = sp.Matrix([[(m1 + m2) * l1**2, m2 * l1 * l2 * c12], [m2 * l1 * l2 * c12, m2 * l2**2]])
    cor = m2 * l1 * l2 * s21 * sp.Matrix([[0, x4], [-x3, 0]])
    grav = sp.Matrix([-(m1 + m2) * l1 * g * sp.sin(x1), -m2 * l2 * g * sp.sin(x2)])
    return mass, cor, grav


def mechanics() -> tuple[
    sp.Matrix, sp.Matrix, sp.Matrix, tuple[sp.Symbol, sp.Symbol], tuple[sp.Symbol, sp.Symbol]
]:
    """``(M (2, 2), C (2, 2), G (2, 1), q, qd)`` of (58) with Table 1 substituted.

    ``q = (x1, x2)`` and ``qd = (x3, x4)`` are the plant's state symbols, so expressions built
    from these (e.g. the backstepping torque) are directly in the plant's states.
    """
    values = {s: sp.Float(PARAMS[s.name]) for s in (m1, m2, l1, l2, g)}
    mass, cor, grav = (mat.xreplace(values) for mat in _mechanics_symbolic())
    return mass, cor, grav, (x1, x2), (x3, x4)


def plant() -> NonlinearPlant:
    """Robot (58) as ``x' = [q'; M(q)^{-1} (tau - C(q, q') q' - G(q))]``, ``y = (q1, q2)``.

    ``M^{-1}`` is the explicit 2x2 inverse ``[[M22, -M12], [-M21, M11]] / det M``; with Table 1
    ``det M = 2 - cos²(q1 - q2) >= 1``, so the plant is defined everywhere.
    """
    mass, cor, grav = _mechanics_symbolic()
    det = mass[0, 0] * mass[1, 1] - mass[0, 1] * mass[1, 0]
    inv = sp.Matrix([[mass[1, 1], -mass[0, 1]], [-mass[1, 0], mass[0, 0]]]) / det
    qdot = sp.Matrix([x3, x4])
    acc = inv * (sp.Matrix([tau1, tau2]) - cor * qdot - grav)
    big = math.inf
    return NonlinearPlant(
        name="paper example 2 two-link robot (58)",
        states=(x1, x2, x3, x4),
        inputs=(tau1, tau2),
        f=(x3, x4, acc[0], acc[1]),
        h=(x1, x2),
        params=dict(PARAMS),
        bounds=((-math.pi, math.pi), (-math.pi, math.pi), (-big, big), (-big, big)),
        output_names=("q1", "q2"),
    )


def premise() -> Premise:
    """Nine rules: x1 and x2 each "about -pi/2", "about 0", "about pi/2" (triangles, shoulders).

    Rule order: rule 1 = (-pi/2, -pi/2), rule 2 = (-pi/2, 0), ..., rule 9 = (pi/2, pi/2)
    (x1 varies slowest), as in §5.2.
    """
    parts = tuple(triangular_partition(v, _C) for v in ("x1", "x2"))
    return Premise.grid(("x1", "x2"), parts)


#: Backstepping gains (k1, k2) of the Example 2 cases: the smallest of {5, 10, 20} that keeps
#: both joints in the premise range [-pi/2, pi/2] under the paper's faults (docs/paper-notes.md).
BACKSTEPPING_GAINS = (10.0, 10.0)


def backstepping_controller(
    *, k1: float = BACKSTEPPING_GAINS[0], k2: float = BACKSTEPPING_GAINS[1]
) -> tuple[sp.Expr, sp.Expr]:
    """Backstepping torque tracking :data:`REFERENCE`, in the symbols x1..x4 and :data:`T`.

    The paper cites Xu et al. (2011b) for k1, k2 without values; :data:`BACKSTEPPING_GAINS`
    is our choice.
    """
    mass, cor, grav, q, qd = mechanics()
    tau = backstepping_tracking_law(mass, cor, grav, q, qd, reference=REFERENCE, t=T, k1=k1, k2=k2)
    return tau[0], tau[1]


# --------------------------------------------------------------------------------------------
# T–S models
# --------------------------------------------------------------------------------------------


def derived_linearisation() -> tuple[TSModel, LinearisationInfo]:
    """``(TSModel, LinearisationInfo)``: Jacobian linearisation at the 9 rule centres.

    Operating points ``(q1_i, q2_i, 0, 0)``, ``tau = 0``. ``A_i = df/dx``,
    ``B_i = [0; M(q_i)^{-1}]``, ``C_i = [I 0]``. The affine remainders
    ``f(x_i, 0) - A_i x_i`` (gravity at the off-equilibrium centres) are dropped and reported
    in the info.
    """
    points = np.zeros((9, 4))
    points[:, :2] = RULE_CENTRES
    return jacobian_linearisation(
        plant(), premise(), points, name="paper example 2 (Jacobian linearisation)"
    )


def ts_model_derived() -> TSModel:
    """The nine-rule model built from the robot (see :func:`derived_linearisation`)."""
    model, _info = derived_linearisation()
    return model


_KIN = ([0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0])

#: The Appendix's A_i rows 3 and 4 as printed, with the A_9 third row missing (None).
_A_PRINTED: tuple[tuple[list[float] | None, list[float]], ...] = (
    ([5.927, -0.315, -0.001, -8.4e-6], [-6.859, 3.155, 0.002, 6.2e-6]),
    ([3.0482, 0.1791, -0.0011, -0.0002], [3.5436, 2.5611, 0.0313, 1.14e-5]),
    ([6.2728, 0.4339, 0.0030, -0.0001], [9.1041, -1.0574, 0.0158, -3.2e-5]),
    ([6.5435, 1.2427, 0.0017, 0.0002], [-3.1873, 5.1911, -0.0306, -1.8e-5]),
    ([11.1336, -1.18145, 0.0, 0.0], [-9.0918, 9.1638, 0.0, 0.0]),
    ([6.1702, 1.6870, 0.0, 0.0002], [-2.3559, 4.5298, 0.0314, 1.1e-5]),
    ([6.1206, 0.6205, -0.0041, 0.0001], [8.8794, -1.0119, -0.0193, 4.4e-5]),
    ([3.6421, 0.0721, 0.0018, 0.0002], [2.4290, 2.9832, -0.0305, -1.9e-5]),
    (None, [-7.4649, 3.2693, 0.0024, 9.2e-6]),
)

_B_EQUAL = [[0.0, 0.0], [0.0, 0.0], [1.0, -1.0], [-1.0, 2.0]]  # q1 = q2: cos = 1
_B_OPPOSITE = [[0.0, 0.0], [0.0, 0.0], [1.0, 1.0], [1.0, 2.0]]  # |q1 - q2| = pi: cos = -1
_B_QUARTER = [[0.0, 0.0], [0.0, 0.0], [0.5, 0.0], [0.0, 1.0]]  # |q1 - q2| = pi/2: cos = 0

#: What was garbled in the Appendix and what :func:`ts_model_published` does about it.
RECONSTRUCTIONS: Mapping[str, str] = types.MappingProxyType(
    {
        "A_i rows 1-2": (
            "Rows 1-2 of every A_i are the kinematics [0 0 1 0; 0 0 0 1] (x1' = x3, x2' = x4); "
            "printed for A_1..A_8, absent for A_9 (whose block is missing), used for all."
        ),
        "A_5": (
            "Printed with 6 rows: rows 1-4 are A_5; row 5 (-9.0918 9.1638 0.0000 0.0002) "
            "repeats row 4 with a stray last entry and row 6 (-2.3559 4.5298 0.0314 1.1e-5) "
            "is A_6's row 4, printed again in A_6's own block. We keep rows 1-4 and drop the "
            "two spilled rows (A_6 loses nothing)."
        ),
        "A_5[2, 1]": ("Printed -1.18145 (six digits, unlike every other entry); kept as printed."),
        "A_6[2, 2]": "Printed '-0.000'; taken as 0.",
        "A_8": (
            "Printed with 5 rows: rows 1-4 are A_8; row 5 (-7.4649 3.2693 0.0024 9.2e-6) is "
            "moved to A_9 (see 'A_9 row 4')."
        ),
        "A_9 row 4": (
            "The A_9 block is missing; the fifth row printed under A_8 "
            "(-7.4649 3.2693 0.0024 9.2e-6) is A_9's row 4: it has the pattern of A_1's row 4 "
            "(-6.859 3.155 0.002 6.2e-6), and rule 9 (pi/2, pi/2) is the mirror image of rule 1 "
            "(-pi/2, -pi/2) under the plant's odd symmetry f(-x, -u) = -f(x, u)."
        ),
        "A_9 row 3": (
            "Lost. Default (a9_row3='symmetry'): A_1's row 3 (5.927 -0.315 -0.001 -8.4e-6), by "
            "the odd symmetry rule 9 <-> rule 1, which the readable pairs (1,9), (2,8), (3,7), "
            "(4,6) follow approximately. Alternative (a9_row3='derived'): the Jacobian of the "
            "robot at (pi/2, pi/2, 0, 0), which is [0 0 0 0]; it is not used by default "
            "because the published A_i are not Jacobians (A_5 differs from the Jacobian at the "
            "origin) and a zero row would model q1'' = 0 where the plant has q1'' = 9.8."
        ),
        "B_1, B_3, B_5, B_7, B_9": (
            "Readable; equal to [0; M(q_i)^-1] at the rule centres (kept as printed)."
        ),
        "B_2": (
            "Printed with 5 rows [0 0; 0 0; 0 0; 0 1; 1 2]; the 0.5 is lost. Reconstructed as "
            "[0; M(q_2)^-1] = [0 0; 0 0; 0.5 0; 0 1] at (q1, q2) = (-pi/2, 0), "
            "where cos(q1 - q2) = 0."
        ),
        "B_4": (
            "Printed with 5 rows [0 0; 0 0; 0 0; 0 1; 0 1]; reconstructed as "
            "[0 0; 0 0; 0.5 0; 0 1] = [0; M(q_4)^-1] at (0, -pi/2)."
        ),
        "B_6": (
            "Printed with 5 rows [0 0; 0 0; 0 0; 0 1; 0 1]; reconstructed as "
            "[0 0; 0 0; 0.5 0; 0 1] = [0; M(q_6)^-1] at (0, pi/2)."
        ),
        "B_8": (
            "Printed with 5 rows [0 0; 0 0; 0 0; 0 1; 0 1]; reconstructed as "
            "[0 0; 0 0; 0.5 0; 0 1] = [0; M(q_8)^-1] at (pi/2, 0). Rule 8 in §5.2 is printed "
            "with 'B_2 u(t)'; a typo for B_8 (numerically the same matrix)."
        ),
        "C_i": (
            "Printed [1 0 0; 0 1 0 0] (first row lost an entry); reconstructed as "
            "[1 0 0 0; 0 1 0 0], the outputs y = (q1, q2) of §5.2, for all rules."
        ),
    }
)


def ts_model_published(*, a9_row3: str = "symmetry") -> TSModel:
    """The Appendix's nine-rule model, reconstructed (see :data:`RECONSTRUCTIONS`).

    Shapes: A (9, 4, 4), B (9, 4, 2), C (9, 2, 4). ``a9_row3`` selects the reconstruction of
    the lost third row of ``A_9``: ``"symmetry"`` (default, A_1's row 3) or ``"derived"``
    (the Jacobian of the robot at rule 9's centre).
    """
    a = published_a(a9_row3=a9_row3)
    b = np.array(
        [
            _B_EQUAL,
            _B_QUARTER,
            _B_OPPOSITE,
            _B_QUARTER,
            _B_EQUAL,
            _B_QUARTER,
            _B_OPPOSITE,
            _B_QUARTER,
            _B_EQUAL,
        ]
    )
    c = np.tile(np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]), (9, 1, 1))
    return TSModel(
        a,
        b,
        c,
        premise(),
        name=f"paper example 2 (published, A_9 row 3: {a9_row3})",
        state_names=("x1", "x2", "x3", "x4"),
        input_names=("tau1", "tau2"),
        output_names=("q1", "q2"),
    )


def published_a(*, a9_row3: str = "symmetry") -> np.ndarray:
    """The Appendix's ``A_i`` as a new array (9, 4, 4); see :func:`ts_model_published`."""
    if a9_row3 == "symmetry":
        row3 = list(_A_PRINTED[0][0])  # type: ignore[arg-type]
    elif a9_row3 == "derived":
        centre = np.array([math.pi / 2, math.pi / 2, 0.0, 0.0])
        jac, _, _ = plant().jacobians(centre, np.zeros(2))
        row3 = [float(v) for v in jac[2]]
    else:
        raise InvalidValueError(
            f"a9_row3 is {a9_row3!r}; expected 'symmetry' (A_1's row 3) or 'derived' (Jacobian)"
        )
    out = np.zeros((9, 4, 4))
    for i, (r3, r4) in enumerate(_A_PRINTED):
        out[i, 0], out[i, 1] = _KIN
        out[i, 2] = row3 if r3 is None else r3
        out[i, 3] = r4
    return out


#: Observer gains L_1 .. L_9 of the Appendix ("by Theorem 3"), readable; shape (9, 4, 2).
PAPER_OBSERVER_GAINS = frozen(
    [
        [
            [4.5110e2, -4.4693e1],
            [-7.5851e1, 2.5735e2],
            [1.2168e3, -1.7120e2],
            [-2.4621e2, 7.7910e2],
        ],
        [
            [4.6963e2, -8.1664e1],
            [-8.0699e1, 2.6313e2],
            [1.2667e3, -2.7067e2],
            [-2.6021e2, 7.9779e2],
        ],
        [
            [4.0385e2, -1.1052e2],
            [-6.4433e1, 2.7854e2],
            [1.0888e3, -3.5054e2],
            [-2.0810e2, 8.4484e2],
        ],
        [
            [4.3523e2, -5.5508e1],
            [-8.8939e1, 2.5128e2],
            [1.1773e3, -1.9855e2],
            [-2.8464e2, 7.6144e2],
        ],
        [
            [3.7229e2, -4.1800e1],
            [-5.7890e1, 2.4382e2],
            [1.0041e3, -1.6094e2],
            [-1.8940e2, 7.3892e2],
        ],
        [
            [4.3828e2, -5.9589e1],
            [-9.2605e1, 2.5321e2],
            [1.1861e3, -2.0975e2],
            [-2.9571e2, 7.6731e2],
        ],
        [
            [4.0793e2, -1.0870e2],
            [-6.6944e1, 2.7792e2],
            [1.1001e3, -3.4554e2],
            [-2.1585e2, 8.4292e2],
        ],
        [
            [4.6273e2, -7.6872e1],
            [-7.9199e1, 2.6137e2],
            [1.2481e3, -2.5757e2],
            [-2.5558e2, 7.9235e2],
        ],
        [
            [4.4698e2, -4.2650e1],
            [-7.6254e1, 2.5663e2],
            [1.2059e3, -1.6560e2],
            [-2.4734e2, 7.7684e2],
        ],
    ]
)

#: Published vs Jacobian-derived A_i (rows 3-4, position columns); see docs/paper-notes.md.
PUBLISHED_VS_DERIVED: str = (
    "The published A_i are not Jacobians of (58) at the rule centres. At the origin the "
    "Jacobian gives rows [19.6, -9.8] and [-19.6, 19.6] (M(0)^-1 diag(19.6, 9.8)); A_5 has "
    "[11.1336, -1.18145] and [-9.0918, 9.1638]. At the eight other centres the Jacobian "
    "position block is [[0, 0], [0, 0]], [[0, 0], [9.8, 0]] or [[4.9, 4.9], [0, 0]] while the "
    "published blocks are all dense and of order 1-10, and the published velocity columns are "
    "nonzero (up to 0.0314) and change sign between mirror rules, although the zero-velocity "
    "Jacobian has none. Not reproduced by: the Jacobian at any single point, the "
    "Teixeira-Zak 'optimal' local approximation, least squares over boxes around the centres "
    "(uniform or triangular weights, half-widths 0.5..4) or a global membership-weighted least "
    "squares on [-pi/2, pi/2]^2; most likely identified from simulated trajectory data."
)
