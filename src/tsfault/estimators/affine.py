"""Affine local models in the observers: the constant term ``Σ_i h_i a_i`` and why it cancels.

A T–S model may carry a constant term per rule (our extension; the paper's (3) has none),
``x' = Σ_i h_i [A_i x + B_i (u + μ) + a_i]``, ``y = C x`` — the Jacobian linearisation at
operating points that are not equilibria through the origin
(:func:`tsfault.model.local.jacobian_linearisation` with ``affine=True``). Every estimator
whose model term is the T–S blend adds the same blended constant to its own model term:

* the T–S observer (52) (``luenberger``, ``s2-ts``, the T–S forms of ``fafe`` and
  ``smo-eoi``): ``x̂' = Σ_i h_i [A_i x̂ + B_i (u + μ̂) + a_i − K_i (ŷ − y)]``;
* the sliding-mode observer (20): ``x̂_i' = A_i x̂_i + h_i (B_i (u + ν_i) + a_i) − K_i e_i``
  (the local state ``x_i = h_i x`` receives ``h_i a_i``; the blended form ``Σ_i h_i a_i``);
* the UIO: ``ζ' = Σ_i h_i [N_i ζ + L_i y + T a_i]`` and
  ``μ̂ = (C B(z))^+ (ẏ_e − C A(z) x̂ − C a(z)) − u``;
* the PI observer, T–S form: the ``x`` rows of the augmented model get ``a_i``;
* the T–S inverse (53): ``μ̂ = Σ_i h_i D_i^{-1} (y_e^{(r)} − Γ_i x̂ − e_i) − u`` with
  ``e_i = [C^j A_i^{r_j − 1} a_i]_j`` (:mod:`tsfault.inverse.linear`).

Why the designs do not change. With the observer's weights equal to the model's (the same
premises), subtracting the observer from the model, e.g. for (52),

    e' = x' − x̂' = Σ_i h_i [A_i e + B_i (μ − μ̂) + a_i − a_i − K_i C e],

so ``a_i`` cancels and the error obeys exactly the equation of the model without it: the LMIs
(22), (29), (56) and the other designs, which are written on the error, are unchanged. For
strategy 2 the fault estimate's offset ``e_i`` also cancels: the plant's inverse gives
``μ = D_i^{-1} (y^{(r)} − Γ_i x − e_i) − u`` on rule ``i``, so ``μ − μ̂_i = −D_i^{-1} Γ_i e``
and the error matrix is ``Ā_i − K_i C`` of (56) as before. What the constant term does
change is how close the model is to the plant: without it a rule linearised away from an
equilibrium misses ``f`` by ``a_i`` at its own operating point, and that model error drives
the estimation error directly.

Code: a model without the term (``model.is_affine`` False) emits nothing, so the compiled
loops of the paper's cases are byte-for-byte those without this module.
"""

from __future__ import annotations

import numpy as np

from tsfault.estimators.base import Dims, Names
from tsfault.model.codegen import CodeWriter


def emit_blended_constant(
    w: CodeWriter, dims: Dims, name: str, stack, target: str, *, subtract: bool = False
) -> None:
    """``target[r] += Σ_i h_i stack[i, r]`` (or ``-=``) for the run-time block ``name`` holding
    ``stack`` (L, k); rules with ``h_i = 0`` skipped."""
    arr = np.asarray(stack, dtype=float)
    k = arr.shape[1]
    block = w.param(name, arr)
    at, h = w.at, Names.h
    op = "-=" if subtract else "+="
    w.line(f"for i in range({dims.L}):")
    w.line(f"    if {at(h, 'i')} != 0.0:")
    w.line(f"        for r in range({k}):")
    w.line(f"            {at(target, 'r')} {op} {at(h, 'i')} * {at(block, 'i', 'r')}")


def emit_local_constant(w: CodeWriter, dims: Dims, name: str, stack, target: str) -> None:
    """``target[i n + r] += h_i stack[i, r]``: the local observers' share of ``a_i`` (20)."""
    n = dims.n
    block = w.param(name, np.asarray(stack, dtype=float))
    at, h = w.at, Names.h
    w.line(f"for i in range({dims.L}):")
    w.line(f"    for r in range({n}):")
    w.line(f"        {at(target, f'i * {n} + r')} += {at(h, 'i')} * {at(block, 'i', 'r')}")
