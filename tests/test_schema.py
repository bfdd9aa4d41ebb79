"""The schema as data (tsfault.config.schema): the reader, the docs page, the JSON Schema and
`tsfault schema` all come from it, and it matches what the reader reads."""

from __future__ import annotations

import collections
import json
import re
import tomllib
from pathlib import Path

import pytest

from jsonschema_lite import errors
from tsfault.cli import main
from tsfault.config import load_config, reader, schema, schema_docs
from tsfault.config.estimator import estimator_keys
from tsfault.config.examples import examples
from tsfault.errors import ConfigError
from tsfault.estimators import registry

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).parent / "data"
#: Every TOML the reader must accept: the shipped examples, the wind turbine's, the tests'.
FILES = sorted(
    [e.path for e in examples()]
    + list((ROOT / "src" / "tsfault" / "windturbine").glob("*.toml"))
    + list(DATA.glob("*.toml"))
    + list((DATA / "schema").glob("*.toml"))
    + [ROOT / "docs" / "img" / "getting-started" / "mycart.toml"]  # the Getting started file
)
#: Tables of user-chosen names (parameters, bounds, substitutions): their keys are not schema.
FREE = ("plant.bounds", "plant.parameters", "ts.substitutions")


def _table_of(label: str) -> str:
    if label == "the top level":
        return ""
    if " sets[" in label:
        return "premise.sets"
    if " terms[" in label:
        return "ts.terms"
    if " substitutions[" in label:
        return "ts.substitutions"
    return re.match(r"\[\[?([^\]]+)\]?\]", label).group(1)


def test_shipped_files_equal_the_data():
    generated = schema_docs.json_schema_text()
    assert schema_docs.shipped_json_schema() == generated, (
        "src/tsfault/data/tsfault.schema.json is stale: "
        "tsfault schema --format json > src/tsfault/data/tsfault.schema.json"
    )
    page = (ROOT / "docs" / "configuration.md").read_text(encoding="utf-8")
    assert page == schema_docs.reference_markdown(), (
        "docs/configuration.md is stale: tsfault schema --format markdown > docs/configuration.md"
    )


def test_every_key_read_is_documented_and_every_documented_key_is_read(monkeypatch):
    """The keys each table's reader asks for (Section.raw / has, present or not) while it
    reads every shipped and test file, against the keys the schema declares."""
    asked: dict[str, set[str]] = collections.defaultdict(set)
    raw, has = reader.Section.raw, reader.Section.has

    def spy_raw(self, key, *args, **kwargs):
        asked[_table_of(self.label)].add(key)
        return raw(self, key, *args, **kwargs)

    def spy_has(self, key):
        asked[_table_of(self.label)].add(key)
        return has(self, key)

    monkeypatch.setattr(reader.Section, "raw", spy_raw)
    monkeypatch.setattr(reader.Section, "has", spy_has)
    for path in FILES:
        load_config(path)
    tables = schema.tables()
    for name, keys in asked.items():
        if name in FREE:
            continue
        assert name in tables, f"the reader reads a table {name!r} the schema does not declare"
        undocumented = keys - set(tables[name].all_keys())
        assert not undocumented, f"[{name}] reads undocumented keys {sorted(undocumented)}"
    for name, t in tables.items():
        if name.startswith("estimator"):  # read generically from the kinds' Params (below)
            continue
        unread = set(t.all_keys()) - asked[name]
        assert not unread, f"[{name}] declares keys the reader never reads: {sorted(unread)}"


def test_the_estimator_tables_are_the_kinds_parameters():
    est, design = (schema.table("estimator"), schema.table("estimator.design"))
    for kind in registry.kinds():
        assert set(est.keys_for(kind=kind)) == set(estimator_keys(kind)), kind
        assert set(design.keys_for(kind=kind)) == set(registry.get(kind).design_options), kind
    assert est.keys_for(kind="none") == ("kind",)


def test_every_key_has_a_description_and_a_known_type():
    for t in schema.tables().values():
        assert t.doc, t.name
        for k in t.keys:
            assert (k.doc and k.doc != k.name) or t.name.startswith("estimator"), (t.name, k.name)
            for sel in k.only:
                assert sel in t.selectors or t.name == "estimator.design", (t.name, k.name)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_every_file_validates_against_the_json_schema(path):
    with path.open("rb") as fh:
        data = tomllib.load(fh)
    assert errors(data, schema_docs.json_schema()) == []


@pytest.mark.parametrize(
    "edit, what",
    [
        (lambda d: d["plant"].update(stats=1), "unknown key 'stats'"),
        (lambda d: d["estimator"].update(kind="s22"), "is not one of"),
        (lambda d: d["estimator"].update(rho=3.0), "'rho' is not one of"),  # s2 takes no rho
        (lambda d: d["estimator"]["design"].update(sliding_rate=1.0), "'sliding_rate'"),
        (lambda d: d["fault"][0].update(omega=1.0), "'omega' is not one of"),  # a constant
        (lambda d: d["simulation"].pop("x0"), "missing 'x0'"),
        (lambda d: d["simulation"].update(seed=1.5), "not of type"),
    ],
)
def test_the_json_schema_refuses_what_the_reader_refuses(tmp_path, edit, what):
    source = next(e.path for e in examples() if e.name == "mass_spring_damper_s2")
    data = tomllib.loads(source.read_text(encoding="utf-8"))
    edit(data)
    found = errors(data, schema_docs.json_schema())
    assert any(what in e for e in found), found


def test_an_unknown_key_gets_the_closest_key_and_its_description(tmp_path):
    source = next(e.path for e in examples() if e.name == "mass_spring_damper_s2")
    bad = tmp_path / "bad.toml"
    bad.write_text(source.read_text(encoding="utf-8").replace("x0 = ", "x_0 = "))
    with pytest.raises(ConfigError) as info:
        load_config(bad)
    msg = str(info.value)
    assert "unknown key 'x_0' in [simulation]" in msg
    assert "did you mean 'x0': initial state, one value per state?" in msg
    assert "`tsfault schema simulation` describes them" in msg


def test_schema_command(capsys):
    assert main(["schema"]) == 0
    out = capsys.readouterr().out
    assert "[plant]" in out and "[estimator.design]" in out
    assert main(["schema", "[controller]"]) == 0
    out = capsys.readouterr().out
    assert "integral_gains" in out and "with kind = pi" in out
    assert main(["schema", "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out) == schema_docs.json_schema()
    assert main(["schema", "plnt"]) == 2
    assert "did you mean 'plant'" in capsys.readouterr().err
    assert main(["schema", "simulation", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    x0 = next(k for k in data["keys"] if k["name"] == "x0")
    assert x0["required"] and data["table"] == "[simulation]"
    assert main(["schema", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == schema_docs.json_schema()
