"""Speed of the compiled loop against a plain per-step numpy loop of the same equations.

The run: Example 2 (the two-link robot (58)) in closed loop with the backstepping law on x,
the paper's faults, the 9-rule T–S Luenberger observer with the paper's L_i; 10 s with
dt = 1e-4 (10^5 RK4 steps). The plain loop below is written here, independently of tsfault's
kernel, with numpy per step; both runs are compared for agreement before the times are shown.

    python benchmarks/bench_kernel.py            # full: both loops over 10^5 steps
    python benchmarks/bench_kernel.py --quick    # plain loop over 10^4 steps, time scaled

The first-call compile time is measured in fresh subprocesses: once with an empty numba cache
(cold) and once more with the cache it left (warm, i.e. "cached across processes").
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from tsfault.control.pdc import ExpressionController
from tsfault.estimators.luenberger import TSLuenbergerObserver
from tsfault.examples import paper_example2 as ex
from tsfault.sim.simulate import Scenario, simulate

K1 = K2 = ex.BACKSTEPPING_GAINS[0]
G = 9.8


def _tri_weights(z: float) -> np.ndarray:
    """Triangles at -pi/2, 0, pi/2 with shoulders, clipped to the range."""
    c = math.pi / 2
    z = min(max(z, -c), c)
    if z <= 0:
        return np.array([-z / c, 1 + z / c, 0.0])
    return np.array([0.0, 1 - z / c, z / c])


def plain_loop(n_steps: int, dt: float, model, L) -> np.ndarray:
    A, B, C = np.asarray(model.A), np.asarray(model.B), np.asarray(model.C)
    L = np.asarray(L)

    def fault(t):
        if t < 3.0:
            return np.zeros(2)
        return np.array([50 * math.sin(2 * (t - 3)), 50 * (1 - math.exp(-4 * (t - 3)))])

    def robot(x, v):
        q1, q2, w1, w2 = x
        c12 = math.cos(q1 - q2)
        s21 = math.sin(q2 - q1)
        M = np.array([[2.0, c12], [c12, 1.0]])
        Cq = s21 * np.array([[0.0, w2], [-w1, 0.0]])
        Gq = np.array([-2 * G * math.sin(q1), -G * math.sin(q2)])
        acc = np.linalg.solve(M, v - Cq @ x[2:] - Gq)
        return np.concatenate([x[2:], acc])

    def control(xh, t):
        q, w = xh[:2], xh[2:]
        qd, wd, ad = math.sin(0.5 * t), 0.5 * math.cos(0.5 * t), -0.25 * math.sin(0.5 * t)
        e1 = q - qd
        e2 = w - (wd - K1 * e1)
        c12 = math.cos(q[0] - q[1])
        s21 = math.sin(q[1] - q[0])
        M = np.array([[2.0, c12], [c12, 1.0]])
        Cq = s21 * np.array([[0.0, w[1]], [-w[0], 0.0]])
        Gq = np.array([-2 * G * math.sin(q[0]), -G * math.sin(q[1])])
        return M @ (ad - K1 * (w - wd) - e1 - K2 * e2) + Cq @ w + Gq

    def rhs(t, t_step, s):
        x, xh = s[:4], s[4:]
        y = x[:2]
        h = np.outer(_tri_weights(y[0]), _tri_weights(y[1])).reshape(9)
        u = control(x, t)
        Ah = np.tensordot(h, A, 1)
        Bh = np.tensordot(h, B, 1)
        Ch = np.tensordot(h, C, 1)
        Lh = np.tensordot(h, L, 1)
        dxh = Ah @ xh + Bh @ u - Lh @ (Ch @ xh - y)
        return np.concatenate([robot(x, u + fault(t_step)), dxh])

    s = np.concatenate([ex.X0, ex.XHAT0]).astype(float)
    for k in range(n_steps):
        t = k * dt
        k1 = rhs(t, t, s)
        k2 = rhs(t + dt / 2, t, s + dt / 2 * k1)
        k3 = rhs(t + dt / 2, t, s + dt / 2 * k2)
        k4 = rhs(t + dt, t, s + dt * k3)
        s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


def compiled(n_steps: int, dt: float):
    plant = ex.plant()
    model = ex.ts_model_published()
    ctrl = ExpressionController(ex.backstepping_controller(), plant.states, ex.T, feedback="state")
    obs = TSLuenbergerObserver(model, ex.PAPER_OBSERVER_GAINS)
    sc = Scenario(
        x0=tuple(ex.X0), t_final=n_steps * dt, dt=dt, fault=ex.fault_profile("paper"), bound=1e12
    )
    return lambda: simulate(plant, sc, estimator=obs, controller=ctrl, xhat0=tuple(ex.XHAT0))


_CHILD = """
import time
t0 = time.perf_counter()
from tsfault.sim.simulate import Scenario, simulate
from tsfault.examples import paper_example2 as ex
r = simulate(ex.plant(), Scenario(x0=tuple(ex.X0), t_final=0.01, dt=1e-4))
print(time.perf_counter() - t0)
"""


def first_call(cache_dir: str) -> float:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run(
        [sys.executable, "-c", _CHILD], env=env, check=True, capture_output=True, text=True
    )
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="plain loop over 1/10 of the steps")
    ap.add_argument("--no-compile", action="store_true", help="skip the compile-time probes")
    args = ap.parse_args()
    dt, n_steps = 1e-4, 100_000
    plain_steps = n_steps // 10 if args.quick else n_steps

    if not args.no_compile:
        with tempfile.TemporaryDirectory() as cache:
            cold = first_call(cache)
            warm = first_call(cache)
        print(
            f"first call in a new process: cold cache {cold:.2f} s, warm cache {warm:.2f} s "
            "(imports included)"
        )

    run = compiled(n_steps, dt)
    model = ex.ts_model_published()
    run()  # compile or load from cache
    best = math.inf
    for _ in range(3):
        r = run()
        best = min(best, r.wall_time_s)
    t0 = time.perf_counter()
    s_plain = plain_loop(plain_steps, dt, model, ex.PAPER_OBSERVER_GAINS)
    plain = time.perf_counter() - t0
    plain_full = plain * n_steps / plain_steps

    if plain_steps == n_steps:
        s_comp = np.concatenate([r.x[-1], r.xhat[-1]])
        diff = np.max(np.abs(s_comp - s_plain)) if r.status == "ok" else math.nan
        print(f"agreement of final states (compiled vs plain): max |diff| = {diff:.3g}")
    else:
        r_short = compiled(plain_steps, dt)()
        diff = np.max(np.abs(np.concatenate([r_short.x[-1], r_short.xhat[-1]]) - s_plain))
        print(f"agreement after {plain_steps} steps: max |diff| = {diff:.3g}")
    print(
        f"compiled loop: {best:.3f} s for {n_steps} RK4 steps ({best / n_steps * 1e6:.2f} us/step)"
    )
    scaled = " (scaled from a shorter run)" if plain_steps != n_steps else ""
    print(f"plain numpy loop: {plain_full:.2f} s for {n_steps} steps{scaled}")
    print(f"ratio plain / compiled: {plain_full / best:.0f}x")


if __name__ == "__main__":
    main()
