"""tsfault: actuator fault estimation for nonlinear systems with Takagi–Sugeno fuzzy models.

The public API, loaded on first use (``import tsfault`` stays cheap)::

    from tsfault import NonlinearPlant, TSModel, Scenario, simulate, ...

Models: :class:`NonlinearPlant`, :class:`TSModel`, :class:`Premise`, :class:`FuzzyPartition`,
:class:`MembershipFunction`, :func:`triangular_partition`, :func:`local_approximation`,
:func:`jacobian_linearisation`, :func:`sector_model`, :func:`parse_expression`.
Inverse systems: :func:`ts_inverse`, :func:`nonlinear_inverse`, :func:`rank_CB`.
Design: :func:`design_observer_gains`, :func:`check_gains`, :func:`check_theorem1`,
:func:`design_theorem1`, :func:`design_relaxed`.
Estimators and controllers (typed as :class:`Estimator`, the base class of every estimator,
and :class:`Controller`, the protocol a controller meets): :class:`TSLuenbergerObserver`,
:class:`SlidingModeObserver`
(strategy 1), :class:`NonlinearInverseObserver`, :class:`TSInverseObserver` (strategy 2),
:class:`PDCController`, :class:`ExpressionController`, :class:`PIController` (integral
action), :func:`backstepping_tracking_law`.
Simulation: :class:`Scenario`, :func:`simulate`, :func:`simulate_stiff`,
:func:`estimate_from_data` (recorded data), :class:`OnlineEstimator` (per sample),
:class:`FaultProfile`,
:class:`FaultTerm`, :class:`NoiseSpec`, :class:`SimulationResult`, :func:`summarise`.
Noise: :func:`noise_gain` (a :class:`NoiseGain`: RMS fault error per unit RMS of noise).
Cases and configurations: :func:`build_case`, :func:`all_cases`, :func:`load_config`,
:func:`run_config`, :func:`reproduce`. One run: :func:`run` (a case or a TOML file, with
overrides) returns a :class:`Run` (``.metrics``, ``.to_pandas()``, ``.plot(ax=)``,
``.save(dir)``), as :func:`read_run` does for a run folder.
"""

from __future__ import annotations

import importlib

from tsfault import _compat

_compat.install()

__version__ = "0.1.0"

_API = {
    "NonlinearPlant": "tsfault.model.plant",
    "TSModel": "tsfault.model.ts_model",
    "Premise": "tsfault.model.premise",
    "FuzzyPartition": "tsfault.model.membership",
    "MembershipFunction": "tsfault.model.membership",
    "triangular_partition": "tsfault.model.membership",
    "local_approximation": "tsfault.model.local",
    "jacobian_linearisation": "tsfault.model.local",
    "sector_model": "tsfault.model.sector",
    "parse_expression": "tsfault.model.expressions",
    "ts_inverse": "tsfault.inverse.linear",
    "nonlinear_inverse": "tsfault.inverse.nonlinear",
    "rank_CB": "tsfault.inverse.nonlinear",
    "design_observer_gains": "tsfault.design.observer_gains",
    "check_gains": "tsfault.design.observer_gains",
    "check_theorem1": "tsfault.design.smo_gains",
    "design_theorem1": "tsfault.design.smo_gains",
    "design_relaxed": "tsfault.design.smo_gains",
    "TSLuenbergerObserver": "tsfault.estimators.luenberger",
    "SlidingModeObserver": "tsfault.estimators.rsmo",
    "NonlinearInverseObserver": "tsfault.estimators.inverse_observer",
    "TSInverseObserver": "tsfault.estimators.inverse_observer",
    "Estimator": "tsfault.estimators.base",
    "Controller": "tsfault.control.base",
    "PDCController": "tsfault.control.pdc",
    "ExpressionController": "tsfault.control.pdc",
    "PIController": "tsfault.control.pi",
    "backstepping_tracking_law": "tsfault.control.backstepping",
    "Scenario": "tsfault.sim.simulate",
    "simulate": "tsfault.sim.simulate",
    "simulate_stiff": "tsfault.sim.implicit",
    "estimate_from_data": "tsfault.sim.estimate",
    "OnlineEstimator": "tsfault.sim.online",
    "FaultProfile": "tsfault.sim.signals",
    "FaultTerm": "tsfault.sim.signals",
    "NoiseSpec": "tsfault.sim.signals",
    "SimulationResult": "tsfault.sim.result",
    "summarise": "tsfault.metrics",
    "noise_gain": "tsfault.analysis.noise_gain",
    "NoiseGain": "tsfault.analysis.noise_gain",
    "build_case": "tsfault.app.cases",
    "all_cases": "tsfault.app.case_registry",
    "load_config": "tsfault.config",
    "run_config": "tsfault.config",
    "reproduce": "tsfault.report.reproduction",
    "read_run": "tsfault.app.run",
    "Run": "tsfault.app.run",
    "run": "tsfault.app.run",
}

__all__ = ["__version__", *sorted(_API)]


def __getattr__(name: str):
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'tsfault' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return list(__all__)
