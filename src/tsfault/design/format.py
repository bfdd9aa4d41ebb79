"""Text of an observer-gain design's certificate (for ``tsfault design`` and the reports)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from tsfault.design.observer_gains import DesignResult


def format_design(result: DesignResult) -> str:
    gains = "\n".join(
        f"  K_{i + 1} = {np.array2string(k, precision=4, suppress_small=True)}".replace(
            "\n", "\n        "
        )
        for i, k in enumerate(result.gains)
    )
    return "\n".join(
        [
            f"designed gains for (56), status {result.status} (solver {result.solver}: "
            f"{result.solver_status})",
            gains,
            f"  decay rate alpha = {result.alpha:g} (the P found certifies "
            f"{result.decay_of_P:.4g}); cond P = {result.P_cond:.4g}",
            f"  max ||K_i|| = {float(np.max(result.gain_norms)):.4g}; largest re-checked block "
            f"eigenvalue {float(np.max(result.block_max_eig)):.3g} (< 0 required)",
            f"  max Re eig(Ā_i - K_i C_j) over all i, j = {result.max_real_part:.4g}",
            f"  {result.message}",
        ]
    )
