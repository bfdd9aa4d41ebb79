"""Membership functions, fuzzy partitions and rule weights of a T–S model, paper (7)–(8).

The numbers are computed in one place only: the compiled (``numba.njit``) functions
:func:`mf_value` and :func:`rule_weights_into`. The Python classes below and
:class:`~tsfault.model.premise.Premise` call them, and so can a compiled time loop (it takes
the arrays of :meth:`~tsfault.model.premise.Premise.arrays`). There is no second
implementation of the same formula.

Membership kinds (integer codes for compiled code, strings for the Python API):

``TRAPEZOID = 0``, params ``(a, b, c, d)``
    0 outside ``(a, d)``, rising linearly on ``[a, b]``, 1 on ``[b, c]``, falling on ``[c, d]``.
    A triangle has ``b == c``; a left shoulder has ``a == b == -inf``; a right shoulder has
    ``c == d == +inf``. The plateau is tested first, so infinities never produce NaN.
``GAUSSIAN = 1``, params ``(centre, sigma, 0, 0)``
    ``exp(-0.5 ((z - centre) / sigma)**2)``.
``SIGMOID = 2``, params ``(centre, slope, 0, 0)``
    ``1 / (1 + exp(-slope (z - centre)))``, evaluated without overflow for large arguments.

Out-of-range policy of :func:`rule_weights_into`: each premise value ``z_j`` is clipped to its
declared range ``[lo_j, hi_j]`` ("saturate the shoulders"); a NaN premise value makes every
weight NaN so that the caller's divergence check catches it.
"""

from __future__ import annotations

import itertools
import math
import sys
from dataclasses import dataclass

import numba
import numpy as np

from tsfault.cache import numba_load
from tsfault.errors import InvalidValueError, ShapeError

__all__ = [
    "GAUSSIAN",
    "SIGMOID",
    "TRAPEZOID",
    "FuzzyPartition",
    "MembershipFunction",
    "mf_value",
    "rule_weights_into",
    "triangular_partition",
]

TRAPEZOID = 0
GAUSSIAN = 1
SIGMOID = 2

_KIND_CODES: dict[str, int] = {"trapezoid": TRAPEZOID, "gaussian": GAUSSIAN, "sigmoid": SIGMOID}

#: Number of points of the dense sample used to check that a partition covers its range.
COVERAGE_SAMPLES = 2001


# --------------------------------------------------------------------------------------------
# Compiled numerics (the only implementation)
# --------------------------------------------------------------------------------------------


@numba.njit(cache=True, error_model="numpy")
def mf_grade(kind, a, b, c, d, z):  # pragma: no cover - compiled
    """Membership grade of ``z`` for one function given by its kind code and four parameters."""
    if kind == TRAPEZOID:
        # Plateau first: with b = -inf or c = +inf this is the only branch that sees infinities
        # on the same side as the parameter, so (z - a) / (b - a) is never inf / inf.
        if b <= z <= c:
            return 1.0
        if z <= a or z >= d:
            return 0.0
        if z < b:
            return (z - a) / (b - a)
        # c < z < d, or z is NaN (every comparison above is False): NaN propagates.
        return (d - z) / (d - c)
    if kind == GAUSSIAN:
        t = (z - a) / b
        return math.exp(-0.5 * t * t)
    if kind == SIGMOID:
        t = b * (z - a)
        if t >= 0.0:
            return 1.0 / (1.0 + math.exp(-t))
        e = math.exp(t)  # t < 0: no overflow; NaN skips both branches' comparisons and lands here
        return e / (1.0 + e)
    raise ValueError("unknown membership kind code (expected 0, 1 or 2)")


@numba.njit(cache=True, error_model="numpy")
def mf_value(kind, par, z):  # pragma: no cover - compiled
    """Membership grade ``M(z)`` in ``[0, 1]``, paper (7).

    Parameters
    ----------
    kind : int
        ``TRAPEZOID`` (0), ``GAUSSIAN`` (1) or ``SIGMOID`` (2).
    par : float64 array, shape (4,)
        The kind's parameters (see the module docstring).
    z : float
        Premise value; ``NaN`` gives ``NaN``, infinities are allowed.
    """
    return mf_grade(kind, par[0], par[1], par[2], par[3], z)


@numba.njit(cache=True, error_model="numpy")
def _mf_values_into(kind, par, z, out):  # pragma: no cover - compiled
    """``out[k] = mf_value(kind, par, z[k])`` for 1-D ``z`` and ``out`` of equal length."""
    for k in range(z.shape[0]):
        out[k] = mf_value(kind, par, z[k])


