"""The metrics of a run against direct numpy formulas on the whole record, bit for bit."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from tsfault.metrics import fault_errors, region_excursion, state_errors
from tsfault.sim.result import SimulationResult


def _result(t: np.ndarray) -> SimulationResult:
    rng = np.random.default_rng(7)
    n_t = t.size
    x = rng.normal(size=(n_t, 2))
    return SimulationResult(
        t=t, x=x, xhat=x + 1e-3 * rng.normal(size=(n_t, 2)), u=np.zeros((n_t, 1)),
        y=x[:, :1], mu=rng.normal(size=(n_t, 1)), muhat=rng.normal(size=(n_t, 1)),
        status="ok", meta={"region": ((-1.5, 1.5), (-2.0, 1.0))},
    )  # fmt: skip


def _direct(res: SimulationResult, window) -> dict:
    """The formulas on the whole record: mask, difference, per-column reductions."""
    mask = (res.t >= window[0] - 1e-12) & (res.t <= window[1] + 1e-12)
    ef = (res.muhat - res.mu)[mask]
    es = (res.xhat - res.x)[mask]
    lo = np.array([r[0] for r in res.meta["region"]])
    hi = np.array([r[1] for r in res.meta["region"]])
    out = np.any((res.x < lo) | (res.x > hi), axis=1)
    return {
        "fault_rmse": [float(np.sqrt(np.mean(np.square(c)))) for c in ef.T],
        "fault_bias": [float(np.mean(c)) for c in ef.T],
        "fault_max_abs_error": [float(np.max(np.abs(c))) for c in ef.T],
        "state_rmse": [float(np.sqrt(np.mean(np.square(c)))) for c in es.T],
        "region_exit_t": float(res.t[np.argmax(out)]),
        "outside_region_s": float(out.sum() * (res.t[1] - res.t[0])),
    }


def test_metrics_equal_the_direct_formulas_bit_for_bit():
    window = (4.0, 10.0)
    ordered = _result(np.arange(100_001) * 1e-4)
    shuffled = replace(ordered, t=np.random.default_rng(1).permutation(ordered.t))  # a mask
    for res in (ordered, shuffled):
        got = {**fault_errors(res, window), **state_errors(res, window), **region_excursion(res)}
        assert got == _direct(res, window)
