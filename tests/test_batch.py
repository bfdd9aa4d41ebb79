"""Many runs through one compiled kernel (:mod:`tsfault.sim.batch`) and the Monte Carlo study on
it: the same arrays and numbers as one :func:`prepare`/:func:`simulate` per run, the kernel
specialised once, and the same rows with one or two worker processes."""

from __future__ import annotations

import threading
from dataclasses import replace

import numpy as np
import pytest

import tsfault.sim.simulate as simulate_module
from tsfault.app.cases import build_case
from tsfault.app.parallel import parallel_map
from tsfault.app.runner import run_setup
from tsfault.app.studies import mc_setup, monte_carlo
from tsfault.sim.batch import Batch
from tsfault.sim.simulate import prepare, simulate
from tsfault.sim.specialise import specialise


def _batch(setup) -> Batch:
    return Batch(setup.plant, setup.scenario, estimator=setup.estimator,
                 controller=setup.controller, xhat0=setup.xhat0)  # fmt: skip


def _assert_same_prepared(a, b) -> None:
    np.testing.assert_array_equal(a.s0, b.s0)
    np.testing.assert_array_equal(a.bound, b.bound)
    np.testing.assert_array_equal(a.kernel.pf, b.kernel.pf)
    np.testing.assert_array_equal(a.kernel.pi, b.kernel.pi)
    assert a.kernel.key == b.kernel.key and a.kernel.module is b.kernel.module
    assert a.switch_times == b.switch_times and a.scenario == b.scenario
    assert type(a.signals) is type(b.signals)
    for x, y in zip(a.signals, b.signals, strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("case", ["ex2-s2-noise", "ex1-constant-s2-noise"])
def test_batch_builds_the_arrays_prepare_builds(case):
    setup = build_case(case, t_final=2.0)
    batch = _batch(setup)
    sc = setup.scenario
    x0 = tuple(np.asarray(sc.x0) + 0.01)
    for scenario in (sc, replace(sc, seed=11, x0=x0), replace(sc, process_noise=None, dt=2e-4)):
        ref = prepare(setup.plant, scenario, estimator=setup.estimator,
                      controller=setup.controller, xhat0=setup.xhat0)  # fmt: skip
        _assert_same_prepared(batch.prepared(scenario), ref)


def test_batch_takes_the_parameters_of_another_plant():
    setup = build_case("ex2-s2", t_final=1.0)
    batch = _batch(setup)
    plant = replace(setup.plant, params={**setup.plant.params, "m2": 1.1})
    got = batch.prepared(setup.scenario, plant=plant)
    ref = prepare(plant, setup.scenario, estimator=setup.estimator,
                  controller=setup.controller, xhat0=setup.xhat0)  # fmt: skip
    _assert_same_prepared(got, ref)
    assert not np.array_equal(got.kernel.pf, batch.kernel.pf)  # the plant's constants moved


def test_batch_simulate_equals_simulate():
    setup = build_case("ex1-constant-s1-paper-noise")  # diverges at once for some draws
    batch = _batch(setup)
    statuses = set()
    rng = np.random.default_rng(1)  # the draws of monte_carlo(seed=1, x0_spread=0.5)
    seeds = rng.integers(0, 2**31 - 1, size=4)
    offsets = rng.uniform(-0.5, 0.5, size=(4, setup.plant.n_states))
    for seed, offset in zip(seeds, offsets, strict=True):
        x0 = tuple(np.asarray(setup.scenario.x0) + offset)
        sc = replace(setup.scenario, seed=int(seed), x0=x0)
        a = batch.simulate(sc)
        b = simulate(setup.plant, sc, estimator=setup.estimator,
                     controller=setup.controller, xhat0=setup.xhat0)  # fmt: skip
        statuses.add(a.status)
        for name in ("t", "x", "xhat", "u", "y", "mu", "muhat", "extra_states"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert (a.status, a.message, a.diverged_at, a.offending) == (
            b.status, b.message, b.diverged_at, b.offending,
        )  # fmt: skip
    assert statuses == {"ok", "diverged"}


KW = {"runs": 5, "seed": 2, "t_final": 1.0, "x0_spread": 0.05, "noise_power": 1e-4}


def _rows(rows):
    return [
        {k: v for k, v in r.items() if k not in ("wall_time_s", "compile_time_s")} for r in rows
    ]


def test_monte_carlo_specialises_once_and_compiles_one_signature(monkeypatch):
    calls = []

    def counting(*args, **kw):
        calls.append(1)
        return specialise(*args, **kw)

    monkeypatch.setattr(simulate_module, "specialise", counting)
    rows = monte_carlo("ex2-s2", **KW)
    assert len(calls) == 1  # in the parent, for the whole study
    probe = build_case("ex2-s2", noise_power=KW["noise_power"], t_final=KW["t_final"])
    module = _batch(probe).kernel.module
    assert len(module.run.signatures) == 1
    # each run equals the run alone, built from what it recorded
    for r in rows[::2]:
        setup = build_case("ex2-s2", noise_power=KW["noise_power"], t_final=KW["t_final"],
                           seed=r["seed"])  # fmt: skip
        x0 = tuple(v + d for v, d in zip(setup.scenario.x0, r["x0_offset"], strict=True))
        alone = run_setup(replace(setup, scenario=replace(setup.scenario, x0=x0)), case="ex2-s2",
                          extra={"x0_offset": r["x0_offset"], "params": {}})[1]  # fmt: skip
        assert _rows([alone]) == _rows([r])


def test_monte_carlo_rows_do_not_depend_on_the_number_of_jobs():
    one = monte_carlo("ex2-s2", jobs=1, **KW)
    two = monte_carlo("ex2-s2", jobs=2, **KW)
    assert _rows(one) == _rows(two)
    assert len({tuple(r["fault_rmse"]) for r in one}) == KW["runs"]  # the draws differ


def test_parameter_draws_respecialise_per_run_only():
    probe = build_case("ex2-s2-paper-gains", t_final=1.0)
    rows = monte_carlo("ex2-s2-paper-gains", runs=3, param_spread={"m2": 0.2}, t_final=1.0,
                       jobs=2)  # fmt: skip
    for r in rows:
        setup = mc_setup(probe, r["seed"], r["x0_offset"], r["params"])
        assert setup.plant.params["m2"] == r["params"]["m2"]
        assert setup.estimator is probe.estimator  # the estimator keeps the nominal model
        extra = {"x0_offset": r["x0_offset"], "params": r["params"]}
        alone = run_setup(setup, case="ex2-s2-paper-gains", extra=extra)[1]
        assert _rows([alone]) == _rows([r])


def test_parallel_map_sends_the_function_by_fork_and_keeps_the_order():
    lock = threading.Lock()  # not picklable: fn reaches the workers by the fork

    def fn(x):
        with lock:
            return x * x

    items = list(range(11))
    for jobs, chunk in ((1, 1), (2, 1), (2, 3), (3, 20)):
        ticks = []

        def progress(it, ticks=ticks):
            for i in it:
                ticks.append(i)
                yield i

        assert parallel_map(fn, items, jobs=jobs, chunk=chunk, progress=progress) == [
            x * x for x in items
        ]
        assert len(ticks) == len(items)
