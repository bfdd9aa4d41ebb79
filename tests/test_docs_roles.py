"""The docs' griffe extension turns the docstrings' Sphinx roles into autorefs links."""

import importlib.util
import re
from pathlib import Path

import griffe  # the [test] extra installs it (and [docs], through mkdocstrings-python)
import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("sphinx_roles", ROOT / "docs/_ext/sphinx_roles.py")
roles = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(roles)


@pytest.fixture(scope="module")
def package():
    return griffe.load("tsfault", search_paths=[str(ROOT / "src")])


def test_roles_become_links_or_code(package):
    module = package["sim.simulate"]
    text = (
        "A :class:`Scenario`, :func:`~tsfault.sim.simulate.simulate`, "
        ":mod:`tsfault.app.cases` and :func:`no_such_thing`; "
        ":class:`the result <SimulationResult>`."
    )
    out = roles.convert(text, module)
    assert ":class:" not in out and ":func:" not in out and ":mod:" not in out
    assert '<autoref identifier="tsfault.sim.simulate.Scenario" optional><code>Scenario' in out
    assert 'identifier="tsfault.sim.simulate.simulate" optional><code>simulate()</code>' in out
    assert 'identifier="tsfault.app.cases" optional><code>tsfault.app.cases</code>' in out
    assert "<code>no_such_thing()</code>;" in out  # unresolved: code, no link
    assert 'identifier="tsfault.sim.result.SimulationResult"' in out
    assert "<code>the result</code>" in out


def test_no_role_survives_in_any_docstring(package):
    roles._walk(package, set())
    left = []

    def visit(obj, seen):
        if obj.path in seen:
            return
        seen.add(obj.path)
        if obj.docstring is not None and re.search(
            r":(func|class|mod|meth|attr|data):`", obj.docstring.value
        ):
            left.append(obj.path)
        for member in obj.members.values():
            if not member.is_alias:
                visit(member, seen)

    visit(package, set())
    assert left == []
