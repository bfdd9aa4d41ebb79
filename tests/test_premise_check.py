"""Undefined premise values end a run with their cause, or refuse its start."""

from __future__ import annotations

import pytest

from tsfault.app.resolve import build
from tsfault.app.runner import run_setup
from tsfault.errors import InvalidValueError

PLANT = """
name = "sqrt-premise"
[plant]
states = ["x1", "x2"]
inputs = ["u"]
[plant.equations]
x1 = "-x1 - 1"
x2 = "-x2 + u"
[plant.outputs]
y = "x2"
[[premise]]
variable = "sqrt(x1)"
centres = [0, 1]
[ts]
method = "given"
A = [[[-1, 0], [0, -1]], [[-1, 0], [0, -2]]]
B = [[[0], [1]], [[0], [1]]]
C = [[0, 1]]
[estimator]
kind = "luenberger"
gains = [[0], [1]]
[simulation]
x0 = [X0, 0]
t_final = 2
dt = 1e-3
eval_window = [1, 2]
"""


def _file(tmp_path, x0: float):
    path = tmp_path / f"p{x0}.toml"
    path.write_text(PLANT.replace("X0", str(x0)))
    return path


def test_a_premise_variable_that_becomes_undefined_is_a_divergence_with_its_cause(tmp_path):
    # x1 = 2 exp(-t) - 1 crosses 0 at t = ln 2: sqrt(x1) is NaN from then on; the rules used
    # to drop out silently (status ok)
    setup, name = build(_file(tmp_path, 1.0))
    _, metrics = run_setup(setup, case=name)
    assert metrics["status"] == "diverged"
    assert metrics["diverged_at"] == pytest.approx(0.6931, abs=2e-3)
    assert "cause: premise variable 'sqrt(x1)' is nan at x1 = -" in metrics["message"]


def test_an_initial_state_with_undefined_premises_is_refused(tmp_path):
    setup, name = build(_file(tmp_path, -1.0))
    with pytest.raises(InvalidValueError, match="undefined at x0: premise variable 'sqrt"):
        run_setup(setup, case=name)


def test_check_warns_when_state_premises_are_not_measured():
    from pathlib import Path

    from tsfault.config import check_report

    examples = Path(__file__).resolve().parents[1] / "examples"
    assert "WARNING: the premise variable(s) ['x1**2', 'x2**3'] use states that no output" in (
        check_report(examples / "mass_spring_damper_s2.toml")
    )
    assert "WARNING: the premise" not in check_report(examples / "paper_example2_s2.toml")


def test_check_lists_only_the_premises_of_unmeasured_states(tmp_path):
    """With a second output measuring x1, x1**2 is measured: only x2**3 is named."""
    from pathlib import Path

    from tsfault.config import check_report

    source = Path(__file__).resolve().parents[1] / "examples" / "mass_spring_damper_s2.toml"
    text = source.read_text(encoding="utf-8")
    text = text.replace('y = "2*x1 + x2"', 'y = "2*x1 + x2"\npos = "x1"')
    path = tmp_path / "msd_pos.toml"
    path.write_text(text, encoding="utf-8")
    report = check_report(path)
    assert "WARNING: the premise variable(s) ['x2**3'] use states" in report


def test_an_estimate_on_a_log_names_the_undefined_premise(tmp_path):
    import numpy as np

    from tsfault.app.recording import estimate_log

    setup, _ = build(_file(tmp_path, 1.0))
    t = np.arange(0, 2.0001, 1e-3)
    rows = np.column_stack([t, 0 * t, 0 * t, 1 - t, 0 * t])  # x1 = 1 - t < 0 after 1 s
    path = tmp_path / "log.csv"
    np.savetxt(path, rows, delimiter=",", header="t,u,y,x1,x2", comments="", fmt="%.10g")
    rec = estimate_log(setup, path, method="euler")
    assert rec.result.status == "diverged" and rec.premise_source == "state"
    assert "cause: premise variable 'sqrt(x1)' is nan at x1 = -" in rec.result.message
