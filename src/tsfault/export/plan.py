"""What an export runs: the estimator of a setup as :class:`~tsfault.sim.online.OnlineEstimator`
runs it on a log of ``t, u, y``, and the layout of its compiled loop.

The premise variables come from where a plain log allows (:func:`tsfault.app.recording.
premise_plan` with no recorded states): the measured state, recovered from the outputs when
each state the premises use is an affine function of one output (``x_i = (y_k − b) / a``, the
other states 0: no premise reads them), else the estimate ``x̂`` (said in :attr:`Plan.notes`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tsfault.app.cases import CaseSetup
from tsfault.app.recording import premise_plan
from tsfault.errors import InvalidValueError, NotApplicableError
from tsfault.export.cmodule import Layout
from tsfault.sim.online import OnlineEstimator
from tsfault.sim.simulate import METHODS, Scenario, prepare, update_stride


@dataclass(frozen=True)
class Plan:
    """The estimator to export, how it runs online, and the notes to show."""

    setup: CaseSetup
    estimator: Any  # an Estimator (Any: the kinds' own attributes are read)
    method: str
    dt: float
    mode: str  # "data" or "data-x" (premise states recovered from y)
    premise_source: str
    premise_map: tuple[tuple[int, int, float, float], ...]
    layout: Layout
    kernel: Any  # tsfault.sim.specialise.Kernel
    notes: tuple[str, ...]
    log_stride: int = 1  # the case's own log, one sample in log_stride (a sampled estimator)

    def online(self) -> OnlineEstimator:
        """The Python reference: the same estimator, step for step."""
        return OnlineEstimator(
            self.setup.plant, self.estimator, dt=self.dt, xhat0=self.setup.xhat0,
            method=self.method,
        )  # fmt: skip

    def premise_x(self, y: np.ndarray) -> np.ndarray | None:
        """The measured states the premises read, from outputs ``y`` (n_t, p) (None in the
        ``data`` mode); as the C computes them."""
        if self.mode != "data-x":
            return None
        x = np.zeros((y.shape[0], self.layout.n))
        for i, k, a, b in self.premise_map:
            x[:, i] = (y[:, k] - b) / a
        return x


def plan(setup: CaseSetup, *, name: str, method: str | None = None) -> Plan:
    """The plan of ``setup``'s estimator (``name`` for messages)."""
    est0 = setup.estimator
    if est0 is None:
        raise InvalidValueError(f"{name} has no estimator to export")
    notes: list[str] = []
    sc_method = setup.scenario.method
    if method is None:
        method = sc_method if sc_method in METHODS else "rk4"
        if sc_method not in METHODS:
            notes.append(
                f"the case integrates with {sc_method!r}; the exported step uses fixed-step "
                "RK4 at the case's sample time (as OnlineEstimator does)"
            )
    if method not in METHODS:
        raise InvalidValueError(f"method = {method!r}; expected one of {sorted(METHODS)}")
    est, source, omap, warnings = premise_plan(setup, "auto", False)
    notes += [w.replace("; --premise-source chooses", "") for w in warnings]
    needs_x = est.premise_source == "state" and est.model.n_rules > 1
    mode = "data-x" if needs_x else "data"
    pmap = tuple(sorted((int(i), int(k), float(a), float(b)) for i, (k, a, b) in
                        (omap or {}).items()))  # fmt: skip
    if needs_x and not pmap:  # pragma: no cover - premise_plan gives a map or 'estimate'
        raise NotApplicableError(f"{name}: the premises need the measured state")
    dt = float(setup.scenario.dt)
    stride = 1
    if est.sample_time is not None:  # every call is one measurement: step at its sample time
        stride = update_stride(est, dt)
        if stride != 1:
            notes.append(
                f"estimator {est.name!r} updates every {est.sample_time:g} s: the export steps "
                f"once per sample time {est.sample_time:g} s (the case's step is {dt:g} s)"
            )
            dt = float(est.sample_time)
    plant = setup.plant
    OnlineEstimator(plant, est, dt=dt, xhat0=setup.xhat0, method=method)  # validates it all
    n = plant.n_states
    scenario = Scenario(x0=(0.0,) * n, t_final=dt, dt=dt, method=method)
    prep = prepare(plant, scenario, estimator=est, xhat0=setup.xhat0, mode=mode)
    k = prep.kernel
    m, p = plant.n_inputs, plant.n_outputs
    n_wk = int(next(ln for ln in k.source.splitlines() if ln.startswith("N_WK =")).split("=")[1])
    deriv = est.derivative
    xd = k.states["xd"].offset if "xd" in k.states else k.states.size
    lay = Layout(
        n=n, m=m, p=p, n_s=k.states.size, n_wk=n_wk, n_rec=k.record.size,
        # the data modes allocate the work blocks y (p), u (m), mu (m), muhat (m), then x̂ (n)
        xe=p + 3 * m, muhat=k.record["muhat"].offset, xd=xd,
        s0=np.asarray(prep.s0, float), bound=np.asarray(prep.bound, float),
        pf=np.asarray(k.pf, float), pi=np.asarray(k.pi, np.int64), dt=dt, method=method,
        mode=mode, has_update=bool(k.has_update),
        deriv_init=_derivative_start(deriv, p) if deriv is not None else (),
        premise_map=pmap,
    )  # fmt: skip
    _check_work_layout(k.source, lay)
    return Plan(setup, est, method, dt, mode, source, pmap, lay, k, tuple(notes), stride)


def _derivative_start(deriv, p: int) -> tuple[int, ...]:
    """Per state of the derivative estimator: the output it starts at (-1: at 0), read from
    its ``initial_state`` on probes; NotApplicableError if that is not a copy of ``y_0``."""
    probe = np.arange(1, p + 1, dtype=float) * 1.25 + 0.5
    at = np.asarray(deriv.initial_state(probe), float)
    out = []
    for v in at:
        hits = np.flatnonzero(probe == v)
        out.append(int(hits[0]) if hits.size else (-1 if v == 0.0 else -2))
    again = np.asarray(deriv.initial_state(probe * -3.0), float)
    expect = np.array([probe[k] * -3.0 if k >= 0 else 0.0 for k in out])
    if -2 in out or not np.array_equal(again, expect):
        raise NotApplicableError(
            f"derivative estimator {deriv.kind!r}: its initial state is not a copy of the "
            "first output y_0, which is what the export can start it at"
        )
    return tuple(out)


def _check_work_layout(source: str, lay: Layout) -> None:
    """The x̂ block is where the export reads it: the estimate's assignments write there."""
    want = [f"wk[{lay.xe + b}]" for b in range(lay.n)]
    block = f"wk[b + {lay.xe}]" if lay.xe else "wk[b]"
    if not (block in source or all(w in source for w in want)):
        raise NotApplicableError(
            "the compiled loop does not keep x̂ at the work offset the export reads "
            f"(wk[{lay.xe}:{lay.xe + lay.n}]); the data-mode work layout changed"
        )
