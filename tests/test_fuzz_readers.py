"""Property-based tests of every reader of user input: the TOML reader, the equation parser,
the CSV log reader, the study store and the run-folder reader.

The property is the same for each: any input ends in a result or in a named tsfault error
(:class:`~tsfault.errors.TsfaultError`), never in another exception (which the command line
would print as an internal error), and never in more than a bounded time.

The default run tries a few dozen inputs per reader; ``HYPOTHESIS_PROFILE=fuzz`` (CI:
``pytest -m fuzz``) tries many more. ``--hypothesis-show-statistics`` prints the counts.
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tsfault.errors import TsfaultError

pytestmark = pytest.mark.fuzz

settings.register_profile(
    "default-fuzz",
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.register_profile(
    "fuzz",
    max_examples=600,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
PROFILE = settings.get_profile(
    "fuzz" if os.environ.get("HYPOTHESIS_PROFILE") == "fuzz" else "default-fuzz"
)
#: the longest any one input may take (s): a hang or a runaway symbolic step fails the test
TIME_LIMIT = 30.0
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
#: the files the TOML mutations start from: cheap to load, and between them every table
SEEDS = ["pendulum_affine_s2ts.toml", "dc_motor_load_pi.toml", "two_tanks_s2.toml"]


def _named_or_result(call, *args, **kwargs):
    """Run ``call``; return its result, or None if it raised a TsfaultError. Any other
    exception fails the test (it would reach the user as an internal error)."""
    start = time.process_time()
    try:
        return call(*args, **kwargs)
    except TsfaultError:
        return None
    finally:
        spent = time.process_time() - start
        assert spent < TIME_LIMIT, f"{getattr(call, '__name__', call)} took {spent:.1f} s of CPU"


# ---------------------------------------------------------------------------------------------
# a small TOML writer (the standard library reads TOML but does not write it)


def _toml_string(text: str) -> str:
    out = json.dumps(text, ensure_ascii=True)  # JSON's escapes are TOML's basic-string escapes
    return out.replace("\x7f", "\\u007f")


def _toml_key(key: str) -> str:
    bare = key and all(c.isascii() and (c.isalnum() or c in "-_") for c in key)
    return key if bare else _toml_string(key)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        inner = ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items())
        return "{" + inner + "}"
    raise TypeError(type(value))


def _is_table_list(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def to_toml(data: dict[str, Any], prefix: str = "") -> str:
    """``data`` as TOML text (tables as [headers], lists of tables as [[headers]])."""
    lines = []
    for key, value in data.items():
        if not isinstance(value, dict) and not _is_table_list(value):
            lines.append(f"{_toml_key(key)} = {_toml_value(value)}")
    for key, value in data.items():
        name = f"{prefix}.{_toml_key(key)}" if prefix else _toml_key(key)
        if isinstance(value, dict):
            lines.append(f"\n[{name}]")
            lines.append(to_toml(value, name))
        elif _is_table_list(value):
            for item in value:
                lines.append(f"\n[[{name}]]")
                lines.append(to_toml(item, name))
    return "\n".join(lines)


def test_the_toml_writer_round_trips_every_example():
    """The writer the mutations use is faithful (else the fuzzing would test the writer)."""
    for path in sorted(EXAMPLES.glob("*.toml")):
        data = tomllib.loads(path.read_text())
        assert tomllib.loads(to_toml(data)) == data, path.name


# ---------------------------------------------------------------------------------------------
# values a user might write, right or wrong

# fmt: off
_EXPRESSION_TOKENS = [
    "x1", "x2", "x3", "u", "u1", "mu", "t", "y", "(", ")", "+", "-", "*", "/", "**", ",",
    "sin", "cos", "exp", "log", "sqrt", "tanh", "abs", "atan2", "min", "max", "heaviside",
    "pi", "e", "0", "1", "2.5", "1e308", "1e-308", "1e400", "nan", "inf", " ", "x1.real",
    "__import__", "lambda", "[", "]", "'a'", "==", "<", "if", "else", "@", "sin(", "x1**x1**x1",
]
# fmt: on
expression_text = st.lists(st.sampled_from(_EXPRESSION_TOKENS), max_size=14).map("".join)

scalar_values = st.one_of(
    st.booleans(),
    st.integers(min_value=-(10**20), max_value=10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 1, -1, 2, 1e-300, 1e300, 0.5, 1e9, -1e-3]),
    st.text(max_size=12),
    expression_text,
    st.sampled_from(["x1", "x2", "u", "s1", "s2", "euler", "rk4", "sector", "state", "sine"]),
)
toml_values = st.recursive(
    scalar_values,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5),
        st.dictionaries(
            st.sampled_from(["x1", "x2", "u", "a", "kind", "alpha"]), inner, max_size=3
        ),
    ),
    max_leaves=8,
)


def _paths(data: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key path in ``data`` (through tables and lists)."""
    out = []
    items = (
        data.items()
        if isinstance(data, dict)
        else enumerate(data)
        if isinstance(data, list)
        else ()
    )
    for key, value in items:
        out.append((*prefix, key))
        out.extend(_paths(value, (*prefix, key)))
    return out


