"""The ``tsfault`` parser and its error boundary: :func:`main` parses the command line, runs
the command and turns every failure into one line and an exit status
(:mod:`tsfault.cli.boundary`)."""

from __future__ import annotations

import argparse
import contextlib
import functools
import gc
import os
import sys
import textwrap
import traceback

from tsfault import __version__
from tsfault.cli import (
    bench,
    cache,
    cases,
    design,
    detect,
    estimate,
    export,
    reproduce,
    schema,
    simulate,
    studies,
    tune,
)
from tsfault.cli.argtypes import max_memory
from tsfault.cli.boundary import (
    ERROR,
    EXIT_STATUS_HELP,
    INTERRUPTED,
    as_tsfault_error,
    exit_status,
)
from tsfault.cli.output import run_json
from tsfault.symbolic.budget import symbolic_budget

#: The command modules, in the order of ``tsfault --help``: each registers its parsers
#: (``register``) and names the examples of each command's ``--help`` (``EXAMPLES``).
COMMANDS = (
    cases, schema, simulate, estimate, design, studies, bench, tune, detect, reproduce, cache,
    export,
)

#: Examples shown at the end of each command's ``--help``.
EXAMPLES: dict[str, tuple[str, ...]] = {k: v for m in COMMANDS for k, v in m.EXAMPLES.items()}

#: The exit statuses, wrapped for a raw (preformatted) epilog.
_EXIT_STATUS_TEXT = textwrap.fill(EXIT_STATUS_HELP, 78)


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``tsfault``: the global options, then one subparser per command."""
    p = argparse.ArgumentParser(
        prog="tsfault",
        description="Actuator fault estimation with Takagi–Sugeno fuzzy models.",
        epilog="examples:\n  tsfault cases\n  tsfault simulate ex2-s2 --out out/ex2\n"
        "  tsfault reproduce --out out/reproduce\n\n'tsfault COMMAND --help' for each command.\n\n"
        + _EXIT_STATUS_TEXT,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"tsfault {__version__}")
    p.add_argument(
        "--debug", action="store_true", help="print the traceback of an error (for a bug report)"
    )
    p.add_argument(
        "--max-memory",
        type=max_memory,
        metavar="SIZE",
        help="refuse a run whose arrays need more than SIZE (e.g. 512M, 16G; default 4G or "
        "$TSFAULT_MAX_MEMORY), before it starts",
    )
    p.add_argument(
        "--symbolic-budget",
        type=float,
        metavar="SECONDS",
        help="time allowed to the symbolic steps on the equations (simplification, Lie "
        "derivatives) of the command, in all; past it they fall back to numeric evaluation or "
        "stop with an error naming the step (default 10, or $TSFAULT_SYMBOLIC_BUDGET, or "
        "symbolic_budget in the TOML file)",
    )
    sub = p.add_subparsers(dest="command", required=True)
    # --debug is accepted after the command too (``tsfault simulate ... --debug``)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS
    )
    sub.add_parser = functools.partial(sub.add_parser, parents=[common], epilog=EXIT_STATUS_HELP)
    for command in COMMANDS:
        command.register(sub)
    _add_json(sub)
    _add_examples(sub)
    return p


def _add_json(sub) -> None:
    """``--json`` on every command: a command without its own prints its text lines and exit
    status as one JSON object (:func:`tsfault.cli.output.run_json`)."""
    from tsfault.cli.options import add_json_record

    for parser in dict.fromkeys(sub.choices.values()):  # an alias shares its parser
        nested = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        for action in nested:  # a command of commands (tsfault cache info|clear)
            _add_json(action)
        if not nested and "--json" not in parser._option_string_actions:
            add_json_record(parser)


def _add_examples(sub) -> None:
    """Each command's ``--help`` ends with its examples (those of each of its names), then the
    exit statuses."""
    names: dict[int, list[str]] = {}
    for name, parser in sub.choices.items():
        names.setdefault(id(parser), []).append(name)
    for parser in sub.choices.values():
        lines = tuple(line for n in names[id(parser)] for line in EXAMPLES.get(n, ()))
        if lines:
            examples = "examples:\n" + "\n".join(f"  {line}" for line in lines)
            parser.epilog = f"{examples}\n\n{_EXIT_STATUS_TEXT}"
            parser.formatter_class = argparse.RawDescriptionHelpFormatter


def _tolerant_streams() -> None:
    """A terminal whose encoding lacks a character tsfault prints (a state named α, the dash
    of "T–S" under a latin-1 locale) shows an escape for it, not a UnicodeEncodeError."""
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None and (stream.errors or "strict") == "strict":
            with contextlib.suppress(ValueError, OSError):  # a closed or detached stream
                reconfigure(errors="backslashreplace")


def main(argv: list[str] | None = None) -> int:
    """Run the command ``argv``; return its exit status (see :mod:`tsfault.cli.boundary`)."""
    _tolerant_streams()
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = getattr(args, "debug", False)
    if args.max_memory:  # the environment carries it to worker processes
        from tsfault.limits import ENV

        os.environ[ENV] = args.max_memory
    try:
        with symbolic_budget(args.symbolic_budget):
            if getattr(args, "json", False) and getattr(args, "json_capture", False):
                return run_json(args, args.fn)
            return int(args.fn(args) or 0)
    except KeyboardInterrupt:  # Ctrl-C or SIGINT: one line, no traceback
        print(
            "tsfault: interrupted; every file already written is whole (a study with --out "
            "continues with --resume)",
            file=sys.stderr,
        )
        return INTERRUPTED
    except BrokenPipeError:  # e.g. `tsfault cases | head`
        sys.stderr.close()
        return 0
    except Exception as exc:  # the error boundary: one line, a traceback only with --debug
        if debug:
            traceback.print_exc()
        err = as_tsfault_error(exc)
        if err is None:
            print(
                f"tsfault: internal error: {type(exc).__name__}: {exc}"
                + ("" if debug else " (run again with --debug for the traceback)"),
                file=sys.stderr,
            )
            return ERROR
        print(f"tsfault: error: {err}", file=sys.stderr)
        return exit_status(err)


def entry() -> None:  # pragma: no cover - the console script
    """``tsfault``: :func:`main`, then exit without a final sweep of the garbage collector over
    the objects the run built (sympy and numba leave hundreds of thousands; the sweep would
    cost a few tenths of a second of a short command)."""
    code = main()
    gc.freeze()
    sys.exit(code)
