"""The fixed part of a lane module: ``run_lanes``, the time loop of ``LANES`` runs in lockstep.

Every array has the runs as its last axis (``s`` (n_s, LANES), ``pf`` (n_pf, LANES), …). Per
lane it performs the operations of ``run`` of :mod:`tsfault.sim.loop_template`, in the same
order: stage states, the right-hand side (:mod:`tsfault.sim.lane_source`), the record every
``stride``-th step, the Euler or RK4 combination and the check of the state. A lane whose
state fails the check keeps its status, failing step, component and state (as ``run``
returns them); it is masked: it starts again from its ``s0`` (so that its numbers stay tame),
and nothing it computes after its failure is returned (its rows after the failure are not
part of the result). The loop ends when every lane has failed or the horizon is reached.
"""

LANE_LOOPS = '''
@numba.njit(cache=True, error_model="numpy", inline="always")
def _stage_lanes(M, s, K, j, hj):
    if j == 0:
        for q in range(s.shape[0]):
            for ln_ in range(LANES):
                M[(q + ROW_S) * LANES + ln_] = s[q, ln_]
    else:
        for q in range(s.shape[0]):
            for ln_ in range(LANES):
                M[(q + ROW_S) * LANES + ln_] = s[q, ln_] + hj * K[j - 1, q, ln_]


@numba.njit(cache=True, error_model="numpy", inline="always")
def _combine_lanes(s, K, dt, method):
    if method == 0:
        for q in range(s.shape[0]):
            for ln_ in range(LANES):
                s[q, ln_] += dt * K[0, q, ln_]
    else:
        for q in range(s.shape[0]):
            for ln_ in range(LANES):
                s[q, ln_] += dt / 6.0 * (
                    K[0, q, ln_] + 2.0 * K[1, q, ln_] + 2.0 * K[2, q, ln_] + K[3, q, ln_]
                )


@numba.njit(cache=True, error_model="numpy", inline="always")
def _any_out(s, bound, out):
    """Whether a lane's state is non-finite or beyond its bound (``out`` (LANES,) flags;
    ``v - v`` is NaN for an infinite or NaN ``v``)."""
    for ln_ in range(LANES):
        out[ln_] = 0.0
    for q in range(s.shape[0]):
        for ln_ in range(LANES):
            v = s[q, ln_]
            out[ln_] += 0.0 if (v - v == 0.0 and abs(v) <= bound[q, ln_]) else 1.0
    total = 0.0
    for ln_ in range(LANES):
        total += out[ln_]
    return total > 0.0


@numba.njit(cache=True, error_model="numpy")
def run_lanes(s0, dt, n_steps, method, stride, bound, pf, pi, sig):
    """``LANES`` runs from ``s0`` (n_s, LANES); returns ``(S, R, status, k_fail, i_fail,
    s_last)`` with ``S`` (LANES, n_rows, n_s), ``R`` (LANES, n_rows, N_REC), ``status``,
    ``k_fail``, ``i_fail`` (LANES,) and ``s_last`` (n_s, LANES): per lane what ``run`` returns.
    ``pf`` (n_pf, LANES) the parameters of each run; ``M`` holds every per-run value the
    right-hand side reads or writes (rows of LANES; see ``ROW_*``).
    """
    n_s = s0.shape[0]
    M = np.zeros(N_M * LANES)
    for q in range(pf.shape[0]):
        for ln_ in range(LANES):
            M[(q + ROW_PF) * LANES + ln_] = pf[q, ln_]
    n_rows = n_steps // stride + 1
    # not filled: a lane's rows after its failure are not part of its result (as run's NaN rows)
    S = np.empty((LANES, n_rows, n_s))
    R = np.empty((LANES, n_rows, N_REC))
    s = s0.copy()
    n_stages = 1 if method == 0 else 4
    K = np.zeros((4, n_s, LANES))
    flags = np.empty(LANES)
    c_node = (0.0, 0.5, 0.5, 1.0)
    status = np.zeros(LANES, dtype=np.int64)
    k_fail = np.full(LANES, -1, dtype=np.int64)
    i_fail = np.full(LANES, -1, dtype=np.int64)
    s_last = np.empty((n_s, LANES))
    live = LANES
    for k in range(n_steps + 1):
        t = k * dt
        for j in range(n_stages if k < n_steps else 1):
            _stage_lanes(M, s, K, j, c_node[j] * dt)
            rhs(t + c_node[j] * dt, t, M, pi, sig)
            for q in range(n_s):
                for ln_ in range(LANES):
                    K[j, q, ln_] = M[(q + ROW_DS) * LANES + ln_]
            if j == 0 and k % stride == 0:
                row = k // stride
                for ln_ in range(LANES):
                    for q in range(n_s):
                        S[ln_, row, q] = s[q, ln_]
                    for q in range(N_REC):
                        R[ln_, row, q] = M[(q + ROW_REC) * LANES + ln_]
        if k == n_steps:
            break
        _combine_lanes(s, K, dt, method)
        if _any_out(s, bound, flags):
            for ln_ in range(LANES):
                if flags[ln_] == 0.0 or status[ln_] != 0:
                    continue
                for q in range(n_s):  # the first offending component, as run's _check
                    if not math.isfinite(s[q, ln_]):
                        status[ln_], i_fail[ln_] = 1, q
                        break
                    if abs(s[q, ln_]) > bound[q, ln_]:
                        status[ln_], i_fail[ln_] = 2, q
                        break
                k_fail[ln_] = k + 1
                for q in range(n_s):
                    s_last[q, ln_] = s[q, ln_]
                    s[q, ln_] = s0[q, ln_]  # masked: tame numbers, never returned
                live -= 1
            if live == 0:
                break
    for ln_ in range(LANES):
        if status[ln_] == 0:
            for q in range(n_s):
                s_last[q, ln_] = s[q, ln_]
    return S, R, status, k_fail, i_fail, s_last
'''
