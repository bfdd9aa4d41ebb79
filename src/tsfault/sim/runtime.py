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
def fault_into(t, t_step, kinds, chans, par, mu):  # pragma: no cover - compiled
    """``mu`` (m,) = the fault profile (see :meth:`FaultProfile.arrays`) at ``t``; a term is
    active iff it is active at the step start ``t_step``."""
    for a in range(mu.shape[0]):
        mu[a] = 0.0
    for k in range(kinds.shape[0]):
        if par[k, 1] <= t_step + 1e-12 and t_step < par[k, 2] - 1e-12:
            amp = par[k, 0]
            tau = t - par[k, 3]
            kind = kinds[k]
            if kind == 0:
                v = amp
            elif kind == 1:
                v = amp * math.sin(par[k, 4] * tau + par[k, 5])
            elif kind == 2:
                v = amp * (1.0 - math.exp(-par[k, 6] * tau))
            else:
                v = amp * tau
            mu[chans[k]] += v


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
def held_index(table, dt_s, t_step):  # pragma: no cover - compiled
    """Row of the sample held at the step start ``t_step`` (0 for a one-row table)."""
    if table.shape[0] == 1:
        return 0
    k = math.floor(t_step / dt_s + 1e-9)
    return min(max(k, 0), table.shape[0] - 1)
