"""The TOML schema as data: every table the reader accepts and every key of it.

The tables are declared once, in :mod:`tsfault.config.schema_tables`; the reader takes the keys
it accepts from here (:meth:`Table.keys_for`, used by :meth:`~tsfault.config.reader.Section.
check_keys`), and the same data gives ``tsfault schema [TABLE]`` (:func:`table_text`), the
"Configuration reference" page of the docs (:func:`reference_markdown`) and the JSON Schema
shipped in the package for editors (:func:`json_schema`, ``tsfault/data/tsfault.schema.json``).

A key may depend on a *selector* of its table (``kind`` of ``[controller]``, ``method`` of
``[ts]``, ``shape`` of ``[[fault]]``): ``Key.only`` maps the selector to the values that take the
key. The ``[estimator]`` tables are built from the estimator registry
(:mod:`tsfault.estimators.registry`), so a kind's ``parameters`` and ``design_options`` are
their own documentation.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

#: The default of a key that must be given.
REQUIRED: Any = type("Required", (), {"__repr__": lambda self: "REQUIRED"})()

#: Each value type: (how the reference names it, its JSON Schema).
_NUMBER = {"type": ["number", "string"]}  # a number, or a constant expression ("pi/2")
_ARRAY_OF_NUMBERS: dict[str, Any] = {"type": ["number", "string", "array"]}
TYPES: dict[str, tuple[str, dict[str, Any]]] = {
    "string": ("string", {"type": "string"}),
    "number": ("number", _NUMBER),
    "integer": ("integer", {"type": "integer"}),
    "boolean": ("true or false", {"type": "boolean"}),
    "names": ("array of names", {"type": "array", "items": {"type": "string"}}),
    "array": ("number or array of numbers", _ARRAY_OF_NUMBERS),
    "expression": ("string: an expression", {"type": "string"}),
    "channel": ("name or 1-based index", {"type": ["string", "integer"]}),
    "table": ("table", {"type": "object"}),
    "tables": ("array of tables", {"type": ["array", "object"], "items": {"type": "object"}}),
    "expressions": (
        'table of name = "expression"',
        {"type": "object", "additionalProperties": {"type": "string"}},
    ),
    "equations": (
        'table of name = "expression" (or an array in order)',
        {"type": ["object", "array"], "additionalProperties": {"type": "string"},
         "items": {"type": "string"}},
    ),
    "numbers": ("table of name = number", {"type": "object", "additionalProperties": _NUMBER}),
    "bounds": (
        "table of state = [lo, hi]",
        {"type": "object", "additionalProperties": {"type": "array", "minItems": 2,
                                                    "maxItems": 2, "items": _NUMBER}},
    ),
    "labels": ("table of name = string", {"type": "object",
                                          "additionalProperties": {"type": "string"}}),
    "spread": (
        "number, array of numbers, or table of state = number",
        {"type": ["number", "string", "array", "object"], "additionalProperties": _NUMBER},
    ),
    "substitutions": (
        'array of tables "expression" = "replacement", one per rule',
        {"type": "array", "items": {"type": "object", "additionalProperties": {"type": "string"}}},
    ),
    "terms": (
        "array of expressions or of tables",
        {"type": "array", "items": {"type": ["string", "object"]}},
    ),
    "matrix": ("array of numbers, or of expression strings", _ARRAY_OF_NUMBERS),
}


@dataclass(frozen=True)
class Key:
    """One key: its value type (a name of :data:`TYPES`), a one-line description, its default
    (:data:`REQUIRED`, ``None`` for "absent unless given", or the value), the unit of its
    value, the strings it may take, and ``only``: selector -> the selector values that take
    the key (empty: every variant of the table)."""

    name: str
    type: str
    doc: str
    default: Any = None
    unit: str = ""
    choices: tuple[str, ...] = ()
    only: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    #: what the reference says of the default when it is not a literal ("the file name")
    default_text: str = ""

    def __post_init__(self) -> None:
        if self.type not in TYPES:
            raise ValueError(f"key {self.name!r}: unknown type {self.type!r}")

    def applies(self, selected: Mapping[str, str | None]) -> bool:
        """Whether a table whose selectors have the values ``selected`` takes this key."""
        return all(selected.get(s) in values for s, values in self.only.items())

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def default_shown(self) -> str:
        """The default as the reference prints it ("" when absent unless given)."""
        if self.default_text:
            return self.default_text
        if self.required:
            return "required"
        if self.default is None:
            return ""
        return toml_value(self.default)


def toml_value(value: Any) -> str:
    """``value`` written as TOML writes it."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float) and value == float("inf"):
        return "inf"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return repr(value)


@dataclass(frozen=True)
class Table:
    """One TOML table: its dotted name (``"plant"``, ``"estimator.design"``; ``""`` the top
    level), a one-line description, its keys, whether it is an array of tables (``[[fault]]``)
    and its selectors (the keys whose values choose the other keys)."""

    name: str
    doc: str
    keys: tuple[Key, ...]
    array: bool = False
    selectors: tuple[str, ...] = ()
    #: a longer paragraph for the reference page
    notes: str = ""

    @property
    def label(self) -> str:
        if not self.name:
            return "the top level"
        return f"[[{self.name}]]" if self.array else f"[{self.name}]"

    def keys_for(self, **selected: str | None) -> tuple[str, ...]:
        """The key names this table takes with the selector values ``selected`` (in order,
        without repeats)."""
        return tuple(dict.fromkeys(k.name for k in self.keys if k.applies(selected)))

    def all_keys(self) -> tuple[str, ...]:
        """Every key name of every variant."""
        return tuple(dict.fromkeys(k.name for k in self.keys))

    def key(self, name: str, **selected: str | None) -> Key:
        """The first :class:`Key` ``name`` that applies to ``selected`` (KeyError if none)."""
        for k in self.keys:
            if k.name == name and k.applies(selected):
                return k
        raise KeyError(name)

    def variants(self, selector: str) -> tuple[str, ...]:
        """The values of ``selector`` (its key's choices)."""
        return self.key(selector).choices if selector in self.all_keys() else ()


def tables() -> dict[str, Table]:
    """Every table by dotted name (the estimator's from the registry, read at call time)."""
    from tsfault.config import schema_tables

    out = {t.name: t for t in schema_tables.STATIC}
    for t in schema_tables.estimator_tables():
        out[t.name] = t
    order = [t.name for t in schema_tables.STATIC]
    return {n: out[n] for n in sorted(out, key=lambda n: _order(n, order))}


def _order(name: str, order: list[str]) -> tuple[int, str]:
    head = name.split(".")[0]
    return (order.index(head) if head in order else len(order), name)


def table(name: str) -> Table:
    """The table ``name`` (``"plant"``, ``"[plant]"``, ``"[[fault]]"``, ``"estimator.design"``);
    KeyError with the known names otherwise."""
    from tsfault.config import schema_tables

    clean = name.strip().strip("[]").strip()
    if clean in ("", "top"):
        return schema_tables.TOP
    known = tables()
    if clean not in known:
        raise KeyError(clean)
    return known[clean]


__all__ = ["REQUIRED", "TYPES", "Key", "Table", "table", "tables", "toml_value"]
