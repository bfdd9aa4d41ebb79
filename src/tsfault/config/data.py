"""The ``[data]`` table: how ``tsfault estimate`` reads a plain log of this plant.

```toml
[data]
columns = { t = "time", u = "force", y = "pos" }   # log column for each channel
premise_source = "output"        # auto (default) | state | output | estimate
resample = 0.001                 # put an irregular log on this uniform step (s)
eval_window = [4.0, 10.0]        # seconds after the log's first sample
```

The keys of ``columns`` are ``t``, a declared state, input or output name, the canonical
``x<k>``, ``u<k>``, ``y<k>``, ``mu<k>``, or ``x``, ``u``, ``y``, ``mu`` for a block of one
channel; the values are column names of the log. The same options exist on the command line
(``--columns``, ``--premise-source``, ``--resample``, ``--eval-window``) and win over the file.
"""

from __future__ import annotations

import types
from collections.abc import Mapping
from dataclasses import dataclass, field

from tsfault.config import schema_tables
from tsfault.config.reader import Section

#: Where the premise variables come from when a log has no recorded states.
PREMISE_SOURCES = schema_tables.DATA_PREMISE_SOURCES


@dataclass(frozen=True)
class DataSpec:
    """How to read a log: ``columns`` (channel -> log column), ``premise_source`` (one of
    :data:`PREMISE_SOURCES`), ``resample`` (a step in s, or None), ``eval_window`` (relative to
    the log start, or None for the setup's)."""

    columns: Mapping[str, str] = field(default_factory=lambda: types.MappingProxyType({}))
    premise_source: str = "auto"
    resample: float | None = None
    eval_window: tuple[float, float] | None = None

    def merged(self, other: DataSpec) -> DataSpec:
        """``other``'s settings where it gives them (the command line over the file)."""
        return DataSpec(
            columns=types.MappingProxyType({**self.columns, **other.columns}),
            premise_source=(
                other.premise_source if other.premise_source != "auto" else self.premise_source
            ),
            resample=other.resample if other.resample is not None else self.resample,
            eval_window=other.eval_window if other.eval_window is not None else self.eval_window,
        )


def parse_data(sec: Section | None) -> DataSpec:
    """The :class:`DataSpec` of a ``[data]`` table (the defaults without one)."""
    if sec is None:
        return DataSpec()
    sec.check_table(schema_tables.DATA)
    cols = sec.raw("columns", {})
    if not isinstance(cols, dict) or not all(isinstance(v, str) for v in cols.values()):
        raise sec.fail('columns must be a table of strings, e.g. { u = "force", y = "pos" }')
    window = None
    if sec.has("eval_window"):
        w = sec.array("eval_window")
        if w.shape != (2,) or not 0 <= w[0] < w[1]:
            raise sec.fail(
                f"eval_window is {w.tolist()}; expected [start, end] with 0 <= start < end "
                "(seconds after the log's first sample)"
            )
        window = (float(w[0]), float(w[1]))
    return DataSpec(
        columns=types.MappingProxyType(dict(cols)),
        premise_source=sec.string("premise_source", "auto", choices=PREMISE_SOURCES),
        resample=sec.number("resample", None, positive=True),
        eval_window=window,
    )
