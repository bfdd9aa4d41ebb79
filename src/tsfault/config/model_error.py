"""How far the T–S model of a configuration is from its plant, in words a TOML user can act on.

Two measures (:func:`model_error_lines`):

* on the region: the blended model against the plant at random points
  (:func:`~tsfault.model.model_check.check_sector_model`; the relative error divides by
  ``max(1, |f|_inf)`` at each point);
* for a Jacobian model, at its own operating points
  (:func:`~tsfault.model.local.operating_point_errors`): zero when the rules keep their affine
  terms, ``|a_i|`` when they drop them.

Above :data:`MODEL_ERROR_WARNING` (either measure; at the operating points relative to
``max(1, |f(x_i, u_i)|)``, so that a dropped affine term is caught however large ``f`` is
elsewhere on the region) the lines carry a ``WARNING`` that names the worst point,
who inherits the error and the remedy (``affine = true`` when the Jacobian model dropped its
affine terms); :func:`model_warnings` gives the same warnings alone, for the commands that run
(``tsfault run``/``simulate`` print them on stderr).
"""

from __future__ import annotations

from typing import cast

import numpy as np

from tsfault.errors import TsfaultError
from tsfault.estimators import registry
from tsfault.model.local import operating_point_errors
from tsfault.model.model_check import SectorCheck, check_sector_model

#: Relative error of the blended T–S model against the plant above which check warns.
MODEL_ERROR_WARNING = 0.1

def ts_form_kinds() -> tuple[str, ...]:
    """The registered kinds that always run the T–S model's dynamics (A_i, B_i, a_i) in their
    model term (class attribute ``ts_form = True``)."""
    return tuple(k for k in registry.kinds() if registry.get(k).ts_form is True)


def runs_ts_model(est) -> bool:
    """True when the configured estimator's model term is the T–S blend
    (:meth:`~tsfault.estimators.base.Estimator.runs_ts_model` of its kind: ``ts_form``, or
    its ``form`` / ``predictor`` parameter is ``"ts"``, by default when not given)."""
    return registry.get(est.kind).runs_ts_model(est.params)


def _region_check(config) -> SectorCheck:
    ts = config.ts
    return ts.sector_check or check_sector_model(ts.model, config.plant)


def _dropped_hint(info) -> str:
    k = int(np.argmax(info.affine_norms))
    return (
        f"The Jacobian linearisation DROPS the affine terms a_i = f(x_i, u_i) - A_i x_i - "
        f"B_i u_i listed above (largest |a_i| = {info.affine_norms[k]:.4g}, rule {k + 1}): set "
        "affine = true in [ts] to keep them (x' = A_i x + B_i u + a_i; the gains and LMIs do "
        "not change), add operating points, or use the exact sector method"
    )


def _operating_points(config) -> tuple[np.ndarray, np.ndarray] | None:
    """``(errors, relative errors)`` (L,) at a Jacobian model's operating points, the
    relative one divided by ``max(1, |f(x_i, u_i)|)``; None for other models."""
    info = config.ts.linearisation
    if info is None:
        return None
    errs = operating_point_errors(config.ts.model, config.plant, info)
    return errs, errs / np.maximum(1.0, info.rhs_norms)


def _warning(config, chk: SectorCheck, at_points) -> str | None:
    """The model-error warning, or None when both measures are below the threshold."""
    far = chk.max_relative_error > MODEL_ERROR_WARNING
    k = None if at_points is None else int(np.argmax(at_points[1]))
    off = k is not None and at_points[1][k] > MODEL_ERROR_WARNING
    if not (far or off):
        return None
    worst = ", ".join(f"{v:.4g}" for v in chk.worst_point)
    parts = []
    if far:
        parts.append(
            f"relative error {chk.max_relative_error:.3g} > {MODEL_ERROR_WARNING:g} on the "
            f"region, max |f - f_TS| = {chk.max_error:.3g}, worst at (x, u) = ({worst})"
        )
    if off:
        parts.append(
            f"at its own operating point of rule {cast(int, k) + 1} it misses f by "
            f"{at_points[0][k]:.3g} "
            f"(relative {at_points[1][k]:.3g})"
        )
    text = (
        f"the blended T–S model is far from the plant ({'; '.join(parts)}): designed gains and "
        "the estimators that run the T–S model (s2-ts, luenberger, s1, pi, uio, ...) inherit "
        "it; the nonlinear s2 form uses the plant"
    )
    est = config.estimator
    if est is not None and runs_ts_model(est):
        text += f"; the chosen estimator {est.kind!r} runs it"
    info = config.ts.linearisation
    if info is not None and not info.kept and np.any(info.affine_norms > 0):
        text += ". " + _dropped_hint(info)
    elif info is not None:
        text += ". More operating points, or the exact sector method, shrink it"
    return text


def model_error_lines(config) -> list[str]:
    """The ``tsfault check`` lines on the model error (indented, with any WARNING)."""
    try:
        chk = _region_check(config)
    except TsfaultError as exc:
        return [f"  blended model vs plant: not computed ({exc})"]
    lines = [f"  {chk.summary()}"]
    at_points = None
    try:
        at_points = _operating_points(config)
    except TsfaultError as exc:
        lines.append(f"  at its own operating points: not computed ({exc})")
    if at_points is not None:
        k = int(np.argmax(at_points[0]))
        kept = config.ts.linearisation.kept
        lines.append(
            f"  at its own operating points: max |f - f_TS| = {at_points[0][k]:.3g} (rule "
            f"{k + 1}); the affine terms are {'kept' if kept else 'dropped'}"
        )
    warning = _warning(config, chk, at_points)
    if warning is not None:
        lines.append(f"  WARNING: {warning}")
    return lines


def model_warnings(config, *, running: bool = False) -> list[str]:
    """The model-error warning of ``config`` (empty without a T–S model, or below the
    threshold, or if the check cannot be computed); with ``running``, only when the
    configured estimator runs the T–S model (:func:`runs_ts_model`), as ``tsfault run``
    prints it."""
    if config.ts is None:
        return []
    if running and (config.estimator is None or not runs_ts_model(config.estimator)):
        return []
    try:
        warning = _warning(config, _region_check(config), _operating_points(config))
    except TsfaultError:
        return []
    return [] if warning is None else [warning]
