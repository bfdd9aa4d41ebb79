"""Fault reconstructions: ``μ̂`` from the state estimate and the output derivatives.

* :class:`TSInverseReconstruction` — the T–S inverse (53),
  ``μ̂ = Σ_i h_i D_i^{-1} (y_e^{(r)} − Γ_i x̂ − e_i) − u`` (with the typo of (53) corrected,
  docs/paper-notes.md; ``e_i`` the offset of an affine model, emitted only when non-zero), on
  the outputs the inverse uses (``D_i^+`` of (51+) for more outputs than inputs,
  :mod:`tsfault.inverse.linear`);
* :class:`NonlinearReconstruction` — the nonlinear inverse (40)/(46),
  ``μ̂ = g^{-1}(x̂, y, y_e', …, y_e^{(a)}) − u``, inlined from its expression tape.
"""

from __future__ import annotations

from dataclasses import dataclass

from tsfault.estimators.base import Dims, Names, Reconstruction
from tsfault.inverse.linear import TSInverse
from tsfault.inverse.nonlinear import NonlinearInverse
from tsfault.model.codegen import CodeWriter


@dataclass(frozen=True)
class TSInverseReconstruction(Reconstruction):
    """The T–S inverse (50)-(51), (53) of a T–S model."""

    inverse: TSInverse

    def emit(self, w: CodeWriter, dims: Dims) -> None:
        """``μ̂ = Σ_i h_i D_i^{-1} (y_e^{(r)} − Γ_i x̂ − e_i) − u``; rules with ``h_i = 0``
        skipped, ``e_i`` only for an affine model."""
        inv = self.inverse
        n, m, L = dims.n, dims.m, dims.L
        outputs = inv.outputs or tuple(range(dims.p))
        p = len(outputs)  # the outputs the inverse uses (a left inverse (51+) for p > m)
        Dinv = w.param("rec_Dinv", inv.Dinv)
        Gam = w.param("rec_Gam", inv.Gamma)
        off = w.param("rec_off", inv.offset) if inv.is_affine else None
        tmp = w.work("rec_tmp", p)
        at, h, mh = w.at, Names.h, Names.muhat
        w.comment("fault reconstruction, T–S inverse (53)")
        if off is not None:
            w.comment("with the affine model's offsets e_i = C A^(r-1) a_i")
        w.line(f"for a in range({m}):")
        w.line(f"    {at(mh, 'a')} = 0.0")
        w.line(f"for i in range({L}):")
        w.line(f"    if {at(h, 'i')} != 0.0:")
        for jj, r in enumerate(inv.r):  # the relative degrees and the outputs are structure
            w.line(f"        acc = {at(Names.d, int(r), outputs[jj])}")
            w.line(f"        for b in range({n}):")
            w.line(f"            acc -= {at(Gam, 'i', jj, 'b')} * {at(Names.xe, 'b')}")
            if off is not None:
                w.line(f"        acc -= {at(off, 'i', jj)}")
            w.line(f"        {at(tmp, jj)} = acc")
        w.line(f"        for a in range({m}):")
        w.line("            acc = 0.0")
        w.line(f"            for jj in range({p}):")
        w.line(f"                acc += {at(Dinv, 'i', 'a', 'jj')} * {at(tmp, 'jj')}")
        w.line(f"            {at(mh, 'a')} += {at(h, 'i')} * acc")
        w.line(f"for a in range({m}):")
        w.line(f"    {at(mh, 'a')} -= {at(Names.u, 'a')}")


@dataclass(frozen=True)
class NonlinearReconstruction(Reconstruction):
    """The nonlinear inverse (37)-(40), (46) from the plant's Lie derivatives."""

    inverse: NonlinearInverse

    def emit(self, w: CodeWriter, dims: Dims) -> None:
        inv = self.inverse
        at = w.at
        inputs = [at(Names.xe, b) for b in range(dims.n)]
        inputs += [at(Names.d, k, j) for k in range(inv.order + 1) for j in range(dims.p)]
        inputs += [at(Names.dist, k) for k in range(len(inv.disturbances))]  # known d
        w.comment("fault reconstruction, nonlinear inverse (40)/(46): u + mu = g^-1(x̂, y_e)")
        w.tape(inv.tape(), "gi_", inputs, [at(Names.muhat, a) for a in range(dims.m)])
        for a in range(dims.m):
            w.line(f"{at(Names.muhat, a)} -= {at(Names.u, a)}")
