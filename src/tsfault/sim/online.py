"""Per-sample (online) use of an estimator: feed ``(u_k, y_k)``, get ``x̂_k`` and ``μ̂_k``.

The estimator advances one sample period per call with the compiled kernel in its data mode,
the input and output interpolated linearly between the previous sample and the new one (both
known at ``t_k``, so the update is causal). Feeding a recording sample by sample gives the same
estimates as :func:`tsfault.sim.estimate.estimate_from_data` on the whole recording.

Each call is one call of the generated ``advance`` (:mod:`tsfault.sim.loop_template`) on
buffers allocated once here: the state, the three-row tables of recorded samples (the new
sample is copied into their last row) and the scratch vector. Per call, Python only checks the
types and shapes of the samples (their finiteness is checked by ``advance``) and allocates the
returned arrays.

This is the one stateful object of the library: it holds the estimator's state between calls.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import ArrayLike

from tsfault.errors import InvalidValueError, ShapeError
from tsfault.estimators.base import Estimator
from tsfault.model.plant import NonlinearPlant
from tsfault.sim.simulate import METHODS, Scenario, prepare, update_stride

#: Statuses of ``advance`` besides those of ``run`` (0 ok, 1 non-finite, 2 bound).
_BAD_SAMPLE, _SHORT_WORK = 3, 4
_ndarray = np.ndarray


class OnlineEstimator:
    """Run ``estimator`` of ``plant`` online at the sample period ``dt``.

    ``step(u, y, x=None)`` takes the samples at the next time (the first call defines
    ``t_0``) and returns ``(x̂, μ̂)``; ``x`` (recorded states) is needed only when the
    estimator takes its premise variables from the measured state (``premise_source="state"``
    with more than one rule), unless ``premise_outputs`` says how to recover those states from
    the outputs: state ``i`` -> ``(k, a, b)`` with ``y_k = a x_i + b``
    (:func:`tsfault.sim.premise_check.output_states`). A step that diverges raises
    :class:`InvalidValueError` and leaves the estimator unusable until :meth:`reset`.
    :meth:`from_config` builds it from a TOML file.
    """

    def __init__(
        self,
        plant: NonlinearPlant,
        estimator: Estimator,
        *,
        dt: float,
        xhat0: ArrayLike | None = None,
        method: str = "rk4",
        premise_outputs: dict[int, tuple[int, float, float]] | None = None,
    ):
        if estimator is None:
            raise InvalidValueError("OnlineEstimator needs an estimator")
        if method not in METHODS:
            raise InvalidValueError(f"method = {method!r}; expected one of {sorted(METHODS)}")
        n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
        self._needs_x = estimator.premise_source == "state" and estimator.model.n_rules > 1
        self._from_y = None
        if premise_outputs and self._needs_x:
            idx = np.array(sorted(premise_outputs), dtype=int)
            rows = [premise_outputs[int(i)] for i in idx]
            self._from_y = (
                idx,
                np.array([r[0] for r in rows], dtype=int),
                np.array([r[1] for r in rows], dtype=float),
                np.array([r[2] for r in rows], dtype=float),
            )
        scenario = Scenario(x0=(0.0,) * n, t_final=dt, dt=dt, method=method)
        self._prep = {
            mode: prepare(plant, scenario, estimator=estimator, xhat0=xhat0, mode=mode)
            for mode in (("data-x",) if self._needs_x else ("data", "data-x"))
        }
        self._plant, self._estimator, self._method = plant, estimator, method
        self._xhat0 = xhat0
        self.dt = float(dt)
        if estimator.sample_time is not None:  # every sample is one measurement update
            update_stride(estimator, self.dt, exact_one=True)
        kernel = self._prep["data-x"].kernel
        states, record = kernel.states, kernel.record
        n_s = states.size
        # buffers shared with the compiled advance (bound into it below, written in place)
        self._s = self._prep["data-x"].s0.copy()
        self._tables = tuple(np.zeros((3, w)) for w in (m, p, n))  # [previous, current, new]
        self._rows = tuple(table[2] for table in self._tables)
        self._shapes = ((m,), (p,), (n,))
        self._work = np.zeros(
            max(prep.kernel.module.advance_work_size(n_s) for prep in self._prep.values())
        )
        self._advance = {}
        for mode, prep in self._prep.items():
            k = prep.kernel
            if k.states != states or k.record != record:  # pragma: no cover - one layout
                raise RuntimeError("the data modes' kernels have different layouts")
            self._advance[mode] = functools.partial(
                k.module.advance, self._s, *self._tables, self._work, self.dt,
                METHODS[method], k.has_update, prep.bound, k.pf, k.pi,
            )  # fmt: skip
        self._n_out = n_s + record.size  # advance's out: [s | rec]
        self._xd = states["xd"].offset
        self._xs = slice(states["xs"].offset, states["xs"].stop)
        self._muhat = slice(n_s + record["muhat"].offset, n_s + record["muhat"].stop)
        self._y = slice(n_s + record["y"].offset, n_s + record["y"].stop)
        probe = np.zeros((1, states["xs"].size))
        ident = type(estimator).estimate_from is Estimator.estimate_from
        self._identity = ident and estimator.estimate(probe) is probe  # x̂ is the state
        self.reset()

    @classmethod
    def from_config(
        cls, path, *, premise_source: str | None = None, method: str | None = None
    ) -> OnlineEstimator:
        """The online estimator of a TOML file's estimator (or a built-in case's), at its
        ``dt``, ``method`` and ``xhat0``: :func:`tsfault.config.online.online_estimator`.
        The file's ``premise_source = "state"`` (the default) becomes ``"output"`` where the
        outputs measure the premise states (``step(u, y)`` is then enough); where they do not,
        the error names ``premise_source = "estimate"`` and ``"output"``."""
        from tsfault.config.online import online_estimator

        return online_estimator(path, premise_source=premise_source, method=method)

    @property
    def premise_source(self) -> str:
        """Where the rule weights come from online: ``"output"`` (recovered from ``y``),
        ``"state"`` (``x=`` at every step), ``"estimate"`` or ``"none"`` (one rule)."""
        if self._estimator.model.n_rules <= 1:
            return "none"
        if self._from_y is not None:
            return "output"
        return self._estimator.premise_source

    def _states_from_outputs(self, y) -> np.ndarray:
        """The premise states recovered from the outputs (``x_i = (y_k - b) / a``), zero for
        the states no premise variable uses."""
        assert self._from_y is not None
        idx, k, a, b = self._from_y
        x = np.zeros(self._shapes[2])
        x[idx] = (self._vector("y", y, self._shapes[1][0])[k] - b) / a
        return x

    def reset(self) -> None:
        """Back to the initial estimate; the next :meth:`step` is sample 0."""
        self._s[:] = self._prep["data-x"].s0
        for table in self._tables:
            table[:] = 0.0
        self._work[:] = 0.0
        self._broken = False
        self.k = -1

    def _vector(self, name: str, value, width: int) -> np.ndarray:
        v = np.asarray(value, dtype=float).reshape(-1)
        if v.shape != (width,):
            raise ShapeError(f"{name} has shape {v.shape}; expected ({width},)")
        if not np.all(np.isfinite(v)):
            raise InvalidValueError(f"{name} = {v.tolist()} has non-finite entries")
        return v

    def _load(self, u, y, x) -> bool:
        """Copy the samples into the tables' new rows if they are arrays of the right shapes
        (their finiteness is left to ``advance``); ``False``: they need :meth:`_load_checked`."""
        su, sy, sx = self._shapes
        if type(u) is not _ndarray or u.shape != su or type(y) is not _ndarray or y.shape != sy:
            return False
        ru, ry, rx = self._rows
        if x is None:
            if self._needs_x:
                return False
            rx[...] = 0.0
        elif type(x) is not _ndarray or x.shape != sx:
            return False
        else:
            rx[...] = x
        ru[...] = u
        ry[...] = y
        return True

    def _load_checked(self, u, y, x) -> None:
        """Every check of the samples in order (the first failure raises), then as :meth:`_load`."""
        m, p, n = (s[0] for s in self._shapes)
        ru, ry, rx = self._rows
        ru[...] = self._vector("u", u, m)
        ry[...] = self._vector("y", y, p)
        if x is None and self._needs_x:
            raise InvalidValueError(
                "the estimator takes its premise variables from the measured state; pass x= "
                "(the measured states) or build it with premise_source='estimate'"
            )
        rx[...] = 0.0 if x is None else self._vector("x", x, n)

    def step(self, u, y, x=None) -> tuple[np.ndarray, np.ndarray]:
        """Advance to the next sample; returns ``(x̂ (n,), μ̂ (m,))`` at that sample."""
        if self._broken:
            raise InvalidValueError("the estimator diverged; call reset() before stepping again")
        start = self.k < 0
        if x is None and self._from_y is not None:
            x = self._states_from_outputs(y)
        if start or not self._load(u, y, x):
            self._load_checked(u, y, x)
            if start:  # sample 0: start the derivative estimator at rest on y_0
                deriv = self._estimator.derivative
                if deriv is not None:
                    self._s[self._xd :] = deriv.initial_state(self._rows[1].copy())
        out = np.empty(self._n_out)
        status = self._advance["data" if x is None else "data-x"](start, out)
        if status:
            if status == _BAD_SAMPLE:  # nothing changed; name the offending sample
                self._load_checked(u, y, x)
                raise InvalidValueError("a sample has non-finite entries")  # pragma: no cover
            if status == _SHORT_WORK:  # pragma: no cover - sized from the same module
                raise RuntimeError("OnlineEstimator: scratch vector too short for advance")
            self._broken = True
            raise InvalidValueError(f"the estimator diverged at sample {self.k + 1}")
        self.k += 1
        xs = out[self._xs]
        xhat = (
            xs if self._identity else self._estimator.estimate_from(xs[None], out[self._y][None])[0]
        )
        return xhat, out[self._muhat]
