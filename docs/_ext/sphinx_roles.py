"""A griffe extension for the API pages: the Sphinx roles of tsfault's docstrings as links.

The docstrings stay plain reStructuredText-flavoured text for ``help()`` and editors
(``:func:`~tsfault.sim.simulate.simulate```); mkdocstrings renders Markdown, where such a role
would show as raw text. When the package has been loaded, every docstring's roles
(``:func:``, ``:class:``, ``:mod:``, ``:meth:``, ``:attr:``, ``:data:``, ``:exc:``, ``:obj:``,
with or without ``py:``, ``~`` and an explicit ``title <target>``) become code spans linked by
mkdocs-autorefs: ``<autoref identifier="tsfault.sim.simulate.simulate" optional>``. The target
is the role's text, or the name resolved in the docstring's scope (``:class:`Scenario``` in
``tsfault.sim.simulate``); a name that does not resolve stays a code span. The links are
``optional``: a target that no API page renders shows as code, without a warning.

Loaded by mkdocs.yml (``extensions: [docs/_ext/sphinx_roles.py]``).
"""

from __future__ import annotations

import html
import re
from typing import Any

import griffe

ROLE = re.compile(
    r":(?:py:)?(?P<role>func|class|mod|meth|attr|data|exc|obj):"
    r"`(?P<tilde>~?)(?P<text>[^`<]+?)(?:\s*<(?P<target>[^>`]+)>)?`"
)


def _target(obj: griffe.Object, name: str) -> str | None:
    """The full path of ``name`` seen from ``obj``, or None."""
    name = name.strip().removesuffix("()")
    if name.startswith("tsfault"):
        return name
    scope: griffe.Object | None = obj
    while scope is not None:
        try:
            return scope.resolve(name)
        except (griffe.NameResolutionError, KeyError, AttributeError):
            head, _, rest = name.partition(".")
            try:
                if rest:
                    return f"{scope.resolve(head)}.{rest}"
            except (griffe.NameResolutionError, KeyError, AttributeError):
                pass
        scope = scope.parent
    return None


def convert(text: str, obj: griffe.Object) -> str:
    """``text`` with every Sphinx role replaced by an optional autorefs link (or code)."""

    def one(m: re.Match) -> str:
        shown = " ".join(m.group("text").split())
        target = _target(obj, re.sub(r"\s+", "", m.group("target") or m.group("text")))
        if m.group("tilde"):
            shown = shown.rsplit(".", 1)[-1]
        if m.group("role") in ("func", "meth") and not shown.endswith(")"):
            shown += "()"
        code = f"<code>{html.escape(shown)}</code>"
        if target is None:
            return code
        return f'<autoref identifier="{html.escape(target)}" optional>{code}</autoref>'

    return ROLE.sub(one, text)


def _walk(obj: griffe.Object, seen: set[str]) -> None:
    if obj.path in seen:
        return
    seen.add(obj.path)
    if obj.docstring is not None:
        obj.docstring.value = convert(obj.docstring.value, obj)
    for member in obj.members.values():
        if not member.is_alias:
            _walk(member, seen)  # type: ignore[arg-type]


class SphinxRoles(griffe.Extension):
    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        _walk(pkg, set())
