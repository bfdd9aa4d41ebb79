"""A compiled setup: the loaded module of its generated time loop, the layouts of its augmented
state and record, and its run-time parameter vectors (built by :mod:`tsfault.sim.specialise`,
or loaded from a prepared run, :mod:`tsfault.sim.frozen`). Cheap to import."""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType

import numpy as np

from tsfault.model.layout import Layout

__all__ = ["Kernel"]


@dataclass(frozen=True)
class Kernel:
    """A compiled setup: its module, the named layouts and the run-time parameter vectors."""

    module: ModuleType
    key: str
    source: str
    states: Layout  # blocks "x", "xs" (estimator), "xd" (derivative estimator), "xc" (controller)
    record: Layout  # blocks "u", "y", "mu", "muhat" (and "dist", the disturbances)
    pf: np.ndarray
    pi: np.ndarray
    has_update: bool = False  # the module's ``update`` is the estimator's discrete update

    def block(self, S: np.ndarray, name: str) -> np.ndarray:
        """Columns of block ``name`` of recorded augmented states ``S`` (n_t, n_s)."""
        b = self.states[name]
        return S[:, b.offset : b.stop]

    def signal(self, R: np.ndarray, name: str) -> np.ndarray:
        b = self.record[name]
        return R[:, b.offset : b.stop]

    def run(self, s0, dt: float, n_steps: int, method: int, stride: int, ustride: int, bound, sig):
        """The compiled loop from ``s0``: ``(S, R, status, k_fail, i_fail, s_last)``.
        ``method``: :data:`tsfault.sim.runtime.EULER` or ``RK4``; ``stride``: record every
        ``stride``-th step; ``ustride``: steps per discrete update (0: none); ``sig``: the
        :class:`~tsfault.sim.signals.Signals`."""
        return self.module.run(
            s0, float(dt), int(n_steps), int(method), int(stride), int(ustride), bound, self.pf,
            self.pi, sig,
        )  # fmt: skip