@numba.njit(cache=True, error_model="numpy")
def rule_weights_into(z, lo, hi, mf_kind, mf_par, rule_sets, nu_work, h_out):  # pragma: no cover
    """Normalised rule weights ``h_i(z)``, paper (7); allocates nothing.

    Parameters
    ----------
    z : float64 array, shape (q,)
        Premise values ``z_1 .. z_q``.
    lo, hi : float64 arrays, shape (q,)
        Declared range of each premise variable; ``z_j`` is clipped to ``[lo_j, hi_j]``.
    mf_kind : int64 array, shape (q, S)
        Kind code of set ``s`` of premise ``j`` (``S`` = most sets of any premise; padded).
    mf_par : float64 array, shape (q, S, 4)
        Parameters of set ``s`` of premise ``j``.
    rule_sets : int64 array, shape (L, q)
        ``rule_sets[i, j]`` is the set of premise ``j`` that rule ``i`` uses (``M_j^i``).
    nu_work : float64 array, shape (L,)
        Output: unnormalised firing strengths ``nu_i = prod_j M_j^i(z_j)``.
    h_out : float64 array, shape (L,)
        Output: ``h_i = nu_i / sum_k nu_k``; ``h_i >= 0`` and ``sum h_i = 1``, paper (8).

    Notes
    -----
    If any ``z_j`` is NaN, ``nu_work`` and ``h_out`` are filled with NaN (the caller's
    divergence check is expected to catch it). If every ``nu_i`` is 0 (only possible when the
    rule base leaves a gap, which :class:`FuzzyPartition` and :meth:`Premise.grid` rule out),
    the weights fall back to uniform, ``h_i = 1 / L``.
    """
    q = z.shape[0]
    n_rules = rule_sets.shape[0]
    for j in range(q):
        if math.isnan(z[j]):
            for i in range(n_rules):
                nu_work[i] = math.nan
                h_out[i] = math.nan
            return
    total = 0.0
    for i in range(n_rules):
        nu = 1.0
        for j in range(q):
            zj = min(max(z[j], lo[j]), hi[j])
            s = rule_sets[i, j]
            nu *= mf_grade(
                mf_kind[j, s],
                mf_par[j, s, 0],
                mf_par[j, s, 1],
                mf_par[j, s, 2],
                mf_par[j, s, 3],
                zj,
            )
            if nu == 0.0:
                break
        nu_work[i] = nu
        total += nu
    if total > 0.0:
        for i in range(n_rules):
            h_out[i] = nu_work[i] / total
    else:
        for i in range(n_rules):
            h_out[i] = 1.0 / n_rules


@numba.njit(cache=True, error_model="numpy")
def _rule_weights_rows(z, lo, hi, mf_kind, mf_par, rule_sets, h_out):  # pragma: no cover
    """:func:`rule_weights_into` for each row of ``z`` (n_t, q) into ``h_out`` (n_t, L)."""
    nu_work = np.empty(rule_sets.shape[0])
    for k in range(z.shape[0]):
        rule_weights_into(z[k], lo, hi, mf_kind, mf_par, rule_sets, nu_work, h_out[k])


# --------------------------------------------------------------------------------------------
# Membership functions
# --------------------------------------------------------------------------------------------


def _fmt(values: tuple[float, ...]) -> str:
    return "(" + ", ".join(f"{v:g}" for v in values) + ")"


