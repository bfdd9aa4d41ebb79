"""Fault reconstructions: ``μ̂`` from the state estimate and the output derivatives.

* :class:`TSInverseReconstruction` — the T–S inverse (53),
  ``μ̂ = Σ_i h_i D_i^{-1} (y_e^{(r)} − Γ_i x̂) − u`` (with the typo of (53) corrected,
  docs/paper-notes.md);
* :class:`NonlinearReconstruction` — the nonlinear inverse (40)/(46),
  ``μ̂ = g^{-1}(x̂, y, y_e', …, y_e^{(a)}) − u``, inlined from its expression tape.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba

from tsfault.estimators.base import Dims, Names, Reconstruction
from tsfault.inverse.linear import TSInverse
from tsfault.inverse.nonlinear import NonlinearInverse
from tsfault.model.codegen import CodeWriter


@numba.njit(cache=True, error_model="numpy")
def ts_inverse_into(h, Dinv, Gam, rel_deg, d, xe, u, tmp, muhat):  # pragma: no cover - compiled
    """(53): ``muhat = Σ_i h_i Dinv_i (d[r_j, j] − Γ_i xe)_j − u``; rules with h_i = 0 skipped.

    ``Dinv`` (L, m, p), ``Gam`` (L, p, n), ``rel_deg`` (p,) int, ``d`` (a + 1, p), ``tmp`` (p,).
    """
    L, m, p = Dinv.shape
    n = Gam.shape[2]
    for a in range(m):
        muhat[a] = 0.0
    for i in range(L):
        if h[i] > 0.0:
            for jj in range(p):
                acc = d[rel_deg[jj], jj]
                for b in range(n):
                    acc -= Gam[i, jj, b] * xe[b]
                tmp[jj] = acc
            for a in range(m):
                acc = 0.0
                for jj in range(p):
                    acc += Dinv[i, a, jj] * tmp[jj]
                muhat[a] += h[i] * acc
    for a in range(m):
        muhat[a] -= u[a]


@dataclass(frozen=True)
class TSInverseReconstruction(Reconstruction):
    """The T–S inverse (50)-(51), (53) of a T–S model."""

    inverse: TSInverse

    def emit(self, w: CodeWriter, dims: Dims) -> None:
        inv = self.inverse
        Dinv = w.param("rec_Dinv", inv.Dinv)
        Gam = w.param("rec_Gam", inv.Gamma)
        r = w.param("rec_r", inv.r, integer=True)
        tmp = w.work("rec_tmp", dims.p)
        fn = w.helper(ts_inverse_into)
        w.comment("fault reconstruction, T–S inverse (53)")
        w.line(f"{fn}({Names.h}, {Dinv}, {Gam}, {r}, {Names.d}, {Names.xe}, {Names.u}, {tmp}, "
               f"{Names.muhat})")  # fmt: skip


@dataclass(frozen=True)
class NonlinearReconstruction(Reconstruction):
    """The nonlinear inverse (37)-(40), (46) from the plant's Lie derivatives."""

    inverse: NonlinearInverse

    def emit(self, w: CodeWriter, dims: Dims) -> None:
        inv = self.inverse
        xe, d = Names.xe, Names.d
        inputs = [f"{xe}[{b}]" for b in range(dims.n)]
        inputs += [f"{d}[{k}, {j}]" for k in range(inv.order + 1) for j in range(dims.p)]
        w.comment("fault reconstruction, nonlinear inverse (40)/(46): u + mu = g^-1(x̂, y_e)")
        w.tape(inv.tape(), "gi_", inputs, [f"{Names.muhat}[{a}]" for a in range(dims.m)])
        w.line(f"for a in range({dims.m}):")
        w.line(f"    {Names.muhat}[a] -= {Names.u}[a]")
