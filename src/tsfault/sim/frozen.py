"""A prepared run as plain values: the compiled loop's source, its parameter vectors, initial
state, signals and the names its result carries, and nothing symbolic.

:func:`freeze` takes them from a live :class:`~tsfault.sim.simulate.Prepared` (after the
setup was built, its gains designed and its kernel generated); :meth:`FrozenRun.to_entry` and
:meth:`FrozenRun.from_entry` turn them into a cache entry and back (float64 and int64 arrays
bit for bit, text as JSON), so a later process runs the same loop on the same numbers without
building the setup again (:mod:`tsfault.app.run_cache`). Its rows become a result through the
same code as a live run's (:mod:`tsfault.sim.outcome`), so the two results are equal bit for
bit (``tests/test_run_cache.py``).

A run that does not end ``ok`` is not explained here: :meth:`FrozenRun.simulate` returns
``None`` and the caller runs the live setup, whose plant, premises and estimator name the
cause. A setup whose result needs its objects (a plant with parametric faults, an estimator
whose ``x̂`` is not its state vector), or with a part from a plugin (whose code the run cache's
key does not cover), is not frozen (:func:`freeze` returns ``None``).
"""

from __future__ import annotations

import functools
import importlib
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from tsfault.model.layout import Layout
from tsfault.sim import kernel_cache
from tsfault.sim.kernel import Kernel
from tsfault.sim.outcome import outcome, timed_run
from tsfault.sim.result import SimulationResult
from tsfault.sim.runtime import STATUS_OK
from tsfault.sim.signals import Signals

if TYPE_CHECKING:
    from tsfault.sim.simulate import Prepared

__all__ = ["FORMAT", "FrozenRun", "LoopGrid", "freeze"]

#: Version of the entry layout.
FORMAT = 1

_IMPORT = re.compile(r"^from ([\w.]+) import ", re.MULTILINE)


@dataclass(frozen=True)
class LoopGrid:
    """The numbers of the scenario that the loop and its result read."""

    dt: float
    n_steps: int
    record_stride: int
    method: str
    name: str


