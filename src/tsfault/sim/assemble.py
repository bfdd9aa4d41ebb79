"""Turn plants, premises, controllers and estimators into the kernel's array tuples.

This is the only place that knows the kernel's tuple layouts (documented in
:mod:`tsfault.sim.kernel`); everything is compiled once per simulation, before the loop.
"""

from __future__ import annotations

import numpy as np

from tsfault.control.pdc import ExpressionController, PDCController
from tsfault.errors import NotApplicableError, ShapeError
from tsfault.estimators.inverse_observer import NonlinearInverseObserver, TSInverseObserver
from tsfault.estimators.luenberger import TSLuenbergerObserver
from tsfault.estimators.rsmo import SlidingModeObserver
from tsfault.model.expressions import parse_expression
from tsfault.model.membership import Premise
from tsfault.model.plant import NonlinearPlant
from tsfault.model.tape import Tape, compile_tape
from tsfault.model.ts_model import TSModel

_I0 = np.zeros((0, 4), dtype=np.int64)


def tape_tuple(tape: Tape) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(code, registers, out_idx)`` of a tape, with a fresh register file."""
    return tape.code, tape.registers(), tape.out_idx


def _empty_tape(n_in: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return _I0, np.zeros(max(n_in, 1)), np.zeros(0, dtype=np.int64)


def plant_tuple(plant: NonlinearPlant) -> tuple:
    """``(f_code, f_regs, f_out, h_code, h_regs, h_out)``: ``f`` over ``[x, u + μ]`` (2)."""
    return (*tape_tuple(plant.f_tape()), *tape_tuple(plant.h_tape()))


def premise_tape(premise: Premise, plant: NonlinearPlant) -> Tape:
    """Compile the premise variables (strings over the plant's state names) to a tape."""
    symbols = {str(s): s for s in plant.states}
    exprs = [
        parse_expression(v, symbols, what=f"premise variable {v!r}") for v in premise.variables
    ]
    return compile_tape(exprs, plant.states)


def premise_tuple(premise: Premise, plant: NonlinearPlant, source: str) -> tuple:
    arr = premise.arrays()
    code, regs, out = tape_tuple(premise_tape(premise, plant))
    return (
        code,
        regs,
        out,
        _w(arr.lo),
        _w(arr.hi),
        _w(arr.mf_kind, np.int64),
        _w(arr.mf_par),
        _w(arr.rule_sets, np.int64),
        0 if source == "state" else 1,
    )


def _w(a, dtype=float) -> np.ndarray:
    """A writable C-contiguous copy: one array type per argument keeps one compiled kernel."""
    return np.array(a, dtype=dtype, order="C", copy=True)


def ts_tuple(model: TSModel) -> tuple:
    return (_w(model.A), _w(model.B), _w(model.C))


def check_model_matches_plant(model: TSModel, plant: NonlinearPlant) -> None:
    dims = (model.n_states, model.n_inputs, model.n_outputs)
    want = (plant.n_states, plant.n_inputs, plant.n_outputs)
    if dims != want:
        raise ShapeError(
            f"T–S model {model.name or ''} has (states, inputs, outputs) = {dims}; the plant "
            f"{plant.name} has {want}"
        )


def controller_tuple(controller, plant: NonlinearPlant, model: TSModel | None) -> tuple:
    """``(kind, K, c_code, c_regs, c_out, feedback)``."""
    n, m = plant.n_states, plant.n_inputs
    L = model.n_rules if model is not None else 1
    k0 = np.zeros((L, m, n))
    if controller is None:
        return (0, k0, *_empty_tape(n + 1), 1)
    fb = 0 if controller.feedback == "estimate" else 1
    if isinstance(controller, PDCController):
        if model is None:
            raise NotApplicableError("a PDC controller needs a T–S model for its weights h_i")
        if controller.gains.shape != (L, m, n):
            raise ShapeError(
                f"PDC gains have shape {controller.gains.shape}; expected ({L}, {m}, {n})"
            )
        return (1, _w(controller.gains), *_empty_tape(n + 1), fb)
    if isinstance(controller, ExpressionController):
        if len(controller.exprs) != m:
            raise ShapeError(
                f"controller has {len(controller.exprs)} expression(s); the plant has {m} input(s)"
            )
        subs = dict(zip(controller.states, plant.states, strict=True))
        exprs = [e.subs(subs, simultaneous=True) for e in controller.exprs]
        tape = compile_tape(exprs, (*plant.states, controller.time))
        return (2, k0, *tape_tuple(tape), fb)
    raise TypeError(f"unsupported controller {type(controller).__name__}")


def initial_estimate(estimator, plant: NonlinearPlant, x0, xhat0, n_e: int) -> np.ndarray:
    """The estimator's initial state: ``x̂(0)`` (n,), or for the sliding-mode observer the
    local states ``x̂_i(0) = h_i(z(0)) x̂(0)`` (12), weights from the premise source."""
    n = plant.n_states
    xhat0 = np.zeros(min(n_e, n)) if xhat0 is None else np.asarray(xhat0, float).reshape(-1)
    if isinstance(estimator, SlidingModeObserver) and estimator.local:
        if xhat0.shape != (n,):
            raise ShapeError(f"xhat0 has shape {xhat0.shape}; expected ({n},)")
        src = np.asarray(x0, float) if estimator.premise_source == "state" else xhat0
        z = premise_tape(estimator.model.premise, plant)(src)
        h = estimator.model.premise.weights(z)
        return (h[:, None] * xhat0[None, :]).reshape(-1)
    if xhat0.shape != (n_e,):
        raise ShapeError(f"xhat0 has shape {xhat0.shape}; expected ({n_e},)")
    return xhat0


def combined_estimate(estimator, block: np.ndarray, n: int) -> np.ndarray:
    """``x̂`` (n_t, n) from the estimator states (n_t, n_e): the sum (34) for local observers."""
    if isinstance(estimator, SlidingModeObserver) and estimator.local:
        return block.reshape(block.shape[0], -1, n).sum(axis=1)
    return block


def estimator_tuples(estimator, plant: NonlinearPlant) -> tuple[tuple, tuple, tuple, int]:
    """``(est, filt, recon, n_e)`` for the kernel."""
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    recon_none = (
        0,
        np.zeros((1, m, p)),
        np.zeros((1, p, n)),
        *_empty_tape(n),
        np.zeros(p, dtype=np.int64),
    )
    filt_none = (1.0, 0)
    model = plant_tuple(plant)  # the estimator's model of f and h: the plant's own by default
    smo_none = (np.zeros((1, 1, p)), np.zeros(1), 0.0, 1.0, 0.0, *model)
    if estimator is None:
        return (0, np.zeros((1, n, p)), False, 0, *smo_none), filt_none, recon_none, 0
    if isinstance(estimator, TSLuenbergerObserver):
        check_model_matches_plant(estimator.model, plant)
        return ((1, _w(estimator.gains), False, n, *smo_none), filt_none, recon_none, n)
    filt = (float(estimator.tau), int(estimator.order))
    if isinstance(estimator, TSInverseObserver):
        check_model_matches_plant(estimator.model, plant)
        inv = estimator.inverse
        recon = (1, _w(inv.Dinv), _w(inv.Gamma), *_empty_tape(n), _w(inv.r, np.int64))
        return (1, _w(estimator.gains), True, n, *smo_none), filt, recon, n
    if isinstance(estimator, NonlinearInverseObserver):
        check_model_matches_plant(estimator.model, plant)
        own = estimator.plant
        if (own.state_names, own.input_names, own.n_outputs) != (
            plant.state_names,
            plant.input_names,
            plant.n_outputs,
        ):
            raise NotApplicableError(
                f"the nonlinear observer's model {own.name!r} has states {own.state_names}, "
                f"inputs {own.input_names} and {own.n_outputs} output(s); the plant "
                f"{plant.name!r} has {plant.state_names}, {plant.input_names} and "
                f"{plant.n_outputs}"
            )
        inv = estimator.inverse
        recon = (
            2,
            np.zeros((1, m, p)),
            np.zeros((1, p, n)),
            *tape_tuple(inv.tape()),
            _w(inv.relative_degree, np.int64),
        )
        smo_own = (*smo_none[:5], *plant_tuple(own))  # its own model, not the plant's
        return (2, _w(estimator.gains), True, n, *smo_own), filt, recon, n
    if isinstance(estimator, SlidingModeObserver):
        check_model_matches_plant(estimator.model, plant)
        inv = estimator.inverse
        recon = (
            2,
            np.zeros((1, m, p)),
            np.zeros((1, p, n)),
            *tape_tuple(inv.tape()),
            _w(inv.relative_degree, np.int64),
        )
        smo = (
            _w(estimator.sliding),
            _w(estimator.rho),
            float(estimator.eta),
            float(estimator.beta),
            float(estimator.boundary_layer),
            *model,
        )
        n_e = estimator.n_local
        kind = 3 if estimator.local else 4
        return (kind, _w(estimator.gains), False, n_e, *smo), filt, recon, n_e
    raise TypeError(f"unsupported estimator {type(estimator).__name__}")
