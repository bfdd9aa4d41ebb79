"""Monte Carlo studies: reproducible, statistics computed correctly, runs repeatable alone."""

import numpy as np
import pytest

from tsfault.app.cases import build_case
from tsfault.app.runner import run_setup
from tsfault.app.studies import mc_statistics, monte_carlo
from tsfault.errors import InvalidValueError


def test_monte_carlo_is_reproducible_and_each_run_repeats_alone():
    kw = {"runs": 4, "seed": 3, "t_final": 5.0, "x0_spread": 0.05}
    a = monte_carlo("ex1-constant-s2-noise", **kw)
    b = monte_carlo("ex1-constant-s2-noise", jobs=2, **kw)
    assert [r["fault_rmse"] for r in a] == [r["fault_rmse"] for r in b]
    assert len({r["seed"] for r in a}) == 4  # independent noise realisations
    # any run can be repeated from what it recorded
    r = a[2]
    setup = build_case("ex1-constant-s2-noise", seed=r["seed"], t_final=5.0)
    from dataclasses import replace

    x0 = tuple(v + d for v, d in zip(setup.scenario.x0, r["x0_offset"], strict=True))
    again = run_setup(
        replace(setup, scenario=replace(setup.scenario, x0=x0)), case="ex1-constant-s2-noise"
    )[1]
    assert again["fault_rmse"] == r["fault_rmse"]


def test_statistics_against_numpy():
    rows = [{"diverged": False, "fault_rmse": [v, 2 * v]} for v in (0.1, 0.2, 0.4, 0.8)]
    rows.append({"diverged": True, "fault_rmse": None})
    st = mc_statistics(rows)
    assert st["runs"] == 5 and st["diverged"] == 1 and st["evaluated"] == 4
    v = np.array([0.1, 0.2, 0.4, 0.8])
    np.testing.assert_allclose(st["fault_rmse_mean"], [v.mean(), 2 * v.mean()])
    np.testing.assert_allclose(st["fault_rmse_std"][0], np.std(v, ddof=1))
    np.testing.assert_allclose(st["fault_rmse_p50"][0], np.median(v))


def test_a_deterministic_study_is_refused():
    with pytest.raises(InvalidValueError, match="every run would be identical"):
        monte_carlo("ex1-constant-s2", runs=3)


def test_parameter_spread_changes_the_plant_not_the_estimator():
    rows = monte_carlo("ex2-s2-paper-gains", runs=3, param_spread={"m2": 0.2}, t_final=5.0)
    masses = [r["params"]["m2"] for r in rows]
    assert all(0.8 <= m <= 1.2 for m in masses) and len(set(masses)) == 3
    # a heavier or lighter link than the estimator's nominal model biases the fault estimate
    assert all(max(r["fault_rmse"]) > 0.05 for r in rows)
    with pytest.raises(InvalidValueError, match="not a parameter"):
        monte_carlo("ex2-s2-paper-gains", runs=2, param_spread={"mass": 0.1})


def test_sweep_gives_the_same_rows_with_one_or_two_processes():
    from tsfault.app.studies import noise_tau_grid

    kw = {"noise_powers": [0.0, 1e-5], "taus": [0.005, 0.02], "seeds": [0, 1]}
    a = noise_tau_grid("ex1-constant-s2", **kw)
    b = noise_tau_grid("ex1-constant-s2", jobs=2, **kw)

    def strip(rows):
        return [
            {k: v for k, v in r.items() if k not in ("wall_time_s", "compile_time_s")} for r in rows
        ]

    assert strip(a) == strip(b)  # bit for bit, in the grid's order
    assert [(r["noise_power"], r["tau"], r["seed"]) for r in a] == [
        (p, t, s) for p in kw["noise_powers"] for t in kw["taus"] for s in kw["seeds"]
    ]