def _mutate(data: dict[str, Any], path: tuple, op: str, value: Any) -> dict[str, Any]:
    data = json.loads(json.dumps(data))  # a deep copy (the examples hold only JSON types)
    holder = data
    for key in path[:-1]:
        holder = holder[key]
    last = path[-1]
    if op == "delete":
        del holder[last]
    elif op == "set":
        holder[last] = value
    elif op == "add" and isinstance(holder, dict):
        holder[f"{last}_extra"] = value
    elif op == "add" and isinstance(holder, list):
        holder.append(value)
    return data


@settings(PROFILE)
@given(
    seed=st.sampled_from(SEEDS),
    pick=st.integers(min_value=0),
    op=st.sampled_from(["delete", "set", "set", "add"]),
    value=toml_values,
)
def test_a_mutated_toml_file_loads_or_is_refused_by_name(tmp_path, seed, pick, op, value):
    from tsfault.config.load import load_config

    data = tomllib.loads((EXAMPLES / seed).read_text())
    paths = _paths(data)
    data = _mutate(data, paths[pick % len(paths)], op, value)
    try:
        text = to_toml(data)
        tomllib.loads(text)
    except (tomllib.TOMLDecodeError, TypeError, ValueError):
        assume(False)  # a mix of tables and values TOML cannot write (e.g. a table in a list)
    path = tmp_path / "plant.toml"
    path.write_text(text, encoding="utf-8")
    config = _named_or_result(load_config, path)
    if config is not None:  # what check, design and run do next: the designs and the setup
        from tsfault.config.load import build_setup

        _named_or_result(build_setup, config, t_final=0.01)


@settings(PROFILE)
@given(text=st.text(max_size=300))
def test_any_text_as_a_toml_file_is_refused_by_name_or_read(tmp_path, text):
    from tsfault.config.load import load_config

    path = tmp_path / "any.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    _named_or_result(load_config, path)


@settings(PROFILE)
@given(raw=st.binary(max_size=200))
def test_any_bytes_as_a_toml_file_is_refused_by_name_or_read(tmp_path, raw):
    from tsfault.config.load import load_config

    path = tmp_path / "bytes.toml"
    path.write_bytes(raw)
    _named_or_result(load_config, path)


# ---------------------------------------------------------------------------------------------
# the equation parser


@settings(PROFILE)
@given(text=st.one_of(expression_text, st.text(max_size=60)))
def test_any_equation_text_parses_over_the_declared_symbols_or_is_refused(text):
    from tsfault.model.expressions import parse_expression

    symbols = {name: sp.Symbol(name) for name in ("x1", "x2", "u")}
    expr = _named_or_result(parse_expression, text, symbols, what="equation for x1'")
    if expr is not None:
        assert isinstance(expr, sp.Basic)
        assert expr.free_symbols <= set(symbols.values()), (text, expr)


@settings(PROFILE)
@given(equation=expression_text, output=expression_text)
def test_any_equation_in_a_plant_table_loads_or_is_refused_by_name(tmp_path, equation, output):
    from tsfault.config.load import load_config

    data = tomllib.loads((EXAMPLES / "pendulum_affine_s2ts.toml").read_text())
    first = next(iter(data["plant"]["equations"]))
    data["plant"]["equations"][first] = equation
    outputs = data["plant"].get("outputs") or {}
    if outputs:
        outputs[next(iter(outputs))] = output
    path = tmp_path / "eq.toml"
    path.write_text(to_toml(data), encoding="utf-8")
    _named_or_result(load_config, path)


# ---------------------------------------------------------------------------------------------
# the CSV log reader

# fmt: off
_CSV_TOKENS = [
    "t", "u", "y", "y1", "x1", "mu", ",", ";", "\t", " ", "\n", "\r\n", "#", "0", "1", "0.5",
    "-", "e", "1e400", "-1e-400", "nan", "inf", "\ufeff", "abc", '"', "t,u,y\n", "0,1,2\n",
]
# fmt: on
csv_text = st.lists(st.sampled_from(_CSV_TOKENS), max_size=60).map("".join)


@settings(PROFILE)
@given(text=st.one_of(csv_text, st.text(max_size=200)), dt=st.floats(1e-9, 10.0))
def test_any_log_text_is_read_or_refused_by_name(tmp_path, text, dt):
    from tsfault.io.datalog import is_uniform, read_log, resample, sample_times

    path = tmp_path / "log.csv"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    log = _named_or_result(read_log, path)
    if log is None or "t" not in log.names:
        return
    t = _named_or_result(sample_times, log)
    if t is None:
        return
    is_uniform(t)
    values = np.zeros((t.size, 1))
    _named_or_result(resample, t, values, dt)


