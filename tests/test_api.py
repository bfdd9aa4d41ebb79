"""The curated public API resolves, lazily."""

import subprocess
import sys

import pytest

import tsfault


@pytest.mark.parametrize("name", [n for n in tsfault.__all__ if n != "__version__"])
def test_every_public_name_resolves(name):
    assert getattr(tsfault, name) is not None


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = tsfault.nope


def test_import_is_cheap():
    code = "import sys, tsfault; print('numba' in sys.modules, 'cvxpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_estimator_and_controller_arguments_are_typed():
    import typing

    from tsfault.control.base import Controller
    from tsfault.estimators.base import Estimator

    for fn, optional in (
        (tsfault.simulate, True),
        (tsfault.simulate_stiff, True),
        (tsfault.estimate_from_data, False),
        (tsfault.OnlineEstimator.__init__, False),
    ):
        hints = typing.get_type_hints(fn)
        assert hints["estimator"] == (Estimator | None if optional else Estimator), fn
        if "controller" in hints:
            assert hints["controller"] == Controller | None, fn


def test_controllers_meet_the_protocol_and_others_are_refused():
    import numpy as np

    from tsfault.control.base import Controller
    from tsfault.control.ftc import Compensated
    from tsfault.examples import paper_example1 as ex

    pdc = tsfault.PDCController(np.asarray(ex.PDC_GAINS, dtype=float))
    assert isinstance(pdc, Controller)
    assert isinstance(Compensated(pdc), Controller)

    class NoName:  # emit alone is not a controller: the loop reports its name and feedback
        def emit(self, w, plant, model, xfb, h, u): ...

    assert not isinstance(NoName(), Controller)
    scenario = tsfault.Scenario(x0=(0.1, 0.5), t_final=0.01, dt=1e-3)
    with pytest.raises(TypeError, match="unsupported controller NoName"):
        tsfault.simulate(ex.plant(), scenario, controller=NoName())
