"""Per-sample (online) use of an estimator: feed ``(u_k, y_k)``, get ``x̂_k`` and ``μ̂_k``.

The estimator advances one sample period per call with the compiled kernel in its data mode,
the input and output interpolated linearly between the previous sample and the new one (both
known at ``t_k``, so the update is causal). Feeding a recording sample by sample gives the same
estimates as :func:`tsfault.sim.estimate.estimate_from_data` on the whole recording.

This is the one stateful object of the library: it holds the estimator's state between calls.
"""

from __future__ import annotations

import numpy as np

from tsfault.errors import InvalidValueError, ShapeError
from tsfault.model.plant import NonlinearPlant
from tsfault.sim.runtime import STATUS_OK
from tsfault.sim.simulate import METHODS, Scenario, prepare


class OnlineEstimator:
    """Run ``estimator`` of ``plant`` online at the sample period ``dt``.

    ``step(u, y, x=None)`` takes the samples at the next time (the first call defines
    ``t_0``) and returns ``(x̂, μ̂)``; ``x`` (recorded states) is needed only when the
    estimator takes its premise variables from the measured state (``premise_source="state"``
    with more than one rule). A step that diverges raises :class:`InvalidValueError` and
    leaves the estimator unusable until :meth:`reset`.
    """

    def __init__(
        self, plant: NonlinearPlant, estimator, *, dt: float, xhat0=None, method: str = "rk4"
    ):
        if estimator is None:
            raise InvalidValueError("OnlineEstimator needs an estimator")
        if method not in METHODS:
            raise InvalidValueError(f"method = {method!r}; expected one of {sorted(METHODS)}")
        n = plant.n_states
        model = getattr(estimator, "model", None)
        self._needs_x = (
            getattr(estimator, "premise_source", "estimate") == "state"
            and model is not None
            and model.n_rules > 1
        )
        scenario = Scenario(x0=(0.0,) * n, t_final=dt, dt=dt, method=method)
        self._prep = {
            mode: prepare(plant, scenario, estimator=estimator, xhat0=xhat0, mode=mode)
            for mode in (("data-x",) if self._needs_x else ("data", "data-x"))
        }
        self._plant, self._estimator, self._method = plant, estimator, method
        self.dt = float(dt)
        self.reset()

    def reset(self) -> None:
        """Back to the initial estimate; the next :meth:`step` is sample 0."""
        self._s = self._prep["data-x"].s0.copy()
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._broken = False
        self.k = -1

    def _vector(self, name: str, value, width: int) -> np.ndarray:
        v = np.asarray(value, dtype=float).reshape(-1)
        if v.shape != (width,):
            raise ShapeError(f"{name} has shape {v.shape}; expected ({width},)")
        if not np.all(np.isfinite(v)):
            raise InvalidValueError(f"{name} = {v.tolist()} has non-finite entries")
        return v

    def step(self, u, y, x=None) -> tuple[np.ndarray, np.ndarray]:
        """Advance to the next sample; returns ``(x̂ (n,), μ̂ (m,))`` at that sample."""
        if self._broken:
            raise InvalidValueError("the estimator diverged; call reset() before stepping again")
        plant = self._plant
        n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
        u = self._vector("u", u, m)
        y = self._vector("y", y, p)
        if x is None and self._needs_x:
            raise InvalidValueError(
                "the estimator takes its premise variables from the measured state; pass x= "
                "(the measured states) or build it with premise_source='estimate'"
            )
        prep = self._prep["data" if x is None else "data-x"]
        x = np.zeros(n) if x is None else self._vector("x", x, n)
        if self._last is None:  # sample 0: start the derivative estimator at rest on y_0
            deriv = self._estimator.derivative
            if deriv is not None:
                self._s[prep.kernel.states["xd"].offset :] = deriv.initial_state(y)
            U, Y, X, steps = u[None], y[None], x[None], 0
        else:
            lu, ly, lx = self._last
            U, Y, X, steps = np.vstack([lu, u]), np.vstack([ly, y]), np.vstack([lx, x]), 1
        sig = prep.signals.with_data(0.0, self.dt, U, Y, X)
        S, R, status, _k, _i, s_last = prep.run(self._s, steps, signals=sig, stride=1)
        if status != STATUS_OK:
            self._broken = True
            raise InvalidValueError(f"the estimator diverged at sample {self.k + 1}")
        self._s = s_last.copy()
        self._last = (u, y, x)
        self.k += 1
        k = prep.kernel
        xhat = self._estimator.estimate(k.block(S[-1:], "xs"))[0]
        return xhat, k.signal(R[-1:], "muhat")[0].copy()