@settings(PROFILE)
@given(raw=st.binary(max_size=300))
def test_any_bytes_as_a_log_are_read_or_refused_by_name(tmp_path, raw):
    from tsfault.io.datalog import read_log

    path = tmp_path / "log.csv"
    path.write_bytes(raw)
    _named_or_result(read_log, path)


# ---------------------------------------------------------------------------------------------
# the study store (runs.sqlite) and the run folder

stored_text = st.one_of(
    st.text(max_size=40),
    st.sampled_from(["{}", "[]", "null", '{"diverged": false}', '{"diverged":', "NaN", '"x"']),
    st.dictionaries(st.sampled_from(["diverged", "rmse", "seed"]), scalar_values, max_size=3).map(
        lambda d: json.dumps(d, allow_nan=True)
    ),
)


def _write_store(path: Path, schema: str, rows: list[tuple]) -> None:
    db = sqlite3.connect(path)
    try:
        db.execute(schema)
        marks = ", ".join("?" * len(rows[0])) if rows else ""
        for row in rows:
            db.execute(f"INSERT INTO runs VALUES ({marks})", row)
        db.commit()
    finally:
        db.close()


@settings(PROFILE)
@given(
    layout=st.sampled_from(["tsfault", "foreign", "bytes", "empty"]),
    rows=st.lists(
        st.tuples(st.integers(-5, 50), stored_text, st.sampled_from(["h", "x"])), max_size=5
    ),
    raw=st.binary(max_size=100),
)
def test_any_store_file_resumes_or_is_refused_by_name(tmp_path, layout, rows, raw):
    from tsfault.app.study_store import STORE, StudyStore

    setup = {"case": "fuzz", "runs": 4}
    folder = tmp_path / "study"
    folder.mkdir(exist_ok=True)
    path = folder / STORE
    path.unlink(missing_ok=True)
    if layout == "tsfault":
        with StudyStore(folder, setup, resume=False) as fresh:
            fresh.put([0], [{"seed": 0, "diverged": False}])
        db = sqlite3.connect(path)
        for idx, text, h in rows:
            sethash = fresh.hash if h == "h" else "another"
            db.execute(
                "INSERT OR REPLACE INTO runs VALUES (?, 0, '{}', ?, ?)", (idx, text, sethash)
            )
        db.commit()
        db.close()
    elif layout == "foreign":
        _write_store(
            path, "CREATE TABLE runs (idx INTEGER, metrics TEXT)", [(i, s) for i, s, _ in rows]
        )
    elif layout == "bytes":
        path.write_bytes(raw)
    else:
        path.write_bytes(b"")

    def resume():
        with StudyStore(folder, setup, resume=True, required=("diverged",)) as store:
            done = store.done()
            found = list(store)
            assert len(found) == len(done) == len(store)
            return found

    _named_or_result(resume)


run_file_text = st.one_of(
    st.text(max_size=60),
    st.sampled_from(
        ["{}", '{"format": 1}', '{"format": 1, "finished": true}', "[]", "t,x1\n0,1\n"]
    ),
    st.dictionaries(
        st.sampled_from(["format", "finished", "files", "tool", "case"]), scalar_values, max_size=4
    ).map(lambda d: json.dumps(d, allow_nan=True)),
)


@settings(PROFILE)
@given(
    manifest=st.one_of(st.none(), st.just("listing"), run_file_text),
    metrics=st.one_of(st.none(), run_file_text),
    trajectory=st.one_of(st.none(), run_file_text, csv_text),
)
def test_any_run_folder_is_read_or_refused_by_name(tmp_path, manifest, metrics, trajectory):
    """``manifest = "listing"``: a finished manifest of tsfault's format that lists the files
    written with their true sizes, so that the files' own contents are read."""
    from tsfault.app.run import read_run

    folder = tmp_path / "run"
    folder.mkdir(exist_ok=True)
    files = {}
    for name, text in (("metrics.json", metrics), ("trajectory.csv", trajectory)):
        (folder / name).unlink(missing_ok=True)
        if text is not None:
            (folder / name).write_text(text, encoding="utf-8", errors="surrogatepass")
            files[name] = (folder / name).stat().st_size
    (folder / "manifest.json").unlink(missing_ok=True)
    if manifest == "listing":
        manifest = json.dumps({"format": 1, "tsfault": "x", "finished": True, "files": files})
    if manifest is not None:
        (folder / "manifest.json").write_text(manifest, encoding="utf-8", errors="surrogatepass")
    _named_or_result(read_run, folder)
