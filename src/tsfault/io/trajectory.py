"""Files: ``trajectory.csv`` and ``metrics.json``.

Both appear whole (:func:`tsfault.files.atomic_write`: a temporary name in the target folder,
then :func:`os.replace`), so a reader never sees half a file.
"""

from __future__ import annotations

import json
import math
import sys
import textwrap
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numba
import numpy as np

from tsfault.cache import numba_load
from tsfault.files import atomic_write
from tsfault.sim.columns import trajectory_array, trajectory_columns
from tsfault.sim.result import SimulationResult

_FMT = "%.10g"

#: Rows formatted per call of the formatter (bounds its buffers).
_CHUNK_ROWS = 8192

#: Longest text of one value (``-0.000dddddddddd``, ``-d.ddddddddde-13``) plus a separator.
_SLOT = 17

#: ``10^k`` for ``k = 0..22``, every one exactly representable in float64.
_POW10 = np.array([float(10**k) for k in range(23)])


@numba.njit(cache=True, nogil=True)
def _format_g10(data, pow10, buf, holes):  # pragma: no cover - compiled (tested through csv_text)
    """``"%.10g"`` of every value of ``data`` (rows, cols), joined by ``,`` and ``\\n``, as bytes.

    Writes into ``buf``; returns ``(length, number of holes)``. A value it does not format
    itself (NaN, inf, magnitude outside [1e-13, 1e32), or too close to a rounding tie) leaves a
    hole: its byte position and flat index go to ``holes`` and the caller formats it with
    Python's ``%``. Exactness: for ``|x|`` with decimal exponent ``e`` the 10 significant
    digits are the integer nearest to ``m = |x| 10^(9-e)``; ``m`` is computed with one
    correctly rounded multiplication or division by an exact power of ten (``|9 - e| <= 22``),
    so it is within ``1e10 * 2^-53 < 1.2e-6`` of the exact value, and the nearest integer of
    the computed ``m`` is that of the exact one unless its fraction is within ``1e-4`` of
    ``0.5`` (then it is a hole). Rounding up to ``10^10`` (a carry into the next decade) is a
    hole too. The layout is C's ``%g``: exponent form for ``e < -4`` or ``e >= 10``,
    trailing zeros dropped, exponent with a sign and two digits.
    """
    rows, cols = data.shape
    n = 0
    h = 0
    dig = np.empty(10, np.uint8)
    for r in range(rows):
        for c in range(cols):
            if c:
                buf[n] = 44  # ,
                n += 1
            x = data[r, c]
            if x == 0.0:
                if math.copysign(1.0, x) < 0.0:
                    buf[n] = 45  # -
                    n += 1
                buf[n] = 48
                n += 1
                continue
            ok = False
            e = 0
            d = 0
            if math.isfinite(x):
                a = abs(x)
                e = math.floor((math.frexp(a)[1] - 1) * 0.30102999566398120)
                m = 0.0
                for _ in range(4):
                    k = 9 - e
                    if k > 22 or k < -22:
                        break
                    m = a * pow10[k] if k >= 0 else a / pow10[-k]
                    if m < 1e9:
                        e -= 1
                    elif m >= 1e10:
                        e += 1
                    else:
                        ok = True
                        break
                if ok:
                    f = m - math.floor(m)
                    d = math.floor(m) + (1 if f > 0.5 else 0)
                    ok = abs(f - 0.5) >= 1e-4 and d < 10_000_000_000
            if not ok:
                holes[h, 0] = n
                holes[h, 1] = r * cols + c
                h += 1
                continue
            for i in range(9, -1, -1):
                dig[i] = 48 + d % 10
                d //= 10
            nd = 10
            while dig[nd - 1] == 48:
                nd -= 1
            if x < 0.0:
                buf[n] = 45
                n += 1
            if e < -4 or e >= 10:
                buf[n] = dig[0]
                n += 1
                if nd > 1:
                    buf[n] = 46  # .
                    n += 1
                    for i in range(1, nd):
                        buf[n] = dig[i]
                        n += 1
                ae = -e if e < 0 else e
                buf[n] = 101  # e
                buf[n + 1] = 45 if e < 0 else 43
                buf[n + 2] = 48 + ae // 10
                buf[n + 3] = 48 + ae % 10
                n += 4
            elif e >= 0:
                for i in range(e + 1):
                    buf[n] = dig[i]
                    n += 1
                if nd > e + 1:
                    buf[n] = 46
                    n += 1
                    for i in range(e + 1, nd):
                        buf[n] = dig[i]
                        n += 1
            else:
                buf[n] = 48
                buf[n + 1] = 46
                n += 2
                for _ in range(-e - 1):
                    buf[n] = 48
                    n += 1
                for i in range(nd):
                    buf[n] = dig[i]
                    n += 1
        buf[n] = 10  # newline
        n += 1
    return n, h


