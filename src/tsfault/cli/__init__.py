"""The ``tsfault`` command line: one module per command (``register`` adds its parser, the
command function runs it), the option types (:mod:`~tsfault.cli.argtypes`), the shared
options (:mod:`~tsfault.cli.options`) and output (:mod:`~tsfault.cli.output`), and the parser
with its error boundary (:mod:`~tsfault.cli.app`)."""

from tsfault.cli.app import build_parser, entry, main

__all__ = ["build_parser", "entry", "main"]
