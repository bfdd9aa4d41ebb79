"""The one compiled time loop.

Every component is an array-only step function; the kernel composes them on one augmented state
``s = [x (n_x) | estimator states (n_e) | derivative-filter states (n_y · a)]`` and integrates it
with fixed-step explicit Euler or classical RK4. Nothing here touches a Python object per step;
the kernel is compiled once per machine (``cache=True``) and reused for every plant, because
plants, controllers and inverse systems arrive as instruction tapes (:mod:`tsfault.model.tape`).

Discontinuities (fault switch-on, held noise samples) are taken at the *step start*: within one
step a fault term is active iff it was active at ``t_k``, and the noise sample is the one held at
``t_k``. With switch times and noise sample times on the step grid this is exact; smooth parts
of the signals are evaluated at the stage times. State-dependent switching terms (sliding modes)
are evaluated at each stage without event location.

The component groups are tuples (numba heterogeneous tuples), unpacked once per call:

``plant = (f_code, f_regs, f_out, h_code, h_regs, h_out)``
    ``f`` tape over ``[x, v]`` with ``v = u + μ`` (paper (2)); ``h`` tape over ``[x]``.
``prem = (p_code, p_regs, p_out, lo, hi, mf_kind, mf_par, rule_sets, source)``
    premise tape over ``[x]`` giving ``z``; membership arrays; ``source`` 0: the true state
    (premise variables measured), 1: the estimate.
``ts = (A, B, C)``: rule stacks (L, n, n), (L, n, m), (L, p, n).
``ctrl = (kind, K, c_code, c_regs, c_out, feedback)``
    kind 0: ``u = 0``; 1: PDC ``u = Σ h_i K_i x_fb`` with K (L, m, n); 2: tape over
    ``[x_fb, t]``. ``feedback`` 0: ``x_fb = x̂``, 1: ``x_fb = x``.
``fault = (kinds, chans, par)``: see :meth:`tsfault.sim.signals.FaultProfile.arrays`.
``noise = (W, V, dt_w, dt_v)``: held process noise (n_w, n_x) and measurement noise (n_v, p).
``est = (kind, Kobs, use_muhat, n_e, F, rho, eta, beta, layer, *model)``, ``model`` the
    estimator's own ``f`` and ``h`` tapes (six arrays, as in ``plant``): kind 0: none; 1: T–S
    Luenberger observer
    ``x̂' = Σ h_i [A_i x̂ + B_i u − K_i (ŷ − y) (+ B_i μ̂)]``, ``ŷ = Σ h_i C_i x̂`` ((52) with
    ``use_muhat``); 2: the nonlinear form of Remark 4,
    ``x̂' = f(x̂, u (+ μ̂)) − Σ h_i K_i (ŷ − y)``, ``ŷ = h(x̂)``; 3: the robust sliding-mode
    observer (20)–(24) with local states ``[x̂_1 | … | x̂_L]`` (``n_e = L n``), sliding
    matrices F (L, q, p), ``ρ_i`` (L,), ``η``, ``β`` and a boundary layer (0 = none), and
    ``x̂ = Σ x̂_i`` (34); 4: the same switching law in one blended observer (``n_e = n``).
    Kinds 1–2 ignore F…layer.
``filt = (tau, order)``: the derivative filter (45), a cascade of ``order`` first-order
    stages per output; ``order = 0`` disables it.
``recon = (kind, Dinv, Gam, r_code, r_regs, r_out, rel_deg)``: the fault reconstruction;
    kind 0: none (μ̂ = NaN); 1: T–S inverse (53) ``μ̂ = D(h)^{-1}(y_e^{(r)} − Γ(h) x̂) − u``
    with per-rule ``Dinv`` (L, m, p) and ``Γ`` (L, p, n) blended; 2: tape over
    ``[x̂, y_e^{(0..a)} stacked by derivative order]`` giving ``u + μ`` ((40), (46)).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from tsfault.model.membership import rule_weights_into
from tsfault.model.tape import tape_run

EULER, RK4 = 0, 1
STATUS_OK, STATUS_NONFINITE, STATUS_BOUND = 0, 1, 2


@numba.njit(cache=True, error_model="numpy")
def _put(dst, off, src):
    """``dst[off : off + len(src)] = src`` as a loop (no array views in the hot path)."""
    for k in range(src.shape[0]):
        dst[off + k] = src[k]


@numba.njit(cache=True, error_model="numpy")
def _fill(dst, value):
    for k in range(dst.shape[0]):
        dst[k] = value


@numba.njit(cache=True, error_model="numpy")
def _weights(xsrc, prem, z, nu, h):
    p_code, p_regs, p_out, lo, hi, mf_kind, mf_par, rule_sets, _ = prem
    _put(p_regs, 0, xsrc)
    tape_run(p_code, p_regs, p_out, z)
    rule_weights_into(z, lo, hi, mf_kind, mf_par, rule_sets, nu, h)


@numba.njit(cache=True, error_model="numpy")
def _fault(t, t_step, fault, mu):
    kinds, chans, par = fault
    _fill(mu, 0.0)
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
def _interp(table, t0, dt, t, out):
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
def _held(table, dt_s, t_step):
    if table.shape[0] == 1:
        return 0
    k = math.floor(t_step / dt_s + 1e-9)
    return min(max(k, 0), table.shape[0] - 1)


@numba.njit(cache=True, error_model="numpy")
def _rsmo(h, y, u, xh, dxh, A, B, C, K, F, rho, eta, beta, layer, blended, ey, sv, gv, nuv):
    """Sliding-mode observers with the switching law (24).

    Local form (``blended = False``, the paper's (20)–(24)), on ``xh = [x̂_1 | … | x̂_L]``:
    ``x̂_i' = A_i x̂_i + h_i B_i u − K_i (C_i x̂_i − h_i y) + h_i B_i ν_i`` with
    ``s_i = F_i (C_i x̂_i − h_i y)``, ``M_i h_i B_i = F_i C_i h_i B_i``.
    Blended form (``blended = True``, one estimate ``x̂``):
    ``x̂' = Σ h_i [A_i x̂ + B_i u − K_i (C_i x̂ − y) + B_i ν_i]`` with ``s_i = F_i (C_i x̂ − y)``
    and ``M_i B_i`` in (24). ``‖·‖`` of a matrix is the Frobenius norm (the spectral norm for the
    paper's vector case); ``layer > 0`` replaces ``g/‖g‖`` by ``g/max(‖g‖, layer)``.
    """
    L = A.shape[0]
    n = A.shape[1]
    m = B.shape[2]
    p = C.shape[1]
    q = F.shape[1]
    if blended:
        for r in range(n):
            dxh[r] = 0.0
    for i in range(L):
        hi = h[i]
        if blended and hi == 0.0:
            continue
        o = 0 if blended else i * n
        w = 1.0 if blended else hi
        for jj in range(p):
            acc = 0.0
            for b in range(n):
                acc += C[i, jj, b] * xh[o + b]
            ey[jj] = acc - w * y[jj]
        s_norm2 = 0.0
        for k in range(q):
            acc = 0.0
            for jj in range(p):
                acc += F[i, k, jj] * ey[jj]
            sv[k] = acc
            s_norm2 += acc * acc
        s_norm = math.sqrt(s_norm2)
        # g = s^T M_i (h_i) B_i (m,), with M_i (h_i) B_i = F_i C_i (h_i) B_i (q, m)
        mhb_norm2 = 0.0
        for a in range(m):
            gv[a] = 0.0
        for k in range(q):
            for a in range(m):
                mhb = 0.0
                for jj in range(p):
                    cb = 0.0
                    for b in range(n):
                        cb += C[i, jj, b] * B[i, b, a]
                    mhb += F[i, k, jj] * cb
                mhb *= w
                mhb_norm2 += mhb * mhb
                gv[a] += sv[k] * mhb
        g_norm2 = 0.0
        for a in range(m):
            g_norm2 += gv[a] * gv[a]
        g_norm = math.sqrt(g_norm2)
        den = g_norm if g_norm > layer else layer
        if g_norm == 0.0 or den == 0.0:
            for a in range(m):
                nuv[a] = 0.0
        else:
            gain = rho[i] * s_norm * math.sqrt(mhb_norm2)
            if eta > 0.0:
                gain += eta * 0.5**beta * s_norm ** (2.0 * beta)
            for a in range(m):
                nuv[a] = -gv[a] / den * gain
        for r in range(n):
            acc = 0.0
            for b in range(n):
                acc += A[i, r, b] * xh[o + b]
            for a in range(m):
                acc += w * B[i, r, a] * (u[a] + nuv[a])
            for jj in range(p):
                acc -= K[i, r, jj] * ey[jj]
            if blended:
                dxh[r] += hi * acc
            else:
                dxh[o + r] = acc


@numba.njit(cache=True, error_model="numpy")
def _rhs(t, t_step, s, ds, rec, plant, prem, ts, ctrl, fault, noise, est, filt, recon, data, wk):
    """Derivative ``ds`` of the augmented state; fills ``rec = [u, y, μ, μ̂]``.

    ``data = (mode, t0, dt, U, Y, X, has_x)``: mode 0 simulates the plant in closed loop;
    mode 1 runs the estimator on recorded samples (``U`` (n_d, m), ``Y`` (n_d, p) and, if
    ``has_x``, the recorded states ``X`` (n_d, n) for measured premise variables), linearly
    interpolated at the stage times; the plant block of ``s`` is then frozen.
    """
    f_code, f_regs, f_out, h_code, h_regs, h_out = plant
    A, B, C = ts
    c_kind, Kc, c_code, c_regs, c_out, feedback = ctrl
    W, V, dt_w, dt_v = noise
    e_kind, Kobs, use_muhat, n_e, Fs, rho, eta, beta, layer = est[:9]
    tau, order = filt
    r_kind, Dinv, Gam, r_code, r_regs, r_out, rel_deg = recon
    mode, d_t0, d_dt, Ud, Yd, Xd, has_x = data
    z, nu, h, y, yhat, u, mu, muhat, tmp_n, d, fx, xe, sv, gv, nuv, xd = wk
    L = A.shape[0]
    n = A.shape[1]
    m = B.shape[2]
    p = C.shape[1]
    if mode == 1 and has_x == 1:
        _interp(Xd, d_t0, d_dt, t, xd)
    else:
        for b in range(n):
            xd[b] = s[b]
    x = xd  # the plant state (simulated, or recorded in data mode)
    xh = s[n : n + n_e]
    # xe: the state estimate x_hat fed to premise, controller and inverse; for the sliding-mode
    # observer it is the sum of the local estimates (34)
    if e_kind == 0:
        _put(xe, 0, x)
    elif e_kind == 3:  # local observers: x_hat = sum_i x_hat_i (34)
        _fill(xe, 0.0)
        for i in range(L):
            for b in range(n):
                xe[b] += xh[i * n + b]
    else:
        for b in range(n):
            xe[b] = xh[b]

    # measured output y = h(x) + v(t), or the recorded output
    if mode == 0:
        _put(h_regs, 0, x)
        tape_run(h_code, h_regs, h_out, y)
        iv = _held(V, dt_v, t_step)
        for j in range(p):
            y[j] += V[iv, j]
    else:
        _interp(Yd, d_t0, d_dt, t, y)

    # premise weights (7)-(8)
    if prem[8] == 0 or e_kind == 0:
        _weights(x, prem, z, nu, h)
    else:
        _weights(xe, prem, z, nu, h)

    # controller (the recorded input in data mode)
    xfb = x if feedback == 1 else xe
    if mode == 1:
        _interp(Ud, d_t0, d_dt, t, u)
    elif c_kind == 0:
        _fill(u, 0.0)
    elif c_kind == 1:
        _fill(u, 0.0)
        for i in range(L):
            if h[i] > 0.0:
                for a in range(m):
                    acc = 0.0
                    for b in range(n):
                        acc += Kc[i, a, b] * xfb[b]
                    u[a] += h[i] * acc
    else:
        _put(c_regs, 0, xfb)
        c_regs[n] = t
        tape_run(c_code, c_regs, c_out, u)

    if mode == 0:
        _fault(t, t_step, fault, mu)
    else:
        _fill(mu, math.nan)  # unknown in recorded data

    # derivative filter (45): d_0 = y, tau w_k' + w_k = d_{k-1}, d_k = w_k'
    off = n + n_e
    for j in range(p):
        d[0, j] = y[j]
        for k in range(order):
            wkj = s[off + j * order + k]
            d[k + 1, j] = (d[k, j] - wkj) / tau
            ds[off + j * order + k] = d[k + 1, j]

    # fault reconstruction
    _fill(muhat, math.nan)
    if r_kind == 1:
        # (53): mu_hat = sum_i h_i Dinv_i (y_e^(r) - Gamma_i x_hat) - u
        _fill(muhat, 0.0)
        for i in range(L):
            if h[i] > 0.0:
                for jj in range(p):
                    acc = d[rel_deg[jj], jj]
                    for b in range(n):
                        acc -= Gam[i, jj, b] * xe[b]
                    yhat[jj] = acc
                for a in range(m):
                    acc = 0.0
                    for jj in range(p):
                        acc += Dinv[i, a, jj] * yhat[jj]
                    muhat[a] += h[i] * acc
        for a in range(m):
            muhat[a] -= u[a]
    elif r_kind == 2:
        # (40)/(46): u + mu = g^{-1}(x_hat, y, y_e', ..., y_e^(a))
        _put(r_regs, 0, xe)
        for k in range(order + 1):
            for j in range(p):
                r_regs[n + k * p + j] = d[k, j]
        tape_run(r_code, r_regs, r_out, muhat)
        for a in range(m):
            muhat[a] -= u[a]

    # estimator
    if e_kind == 1:
        for jj in range(p):
            acc = 0.0
            for i in range(L):
                if h[i] > 0.0:
                    for b in range(n):
                        acc += h[i] * C[i, jj, b] * xh[b]
            yhat[jj] = acc - y[jj]  # innovation y_hat - y
        for a in range(m):
            tmp_n[a] = u[a] + (muhat[a] if use_muhat else 0.0)
        for r in range(n):
            acc = 0.0
            for i in range(L):
                if h[i] > 0.0:
                    ai = 0.0
                    for b in range(n):
                        ai += A[i, r, b] * xh[b]
                    for a in range(m):
                        ai += B[i, r, a] * tmp_n[a]
                    for jj in range(p):
                        ai -= Kobs[i, r, jj] * yhat[jj]
                    acc += h[i] * ai
            ds[n + r] = acc
    elif e_kind == 2:
        # Remark 4: x_hat' = f(x_hat, u + mu_hat) - sum_i h_i K_i (y_hat - y), y_hat = h(x_hat),
        # with the estimator's own model of f and h (est[9:15]), which may differ from the plant
        ef_regs = est[10]
        eh_regs = est[13]
        for b in range(n):
            eh_regs[b] = xh[b]
        tape_run(est[12], eh_regs, est[14], yhat)
        for jj in range(p):
            yhat[jj] -= y[jj]
        for b in range(n):
            ef_regs[b] = xh[b]
        for a in range(m):
            ef_regs[n + a] = u[a] + (muhat[a] if use_muhat else 0.0)
        tape_run(est[9], ef_regs, est[11], fx)
        for r in range(n):
            acc = fx[r]
            for i in range(L):
                if h[i] > 0.0:
                    for jj in range(p):
                        acc -= h[i] * Kobs[i, r, jj] * yhat[jj]
            ds[n + r] = acc
    elif e_kind == 3 or e_kind == 4:
        _rsmo(
            h,
            y,
            u,
            xh,
            ds[n : n + n_e],
            A,
            B,
            C,
            Kobs,
            Fs,
            rho,
            eta,
            beta,
            layer,
            e_kind == 4,
            yhat,
            sv,
            gv,
            nuv,
        )

    # plant (2): x' = f(x, u + mu) + w(t); frozen in data mode
    if mode == 0:
        _put(f_regs, 0, x)
        for a in range(m):
            f_regs[n + a] = u[a] + mu[a]
        tape_run(f_code, f_regs, f_out, fx)
        iw = _held(W, dt_w, t_step)
        for r in range(n):
            ds[r] = fx[r] + W[iw, r]
    else:
        for r in range(n):
            ds[r] = 0.0

    _put(rec, 0, u)
    _put(rec, m, y)
    _put(rec, m + p, mu)
    _put(rec, 2 * m + p, muhat)


@numba.njit(cache=True, error_model="numpy")
def _work(prem, ts, est, filt):
    """Work buffers of :func:`_rhs`, allocated once per run."""
    A, B, C = ts
    L = A.shape[0]
    n = A.shape[1]
    m = B.shape[2]
    p = C.shape[1]
    order = filt[1]
    return (
        np.empty(prem[2].shape[0]),
        np.empty(L),
        np.empty(L),
        np.empty(p),
        np.empty(p),
        np.empty(m),
        np.empty(m),
        np.empty(m),
        np.empty(max(n, m)),
        np.zeros((order + 1, p)),
        np.empty(n),
        np.empty(n),
        np.empty(est[4].shape[1]),
        np.empty(m),
        np.empty(m),
        np.empty(n),
    )


@numba.njit(cache=True, error_model="numpy")
def evaluate(t, t_step, s, plant, prem, ts, ctrl, fault, noise, est, filt, recon, data):
    """One evaluation of the augmented right-hand side: ``(ds (n_s,), rec (3m + p,))``.

    For integrators outside the kernel (the implicit reference of
    :mod:`tsfault.sim.implicit`); the fixed-step loop is :func:`run`.
    """
    m = ts[1].shape[2]
    p = ts[2].shape[1]
    ds = np.zeros(s.shape[0])
    rec = np.empty(3 * m + p)
    _rhs(
        t,
        t_step,
        s,
        ds,
        rec,
        plant,
        prem,
        ts,
        ctrl,
        fault,
        noise,
        est,
        filt,
        recon,
        data,
        _work(prem, ts, est, filt),
    )
    return ds, rec


@numba.njit(cache=True, error_model="numpy")
def run(
    s0, dt, n_steps, method, stride, bound, plant, prem, ts, ctrl, fault, noise, est, filt, recon,
    data,
):  # fmt: skip
    """Integrate from ``s0``; returns ``(S, R, status, k_fail, i_fail, s_last)``.

    ``S`` (n_rec, n_s) augmented states and ``R`` (n_rec, 3m + p) recorded signals at every
    ``stride``-th step; ``status`` 0 ok, 1 non-finite, 2 a state left ``bound`` (n_s,);
    ``k_fail`` the step and ``i_fail`` the offending component of the augmented state;
    ``s_last`` the augmented state at the end (at the failure: with the offending values).
    """
    m = ts[1].shape[2]
    p = ts[2].shape[1]
    n_s = s0.shape[0]
    wk = _work(prem, ts, est, filt)
    n_rec = n_steps // stride + 1
    S = np.full((n_rec, n_s), np.nan)
    R = np.full((n_rec, 3 * m + p), np.nan)
    s = s0.copy()
    # one call site of _rhs for every stage keeps the compiled code (and compile time) small
    n_stages = 1 if method == EULER else 4
    K = np.empty((4, n_s))
    st = np.empty(n_s)
    rec = np.empty(3 * m + p)
    junk = np.empty(3 * m + p)
    c_node = (0.0, 0.5, 0.5, 1.0)  # RK4 nodes; stage j evaluates at s + c_j dt K[j - 1]
    status = STATUS_OK
    k_fail = -1
    i_fail = -1
    for k in range(n_steps + 1):
        t = k * dt
        for j in range(n_stages if k < n_steps else 1):
            if j == 0:
                for q in range(n_s):
                    st[q] = s[q]
            else:
                h = c_node[j] * dt
                for q in range(n_s):
                    st[q] = s[q] + h * K[j - 1, q]
            _rhs(
                t + c_node[j] * dt,
                t,
                st,
                K[j],
                rec if j == 0 else junk,
                plant,
                prem,
                ts,
                ctrl,
                fault,
                noise,
                est,
                filt,
                recon,
                data,
                wk,
            )
            if j == 0 and k % stride == 0:
                row = k // stride
                for q in range(n_s):
                    S[row, q] = s[q]
                for q in range(rec.shape[0]):
                    R[row, q] = rec[q]
        if k == n_steps:
            break
        if method == EULER:
            for q in range(n_s):
                s[q] += dt * K[0, q]
        else:
            for q in range(n_s):
                s[q] += dt / 6.0 * (K[0, q] + 2.0 * K[1, q] + 2.0 * K[2, q] + K[3, q])
        for q in range(n_s):
            if not math.isfinite(s[q]):
                status = STATUS_NONFINITE
                i_fail = q
                break
            if abs(s[q]) > bound[q]:
                status = STATUS_BOUND
                i_fail = q
                break
        if status != STATUS_OK:
            k_fail = k + 1
            break
    return S, R, status, k_fail, i_fail, s