def csv_text(block: np.ndarray) -> str:
    """The rows of ``block`` (rows, cols) as ``np.savetxt(..., delimiter=",", fmt="%.10g")``
    writes them: compiled formatting (:func:`_format_g10`), Python's ``%`` for the holes.
    """
    block = np.ascontiguousarray(block, dtype=np.float64)
    if block.ndim == 1:
        block = block[:, None]
    if block.size == 0:
        return ""
    buf = np.empty(block.size * _SLOT + block.shape[0], np.uint8)
    holes = np.empty((block.size, 2), np.int64)
    n, h = _format_g10(block, _POW10, buf, holes)
    text = buf[:n].tobytes().decode("ascii")
    if h == 0:
        return text
    flat = block.ravel()
    parts = []
    prev = 0
    for pos, idx in holes[:h].tolist():
        parts.append(text[prev:pos])
        parts.append(_FMT % flat[idx])
        prev = pos
    parts.append(text[prev:])
    return "".join(parts)


def csv_chunks(data: np.ndarray, header: str) -> Iterator[str]:
    """The text ``np.savetxt(f, data, delimiter=",", header=header, comments="", fmt="%.10g")``
    writes, in pieces of :data:`_CHUNK_ROWS` rows (:func:`csv_text`).
    """
    yield header + "\n"
    data = np.asarray(data, dtype=np.float64)
    if data.ndim == 1:
        data = data[:, None]
    for start in range(0, data.shape[0], _CHUNK_ROWS):
        yield csv_text(data[start : start + _CHUNK_ROWS])


def write_trajectory(result: SimulationResult, path: Path, *, every: int = 1) -> Path:
    """Write ``trajectory.csv`` (every ``every``-th sample; NaN written as ``nan``).

    The bytes are those of ``np.savetxt(path, data, delimiter=",", header=..., comments="",
    fmt="%.10g")``; the file appears whole (temporary name, then rename).
    """
    data = trajectory_array(result)[:: max(int(every), 1)]
    header = ",".join(trajectory_columns(result))
    return atomic_write(Path(path), csv_chunks(data, header), encoding="latin1")


def read_trajectory(path: Path) -> dict[str, np.ndarray]:
    """Read a ``trajectory.csv`` (or any log :func:`~tsfault.io.datalog.read_log` accepts) back
    as a dict of columns."""
    from tsfault.io.datalog import read_log

    log = read_log(path)
    return {name: log.data[:, j] for j, name in enumerate(log.names)}


def _clean(value: Any) -> Any:
    """JSON-safe: NaN/inf become None, numpy scalars become Python numbers."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_text(data: Any) -> str:
    """``data`` as indented JSON (NaN and inf as ``null``, numpy values as numbers), with
    non-ASCII characters as themselves (``"x̂"``, not ``"x\\u0302"``): write it as UTF-8."""
    return json.dumps(_clean(data), indent=2, allow_nan=False, ensure_ascii=False) + "\n"


def write_json(data: Any, path: Path) -> Path:
    """Write ``data`` as indented JSON (NaN and inf as ``null``); the file appears whole."""
    return atomic_write(Path(path), [json_text(data)], encoding="utf-8")


def write_json_rows(
    rows: Iterable[Any], path: Path, *, head: dict[str, Any] | None = None, key: str = "runs"
) -> Path:
    """Write the list ``rows`` (``head = None``), or ``{**head, key: rows}``, as
    :func:`write_json` writes it, text for text, reading ``rows`` once as it writes (a
    study's rows stream from its store, never all in memory); the file appears whole."""
    return atomic_write(Path(path), _rows_chunks(rows, head, key), encoding="utf-8")


def _rows_chunks(rows: Iterable[Any], head: dict[str, Any] | None, key: str) -> Iterator[str]:
    level = 1
    if head is not None:
        level = 2
        body = json.dumps(_clean(head), indent=2, allow_nan=False)
        yield (body[:-2] + ",\n" if head else "{\n") + f"  {json.dumps(str(key))}: "
    pad, first = "  " * level, True
    yield "["
    for row in rows:
        text = json.dumps(_clean(row), indent=2, allow_nan=False)
        yield ("\n" if first else ",\n") + textwrap.indent(text, pad)
        first = False
    yield "]" if first else "\n" + "  " * (level - 1) + "]"
    yield "\n}\n" if head is not None else "\n"


#: Most rows ``trajectory.csv`` gets by default (``tsfault simulate`` and ``run``).
MAX_ROWS = 10_000


def default_every(n_samples: int, max_rows: int = MAX_ROWS) -> int:
    """The smallest stride that writes at most ``max_rows`` of ``n_samples`` samples."""
    return max(1, -(-int(n_samples) // int(max_rows)))


# cached overloads load without numba's whole start-up (tsfault.cache.numba_load)
numba_load.light_loading(sys.modules[__name__])
