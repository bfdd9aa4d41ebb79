"""Typed, path-aware access to the tables of a parsed TOML file.

Every accessor checks the type of what it reads and raises :class:`ConfigError` naming the
file, the table, the key, what was expected and what was found. Numbers may be written as TOML
numbers or as strings holding a constant expression (``"pi/2"``, ``"-2*pi/3"``), which are
parsed by the safe parser :func:`~tsfault.model.expressions.parse_expression` (no symbols) and
evaluated — nothing is executed.
"""

from __future__ import annotations

import contextlib
import difflib
import keyword
import math
import re
import unicodedata
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, Literal, overload

import numpy as np
import sympy as sp

from tsfault.config.schema import Table
from tsfault.errors import ConfigError, TsfaultError
from tsfault.model.expressions import CONSTANTS, FUNCTIONS, parse_expression

MISSING: Any = object()

#: Names reserved by tsfault: time in controller laws, derivative symbols of the inverse.
RESERVED = {"t"}
_DERIVATIVE = re.compile(r"y\d+_d\d+$")
MAX_NAME_LENGTH = 64
#: Largest array (entries) a file may give.
MAX_ARRAY_SIZE = 200_000


def kind_of(value: Any) -> str:
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, int):
        return f"an integer ({value})"
    if isinstance(value, float):
        return f"a float ({value!r})"
    if isinstance(value, str):
        shown = value if len(value) <= 60 else value[:57] + "..."
        return f"a string ({shown!r})"
    if isinstance(value, list):
        return f"an array of {len(value)} item(s)"
    if isinstance(value, dict):
        return "a table"
    return type(value).__name__


def constant(value: Any, where: str, *, allow_inf: bool = False) -> float:
    """A finite float from a TOML number or a constant-expression string (``"pi/2"``)."""
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise ValueError(
            f"{where} is {kind_of(value)}; expected a number (or a string like 'pi/2')"
        )
    if isinstance(value, str):
        try:
            expr = parse_expression(value, {}, what=where)
        except TsfaultError as exc:
            raise ValueError(f"{exc}; expected a number or a constant expression") from None
        v = sp.N(expr, 30)
        if not v.is_real:
            raise ValueError(f"{where} = {value!r} is not a real number")
        out = float(v)
    else:
        out = float(value)
    if math.isnan(out) or (math.isinf(out) and not allow_inf):
        raise ValueError(f"{where} is {out}; expected a finite number")
    return out


def to_array(value: Any, where: str) -> np.ndarray:
    """A rectangular float array from nested TOML arrays of numbers / constant strings."""
    count = [0]

    def walk(v: Any, path: str) -> tuple[tuple[int, ...], list[float]]:
        if isinstance(v, list):
            parts = [walk(x, f"{path}[{i}]") for i, x in enumerate(v)]
            if not parts:
                return (0,), []
            shapes = [p[0] for p in parts]
            for i, sh in enumerate(shapes[1:], start=1):
                if sh != shapes[0]:
                    item = path[len(where) :]
                    raise ValueError(
                        f"{where} is ragged: item {item}[0] has shape {shapes[0]} but "
                        f"{item}[{i}] has shape {sh}; expected a rectangular array"
                    )
            return (len(v), *shapes[0]), [f for p in parts for f in p[1]]
        count[0] += 1
        if count[0] > MAX_ARRAY_SIZE:
            raise ValueError(f"{where} has more than {MAX_ARRAY_SIZE} entries")
        return (), [constant(v, path)]

    shape, flat = walk(value, where)
    return np.array(flat, dtype=np.float64).reshape(shape)


def check_name(name: Any, where: str, kind: str) -> str:
    """A valid symbol name: an identifier, not a keyword, not a function/constant/reserved."""
    if not isinstance(name, str):
        raise ValueError(f"{where} is {kind_of(name)}; expected a {kind} name (a string)")
    if not name.isidentifier() or keyword.iskeyword(name) or len(name) > MAX_NAME_LENGTH:
        raise ValueError(
            f"{where} = {name!r} is not a valid {kind} name; expected a Python-style "
            f"identifier (letters, digits, _), at most {MAX_NAME_LENGTH} characters"
        )
    normal = unicodedata.normalize("NFKC", name)
    if normal != name:  # equations are read as Python reads identifiers: in NFKC form
        raise ValueError(
            f"{where} = {name!r} contains compatibility characters: an equation would read it "
            f"as {normal!r} (Unicode NFKC); write {normal!r}"
        )
    if name.startswith("_"):
        raise ValueError(f"{where} = {name!r}: names starting with '_' are reserved")
    if name in FUNCTIONS or name in CONSTANTS:
        raise ValueError(
            f"{where} = {name!r} is the name of a function or constant of the equation "
            "language; choose another name"
        )
    if name in RESERVED:
        raise ValueError(f"{where} = {name!r} is reserved for time; choose another name")
    if _DERIVATIVE.match(name):
        raise ValueError(
            f"{where} = {name!r} has the form y<j>_d<k> reserved for output derivatives; "
            "choose another name"
        )
    return name


