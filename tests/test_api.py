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
