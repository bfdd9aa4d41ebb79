"""A damaged kernel cache is rebuilt with a warning and gives the right numbers, in each of
the six ways a cache file was seen damaged; it never crashes and never runs other code."""

from __future__ import annotations

import sys

import pytest

from tsfault.sim import kernel_cache
from tsfault.sim.kernel_cache import KernelCacheWarning

SOURCE = """import math
import numba


@numba.njit(cache=True)
def run(x):
    return math.sin(x) + 1.0
"""


def _fresh_process(monkeypatch):
    """Forget the kernels this process loaded, as a new process would."""
    monkeypatch.setattr(kernel_cache, "_LOADED", {})
    for name in [n for n in sys.modules if n.startswith("tsfault_kernels.")]:
        monkeypatch.delitem(sys.modules, name)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TSFAULT_CACHE_DIR", str(tmp_path))
    _fresh_process(monkeypatch)
    mod = kernel_cache.load(SOURCE, [])
    assert mod.run(0.5) == pytest.approx(1.479425538604203)  # compiles and caches
    key = kernel_cache.source_key(SOURCE, [])
    numba_files = sorted((tmp_path / "__pycache__").glob(f"k_{key}.*"))
    assert {p.suffix for p in numba_files} == {".nbi", ".nbc"}
    return tmp_path / f"k_{key}.py", numba_files


def _damage(kind, py, numba_files):
    nbi = next(p for p in numba_files if p.suffix == ".nbi")
    nbc = next(p for p in numba_files if p.suffix == ".nbc")
    if kind == "changed token":
        py.write_text(SOURCE.replace("math.sin(", "math.cos("))
    elif kind == "empty source":
        py.write_text("")
    elif kind == "truncated source":
        py.write_text(SOURCE[: len(SOURCE) // 2])
    elif kind == "random source":
        py.write_bytes(bytes(range(256)) * 4)
    elif kind == "random index":
        nbi.write_bytes(b"\x80\x04garbage" + bytes(range(200)))
    elif kind == "flipped bitcode":
        data = bytearray(nbc.read_bytes())
        for i in range(len(data) // 3, len(data) // 3 + 64):
            data[i] ^= 0xFF
        nbc.write_bytes(bytes(data))
    elif kind == "empty bitcode":
        nbc.write_bytes(b"")


@pytest.mark.parametrize(
    "kind",
    [
        "changed token",
        "empty source",
        "truncated source",
        "random source",
        "random index",
        "flipped bitcode",
        "empty bitcode",
    ],
)
def test_a_damaged_entry_is_rebuilt_with_a_warning_and_runs_right(kind, cache, monkeypatch):
    py, numba_files = cache
    _damage(kind, py, numba_files)
    _fresh_process(monkeypatch)
    with pytest.warns(KernelCacheWarning, match=r"kernel cache: .*k_"):
        mod = kernel_cache.load(SOURCE, [])
        value = mod.run(0.5)
    assert value == pytest.approx(1.479425538604203)  # sin, not the cos of the edited file
    assert py.read_text() == SOURCE


def test_an_intact_entry_loads_without_a_warning(cache, monkeypatch, recwarn):
    _fresh_process(monkeypatch)
    assert kernel_cache.load(SOURCE, []).run(0.5) == pytest.approx(1.479425538604203)
    assert not [w for w in recwarn if issubclass(w.category, KernelCacheWarning)]


_WAIT_THEN_RUN = """
import sys, time
from pathlib import Path
from tsfault.sim import kernel_cache
mod = kernel_cache.load(sys.argv[1], [])
while not Path(sys.argv[2]).exists():  # both processes ask for the kernel at the same moment
    time.sleep(0.005)
mod.run(0.5)
print(sum(mod.run.stats.cache_misses.values()))  # 1: this process compiled it
"""


def test_two_processes_that_need_one_kernel_at_once_compile_it_once(tmp_path):
    import os
    import subprocess
    import time

    source = SOURCE + "\n# this test's own kernel\n"
    env = {**os.environ, "TSFAULT_CACHE_DIR": str(tmp_path)}
    go = tmp_path / "go"
    cmd = [sys.executable, "-c", _WAIT_THEN_RUN, source, str(go)]
    procs = [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True) for _ in "ab"]
    time.sleep(3)  # both imported and waiting
    go.touch()
    misses = sorted(int(p.communicate(timeout=120)[0].split()[-1]) for p in procs)
    assert misses == [0, 1]  # one compiled; the other waited and loaded its machine code


ARRAY_SOURCE = """import math
import numba
import numpy as np


@numba.njit(cache=True)
def run(x, n):
    out = np.empty(n)
    for i in range(n):
        out[i] = math.sin(x * i)
    return out
"""

_CHILD = """
import json, sys
import numpy as np
from tsfault.cache import numba_load
from tsfault.sim import kernel_cache
out = kernel_cache.load(sys.argv[1], []).run(0.25, 5)
print(json.dumps({"out": [float(v).hex() for v in out], "stats": numba_load.stats(),
                  "registries": "numba.np.arraymath" in sys.modules}))
"""


def _child(tmp_path, light: str) -> dict:
    import json
    import os
    import subprocess

    import tsfault

    src = os.path.dirname(os.path.dirname(tsfault.__file__))  # this tsfault, in the child too
    env = dict(os.environ, TSFAULT_CACHE_DIR=str(tmp_path), TSFAULT_NUMBA_LIGHT_LOAD=light)
    env["PYTHONPATH"] = os.pathsep.join([src, env.get("PYTHONPATH", "")])
    done = subprocess.run(
        [sys.executable, "-c", _CHILD, ARRAY_SOURCE], env=env, capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_a_cached_kernel_loads_without_numba_registries_and_gives_the_same_numbers(tmp_path):
    first = _child(tmp_path, "1")  # compiles and caches
    assert first["stats"]["compiled"] == 1 and first["stats"]["loaded"] == 0
    assert first["stats"]["compile_s"] > 0
    light = _child(tmp_path, "1")
    full = _child(tmp_path, "0")  # numba's own loading
    assert light["stats"] == {"loaded": 1, "compiled": 0, "compile_s": 0.0}
    assert not light["registries"]  # the ~1 s numba's refresh spends is not spent
    assert full["registries"]
    assert light["out"] == full["out"] == first["out"]  # bit for bit