class Section:
    """One TOML table, with the file name and its label (``[plant]``, ``[[fault]] #2``)."""

    def __init__(self, data: Mapping[str, Any], label: str, file: str):
        self.data = data
        self.label = label
        self.file = file
        #: the schema table checked by :meth:`check_table` (its descriptions fill the hints)
        self.schema: Table | None = None
        self._selected: dict[str, str | None] = {}

    # errors -------------------------------------------------------------------------------
    def error(self, message: str) -> ConfigError:
        """``ConfigError("<file>: <message>")``."""
        return ConfigError(f"{self.file}: {message}")

    def fail(self, message: str) -> ConfigError:
        """``ConfigError("<file>: <label> <message>")``."""
        return ConfigError(f"{self.file}: {self.label} {message}")

    def wrap(self, exc: Exception, key: str | None = None) -> ConfigError:
        """A library error (or ValueError) re-raised with the file and table named."""
        where = f"{self.label} {key}" if key else self.label
        return ConfigError(f"{self.file}: {where}: {exc}")

    def where(self, key: str) -> str:
        return f"{self.label} {key}"

    # keys ---------------------------------------------------------------------------------
    def check_keys(self, allowed: Iterable[str], *, why: str = "") -> None:
        allowed = list(allowed)
        for key in self.data:
            if key not in allowed:
                close = difflib.get_close_matches(str(key), allowed, n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                raise self.error(
                    f"unknown key '{key}' in {self.label}{why}; expected one of: "
                    f"{', '.join(allowed)}{hint}"
                )

    def check_table(self, table: Table, **selected: str | None) -> None:
        """:meth:`check_keys` with the keys that ``table`` takes with the selector values
        ``selected`` (``kind = "pdc"``); an unknown key's message names the closest key with
        its description and the ``tsfault schema`` command that lists them all."""
        self.schema = table
        self._selected = selected
        allowed = table.keys_for(**selected)
        shown = [f"{k} = {v!r}" for k, v in selected.items() if k in self.data]
        why = f" with {', '.join(shown)}" if shown else ""
        for key in self.data:
            if key not in allowed:
                close = difflib.get_close_matches(str(key), allowed, n=1)
                hint = ""
                if close:
                    doc = table.key(close[0], **selected).doc
                    hint = f" (did you mean '{close[0]}': {doc}?)"
                raise self.error(
                    f"unknown key '{key}' in {self.label}{why}; expected one of: "
                    f"{', '.join(allowed)}{hint}; `tsfault schema {table.name or 'top'}` "
                    "describes them"
                )

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = MISSING, *, hint: str = "") -> Any:
        if key in self.data:
            return self.data[key]
        if default is MISSING:
            if not hint and self.schema is not None:
                with contextlib.suppress(KeyError):
                    hint = self.schema.key(key, **self._selected).doc
            extra = f" ({hint})" if hint else ""
            raise self.error(f"{self.label} is missing the key '{key}'{extra}")
        return default

    # sub-tables ---------------------------------------------------------------------------
    @overload
    def table(self, key: str, *, required: Literal[True], hint: str = "") -> Section: ...
    @overload
    def table(self, key: str, *, required: bool = False, hint: str = "") -> Section | None: ...
    def table(self, key: str, *, required: bool = False, hint: str = "") -> Section | None:
        value = self.raw(key, MISSING if required else None, hint=hint)
        if value is None:
            return None
        if not isinstance(value, dict):
            raise self.fail(f"{key} is {kind_of(value)}; expected a table{_hint(hint)}")
        sub = f"{self.label[1:-1]}.{key}" if self.label.startswith("[") else key
        return Section(value, f"[{sub}]", self.file)

    def tables(self, key: str) -> list[Section]:
        """An array of tables ``[[key]]`` (a single table is accepted as one item)."""
        value = self.raw(key, None)
        if value is None:
            return []
        items = [value] if isinstance(value, dict) else value
        if not isinstance(items, list) or not all(isinstance(v, dict) for v in items):
            raise self.fail(
                f"{key} is {kind_of(value)}; expected an array of tables ([[{key}]] blocks)"
            )
        return [Section(v, f"[[{key}]] #{i + 1}", self.file) for i, v in enumerate(items)]

    # scalars ------------------------------------------------------------------------------
    def string(
        self,
        key: str,
        default: Any = MISSING,
        *,
        choices: Sequence[str] | None = None,
        hint: str = "",
    ) -> Any:
        value = self.raw(key, default, hint=hint)
        if value is default and default is not MISSING:
            return value
        if not isinstance(value, str):
            raise self.fail(f"{key} is {kind_of(value)}; expected a string{_hint(hint)}")
        if choices is not None and value not in choices:
            close = difflib.get_close_matches(value, list(choices), n=1)
            extra = f" (did you mean '{close[0]}'?)" if close else ""
            raise self.fail(
                f"{key} = {value!r} is not known; expected one of: {', '.join(choices)}{extra}"
            )
        return value

    def boolean(self, key: str, default: Any = MISSING) -> Any:
        value = self.raw(key, default)
        if value is default and default is not MISSING:
            return value
        if not isinstance(value, bool):
            raise self.fail(f"{key} is {kind_of(value)}; expected true or false")
        return value

    def number(
        self,
        key: str,
        default: Any = MISSING,
        *,
        minimum: float | None = None,
        positive: bool = False,
        below: float | None = None,
        allow_inf: bool = False,
        hint: str = "",
    ) -> Any:
        value = self.raw(key, default, hint=hint)
        if value is default and default is not MISSING:
            return value
        try:
            v = constant(value, self.where(key), allow_inf=allow_inf)
        except ValueError as exc:
            raise self.error(str(exc)) from None
        if positive and not v > 0:
            raise self.fail(f"{key} = {v:g}; expected a number > 0{_hint(hint)}")
        if minimum is not None and v < minimum:
            raise self.fail(f"{key} = {v:g}; expected a number >= {minimum:g}{_hint(hint)}")
        if below is not None and not v < below:
            raise self.fail(f"{key} = {v:g}; expected a number < {below:g}{_hint(hint)}")
        return v

    def integer(
        self, key: str, default: Any = MISSING, *, minimum: int | None = None, hint: str = ""
    ) -> Any:
        value = self.raw(key, default, hint=hint)
        if value is default and default is not MISSING:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(f"{key} is {kind_of(value)}; expected an integer{_hint(hint)}")
        if minimum is not None and value < minimum:
            raise self.fail(f"{key} = {value}; expected an integer >= {minimum}")
        return value

    # collections --------------------------------------------------------------------------
    def names(
        self, key: str, kind: str, *, default: Any = MISSING, max_count: int = 64, hint: str = ""
    ) -> tuple[str, ...]:
        value = self.raw(key, default, hint=hint)
        if value is default and default is not MISSING:
            return value
        if not isinstance(value, list):
            raise self.fail(
                f"{key} is {kind_of(value)}; expected an array of {kind} names{_hint(hint)}"
            )
        if len(value) > max_count:
            raise self.fail(f"{key} has {len(value)} names; at most {max_count} allowed")
        out = []
        for i, v in enumerate(value):
            try:
                out.append(check_name(v, f"{self.where(key)}[{i}]", kind))
            except ValueError as exc:
                raise self.error(str(exc)) from None
        dup = sorted({v for v in out if out.count(v) > 1})
        if dup:
            raise self.fail(f"{key} repeats {dup}; expected distinct names")
        return tuple(out)

    def array(self, key: str, default: Any = MISSING, *, hint: str = "") -> Any:
        value = self.raw(key, default, hint=hint)
        if value is default and default is not MISSING:
            return value
        if not isinstance(value, list | int | float | str) or isinstance(value, bool):
            raise self.fail(f"{key} is {kind_of(value)}; expected a number or an array of numbers")
        try:
            return to_array(value, self.where(key))
        except ValueError as exc:
            raise self.error(str(exc)) from None

    def vector(
        self, key: str, length: int, default: Any = MISSING, *, what: str = "", hint: str = ""
    ) -> Any:
        value = self.raw(key, default, hint=hint)
        if value is default and default is not MISSING:
            return value
        if not isinstance(value, list):
            raise self.fail(f"{key} is {kind_of(value)}; expected an array of {length} number(s)")
        arr = self.array(key)
        if arr.shape != (length,):
            extra = f" ({what})" if what else ""
            raise self.fail(f"{key} has shape {arr.shape}; expected ({length},){extra}")
        return arr

    def strings(self, key: str, default: Any = MISSING, *, hint: str = "") -> Any:
        """A table ``name = "text"`` as an ordered dict (values must be strings)."""
        value = self.raw(key, default, hint=hint)
        if value is default and default is not MISSING:
            return value
        if not isinstance(value, dict):
            raise self.fail(f'{key} is {kind_of(value)}; expected a table of name = "text"')
        for name, text in value.items():
            if not isinstance(text, str):
                raise self.fail(
                    f"{key}.{name} is {kind_of(text)}; expected a string (an equation in quotes, "
                    'e.g. "x2")'
                )
        return dict(value)


def _hint(hint: str) -> str:
    return f" ({hint})" if hint else ""
