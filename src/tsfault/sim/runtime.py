"""Compiled helpers of the generated time loops: signals that are data, not components.

Faults (kinds, channels and parameters as arrays), held noise samples and recorded data
(linearly interpolated) are evaluated here; the generated right-hand side calls these.
"""

from __future__ import annotations

import math

import numba

EULER, RK4 = 0, 1
STATUS_OK, STATUS_NONFINITE, STATUS_BOUND = 0, 1, 2


@numba.njit(cache=True, error_model="numpy")
def fault_term(t, t_step, kind, amp, t_on, t_off, t_ref, omega, phase, rate):  # pragma: no cover
    """Value at ``t`` of one fault term (see :meth:`FaultProfile.arrays`); it is active iff it
    is active at the step start ``t_step``. Kinds: 0 step, 1 sine, 2 exponential rise, 3 ramp.
    """
    if not (t_on <= t_step + 1e-12 and t_step < t_off - 1e-12):
        return 0.0
    tau = t - t_ref
    if kind == 0:
        return amp
    if kind == 1:
        return amp * math.sin(omega * tau + phase)
    if kind == 2:
        return amp * (1.0 - math.exp(-rate * tau))
    return amp * tau


@numba.njit(cache=True, error_model="numpy")
def interp_into(table, t0, dt, t, out):  # pragma: no cover - compiled
    """``out`` = the rows of ``table`` (n_d, w) linearly interpolated at ``t`` (clamped)."""
    n_d = table.shape[0]
    if n_d == 1:
        for c in range(out.shape[0]):
            out[c] = table[0, c]
        return
    pos = (t - t0) / dt
    k = math.floor(pos + 1e-9)
    k = min(max(k, 0), n_d - 2)
    w = min(max(pos - k, 0.0), 1.0)
    for c in range(out.shape[0]):
        out[c] = (1.0 - w) * table[k, c] + w * table[k + 1, c]


@numba.njit(cache=True, error_model="numpy")
def held_index(n_rows, dt_s, t_step):  # pragma: no cover - compiled
    """Row of the sample held at the step start ``t_step`` in a table of ``n_rows`` rows."""
    if n_rows == 1:
        return 0
    k = math.floor(t_step / dt_s + 1e-9)
    return min(max(k, 0), n_rows - 1)
