"""The fixed part of every generated module: the time loops around the generated ``rhs``.

``run`` integrates with explicit Euler or classical RK4 (one call site of ``rhs`` for every
stage keeps the compiled code small), records every ``stride``-th step and stops at the first
non-finite value or bound violation. ``evaluate`` is one right-hand-side evaluation (for the
implicit reference integrator); ``advance`` integrates a few steps in place (online use).

Discontinuities (fault switch-on, held noise samples) are taken at the *step start*: within one
step a fault term is active iff it was active at ``t_k``, and the noise sample is the one held
at ``t_k``. With switch times and noise sample times on the step grid this is exact.
"""

LOOPS = '''
@numba.njit(cache=True, error_model="numpy")
def evaluate(t, t_step, s, pf, pi, sig):
    """One evaluation of the augmented right-hand side: ``(ds (n_s,), rec (n_rec,))``."""
    wk = np.zeros(N_WK)
    ds = np.zeros(s.shape[0])
    rec = np.empty(N_REC)
    rhs(t, t_step, s, ds, rec, pf, pi, wk, sig)
    return ds, rec


@numba.njit(cache=True, error_model="numpy")
def run(s0, dt, n_steps, method, stride, bound, pf, pi, sig):
    """Integrate from ``s0``; returns ``(S, R, status, k_fail, i_fail, s_last)``.

    ``S`` (n_rows, n_s) augmented states and ``R`` (n_rows, N_REC) recorded signals at every
    ``stride``-th step; ``status`` 0 ok, 1 non-finite, 2 a state left ``bound`` (n_s,);
    ``k_fail`` the step and ``i_fail`` the offending component of the augmented state;
    ``s_last`` the augmented state at the end (at the failure: with the offending values).
    ``method`` 0 is explicit Euler, 1 classical RK4.
    """
    n_s = s0.shape[0]
    wk = np.zeros(N_WK)
    n_rows = n_steps // stride + 1
    S = np.full((n_rows, n_s), np.nan)
    R = np.full((n_rows, N_REC), np.nan)
    s = s0.copy()
    n_stages = 1 if method == 0 else 4
    K = np.zeros((4, n_s))
    st = np.empty(n_s)
    rec = np.empty(N_REC)
    c_node = (0.0, 0.5, 0.5, 1.0)  # RK4 nodes; stage j evaluates at s + c_j dt K[j - 1]
    status = 0
    k_fail = -1
    i_fail = -1
    for k in range(n_steps + 1):
        t = k * dt
        for j in range(n_stages if k < n_steps else 1):
            if j == 0:
                for q in range(n_s):
                    st[q] = s[q]
            else:
                hj = c_node[j] * dt
                for q in range(n_s):
                    st[q] = s[q] + hj * K[j - 1, q]
            # every stage writes rec; the row is copied right after stage 0
            rhs(t + c_node[j] * dt, t, st, K[j], rec, pf, pi, wk, sig)
            if j == 0 and k % stride == 0:
                row = k // stride
                for q in range(n_s):
                    S[row, q] = s[q]
                for q in range(N_REC):
                    R[row, q] = rec[q]
        if k == n_steps:
            break
        if method == 0:
            for q in range(n_s):
                s[q] += dt * K[0, q]
        else:
            for q in range(n_s):
                s[q] += dt / 6.0 * (K[0, q] + 2.0 * K[1, q] + 2.0 * K[2, q] + K[3, q])
        for q in range(n_s):
            if not math.isfinite(s[q]):
                status = 1
                i_fail = q
                break
            if abs(s[q]) > bound[q]:
                status = 2
                i_fail = q
                break
        if status != 0:
            k_fail = k + 1
            break
    return S, R, status, k_fail, i_fail, s
'''
