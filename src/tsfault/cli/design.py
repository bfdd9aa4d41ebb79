"""``tsfault check`` and ``tsfault design``: what a configuration says, and the gains with
their certificate."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tsfault.cli.options import TARGET_HELP
from tsfault.errors import ConfigError

EXAMPLES = {
    "check": ("tsfault check examples/mass_spring_damper_s2.toml",),
    "design": ("tsfault design ex2-s2-paper-gains", "tsfault design my_plant.toml"),
}


def register(sub) -> None:
    k = sub.add_parser("check", help="validate a TOML configuration and print what it says")
    k.add_argument(
        "config", help="path of the .toml file, or a built-in case written as one (wt-*)"
    )
    _add_json(k)
    k.set_defaults(fn=check)

    d = sub.add_parser(
        "design", help="print the observer gains and their certificate (case or TOML file)"
    )
    d.add_argument("case", help=TARGET_HELP)
    _add_json(d)
    d.set_defaults(fn=design)


def _add_json(p) -> None:
    p.add_argument(
        "--json",
        action="store_true",
        help="print the estimator's noise gain as JSON instead of the report",
    )


def check(args: argparse.Namespace) -> int:
    """The report on stdout; one progress line per step (and its time) on stderr."""
    from tsfault.app.resolve import example_path, is_config, resolve
    from tsfault.config import check_report
    from tsfault.symbolic import budget

    budget.active().progress = lambda line: print(f"check: {line}", file=sys.stderr, flush=True)

    path = example_path(args.config) or Path(args.config)
    if not is_config(args.config):
        target = resolve(args.config)  # an unknown name: the closest case names
        if target.path is None:
            raise ConfigError(
                f"{args.config!r} is a built-in case of the paper, not a configuration; "
                "`tsfault design` prints its gains"
            )
        path = target.path
    text = check_report(path)
    return _with_noise_gain(args.config, text, as_json=args.json)


def design(args: argparse.Namespace) -> int:
    from tsfault.app.resolve import resolve

    return _with_noise_gain(args.case, resolve(args.case).design_text(), as_json=args.json)


def _with_noise_gain(spec: str, text: str, *, as_json: bool) -> int:
    """The report, then the estimator's noise gain (:mod:`tsfault.analysis.noise_gain`) along
    the target's noise-free run; with ``as_json`` the gain alone, as JSON."""
    from tsfault.analysis.noise_gain import noise_gain, noise_gain_text
    from tsfault.app.resolve import resolve
    from tsfault.cli.output import write_utf8
    from tsfault.errors import TsfaultError
    from tsfault.io.trajectory import json_text
    from tsfault.symbolic import budget

    target = resolve(spec)
    try:
        with budget.step("design and the noise gain's run", symbolic=False):
            gain = noise_gain(target.setup())
        record, lines = gain.as_dict(), noise_gain_text(gain)
    except TsfaultError as exc:  # the report stands without it (e.g. a design that fails)
        record, lines = {"reason": str(exc)}, f"noise gain: not computed ({exc})"
    if as_json:
        write_utf8(json_text({"target": target.name, "noise_gain": record}))
        return 0
    print(text)
    print(lines)
    return 0
