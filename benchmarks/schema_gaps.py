"""The numbers of three schema gaps of issue 11: disturbance inputs, PI control, p > m.

Runs the setups of tests/test_disturbance.py, tests/test_pi_controller.py and
tests/test_inverse_outputs.py (the DC motor of examples/dc_motor_s2.toml with a load torque,
a PI speed controller, a current sensor) and prints what those tests bound. Not a speed claim.

    python benchmarks/schema_gaps.py
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from test_disturbance import motor_with_load  # noqa: E402
from test_inverse_outputs import motor  # noqa: E402
from test_pi_controller import FAULT, K_I, REF, K, motor_pi  # noqa: E402
from tsfault.config import build_setup  # noqa: E402
from tsfault.sim.simulate import simulate  # noqa: E402


def run(setup, scenario=None, estimator=None):
    return simulate(
        setup.plant, scenario or setup.scenario, estimator=estimator or setup.estimator,
        controller=setup.controller, xhat0=setup.xhat0,
    )  # fmt: skip


def disturbance(tmp: Path) -> None:
    setup = build_setup(motor_with_load(tmp))
    res = run(setup)
    late = res.t >= 5.0
    err = res.muhat[late, 0] - res.mu[late, 0]
    print(f"1. unknown load: mean(muhat - mu) on [5, 6] s = {np.mean(err):.6f} V; "
          f"max |err + R T_L / Kt| = {np.max(np.abs(err + 0.2)):.2e}")  # fmt: skip
    load = setup.scenario.disturbance
    zero = dataclasses.replace(
        load, terms=tuple(dataclasses.replace(t, amplitude=0.0) for t in load.terms)
    )
    free = run(setup, dataclasses.replace(setup.scenario, disturbance=zero))
    print(f"   no load: max |muhat - mu| = {np.max(np.abs(free.muhat[late] - free.mu[late])):.2e}")
    path = motor_with_load(tmp)
    path.write_text(path.read_text().replace("tau = 0.005", 'tau = 0.005\ndisturbance = "known"'))
    known = run(build_setup(path))
    err = np.max(np.abs(known.muhat[late] - known.mu[late]))
    print(f"   known load (disturbance = 'known'): max |muhat - mu| = {err:.2e}")


def pi_control(tmp: Path) -> None:
    for feedback in ("state", "estimate"):
        setup = build_setup(motor_pi(tmp, feedback))
        res = run(setup)
        at5 = abs(res.y[res.t >= 5.0][0, 0] - REF)
        print(f"2. PI on the {feedback}: |speed - 8| at t = 5 s {at5:.2e}, at 6 s "
              f"{abs(res.y[-1, 0] - REF):.2e}")  # fmt: skip
    setup = build_setup(motor_pi(tmp, "state"))
    res = run(setup)
    plant = setup.plant

    def rhs(t, s, mu):
        return [*plant.rhs(s[:2], [-np.dot(K, s[:2]) + K_I * s[2]], [mu]), REF - s[0]]

    s0, worst = np.zeros(3), 0.0
    for span, mu, sel in (((0, 3), 0.0, res.t < 3), ((3, 6), FAULT, res.t >= 3)):
        sol = solve_ivp(rhs, span, s0, args=(mu,), method="LSODA", rtol=1e-10, atol=1e-12,
                        dense_output=True)  # fmt: skip
        got = np.column_stack([res.x[sel], res.controller_states[sel]])
        worst = max(worst, float(np.max(np.abs(got - sol.sol(res.t[sel]).T))))
        s0 = sol.y[:, -1]
    print(f"   max |RK4 loop - solve_ivp| over (w, i, xi): {worst:.2e}")
    static = build_setup(ROOT / "examples" / "dc_motor_s2.toml", t_final=6.0, dt=2e-4)
    base = run(static, dataclasses.replace(static.scenario, fault=setup.scenario.fault))
    print(f"   static law v = 4 + 0.5 (8 - w): |speed - 8| at 6 s {abs(base.y[-1, 0] - REF):.3f}")


def more_outputs(tmp: Path) -> None:
    square = build_setup(motor(tmp, current=False))
    chosen = build_setup(motor(tmp, current=True, extra='inverse_outputs = ["speed"]'))
    gains = np.concatenate([square.estimator.gains, 0 * square.estimator.gains], axis=2)
    a = run(square)
    b = run(chosen, estimator=dataclasses.replace(chosen.estimator, gains=gains))
    print(f"3. chosen outputs vs square system: max |muhat diff| "
          f"{np.max(np.abs(a.muhat - b.muhat)):.1e}, max |xhat diff| "
          f"{np.max(np.abs(a.xhat - b.xhat)):.1e}")  # fmt: skip
    left = run(build_setup(motor(tmp, current=True)))
    late = left.t >= 4.0

    def rmse(r):
        return float(np.sqrt(np.mean((r.muhat[late] - r.mu[late]) ** 2)))

    print(f"   left inverse: fault RMSE on [4, 6] s {rmse(left):.2e} (speed alone {rmse(a):.2e})")


def main() -> None:
    tmp = Path(tempfile.mkdtemp())
    disturbance(tmp)
    pi_control(tmp)
    more_outputs(tmp)


if __name__ == "__main__":
    main()
