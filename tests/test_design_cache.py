"""The disk cache of certified observer designs: bit-identical, re-checked, never blindly used."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tsfault.design import cache as design_cache
from tsfault.design.observer_gains import design_observer_gains
from tsfault.errors import DesignError

#: Two rules, n = 3, p = 1: a chain of integrators with rule-dependent couplings.
A_BAR = np.array(
    [
        [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.5, 0.2]],
        [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.3, -0.4, 0.1]],
    ]
)
C = np.array([[1.0, 0.0, 0.0]])

FIELDS = ("gains", "P", "block_max_eig", "closed_loop_eigs", "gain_norms")
SCALARS = ("alpha", "P_min_eig", "kappa", "P_cond", "decay_of_P")


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TSFAULT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("TSFAULT_DESIGN_CACHE", raising=False)
    return tmp_path / "cache" / "designs"


def assert_identical(a, b):
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), f
    for f in SCALARS:
        assert np.float64(getattr(a, f)).tobytes() == np.float64(getattr(b, f)).tobytes(), f
    for f in ("status", "solver", "solver_status", "message"):
        assert getattr(a, f) == getattr(b, f), f


def stored(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.npz")) if folder.exists() else []


def test_a_cached_design_is_bit_identical_to_a_fresh_solve(private_cache):
    fresh = design_observer_gains(A_BAR, C, alpha=0.3, cache=False)
    assert stored(private_cache) == []
    first = design_observer_gains(A_BAR, C, alpha=0.3)
    assert not first.cached
    (path,) = stored(private_cache)
    again = design_observer_gains(A_BAR, C, alpha=0.3, name="another name")
    assert again.cached and not fresh.cached
    assert_identical(fresh, first)
    assert_identical(
        first,
        design_observer_gains(A_BAR, C, alpha=0.3),
    )
    assert again.message == first.message.replace("observer design", "another name")
    # only whole files in the folder (no temporaries left)
    assert sorted(p.name for p in private_cache.iterdir()) == [path.name]


def test_the_key_covers_inputs_and_options(private_cache):
    design_observer_gains(A_BAR, C, alpha=0.3)
    assert not design_observer_gains(A_BAR, C, alpha=0.31).cached
    assert not design_observer_gains(A_BAR, C, alpha=0.3, margin=2e-3).cached
    assert not design_observer_gains(A_BAR, C, alpha=0.3, max_gain_norm=50.0).cached
    bumped = A_BAR.copy()
    bumped[0, 2, 2] = np.nextafter(bumped[0, 2, 2], 1.0)
    assert not design_observer_gains(bumped, C, alpha=0.3).cached
    assert len(stored(private_cache)) == 5
    assert design_observer_gains(A_BAR, C, alpha=0.3).cached


def _rewrite(path: Path, **changes) -> None:
    with np.load(path, allow_pickle=False) as z:
        content = {k: z[k] for k in z.files}
    content.update(changes)
    with path.open("wb") as fh:
        np.savez(fh, **content)


def test_a_stored_design_that_fails_the_recheck_is_solved_again(private_cache):
    first = design_observer_gains(A_BAR, C, alpha=0.3)
    (path,) = stored(private_cache)
    # K = 0 leaves the unstable Ā_i: the blocks cannot all be negative definite
    _rewrite(path, out_K=np.zeros_like(first.gains))
    again = design_observer_gains(A_BAR, C, alpha=0.3)
    assert not again.cached
    assert_identical(first, again)
    assert design_observer_gains(A_BAR, C, alpha=0.3).cached  # the file was written afresh


def test_a_stored_design_for_other_matrices_is_not_used(private_cache):
    design_observer_gains(A_BAR, C, alpha=0.3)
    (path,) = stored(private_cache)
    _rewrite(path, in_A_bar=A_BAR * 1.0000001)  # as if another input had the same hash
    assert not design_observer_gains(A_BAR, C, alpha=0.3).cached


@pytest.mark.parametrize("garbage", [b"", b"not a zip file", b"PK\x03\x04broken"])
def test_an_unreadable_file_is_a_miss(private_cache, garbage):
    first = design_observer_gains(A_BAR, C, alpha=0.3)
    (path,) = stored(private_cache)
    path.write_bytes(garbage)
    again = design_observer_gains(A_BAR, C, alpha=0.3)
    assert not again.cached
    assert_identical(first, again)


def test_the_cache_can_be_turned_off(private_cache, monkeypatch):
    monkeypatch.setenv("TSFAULT_DESIGN_CACHE", "0")
    assert not design_cache.enabled()
    design_observer_gains(A_BAR, C, alpha=0.3)
    assert not design_observer_gains(A_BAR, C, alpha=0.3).cached
    assert stored(private_cache) == []


def test_failures_are_not_stored(private_cache):
    A = np.array([[[0.0, 1.0], [0.0, 0.0]]])
    with pytest.raises(DesignError, match="infeasible"):
        design_observer_gains(A, np.array([[1.0, 0.0]]), alpha=1.0, max_gain_norm=0.1)
    assert stored(private_cache) == []


def test_an_unwritable_folder_only_costs_the_shortcut(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("TSFAULT_CACHE_DIR", str(blocker))  # designs/ cannot be created
    res = design_observer_gains(A_BAR, C, alpha=0.3)
    assert not res.cached and res.status == "certified"


def test_cache_folder_convention(monkeypatch, tmp_path):
    monkeypatch.setenv("TSFAULT_CACHE_DIR", str(tmp_path / "k"))
    assert design_cache.cache_dir() == tmp_path / "k" / "designs"
    monkeypatch.delenv("TSFAULT_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert design_cache.cache_dir() == tmp_path / "xdg" / "tsfault" / "designs"


def test_a_new_process_loads_the_design_without_cvxpy(private_cache):
    """The point of the cache: ``import tsfault.design`` and a cached design load no cvxpy."""
    script = textwrap.dedent(
        """
        import sys
        import numpy as np
        import tsfault.design
        assert "cvxpy" not in sys.modules, "importing tsfault.design loaded cvxpy"
        from tsfault.design import design_observer_gains
        A = np.array(%r)
        C = np.array(%r)
        r = design_observer_gains(A, C, alpha=0.3)
        print(r.cached, "cvxpy" in sys.modules, r.gains.tobytes().hex(), r.P.tobytes().hex())
        """
    ) % (A_BAR.tolist(), C.tolist())
    env = dict(os.environ)

    def run() -> list[str]:
        out = subprocess.run(
            [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
        )
        return out.stdout.split()

    first, second = run(), run()
    assert first[:2] == ["False", "True"]
    assert second[:2] == ["True", "False"]
    assert first[2:] == second[2:]
    fresh = design_observer_gains(A_BAR, C, alpha=0.3, cache=False)
    assert second[2:] == [fresh.gains.tobytes().hex(), fresh.P.tobytes().hex()]


def test_key_names_the_installed_cvxpy_distribution():
    # cvxpy may be installed as "cvxpy" or as "cvxpy-base": the key must see its version
    # either way (an "absent" would let two cvxpy versions share stored designs)
    from importlib import metadata

    import cvxpy

    from tsfault.cache import store

    name, version = store.version(("cvxpy", "cvxpy-base")).split(" ")
    assert name in {"cvxpy", "cvxpy-base"}
    assert version == metadata.version(name) == cvxpy.__version__
    assert store.version(("no-such-distribution-xyz",)) == "absent"


def test_a_stored_gain_check_is_the_solved_one_bit_for_bit(private_cache, monkeypatch):
    from tsfault.design import observer_gains
    from tsfault.design.observer_gains import check_gains

    K = design_observer_gains(A_BAR, C, alpha=0.3, cache=False).gains
    monkeypatch.setenv("TSFAULT_DESIGN_CACHE", "0")
    plain = check_gains(A_BAR, C, K)
    monkeypatch.delenv("TSFAULT_DESIGN_CACHE")
    first = check_gains(A_BAR, C, K)  # solves and stores
    monkeypatch.setattr(observer_gains, "solve", lambda *a, **k: pytest.fail("solved again"))
    again = check_gains(A_BAR, C, K)
    for check in (first, again):
        for f in ("P", "block_max_eig", "eigenvalues"):
            assert getattr(check, f).tobytes() == getattr(plain, f).tobytes(), f
        assert (check.lmi_bound, check.common_P, check.message, check.solver_status) == (
            plain.lmi_bound, plain.common_P, plain.message, plain.solver_status
        )
    with pytest.raises(pytest.fail.Exception, match="solved again"):
        check_gains(A_BAR, C, K * 1.01)  # other gains are not the stored check