@dataclass(frozen=True)
class MembershipFunction:
    """One fuzzy set ``M(z)`` of a premise variable, paper (7).

    Parameters
    ----------
    kind : {"trapezoid", "gaussian", "sigmoid"}
        Triangles and shoulders are trapezoids (see the constructors).
    params : tuple of 4 floats
        ``(a, b, c, d)`` for a trapezoid, ``(centre, sigma, 0, 0)`` for a Gaussian,
        ``(centre, slope, 0, 0)`` for a sigmoid.
    label : str
        Text used in rule labels, e.g. ``"about 0"``.

    Calling the function on a scalar returns a float, on an array an array of the same shape.
    """

    kind: str
    params: tuple[float, float, float, float]
    label: str = ""

    def __post_init__(self) -> None:
        if self.kind not in _KIND_CODES:
            raise InvalidValueError(
                f"MembershipFunction {self.label!r} has kind {self.kind!r}; "
                f"expected one of {sorted(_KIND_CODES)}"
            )
        try:
            params = tuple(float(p) for p in self.params)
        except (TypeError, ValueError):
            raise InvalidValueError(
                f"MembershipFunction {self.label!r} ({self.kind}) has params {self.params!r}; "
                "expected 4 numbers"
            ) from None
        if len(params) != 4:
            raise ShapeError(
                f"MembershipFunction {self.label!r} ({self.kind}) has {len(params)} params "
                f"{_fmt(params)}; expected 4"
            )
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "label", str(self.label))
        self._validate()

    def _fail(self, expected: str) -> InvalidValueError:
        return InvalidValueError(
            f"MembershipFunction {self.label!r} ({self.kind}) has params {_fmt(self.params)}; "
            f"expected {expected}"
        )

    def _validate(self) -> None:
        a, b, c, d = self.params
        if any(math.isnan(p) for p in self.params):
            raise self._fail("no NaN")
        if self.kind == "trapezoid":
            if not a <= b <= c <= d:
                raise self._fail("a <= b <= c <= d")
            if b == math.inf or c == -math.inf:
                raise self._fail("a plateau [b, c] that meets the real line (b < inf, c > -inf)")
            if a == -math.inf and b != -math.inf:
                raise self._fail("a = -inf only together with b = -inf (a left shoulder)")
            if d == math.inf and c != math.inf:
                raise self._fail("d = +inf only together with c = +inf (a right shoulder)")
            return
        if c != 0.0 or d != 0.0:
            raise self._fail("the last two params to be 0")
        if not math.isfinite(a):
            raise self._fail("a finite centre")
        if self.kind == "gaussian":
            if not (math.isfinite(b) and b > 0.0):
                raise self._fail("a finite sigma > 0")
        elif not (math.isfinite(b) and b != 0.0):
            raise self._fail("a finite, nonzero slope")

    # constructors -------------------------------------------------------------------------
    @classmethod
    def trapezoid(
        cls, a: float, b: float, c: float, d: float, *, label: str = ""
    ) -> MembershipFunction:
        """0 outside ``(a, d)``, rising on ``[a, b]``, 1 on ``[b, c]``, falling on ``[c, d]``."""
        return cls("trapezoid", (a, b, c, d), label)

    @classmethod
    def triangle(cls, a: float, b: float, c: float, *, label: str = "") -> MembershipFunction:
        """0 outside ``(a, c)``, peak 1 at ``b``."""
        return cls("trapezoid", (a, b, b, c), label)

    @classmethod
    def left_shoulder(cls, b: float, c: float, *, label: str = "") -> MembershipFunction:
        """1 for ``z <= b``, falling linearly to 0 at ``c``."""
        return cls("trapezoid", (-math.inf, -math.inf, b, c), label)

    @classmethod
    def right_shoulder(cls, a: float, b: float, *, label: str = "") -> MembershipFunction:
        """0 for ``z <= a``, rising linearly to 1 at ``b`` and 1 beyond."""
        return cls("trapezoid", (a, b, math.inf, math.inf), label)

    @classmethod
    def gaussian(cls, centre: float, sigma: float, *, label: str = "") -> MembershipFunction:
        """``exp(-0.5 ((z - centre) / sigma)**2)``, ``sigma > 0``."""
        return cls("gaussian", (centre, sigma, 0.0, 0.0), label)

    @classmethod
    def sigmoid(cls, centre: float, slope: float, *, label: str = "") -> MembershipFunction:
        """``1 / (1 + exp(-slope (z - centre)))``, ``slope != 0``."""
        return cls("sigmoid", (centre, slope, 0.0, 0.0), label)

    # evaluation ---------------------------------------------------------------------------
    @property
    def code(self) -> int:
        """Integer kind code used by compiled code (``TRAPEZOID``, ``GAUSSIAN``, ``SIGMOID``)."""
        return _KIND_CODES[self.kind]

    def param_array(self) -> np.ndarray:
        """The params as a new float64 array of shape (4,)."""
        return np.array(self.params, dtype=np.float64)

    def __call__(self, z):
        """Membership grade of ``z`` (scalar -> float, array of any shape -> same shape)."""
        try:
            arr = np.asarray(z, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidValueError(
                f"MembershipFunction {self.label!r} called with {z!r}; expected numbers"
            ) from None
        par = self.param_array()
        if arr.ndim == 0:
            return float(mf_value(self.code, par, float(arr)))
        flat = np.ascontiguousarray(arr).reshape(-1)
        out = np.empty_like(flat)
        _mf_values_into(self.code, par, flat, out)
        return out.reshape(arr.shape)


# --------------------------------------------------------------------------------------------
# Partitions
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FuzzyPartition:
    """The fuzzy sets of one premise variable on its declared range ``[lo, hi]``.

    Premise values outside ``[lo, hi]`` are clipped to the range by :func:`rule_weights_into`.
    Construction checks that the sum of the sets is > 0 at ``COVERAGE_SAMPLES`` evenly spaced
    points of ``[lo, hi]`` (no gap in which no rule fires).
    """

    name: str
    lo: float
    hi: float
    sets: tuple[MembershipFunction, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "name", str(self.name))
        try:
            lo, hi = float(self.lo), float(self.hi)
        except (TypeError, ValueError):
            raise InvalidValueError(
                f"FuzzyPartition {self.name!r} has range [{self.lo!r}, {self.hi!r}]; "
                "expected two numbers"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InvalidValueError(
                f"FuzzyPartition {self.name!r} has range [{lo:g}, {hi:g}]; expected finite lo < hi"
            )
        sets = tuple(self.sets)
        if not sets:
            raise InvalidValueError(
                f"FuzzyPartition {self.name!r} has no sets; expected at least one"
            )
        for k, s in enumerate(sets):
            if not isinstance(s, MembershipFunction):
                raise InvalidValueError(
                    f"FuzzyPartition {self.name!r} set {k} is {type(s).__name__}; "
                    "expected MembershipFunction"
                )
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "sets", sets)
        sample = np.linspace(lo, hi, COVERAGE_SAMPLES)
        total = np.sum(self.grades(sample), axis=-1)
        bad = np.flatnonzero(~(total > 0.0))
        if bad.size:
            raise InvalidValueError(
                f"FuzzyPartition {self.name!r} does not cover its range [{lo:g}, {hi:g}]: "
                f"the sum of its sets is {total[bad[0]]:g} at z = {sample[bad[0]]:.10g}; "
                "expected > 0 everywhere"
            )

    @property
    def n_sets(self) -> int:
        """Number of fuzzy sets."""
        return len(self.sets)

    def grades(self, z):
        """Grades of every set at ``z`` (not clipped): shape ``z.shape + (n_sets,)``."""
        return np.stack([np.asarray(s(z), dtype=np.float64) for s in self.sets], axis=-1)


def triangular_partition(
    name: str, centres, *, lo: float | None = None, hi: float | None = None
) -> FuzzyPartition:
    """Triangles peaked at the sorted ``centres`` that sum to 1 everywhere (partition of unity).

    The first set is a left shoulder and the last a right shoulder, so the outer sets saturate
    at 1 beyond the outer centres. Sets are labelled ``f"about {c:g}"``. ``lo``/``hi`` default
    to the first/last centre; a single centre gives one set equal to 1 everywhere and needs an
    explicit ``lo < hi``.
    """
    try:
        cs = sorted(float(c) for c in centres)
    except (TypeError, ValueError):
        raise InvalidValueError(
            f"triangular_partition {name!r} has centres {centres!r}; expected numbers"
        ) from None
    if not cs:
        raise InvalidValueError(f"triangular_partition {name!r} has no centres; expected >= 1")
    if not all(math.isfinite(c) for c in cs):
        raise InvalidValueError(
            f"triangular_partition {name!r} has centres {_fmt(tuple(cs))}; expected finite"
        )
    for left, right in itertools.pairwise(cs):
        if not left < right:
            raise InvalidValueError(
                f"triangular_partition {name!r} has centres {_fmt(tuple(cs))}; "
                f"expected distinct values ({left:g} repeats)"
            )
    labels = [f"about {c:g}" for c in cs]
    sets: tuple[MembershipFunction, ...]
    if len(cs) == 1:
        sets = (
            MembershipFunction.trapezoid(-math.inf, -math.inf, math.inf, math.inf, label=labels[0]),
        )
    else:
        inner = [
            MembershipFunction.triangle(cs[k - 1], cs[k], cs[k + 1], label=labels[k])
            for k in range(1, len(cs) - 1)
        ]
        sets = (
            MembershipFunction.left_shoulder(cs[0], cs[1], label=labels[0]),
            *inner,
            MembershipFunction.right_shoulder(cs[-2], cs[-1], label=labels[-1]),
        )
    return FuzzyPartition(name, cs[0] if lo is None else lo, cs[-1] if hi is None else hi, sets)


# cached overloads load without numba's whole start-up (tsfault.cache.numba_load)
numba_load.light_loading(sys.modules[__name__])
