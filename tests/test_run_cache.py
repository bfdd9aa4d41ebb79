"""The run cache: a stored run gives the uncached run's numbers bit for bit, is keyed by every
input, survives damage with a warning, and a warm command imports no symbolic or LMI stack."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tsfault.app import run_cache
from tsfault.app.run_cache import RunCacheWarning

ROOT = Path(__file__).resolve().parents[1]
PENDULUM = ROOT / "examples" / "pendulum_affine_s2ts.toml"
#: Short horizons: the kernels are the full cases' (t_final is run-time data).
SHORT = {"t_final": 1.0}


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TSFAULT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("TSFAULT_RUN_CACHE", raising=False)
    return tmp_path / "cache" / "runs"


def _arrays(result) -> dict[str, bytes]:
    out = {k: getattr(result, k) for k in ("t", "x", "xhat", "u", "y", "mu", "muhat")}
    out.update({f"extra_{k}": v for k, v in result.extra_signals.items()})
    out["extra_states"] = result.extra_states
    out["controller_states"] = result.controller_states
    return {k: (np.asarray(v).dtype.str, np.asarray(v).shape, np.asarray(v).tobytes())
            for k, v in out.items()}  # fmt: skip


def _metrics(m: dict) -> str:
    return json.dumps({k: v for k, v in m.items() if k not in ("wall_time_s", "compile_time_s")})


@pytest.mark.parametrize("spec", ["ex2-s2", str(PENDULUM)])
def test_a_cached_run_equals_an_uncached_run_bit_for_bit(spec, cache, monkeypatch):
    monkeypatch.setenv("TSFAULT_RUN_CACHE", "0")
    plain = run_cache.run(spec, SHORT)
    assert not plain.cached and not cache.exists()
    monkeypatch.delenv("TSFAULT_RUN_CACHE")
    first = run_cache.run(spec, SHORT)  # prepares and stores
    again = run_cache.run(spec, SHORT)  # loads
    assert not first.cached and again.cached
    assert len(list(cache.glob("run_*.npz"))) == 1
    for ran in (first, again):
        assert _arrays(ran.result) == _arrays(plain.result)
        assert _metrics(ran.metrics) == _metrics(plain.metrics)
        assert ran.name == plain.name and ran.warnings == plain.warnings
    assert again.result.meta["names"] == plain.result.meta["names"]


def test_every_input_is_in_the_key(cache, tmp_path, monkeypatch):
    toml = tmp_path / "p.toml"
    shutil.copy(PENDULUM, toml)
    base = run_cache.run_key(str(toml), SHORT)
    assert run_cache.run_key(str(toml), SHORT) == base
    assert run_cache.run_key(str(toml), {"t_final": 2.0}) != base
    assert run_cache.run_key(str(toml), {**SHORT, "seed": 3}) != base
    text = toml.read_text()
    toml.write_text(text.replace("d = 0.5", "d = 0.6"))
    changed = run_cache.run_key(str(toml), SHORT)
    assert changed != base
    toml.write_text(text)
    assert run_cache.run_key(str(toml), SHORT) == base
    (tmp_path / "wind.csv").write_text("t,w\n0,1\n")
    toml.write_text(text + '\n# a named file: file = "wind.csv"\n[extra_note]\nfile = "wind.csv"\n')
    named = run_cache.run_key(str(toml), SHORT)
    (tmp_path / "wind.csv").write_text("t,w\n0,2\n")
    assert run_cache.run_key(str(toml), SHORT) != named  # a file the TOML names is an input
    assert run_cache.run_key("ex2-s2", SHORT) != run_cache.run_key("ex2-s2-noise", SHORT)
    from tsfault.cache import store

    monkeypatch.setattr(store, "code_fingerprint", lambda: "other code")
    assert run_cache.run_key("ex2-s2", SHORT) != base  # other tsfault, numpy, sympy, ... versions


def test_a_changed_input_is_a_new_run_not_the_stored_one(cache, tmp_path):
    toml = tmp_path / "p.toml"
    shutil.copy(PENDULUM, toml)
    first = run_cache.run(str(toml), SHORT)
    assert run_cache.run(str(toml), SHORT).cached
    toml.write_text(toml.read_text().replace("d = 0.5", "d = 0.6"))
    changed = run_cache.run(str(toml), SHORT)
    assert not changed.cached
    assert not np.array_equal(changed.result.x, first.result.x)


@pytest.mark.parametrize("damage", ["truncated", "garbage", "wrong meta"])
def test_a_damaged_entry_is_rebuilt_with_a_warning(damage, cache):
    first = run_cache.run("ex2-s2", SHORT)
    (path,) = cache.glob("run_*.npz")
    if damage == "truncated":
        path.write_bytes(path.read_bytes()[:200])
    elif damage == "garbage":
        path.write_bytes(os.urandom(3000))
    else:
        from tsfault.cache import store

        meta, arrays = store.read_entry(path)
        meta["state_names"] = meta["state_names"][:1]
        del meta["app"]["window"]
        store.write_entry(path, meta, arrays)
    with pytest.warns(RunCacheWarning, match=r"run cache: .*run_.*could not be used"):
        again = run_cache.run("ex2-s2", SHORT)
    assert not again.cached
    assert _arrays(again.result) == _arrays(first.result)
    assert run_cache.run("ex2-s2", SHORT).cached  # written afresh


_WARM = """
import json, sys
import tsfault
from tsfault.cache import numba_load
assert tsfault.run(sys.argv[1], t_final=1.0).metrics["status"] == "ok"
heavy = ("sympy", "cvxpy", "scipy.optimize", "matplotlib", "dask", "clarabel")
print(json.dumps({"heavy": [m for m in heavy if m in sys.modules], "stats": numba_load.stats()}))
"""


def _child(args: list[str], cache_dir: Path) -> str:
    import tsfault

    src = os.path.dirname(os.path.dirname(tsfault.__file__))
    env = dict(os.environ, TSFAULT_CACHE_DIR=str(cache_dir))
    env["PYTHONPATH"] = os.pathsep.join([src, env.get("PYTHONPATH", "")])
    done = subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout


@pytest.mark.parametrize("spec", ["ex2-s2", str(PENDULUM)])
def test_a_warm_run_imports_no_symbolic_lmi_plotting_or_dask_stack(spec, tmp_path):
    _child(["-m", "tsfault", "simulate", spec, "--t-final", "1"], tmp_path)  # prepares
    out = json.loads(_child(["-c", _WARM, spec], tmp_path).splitlines()[-1])
    assert out["heavy"] == []
    assert out["stats"]["compiled"] == 0 and out["stats"]["loaded"] >= 1


def test_cache_info_and_clear(tmp_path):
    _child(["-m", "tsfault", "simulate", "ex2-s2", "--t-final", "1"], tmp_path)
    info = _child(["-m", "tsfault", "cache", "info"], tmp_path)
    runs = next(line for line in info.splitlines() if line.startswith("runs"))
    assert runs.split()[1] == "1"
    cleared = _child(["-m", "tsfault", "cache", "clear", "--kind", "runs"], tmp_path)
    assert cleared.startswith("removed 1 files (runs)")
    assert not list((tmp_path / "runs").glob("*.npz"))
    assert list(tmp_path.glob("k_*.py"))  # the kernels were kept
