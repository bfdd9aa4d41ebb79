"""The same plant in other units gets the same verdicts and the same fault estimates.

A mass–spring–damper with a cubic spring, written once in its own units and once with the
states (and so the output) in units 1e6 times smaller (``X = 1e6 x``: µm instead of m), or
1e6 times larger. Every registered kind gets the same applicability from the one rule
``check`` and ``bench`` share, and where it applies, its default design run on both gives
the same fault estimate (the fault is in the input's units, unchanged) to 1e-6 relative.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tsfault.bench.study as bench
from tsfault.bench.cases import resolve_case
from tsfault.estimators import registry
from tsfault.estimators.applicability import applicability

TEMPLATE = """
name = "msd-units"
[plant]
states = ["x1", "x2"]
inputs = ["u"]
parameters = { K = %(k)r, K2 = %(k2)r }
bounds = { x1 = [%(lo)r, %(hi)r], x2 = [%(lo2)r, %(hi2)r] }
[plant.equations]
x1 = "K*(x2/K2)"
x2 = "K2*(-(x2/K2) - 0.5*(x1/K) - 0.3*(x1/K)**3 + u)"
[plant.outputs]
y = "K*(2*(x1/K) + (x2/K2))"
[[premise]]
variable = "x1"
centres = [%(lo)r, 0.0, %(hi)r]
[ts]
method = "jacobian"
[[fault]]
shape = "constant"
amplitude = 0.5
t_on = 0.3
[controller]
kind = "expression"
feedback = "state"
law = { u = "-(x1/K) - (x2/K2)" }
[estimator]
kind = "luenberger"
design = { alpha = 1.0 }
[simulation]
t_final = 1.0
dt = 1e-3
x0 = [%(x0)r, 0.0]
eval_window = [0.5, 1.0]
"""


def _case(tmp_path, k: float, k2: float | None = None):
    """The plant with ``x1`` (and the output) in units ``1/k``, ``x2`` in units ``1/k2``
    (default ``k``)."""
    k2 = k if k2 is None else k2
    text = TEMPLATE % {"k": k, "k2": k2, "lo": -1.5 * k, "hi": 1.5 * k, "lo2": -1.5 * k2,
                       "hi2": 1.5 * k2, "x0": 0.5 * k}  # fmt: skip
    path = tmp_path / f"msd_{k:g}_{k2:g}.toml".replace("+", "")
    path.write_text(text, encoding="utf-8")
    return resolve_case(str(path))


def _estimate(kind, case):
    from tsfault.sim.batch import Batch

    est, status, reason, _ = bench.design(kind, case, case.scenario)
    if est is None:
        return status, reason, None
    batch = Batch(case.plant, case.scenario, estimator=est, controller=case.controller,
                  xhat0=case.xhat0)  # fmt: skip
    res = batch.simulate(case.scenario)
    return res.status, res.message, np.asarray(res.muhat)


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("units")
    return {k: _case(tmp, k) for k in (1.0, 1e6, 1e-6)}


def test_the_scaled_plants_are_the_same_plant(cases):
    for k in (1e6, 1e-6):
        x = np.array([0.3, -0.2])
        np.testing.assert_allclose(
            cases[k].plant.rhs(k * x, [0.1]), k * cases[1.0].plant.rhs(x, [0.1]), rtol=1e-12
        )


@pytest.mark.parametrize("kind", registry.kinds())
def test_same_verdict_and_estimate_in_other_units(cases, kind):
    base = cases[1.0]
    verdict = applicability(kind, base.plant, base.model)
    ref = _estimate(kind, base)
    for k in (1e6, 1e-6):
        case = cases[k]
        assert (applicability(kind, case.plant, case.model) is None) == (verdict is None)
        got = _estimate(kind, case)
        assert got[0] == ref[0], (k, got[:2], ref[:2])
        if ref[2] is not None:
            scale = float(np.abs(ref[2]).max())
            np.testing.assert_allclose(got[2], ref[2], rtol=0, atol=1e-6 * scale)


#: The kinds whose default design is an LMI with the input matrix in it (an equality
#: ``Bᵀ P = F C``, or the augmented PI model): solved on the balanced model, mapped back.
BALANCED_LMI_KINDS = ("fafe", "smo-eoi", "pi")


@pytest.mark.parametrize("kind", BALANCED_LMI_KINDS)
def test_balanced_lmi_designs_map_back_to_the_same_gains(tmp_path, cases, kind):
    """x1 in µm and x2 in Mm/s (the state units 1e12 apart, so A's entries change too, not
    only B's): the designed gains are the base plant's mapped by the change of units
    (``L → D L D_y⁻¹``), and the fault estimate is the same to 1e-6 of its scale."""
    from tsfault.estimators.registry import get

    base, case = cases[1.0], _case(tmp_path, 1e6, 1e-6)
    cls = get(kind)
    ref = cls.default(base.plant, base.model, base.scenario)
    got = cls.default(case.plant, case.model, case.scenario)
    n = base.model.n_states
    Dx = np.ones(len(ref.gains[0]))  # x̄ = [x; ξ] for pi: ξ in the fault's units, unchanged
    Dx[:n] = [1e6, 1e-6]
    want = ref.gains * Dx[None, :, None] / 1e6  # y in units 1e6 smaller
    scale = np.abs(want).max(axis=(0, 2), keepdims=True)
    np.testing.assert_allclose(got.gains / scale, want / scale, rtol=0, atol=1e-6)
    e_ref, e_got = _estimate(kind, base), _estimate(kind, case)
    assert e_got[0] == e_ref[0] == "ok", (e_got[:2], e_ref[:2])
    np.testing.assert_allclose(e_got[2], e_ref[2], rtol=0, atol=1e-6 * np.abs(e_ref[2]).max())


@pytest.mark.parametrize("k, k2", [(1e6, 1e-6), (1e-6, 1e6), (1e6, 1.0)])
def test_same_verdicts_when_the_states_change_units_differently(tmp_path, cases, k, k2):
    """x1 in um and x2 in Mm/s (or the reverse): the T–S matrices' entries now span 1e-12 to
    1e12, and every rank, observability and relative-degree test must still say the same."""
    base, case = cases[1.0], _case(tmp_path, k, k2)
    for kind in registry.kinds():
        want = applicability(kind, base.plant, base.model)
        got = applicability(kind, case.plant, case.model)
        assert (got is None) == (want is None), (kind, got, want)


FIXTURE = Path(__file__).resolve().parent / "fixtures" / "wt_drive_train_si.toml"


def test_si_drive_train_structure_is_seen():
    """K = 2.7e9 N m/rad beside J_g = 390 kg m^2: the relative degree of ω_r (through τ_g, ω_g
    and the torsion) is 3, not 'C A^k B = 0 relative to tol = 1e-09' as before the balancing."""
    from tsfault.config import load_config
    from tsfault.inverse.linear import ts_inverse
    from tsfault.inverse.nonlinear import rank_CB

    cfg = load_config(FIXTURE)
    assert ts_inverse(cfg.model).r == (3, 2, 1)
    assert rank_CB(cfg.model) == 1


def test_check_prints_the_verdicts_bench_acts_on(cases):
    from tsfault.config.report import check_report

    case = cases[1.0]
    text = check_report(case.source.split("configuration ", 1)[1])
    for kind in registry.kinds():
        reason = applicability(kind, case.plant, case.model)
        line = next(ln for ln in text.splitlines() if ln.startswith(f"  {kind} ") or
                    ln.startswith(f"  {kind}:"))  # fmt: skip
        assert ("NOT applicable" in line) == (reason is not None), line
        status = bench.design(kind, case, case.scenario)[1]
        assert (status == "not applicable") == (reason is not None), (kind, status)