@dataclass(frozen=True, eq=False)
class FrozenRun:
    """Everything one run of a compiled setup needs, as values (module docstring)."""

    source: str
    key: str
    states: Layout
    record: Layout
    pf: np.ndarray
    pi: np.ndarray
    has_update: bool
    method_code: int
    ustride: int
    s0: np.ndarray
    bound: np.ndarray
    signals: Signals
    scenario: LoopGrid
    meta: dict[str, Any]
    state_names: tuple[str, ...]
    parameter_faults: tuple[str, ...] = ()

    @functools.cached_property
    def kernel(self) -> Kernel:
        """The compiled kernel (loaded from the kernel cache; its helper modules first, whose
        files are part of the kernel's key)."""
        modules = helper_modules(self.source)
        for name in modules:
            importlib.import_module(name)
        module = kernel_cache.load(self.source, modules)
        if kernel_cache.source_key(self.source, modules) != self.key:
            raise ValueError("the kernel's helpers changed since the run was prepared")
        return Kernel(
            module=module, key=self.key, source=self.source, states=self.states,
            record=self.record, pf=self.pf, pi=self.pi, has_update=self.has_update,
        )  # fmt: skip

    def run(self):
        sc = self.scenario
        return self.kernel.run(
            self.s0, sc.dt, sc.n_steps, self.method_code, sc.record_stride, self.ustride,
            self.bound, self.signals,
        )  # fmt: skip

    def state_name(self, i: int) -> str:
        return self.state_names[i]

    def estimate(self, xs: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``x̂``: the estimator's states themselves (:func:`freeze` freezes no other kind)."""
        return xs

    def labels(self) -> dict[str, Any]:
        return {**self.meta, "names": dict(self.meta["names"])}

    def simulate(self) -> SimulationResult | None:
        """The result of the run, or ``None`` if it did not end ``ok`` (module docstring)."""
        # a FrozenRun has the attributes of a Prepared that these two read on an ok run
        rows = timed_run(self)  # type: ignore[arg-type]
        if rows[2] != STATUS_OK:
            return None
        return outcome(self, rows)  # type: ignore[arg-type]

    # -- entries -------------------------------------------------------------------------------
    def to_entry(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """``(meta, arrays)`` for :func:`tsfault.cache.store.write_entry`."""
        sc, labels = self.scenario, self.meta
        region = labels["region"]
        meta = {
            "format": FORMAT,
            "source": self.source,
            "key": self.key,
            "states": _layout_meta(self.states),
            "record": _layout_meta(self.record),
            "has_update": self.has_update,
            "method_code": self.method_code,
            "ustride": self.ustride,
            "grid": {"n_steps": sc.n_steps, "record_stride": sc.record_stride,
                     "method": sc.method, "name": sc.name},
            "labels": {k: v for k, v in labels.items() if k != "region"},
            "has_region": region is not None,
            "state_names": list(self.state_names),
            "signal_fields": list(Signals._fields),
        }  # fmt: skip
        arrays = {"pf": self.pf, "pi": self.pi, "s0": self.s0, "bound": self.bound}
        arrays["dt"] = np.array(sc.dt, dtype=np.float64)
        if region is not None:
            arrays["region"] = np.array(region, dtype=float).reshape(-1, 2)
        for name, value in zip(Signals._fields, self.signals, strict=True):
            arrays[f"sig_{name}"] = np.asarray(value)
        return meta, arrays

    @classmethod
    def from_entry(cls, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> FrozenRun:
        """The run of an entry of :meth:`to_entry` (KeyError, TypeError or ValueError if it is
        not one)."""
        if meta["format"] != FORMAT or meta["signal_fields"] != list(Signals._fields):
            raise ValueError("an entry of another layout")
        sig = []
        for name in Signals._fields:
            value = arrays[f"sig_{name}"]
            sig.append(float(value) if value.ndim == 0 else value)  # the float fields
        grid = meta["grid"]
        labels = dict(meta["labels"])
        labels["names"] = {k: tuple(v) for k, v in labels["names"].items()}
        region = None
        if meta["has_region"]:
            region = tuple((float(lo), float(hi)) for lo, hi in arrays["region"])
        labels["region"] = region
        return cls(
            source=str(meta["source"]),
            key=str(meta["key"]),
            states=_layout(meta["states"], "s"),
            record=_layout(meta["record"], "rec"),
            pf=arrays["pf"],
            pi=arrays["pi"],
            has_update=bool(meta["has_update"]),
            method_code=int(meta["method_code"]),
            ustride=int(meta["ustride"]),
            s0=arrays["s0"],
            bound=arrays["bound"],
            signals=Signals._make(sig),
            scenario=LoopGrid(
                float(arrays["dt"]), int(grid["n_steps"]), int(grid["record_stride"]),
                str(grid["method"]), str(grid["name"]),
            ),
            meta={k: labels[k] for k in ("scenario", "estimator", "controller", "region", "names")},
            state_names=tuple(meta["state_names"]),
        )


def helper_modules(source: str) -> list[str]:
    """The modules whose compiled helpers a kernel's source imports (numba does not track
    their files; they are part of the kernel's key, :func:`tsfault.sim.kernel_cache.source_key`)."""
    return sorted({m for m in _IMPORT.findall(source) if m.startswith("tsfault.")})


def _layout_meta(layout: Layout) -> list[list[Any]]:
    return [[name, list(block.shape)] for name, block in layout.blocks.items()]


def _layout(items: list, vector: str) -> Layout:
    out = Layout(vector)
    for name, shape in items:
        out.add(str(name), tuple(int(s) for s in shape))
    return out


def freeze(prep: Prepared) -> FrozenRun | None:
    """The values of ``prep`` (module docstring), or ``None`` for a setup whose result needs
    its objects."""
    from tsfault.estimators.base import Estimator
    from tsfault.sim.simulate import METHODS, update_stride

    est, sc, k = prep.estimator, prep.scenario, prep.kernel
    if prep.parameter_faults or sc.method not in METHODS:
        return None
    parts = (est, prep.controller, getattr(est, "derivative", None),
             getattr(est, "reconstruction", None))  # fmt: skip
    if any(p is not None and not type(p).__module__.startswith("tsfault.") for p in parts):
        return None  # a plugin's code is not in the key of a stored run
    if est is not None and (
        type(est).estimate_from is not Estimator.estimate_from
        or type(est).estimate is not Estimator.estimate
    ):
        return None  # its x̂ is computed from its states by its own code
    if kernel_cache.source_key(k.source, helper_modules(k.source)) != k.key:
        return None  # the kernel imports helpers this module does not see in its source
    return FrozenRun(
        source=k.source,
        key=k.key,
        states=k.states,
        record=k.record,
        pf=k.pf,
        pi=k.pi,
        has_update=k.has_update,
        method_code=METHODS[sc.method],
        ustride=update_stride(est, sc.dt) if est is not None and k.has_update else 0,
        s0=prep.s0,
        bound=prep.bound,
        signals=prep.signals,
        scenario=LoopGrid(sc.dt, sc.n_steps, sc.record_stride, sc.method, sc.name),
        meta=prep.labels(),
        state_names=tuple(prep.state_name(i) for i in range(k.states.size)),
    )
