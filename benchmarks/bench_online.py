"""Per-sample (online) estimation: tsfault's OnlineEstimator against a plain numpy update.

Both advance the Example 2 T–S Luenberger observer (9 rules, the paper's L_i) by one sample
per call on the same recording (10 s of the closed loop at a 1 ms sample period), with the
input and output interpolated linearly between samples and one RK4 step per sample. The plain
update is written here with numpy; the two must agree before the times are compared.

    python benchmarks/bench_online.py
"""

from __future__ import annotations

import time

import numpy as np

from bench_kernel import _tri_weights
from tsfault.cases import build_case
from tsfault.examples import paper_example2 as ex
from tsfault.sim.online import OnlineEstimator
from tsfault.sim.simulate import simulate

DT = 1e-3


def plain_online(model, L, xhat0):
    """A per-sample numpy update of the same observer; returns step(u, y, x) -> xhat."""
    A, B, C, L = (np.asarray(a) for a in (model.A, model.B, model.C, L))
    state = {"xh": np.asarray(xhat0, float), "last": None}

    def rhs(xh, u, y, x):
        h = np.outer(_tri_weights(x[0]), _tri_weights(x[1])).reshape(9)
        Ah, Bh, Ch, Lh = (np.tensordot(h, M, 1) for M in (A, B, C, L))
        return Ah @ xh + Bh @ u - Lh @ (Ch @ xh - y)

    def step(u, y, x):
        if state["last"] is not None:
            u0, y0, x0 = state["last"]
            mid = [(a + b) / 2 for a, b in ((u0, u), (y0, y), (x0, x))]
            xh = state["xh"]
            k1 = rhs(xh, u0, y0, x0)
            k2 = rhs(xh + DT / 2 * k1, *mid)
            k3 = rhs(xh + DT / 2 * k2, *mid)
            k4 = rhs(xh + DT * k3, u, y, x)
            state["xh"] = xh + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        state["last"] = (u, y, x)
        return state["xh"]

    return step


def main() -> None:
    setup = build_case("ex2-luenberger", dt=DT)
    r = simulate(
        setup.plant,
        setup.scenario,
        estimator=setup.estimator,
        controller=setup.controller,
        xhat0=setup.xhat0,
    )
    n = r.t.shape[0]
    online = OnlineEstimator(setup.plant, setup.estimator, dt=DT, xhat0=setup.xhat0)
    online.step(r.u[0], r.y[0], x=r.x[0])  # compile or load the kernel
    online.reset()
    t0 = time.perf_counter()
    ours = np.array([online.step(r.u[k], r.y[k], x=r.x[k])[0] for k in range(n)])
    t_ours = time.perf_counter() - t0
    plain = plain_online(ex.ts_model_published(), ex.PAPER_OBSERVER_GAINS, setup.xhat0)
    t0 = time.perf_counter()
    ref = np.array([plain(r.u[k], r.y[k], r.x[k]) for k in range(n)])
    t_plain = time.perf_counter() - t0
    print(
        f"agreement (OnlineEstimator vs plain numpy): max |diff| = {np.max(np.abs(ours - ref)):.3g}"
    )
    print(f"OnlineEstimator.step: {t_ours / n * 1e6:.1f} us per sample ({n} samples)")
    print(f"plain numpy update:   {t_plain / n * 1e6:.1f} us per sample")
    print(f"ratio plain / OnlineEstimator: {t_plain / t_ours:.1f}x")


if __name__ == "__main__":
    main()
