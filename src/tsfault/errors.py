"""The exceptions tsfault raises.

One base class, :class:`TsfaultError`; every subclass also derives from the matching built-in
exception, so ``except ValueError`` keeps working for callers that do not know tsfault.
A message names the object, what was expected and what was found.
"""

from __future__ import annotations


class TsfaultError(Exception):
    """Base class of every error raised by tsfault."""


class ShapeError(TsfaultError, ValueError):
    """An array has the wrong shape, e.g. ``B_2 has shape (5, 2); expected (4, 2)``."""


class InvalidValueError(TsfaultError, ValueError):
    """A value is out of range, not finite, or otherwise unusable."""


class ExpressionError(TsfaultError, ValueError):
    """A symbolic expression cannot be compiled (unknown symbol, unsupported function)."""


class NotApplicableError(TsfaultError, ValueError):
    """A method does not apply to the given plant (e.g. strategy 1 with rank(CB) = 0)."""


class DesignError(TsfaultError, ValueError):
    """An observer or controller design failed: infeasible, inaccurate or not verified."""


class UsageError(TsfaultError, ValueError):
    """A command-line argument or option names something that does not exist or cannot be
    combined with the others (the CLI exits with status 2, as for argparse's own errors)."""


class MissingDependencyError(TsfaultError, ImportError):
    """An optional dependency is not installed; the message names the extra to install
    (e.g. ``pip install 'tsfault[pandas]'``)."""


class UnknownCaseError(UsageError, KeyError):
    """A named case does not exist."""

    def __str__(self) -> str:  # KeyError quotes its argument; keep the message readable
        return str(self.args[0]) if self.args else ""


class ConfigError(TsfaultError, ValueError):
    """A configuration file cannot be used: unreadable, a TOML syntax error, an unknown or
    missing key, a wrong type or shape, a bad equation, a method that does not apply or a
    design that fails. The message starts with the file name, names the table and key, says
    what was expected and what was found, and what to change."""


class DataError(TsfaultError, ValueError):
    """A data log (a CSV of recordings) cannot be used; the message names the file, the line
    and the column."""


class DataFileError(DataError):
    """The log cannot be read as text: missing, a folder, not UTF-8, empty or header-only."""


class DataColumnError(DataError):
    """The header is unusable (duplicate or empty names, numbers) or a needed column is
    missing."""


class DataValueError(DataError):
    """A row is ragged, or a value is not a number or not finite where it is used."""


class DataTimeError(DataError):
    """The time column is not strictly increasing, has too few rows, or cannot be resampled."""


class InputFileError(TsfaultError, OSError):
    """A file to read is missing, is a folder, cannot be read or is not text."""


class OutputError(TsfaultError, OSError):
    """An output path cannot be written: a file where a folder is needed, a folder under a
    file, a read-only folder, a full disk. Checked before any work starts where possible."""


class ResourceLimitError(TsfaultError, MemoryError):
    """A run would allocate more than the configured limit (steps x record width), or the
    machine ran out of memory; the message names the sizes and how to change the limit."""


class StoreError(TsfaultError, ValueError):
    """A study's store (``runs.sqlite``) is not one tsfault wrote, or a stored row is damaged."""


class RunFolderError(TsfaultError, ValueError):
    """A run folder cannot be loaded: no manifest, an unfinished run, or a missing or
    truncated file."""


class UnknownKindError(UsageError, InvalidValueError):
    """A named estimator kind is not registered."""


class KernelCompileError(TsfaultError, TypeError):
    """The generated source of a setup does not compile; the message names the estimator's
    kind and the generated line numba (or Python) stopped at."""


class PluginError(TsfaultError, ImportError):
    """An installed plugin (an entry point of a ``tsfault.*`` group) does not load or is not
    what its group expects; the message names the plugin and its distribution."""


class ToolError(TsfaultError, RuntimeError):
    """An external tool that a command runs (a C compiler, an exported driver) is missing or
    failed; the message gives its command line and what it printed."""
