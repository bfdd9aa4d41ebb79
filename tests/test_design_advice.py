"""tsfault design's advice: strategy-1 gains that paste back into TOML, the suggested ρ, the
decay-rate hint (tsfault.design.advice)."""

import re
import tomllib
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from tsfault.cli import main
from tsfault.config.load import build_setup, load_config
from tsfault.design import advice

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _block(text: str) -> str:
    """The pasteable lines: from ``gains =`` to ``rho =`` (comments are TOML too)."""
    return re.search(r"^gains = .*?^rho = [^\n]*$", text, re.S | re.M).group(0)


def test_printed_s1_gains_paste_back_into_the_toml(tmp_path, capsys):
    src = EXAMPLES / "mass_spring_damper_s1.toml"
    assert main(["design", str(src)]) == 0
    block = _block(capsys.readouterr().out)
    designed = build_setup(load_config(src)).estimator
    pasted = tomllib.loads(block)
    np.testing.assert_array_equal(pasted["gains"], designed.gains)
    np.testing.assert_array_equal(pasted["F"], designed.sliding)
    # the file with the design replaced by the printed lines builds the same observer
    text = src.read_text()
    design_line = re.search(r'^design = \{ alpha = 1.0, method = "relaxed" \}$', text, re.M)
    text = text.replace(design_line.group(0), block).replace("rho = 20.0", "")
    copy = tmp_path / "msd_given.toml"
    copy.write_text(text)
    given = build_setup(load_config(copy)).estimator
    np.testing.assert_array_equal(given.gains, designed.gains)
    np.testing.assert_array_equal(given.sliding, designed.sliding)
    np.testing.assert_array_equal(given.rho, pasted["rho"])


@pytest.mark.parametrize("shape", [(3,), (2, 3), (4, 2, 1), (2, 2, 3)])
def test_toml_array_is_exact(shape):
    a = np.random.default_rng(0).normal(size=shape) * 10.0 ** np.arange(shape[-1])
    assert np.array_equal(tomllib.loads("x = " + advice.toml_array(a))["x"], a)


def _model(A, B, C):
    A, B, C = (np.asarray(x, dtype=float) for x in (A, B, C))
    return SimpleNamespace(A=A, B=B, C=C, n_rules=A.shape[0])


def test_suggested_rho_by_hand_and_its_band():
    # one rule: A0 = -1 - 1 = -2, C A0^-1 B = -0.5, F = 2: σ_min(F) = 2, M B = 2
    model = _model([[[-1.0]]], [[[1.0]]], [[[1.0]]])
    rho, per_rule = advice.suggest_rho(model, np.array([[[1.0]]]), np.array([[[2.0]]]))
    assert rho == pytest.approx(100 / (2 * 0.5 * 2)) and per_rule.tolist() == [rho]
    # the band is the bias without switching (0.5 μ̄), 100 times smaller
    assert advice.output_band(model, [[[2.0]]], rho, 3.0) == pytest.approx(0.5 * 3.0 / 100)
    assert advice.sliding_rate(model, [[[2.0]]], rho) == pytest.approx(rho * 4)


def test_suggested_rho_is_the_worst_rule_of_two():
    rng = np.random.default_rng(1)
    A = np.stack([[[0.0, 1.0], [-2.0, -3.0]], [[0.0, 1.0], [-1.0, -0.5]]])
    B = np.array([[[0.0], [1.0]]] * 2)
    C = np.array([[[1.0, 1.0]]] * 2)
    K = rng.uniform(0.5, 1.5, size=(2, 2, 1))
    F = np.array([[[0.7]], [[1.3]]])
    rho, per_rule = advice.suggest_rho(_model(A, B, C), K, F)
    for i in range(2):
        bias = abs((C[i] @ np.linalg.inv(A[i] - K[i] @ C[i]) @ B[i]).item())
        band = 1.0 / (per_rule[i] * F[i].item() * abs((F[i] @ C[i] @ B[i]).item()))
        assert band == pytest.approx(bias / 100)
    assert rho == max(per_rule)


def test_decay_hint_rule():
    never = pytest.fail  # the feasibility solve must not be asked for
    assert advice.decay_hint(1.0, 5.0, 1.0, lambda a: never("asked")) is None  # e^-5 < 1 %
    assert advice.decay_hint(1.0, 1.0, 1.0, lambda a: False) is None  # 2α infeasible
    asked = []
    hint = advice.decay_hint(0.5, 0.65, 1.0, lambda a: asked.append(a) or True)
    assert asked == [1.0]
    assert "alpha = 1 }" in hint and "0.52 of the error" in hint
    early = advice.decay_hint(2.0, 5.0, -1.0, lambda a: True)  # window opens before the fault
    assert "before the fault" in early and "alpha = 4 }" in early


def test_design_prints_decay_and_the_hint_only_when_it_applies(tmp_path, capsys):
    tanks = (EXAMPLES / "two_tanks_s2.toml").read_text()
    slow = tmp_path / "tanks.toml"
    slow.write_text(tanks.replace("design = { alpha = 2.0 }", "design = { alpha = 0.5 }"))
    assert main(["design", str(slow)]) == 0
    out = capsys.readouterr().out
    assert "decay rate achieved" in out and "alpha = 0.5 requested" in out
    assert "hint: alpha may limit accuracy" in out and "design = { alpha = 1 }" in out
    assert main(["design", str(EXAMPLES / "two_tanks_s2.toml")]) == 0  # 4 is infeasible
    out = capsys.readouterr().out
    assert "decay rate achieved" in out and "hint" not in out


def test_builtin_s1_case_prints_its_gains_and_rho(capsys):
    from tsfault.examples import paper_example1 as ex

    assert main(["design", "ex1-constant-s1"]) == 0
    pasted = tomllib.loads(_block(capsys.readouterr().out))
    np.testing.assert_array_equal(pasted["gains"], np.asarray(ex.OBSERVER_GAINS, dtype=float))
    np.testing.assert_array_equal(np.ravel(pasted["F"]), np.ravel(ex.SLIDING_F))
    assert pasted["rho"] > 0
