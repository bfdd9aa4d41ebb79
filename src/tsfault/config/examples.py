"""The example configurations shipped in the package (``tsfault/data/examples/*.toml``).

Every command that takes a file takes an example's name too (``tsfault run
pendulum_affine_s2ts``, :func:`find`); ``tsfault examples`` lists them (:func:`examples`) and
``tsfault new NAME --from pendulum`` starts a file of one's own from one (:func:`starter`).
The repository's ``examples/`` folder holds the same files (a test keeps them equal).
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from tsfault.errors import UnknownCaseError

#: Short names for ``tsfault new --from`` (and every command): alias -> example name.
ALIASES = {
    "pendulum": "pendulum_affine_s2ts",
    "motor": "dc_motor_s2",
    "motor-pi": "dc_motor_load_pi",
    "pmsm": "pmsm_dq_s2",
    "tanks": "two_tanks_s2",
    "mass-spring": "mass_spring_damper_s2",
    "linear": "linear_mass_spring_s1",
    "robot": "paper_example2_s2",
    "paper1": "paper_example1_s2",
}


@dataclass(frozen=True)
class Example:
    """One shipped example: its name (the file stem), path and one-line description."""

    name: str
    path: Path
    description: str

    @property
    def aliases(self) -> tuple[str, ...]:
        return tuple(a for a, n in ALIASES.items() if n == self.name)


def folder() -> Path:
    """The folder of the shipped examples (inside the installed package)."""
    return Path(str(resources.files("tsfault").joinpath("data", "examples")))


def examples() -> tuple[Example, ...]:
    """Every shipped example, by name."""
    out = []
    for path in sorted(folder().glob("*.toml")):
        with path.open("rb") as fh:
            description = str(tomllib.load(fh).get("description", ""))
        out.append(Example(path.stem, path, description))
    return tuple(out)


def find(name: str) -> Path | None:
    """The path of the example ``name`` (its stem, its stem with ``.toml``, or an alias);
    None when there is no such example."""
    stem = ALIASES.get(name, name.removesuffix(".toml"))
    if "/" in stem or "\\" in stem or not stem:
        return None
    path = folder() / f"{stem}.toml"
    return path if path.is_file() else None


def get(name: str) -> Example:
    """The example ``name`` (or alias); UnknownCaseError with the closest names otherwise."""
    path = find(name)
    if path is None:
        import difflib

        known = [e.name for e in examples()] + list(ALIASES)
        close = difflib.get_close_matches(name, known, n=3)
        hint = f" (did you mean {', '.join(repr(c) for c in close)}?)" if close else ""
        raise UnknownCaseError(
            f"no example named {name!r}{hint}; `tsfault examples` lists them: "
            f"{', '.join(known)}"
        )
    return next(e for e in examples() if e.path == path)


_NAME = re.compile(r'^name\s*=\s*"[^"]*"', re.MULTILINE)


def starter(new: str, source: str) -> str:
    """The text of a new configuration ``new`` started from the example ``source``: the
    example with its name replaced, its commands pointed at the new file, and a header that
    says where to go next."""
    ex = get(source)
    text = ex.path.read_text(encoding="utf-8")
    text = text.replace(f"examples/{ex.path.name}", f"{new}.toml")
    if _NAME.search(text):
        text = _NAME.sub(f'name = "{new}"', text, count=1)
    else:
        text = f'name = "{new}"\n' + text
    header = (
        f"# {new}.toml: your own plant, started from the example {ex.name!r}\n"
        f"# (tsfault new {new} --from {source}). Edit the tables below, then:\n"
        f"#\n"
        f"#   tsfault check {new}.toml                 # what tsfault understood\n"
        f"#   tsfault run   {new}.toml --out out/{new} --plot\n"
        f"#   tsfault bench --case {new}.toml --out out/{new}-bench\n"
        f"#\n"
        f"# Every table and key: `tsfault schema` (e.g. `tsfault schema plant`), or the\n"
        f"# Configuration reference of the documentation.\n"
        f"#\n"
    )
    return header + text


__all__ = ["ALIASES", "Example", "examples", "find", "get", "starter"]
