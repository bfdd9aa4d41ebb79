"""``python -m tsfault``."""

from tsfault.cli import entry

entry()
