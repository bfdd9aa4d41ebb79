"""Helpers shared by the example modules."""

from __future__ import annotations

from typing import Any

import numpy as np


def frozen(values: Any) -> np.ndarray:
    """A read-only float64 array: published numbers must not be changed by accident."""
    arr = np.array(values, dtype=np.float64)
    arr.setflags(write=False)
    return arr
