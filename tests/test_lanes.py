"""Monte Carlo lanes: runs in lockstep through one compiled call give, run by run, the results
of one run at a time, to the bit — with noise, initial-state spread, a partial group and a run
that diverges (its lane masked from then on) — and a setup the lane form does not take runs
one at a time."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tsfault.app.cases import build_case
from tsfault.app.studies import monte_carlo, study_batch
from tsfault.sim.lane_source import NotLaneable
from tsfault.sim.lanes import LANES, lane_source, run_lanes, simulate_many
from tsfault.sim.simulate import prepare, run_prepared

CASE = "ex1-constant-s2-noise"  # noise on both channels; a small kernel (2 states, 2 rules)
FIELDS = ("t", "x", "xhat", "u", "y", "mu", "muhat", "extra_states", "controller_states")


def _same(a, b) -> None:
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.shape == y.shape and np.array_equal(x, y, equal_nan=True), f
    assert (a.status, a.diverged_at, a.offending, a.message) == (
        b.status, b.diverged_at, b.offending, b.message,
    )  # fmt: skip


@pytest.fixture(scope="module")
def preps():
    setup = build_case(CASE, t_final=2.0)
    sc = setup.scenario
    batch = study_batch(setup)
    rng = np.random.default_rng(5)
    out = []
    for i in range(LANES + 3):
        x0 = tuple(np.asarray(sc.x0) + rng.uniform(-0.05, 0.05, len(sc.x0)))
        # run 2 leaves a tight bound early: it diverges and its lane is masked
        bound = 0.9 * max(abs(v) for v in sc.x0) if i == 2 else sc.bound
        out.append(batch.prepared(replace(sc, seed=100 + i, x0=x0, bound=bound)))
    return out


def test_lanes_give_each_run_its_result_alone_to_the_bit(preps):
    group = preps[:LANES]
    lanes = run_lanes(group)
    alone = [run_prepared(p) for p in group]
    assert alone[2].status == "diverged" and all(r.status == "ok" for r in alone[3:])
    for a, b in zip(lanes, alone, strict=True):
        _same(a, b)
    partial = run_lanes(preps[LANES:])  # 3 runs; the idle lanes repeat the first
    for a, p in zip(partial, preps[LANES:], strict=True):
        _same(a, run_prepared(p))


def test_simulate_many_groups_runs_and_keeps_their_order(preps):
    mixed = [*preps, replace(preps[0], scenario=replace(preps[0].scenario, method="euler"))]
    for a, p in zip(simulate_many(mixed), mixed, strict=True):
        _same(a, run_prepared(p))


def test_monte_carlo_rows_are_the_same_with_lanes():
    kw = {"runs": LANES + 1, "seed": 3, "t_final": 2.0, "x0_spread": 0.05}
    plain = monte_carlo(CASE, **kw)
    lanes = monte_carlo(CASE, lanes=True, jobs=2, **kw)
    for a, b in zip(plain, lanes, strict=True):
        for timing in ("wall_time_s", "compile_time_s"):  # seconds, not results
            a.pop(timing, None)
            b.pop(timing, None)
        assert a == b


def test_a_right_hand_side_with_an_array_view_has_no_lane_form():
    setup = build_case("ex1-constant-s1")  # the sliding-mode observer's compiled helper
    prep = prepare(setup.plant, setup.scenario, estimator=setup.estimator,
                   controller=setup.controller)  # fmt: skip
    with pytest.raises(NotLaneable, match="rsmo_rhs"):
        lane_source(prep.kernel)
