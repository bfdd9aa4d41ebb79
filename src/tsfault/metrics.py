"""Numbers that summarise a run: fault-estimation and state-estimation errors on a window."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tsfault.analysis.quality import quality
from tsfault.errors import InvalidValueError
from tsfault.sim.result import SimulationResult

DEFAULT_WINDOW = (4.0, 10.0)


def _window_mask(t: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    lo, hi = window
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise InvalidValueError(f"eval_window = {window}; expected two finite times lo < hi")
    return (t >= lo - 1e-12) & (t <= hi + 1e-12)


def _window_rows(t: np.ndarray, window: tuple[float, float]) -> slice | np.ndarray:
    """The samples of ``window``: a slice when they are consecutive (times in order), else the
    mask. ``a[rows] - b[rows]`` has the elements of ``(a - b)[mask]`` without subtracting
    outside the window."""
    mask = _window_mask(t, window)
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return slice(0, 0)
    lo, hi = int(idx[0]), int(idx[-1]) + 1
    return slice(lo, hi) if hi - lo == idx.size else mask


def _per_column(err: np.ndarray, fn) -> list[float | None] | None:
    if err.shape[0] == 0 or err.shape[1] == 0:
        return None
    out: list[float | None] = []
    for j in range(err.shape[1]):
        col = err[:, j]
        out.append(float(fn(col)) if np.all(np.isfinite(col)) else None)
    return out


def rmse(err: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(err))))


def fault_errors(result: SimulationResult, window=DEFAULT_WINDOW) -> dict[str, Any]:
    """``fault_rmse``, ``fault_bias`` (mean of ``μ̂ − μ``), ``fault_max_abs_error`` per channel."""
    if not result.has_fault_estimate:
        return {"fault_rmse": None, "fault_bias": None, "fault_max_abs_error": None}
    rows = _window_rows(result.t, window)
    err = result.muhat[rows] - result.mu[rows]
    return {
        "fault_rmse": _per_column(err, rmse),
        "fault_bias": _per_column(err, np.mean),
        "fault_max_abs_error": _per_column(err, lambda c: np.max(np.abs(c))),
    }


def state_errors(result: SimulationResult, window=DEFAULT_WINDOW) -> dict[str, Any]:
    """``state_rmse``: RMS of ``x̂ − x`` per state on the window (None without an estimate)."""
    if result.xhat.shape[1] != result.x.shape[1]:
        return {"state_rmse": None}
    rows = _window_rows(result.t, window)
    return {"state_rmse": _per_column(result.xhat[rows] - result.x[rows], rmse)}


def region_excursion(result: SimulationResult) -> dict[str, Any]:
    """When the plant state first left its declared region, and for how long it was outside."""
    region = result.meta.get("region")
    if region is None or result.t.size == 0:
        return {"region_exit_t": None, "outside_region_s": None}
    outside = np.zeros(result.t.size, dtype=bool)
    for j, (lo, hi) in enumerate(region):  # column by column: no (n_t, n) temporaries
        col = result.x[:, j]
        outside |= (col < lo) | (col > hi)
    first = float(result.t[np.argmax(outside)]) if outside.any() else None
    return {
        "region_exit_t": first,
        "outside_region_s": float(
            outside.sum() * (result.t[1] - result.t[0] if result.t.size > 1 else 0.0)
        ),
    }


def quality_of(result: SimulationResult, fault_rmse) -> dict[str, Any]:
    """``quality``, ``quality_ratio`` and ``fault_amplitude`` of a run
    (:func:`tsfault.analysis.quality.quality`; no verdict without a fault estimate or for a
    diverged run, whose ``status`` says it all)."""
    if not result.has_fault_estimate or result.diverged:
        return quality(result.mu[:0], None)
    return quality(result.mu, fault_rmse)


def summarise(
    result: SimulationResult,
    *,
    case: str,
    window=DEFAULT_WINDOW,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The ``metrics.json`` record of one run."""
    window = (float(window[0]), float(window[1]))
    mask = _window_mask(result.t, window)
    out: dict[str, Any] = {
        "case": case,
        "estimator": result.meta.get("estimator", "none"),
        "controller": result.meta.get("controller", "none"),
        "method": result.method,
        "dt": result.dt,
        "steps": result.steps,
        "t_final": result.steps * result.dt,
        "eval_window": list(window),
        "eval_samples": int(mask.sum()),
    }
    out.update(fault_errors(result, window))
    out.update(state_errors(result, window))
    out.update(region_excursion(result))
    out.update(
        {
            "status": result.status,
            **quality_of(result, out["fault_rmse"]),
            "diverged": result.diverged,
            "diverged_at": result.diverged_at,
            "message": result.message,
            "wall_time_s": result.wall_time_s,
            "compile_time_s": float(result.meta.get("compile_time_s") or 0.0),
        }
    )
    out.update(by_name(out, result))
    if extra:
        out.update(extra)
    return out


#: Per-channel metrics and the names that key them: inputs (faults) or states.
PER_CHANNEL = {
    "fault_rmse": "inputs",
    "fault_bias": "inputs",
    "fault_max_abs_error": "inputs",
    "quality_ratio": "inputs",
    "fault_amplitude": "inputs",
    "state_rmse": "states",
}


def by_name(metrics: dict[str, Any], result: SimulationResult) -> dict[str, Any]:
    """``<key>_by_name`` (``{channel name: value}``) for every per-channel list of
    :data:`PER_CHANNEL` in ``metrics``, and ``channels`` (the declared state, input and output
    names); the lists themselves stay as they are."""
    names = result.meta.get("names")
    if not names:
        return {}
    out: dict[str, Any] = {"channels": {k: list(v) for k, v in names.items()}}
    for key, kind in PER_CHANNEL.items():
        values = metrics.get(key)
        if values is not None and len(values) == len(names[kind]):
            out[f"{key}_by_name"] = dict(zip(names[kind], values, strict=True))
    return out
