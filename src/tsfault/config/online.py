"""The online estimator of a TOML file (:meth:`tsfault.sim.online.OnlineEstimator.from_config`).

A file's estimator runs on measured signals when its rule weights can be computed from them.
The TOML default, ``premise_source = "state"``, computes them from the true state, which a
simulation has and a real system does not. Online, each premise source means:

- ``"state"``: the caller passes the measured states, ``step(u, y, x=...)``;
- ``"output"``: every state the premise variables use is an affine function of one output
  (``y_k = a x_i + b``, :func:`tsfault.sim.premise_check.output_states`); it is recovered
  from ``y`` at each step, so ``step(u, y)`` is enough;
- ``"estimate"``: the rule weights are computed from the estimate ``x̂`` (always possible;
  the estimate is then no longer the one the gains were designed for, which the file's
  ``premise_source = "estimate"`` makes explicit).

By default (``premise_source=None``) the file's choice is kept, except that ``"state"``
becomes ``"output"`` where the outputs measure the premise states; where they do not, the
error names both ways out. A one-rule model needs no premise at all.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from tsfault.errors import ConfigError, InvalidValueError
from tsfault.sim.online import OnlineEstimator
from tsfault.sim.premise_check import output_states

#: The premise sources :func:`online_estimator` accepts.
SOURCES = ("state", "output", "estimate")


def online_estimator(
    spec, *, premise_source: str | None = None, method: str | None = None
) -> OnlineEstimator:
    """The :class:`~tsfault.sim.online.OnlineEstimator` of the estimator of ``spec`` (a TOML
    file, a loaded :class:`~tsfault.config.Config`, or a built-in case name), at the file's
    ``[simulation] dt`` and ``method`` (``method`` overrides it) and its ``xhat0``.

    ``premise_source``: ``None`` (the file's, ``"state"`` made ``"output"`` where the outputs
    measure the premise states), ``"state"`` (pass ``x=`` to every step), ``"output"`` or
    ``"estimate"``; see the module docstring. Raises :class:`~tsfault.errors.ConfigError` for
    a file without an estimator, :class:`~tsfault.errors.InvalidValueError` when the premise
    variables cannot come from the measured signals (the message names
    ``premise_source = "estimate"`` and ``"output"``).
    """
    if premise_source is not None and premise_source not in SOURCES:
        raise InvalidValueError(
            f"premise_source = {premise_source!r}; expected one of {', '.join(SOURCES)}"
        )
    setup, name = _setup(spec)
    est = setup.estimator
    if est is None:
        raise ConfigError(f"{name}: no [estimator] table: nothing to run online")
    plant, model = setup.plant, est.model
    omap = None
    if model.n_rules > 1:
        wanted = premise_source or est.premise_source
        if wanted == "estimate":
            est = replace(est, premise_source="estimate")
        elif wanted == "output" or (wanted == "state" and premise_source is None):
            omap = output_states(plant, model.premise.variables)
            if omap is None:
                raise InvalidValueError(_refusal(name, model.premise.variables, plant, wanted))
            est = replace(est, premise_source="state")
        else:  # "state", asked for: the caller passes x
            est = replace(est, premise_source="state")
    return OnlineEstimator(
        plant, est, dt=setup.scenario.dt, xhat0=setup.xhat0,
        method=method or setup.scenario.method, premise_outputs=omap,
    )  # fmt: skip


def _setup(spec):
    from tsfault.app.resolve import resolve
    from tsfault.config.load import Config, build_setup

    if isinstance(spec, Config):
        return build_setup(spec), spec.name
    target = resolve(spec if isinstance(spec, Path) else str(spec))
    return target.setup(), str(target.path or target.name)


def _refusal(name: str, variables, plant, wanted: str) -> str:
    outputs = ", ".join(f"{n} = {h}" for n, h in zip(plant.output_names, plant.h, strict=True))
    head = (
        f"{name}: the estimator's premise variables {list(variables)} use states that no "
        f"output measures ({outputs})"
    )
    if wanted == "output":
        head += ", so premise_source = 'output' cannot recover them"
    else:
        head += (
            ", and premise_source = 'state' (the TOML default) takes them from the true state, "
            "which a real system does not give"
        )
    return (
        f'{head}: set premise_source = "estimate" in [estimator] (or pass '
        "premise_source='estimate'; the rule weights then come from x̂), or measure them: "
        "premise_source='output' needs each premise state to be y = a x + b of one output, "
        "premise_source='state' needs x= at every step"
    )
