"""The error of a bad configuration file.

:class:`ConfigError` is defined here because ``tsfault/errors.py`` belongs to another change;
it is meant to move there (same name, same bases).
"""

from __future__ import annotations

from tsfault.errors import TsfaultError


class ConfigError(TsfaultError, ValueError):
    """A configuration file cannot be used: unreadable, a TOML syntax error, an unknown or
    missing key, a wrong type or shape, a bad equation, a method that does not apply or a
    design that fails. The message starts with the file name, names the table and key, says
    what was expected and what was found, and what to change."""
