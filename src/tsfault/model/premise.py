"""The premise of a T–S model: its variables, their fuzzy partitions and the rule base, paper
(3) and (7); the rule weights ``h(z)`` through :func:`~tsfault.model.membership.rule_weights_into`'s
row form, the one compiled implementation."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from tsfault.errors import InvalidValueError, ShapeError
from tsfault.model.membership import TRAPEZOID, FuzzyPartition, _rule_weights_rows

__all__ = ["Premise", "PremiseArrays", "rule_index"]


def rule_index(i, n_rules: int) -> int:
    """``i`` if it is a rule index ``0 .. n_rules - 1`` (an integer, not a bool), else a clear
    :class:`~tsfault.errors.InvalidValueError`."""
    if isinstance(i, bool) or not isinstance(i, int | np.integer) or not (0 <= i < n_rules):
        raise InvalidValueError(
            f"rule index {i!r}; expected an integer in 0..{n_rules - 1} (0-based)"
        )
    return int(i)


class PremiseArrays(NamedTuple):
    """Contiguous arrays of a :class:`Premise` for :func:`rule_weights_into`.

    ``lo``, ``hi``: float64 (q,); ``mf_kind``: int64 (q, S); ``mf_par``: float64 (q, S, 4);
    ``rule_sets``: int64 (L, q). Padding entries (``s >= n_sets`` of premise ``j``) have kind
    ``TRAPEZOID`` and NaN params; no rule refers to them.
    """

    lo: np.ndarray
    hi: np.ndarray
    mf_kind: np.ndarray
    mf_par: np.ndarray
    rule_sets: np.ndarray


@dataclass(frozen=True, eq=False)
class Premise:
    """Premise variables, their partitions and the rule base, paper (3) and (7).

    Parameters
    ----------
    variables : tuple of str, length q
        Name or expression of premise variable ``z_j`` (computing ``z`` from the state is done
        elsewhere; this class only handles ``z``).
    partitions : tuple of FuzzyPartition, length q
        Fuzzy sets of each premise variable.
    rule_sets : int64 array, shape (L, q)
        ``rule_sets[i, j]``: index of the set of premise ``j`` used by rule ``i`` (0-based; the
        paper's rule ``i + 1``).

    Use :meth:`grid` for the full grid of rules.
    """

    variables: tuple[str, ...]
    partitions: tuple[FuzzyPartition, ...]
    rule_sets: np.ndarray
    _arrays: PremiseArrays = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        variables = tuple(self.variables)
        partitions = tuple(self.partitions)
        for j, v in enumerate(variables):
            if not isinstance(v, str):
                raise InvalidValueError(f"Premise variable {j} is {type(v).__name__}; expected str")
        for j, p in enumerate(partitions):
            if not isinstance(p, FuzzyPartition):
                raise InvalidValueError(
                    f"Premise partition {j} is {type(p).__name__}; expected FuzzyPartition"
                )
        q = len(partitions)
        if len(variables) != q:
            raise ShapeError(
                f"Premise has {len(variables)} variables {variables}; expected {q} "
                "(one per partition)"
            )
        if q == 0:
            raise InvalidValueError("Premise has no premise variables; expected at least one")
        try:
            raw = np.asarray(self.rule_sets)
        except (TypeError, ValueError):
            raise InvalidValueError(
                f"rule_sets is {self.rule_sets!r}; expected an integer array (n_rules, {q})"
            ) from None
        if raw.ndim != 2 or raw.shape[1] != q or raw.shape[0] < 1:
            raise ShapeError(f"rule_sets has shape {raw.shape}; expected (n_rules, {q})")
        if raw.dtype.kind not in "iu" and not (
            raw.dtype.kind == "f" and np.all(np.isfinite(raw)) and np.all(raw == np.round(raw))
        ):
            raise InvalidValueError(
                f"rule_sets has dtype {raw.dtype}; expected integer set indices"
            )
        rule_sets = np.array(raw, dtype=np.int64, order="C")
        for j, p in enumerate(partitions):
            col = rule_sets[:, j]
            bad = np.flatnonzero((col < 0) | (col >= p.n_sets))
            if bad.size:
                i = int(bad[0])
                raise InvalidValueError(
                    f"rule_sets[{i}, {j}] = {int(col[i])} (rule {i + 1}, premise "
                    f"{variables[j]!r}); expected a set index in 0..{p.n_sets - 1}"
                )
        rule_sets.setflags(write=False)
        object.__setattr__(self, "variables", variables)
        object.__setattr__(self, "partitions", partitions)
        object.__setattr__(self, "rule_sets", rule_sets)
        object.__setattr__(self, "_arrays", self._build_arrays())

    @classmethod
    def grid(cls, variables, partitions) -> Premise:
        """Every combination of sets, ``L = prod_j n_sets_j`` rules.

        Rules follow ``itertools.product`` order, the first premise varying slowest: with two
        partitions of 3 sets, rule 1 = (set 0, set 0), rule 2 = (set 0, set 1), ...,
        rule 9 = (set 2, set 2), as in the paper's Example 2.
        """
        partitions = tuple(partitions)
        for j, p in enumerate(partitions):
            if not isinstance(p, FuzzyPartition):
                raise InvalidValueError(
                    f"Premise partition {j} is {type(p).__name__}; expected FuzzyPartition"
                )
        combos = list(itertools.product(*(range(p.n_sets) for p in partitions)))
        rule_sets = np.array(combos, dtype=np.int64).reshape(len(combos), len(partitions))
        return cls(tuple(variables), partitions, rule_sets)

    # structure ----------------------------------------------------------------------------
    @property
    def n_rules(self) -> int:
        """Number of rules ``L``."""
        return int(self.rule_sets.shape[0])

    @property
    def n_premises(self) -> int:
        """Number of premise variables ``q``."""
        return len(self.partitions)

    def _build_arrays(self) -> PremiseArrays:
        q = self.n_premises
        n_max = max(p.n_sets for p in self.partitions)
        mf_kind = np.full((q, n_max), TRAPEZOID, dtype=np.int64)
        mf_par = np.full((q, n_max, 4), np.nan, dtype=np.float64)
        for j, p in enumerate(self.partitions):
            for s, mf in enumerate(p.sets):
                mf_kind[j, s] = mf.code
                mf_par[j, s] = mf.params
        return PremiseArrays(
            lo=np.array([p.lo for p in self.partitions], dtype=np.float64),
            hi=np.array([p.hi for p in self.partitions], dtype=np.float64),
            mf_kind=mf_kind,
            mf_par=mf_par,
            rule_sets=np.array(self.rule_sets, dtype=np.int64, order="C"),
        )

    def arrays(self) -> PremiseArrays:
        """New contiguous arrays (float64/int64) for :func:`rule_weights_into`."""
        return PremiseArrays(*(a.copy() for a in self._arrays))

    # evaluation ---------------------------------------------------------------------------
    def weights(self, z) -> np.ndarray:
        """Normalised rule weights ``h(z)``, paper (7).

        ``z`` of shape (q,) gives (L,); ``z`` of shape (n_t, q) gives (n_t, L). Values outside
        a partition's range are clipped to it; a NaN in ``z`` gives NaN weights (that row).
        """
        try:
            arr = np.asarray(z, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidValueError(f"z is {z!r}; expected numbers") from None
        q = self.n_premises
        if arr.ndim == 0 and q == 1:
            arr = arr.reshape(1)
        if arr.ndim not in (1, 2) or arr.shape[-1] != q:
            raise ShapeError(f"z has shape {arr.shape}; expected ({q},) or (n_t, {q})")
        a = self._arrays
        rows = np.ascontiguousarray(arr.reshape(-1, q))
        out = np.empty((rows.shape[0], self.n_rules), dtype=np.float64)
        _rule_weights_rows(rows, a.lo, a.hi, a.mf_kind, a.mf_par, a.rule_sets, out)
        return out[0] if arr.ndim == 1 else out

    def rule_label(self, i: int) -> str:
        """Text of rule ``i`` (0-based), e.g. ``"x1 is about 0 and x2 is about 1.5708"``."""
        rule_index(i, self.n_rules)
        parts = []
        for j, (var, p) in enumerate(zip(self.variables, self.partitions, strict=True)):
            s = int(self.rule_sets[i, j])
            text = p.sets[s].label or f"set {s + 1} of {p.name}"
            parts.append(f"{var} is {text}")
        return " and ".join(parts)

    # value semantics (rule_sets is an array) ------------------------------------------------
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Premise):
            return NotImplemented
        return (
            self.variables == other.variables
            and self.partitions == other.partitions
            and np.array_equal(self.rule_sets, other.rule_sets)
        )

    def __hash__(self) -> int:
        return hash((self.variables, self.partitions, self.rule_sets.tobytes()))
