"""``tsfault export --lang c``: the C99 module of an estimator, compiled with the system ``cc``
(and clang where installed), run by its CSV driver on the case's own closed-loop log and
compared with OnlineEstimator sample by sample (double: relative error ≤ 1e-12; float: the
error printed and bounded). The modules of one test are compiled in one compiler run."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest

from tsfault.app.case_registry import all_cases
from tsfault.app.cases import build_case
from tsfault.app.resolve import resolve
from tsfault.cli.app import main
from tsfault.errors import NotApplicableError, TsfaultError
from tsfault.estimators.luenberger import TSLuenbergerObserver
from tsfault.export import c_identifier, export_setup, write_export
from tsfault.export.check import (
    build,
    build_many,
    case_log,
    compare,
    compilers,
    read_rows,
    reference,
    run_driver,
    write_log,
)
from tsfault.export.package import FAST_FLAGS
from tsfault.model.codegen import Names

ROOT = Path(__file__).parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))
CC = next(iter(compilers()), None)
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc, gcc or clang) on PATH")
CLANG = shutil.which("clang")
N_QUICK = 1000  # samples of each log in the quick tests
N_ALL = 600  # samples of each log in the test of every case and example


def _export_and_log(target: str, folder: Path, n_max: int, precision="double", name=None):
    t = resolve(target)
    setup = t.setup()
    name = name or c_identifier(Path(t.name).stem)
    export, plan = export_setup(setup, name=name, source=t.name, precision=precision)
    write_export(export, folder / name)
    log = case_log(plan, n_max)
    log_path = write_log(log, folder / name / "log.csv", plan.layout.m, plan.layout.p)
    return export, plan, log, log_path


def _check_all(targets: list[str], folder: Path, n_max: int, cc: str, precision="double",
               flags: tuple[str, ...] = ()):  # fmt: skip
    """Export every target, compile them in one run, compare each with Python."""
    made = {}
    for target in targets:
        made[target] = _export_and_log(target, folder, n_max, precision,
                                       name=None if precision == "double" else
                                       c_identifier(Path(target).stem) + "_f")  # fmt: skip
    folders = {e.name: folder / e.name for e, *_ in made.values()}
    exe = build_many(cc, folders, folder / "all", flags)
    if CLANG is not None and cc != CLANG:  # warning-free under clang too (-Werror)
        build_many(CLANG, folders, folder / "all-clang", flags)
    results = {}
    for target, (export, plan, log, log_path) in made.items():
        out_csv = folder / export.name / "o.csv"
        out, diverged = run_driver([str(exe), export.name], log_path, out_csv)
        results[target] = (compare(out, plan, reference(plan, log), cc, diverged), export)
    return results


QUICK = ["ex2-s2", "examples/linear_mass_spring_s1.toml"]


@needs_cc
def test_exports_match_online_estimator_to_the_bit(tmp_path):
    """Strategy 2 (the robot) and the sliding-mode observer (its compiled helper translated):
    the exported step gives OnlineEstimator's numbers (the same operations)."""
    results = _check_all([str(ROOT / q) if q.endswith(".toml") else q for q in QUICK],
                         tmp_path, N_QUICK, CC)  # fmt: skip
    for target, (res, export) in results.items():
        print(f"{target}: {res.text()}; {export.flops.arith} flops per step")
        assert res.n >= 2, target
        assert res.worst <= 1e-12, (target, res)


def _all_targets() -> list:
    out = []
    for case in all_cases():
        out.append(pytest.param(case.name, id=case.name))
    for path in EXAMPLES:
        out.append(pytest.param(str(path), id=path.name))
    return out


@needs_cc
@pytest.mark.slow
def test_every_case_and_example_exports_and_matches(tmp_path):
    """Every built-in case and every examples/*.toml: exported, compiled (one compiler run),
    run on its own log and equal to OnlineEstimator to 1e-12. A target whose own design
    fails on this machine is reported, not exported."""
    targets, skipped = [], []
    for p in _all_targets():
        target = p.values[0]
        try:
            resolve(target).setup()
        except TsfaultError as exc:  # e.g. an LMI solver status on this CPU (pmsm_dq_s2)
            skipped.append(f"{target}: {exc}")
            continue
        targets.append(target)
    seen = {}
    for t in targets:  # one export per C name (ex1-*-noise and ex1-* are different names)
        seen.setdefault(c_identifier(Path(t).stem), t)
    results = _check_all(list(seen.values()), tmp_path, N_ALL, CC)
    for target, (res, export) in results.items():
        print(f"{target}: {res.text()}; {export.flops.arith} flops")
        assert res.worst <= 1e-12, (target, res)
    for line in skipped:
        print(f"not exported (its setup fails here): {line}")
    assert len(results) >= len(targets) - 1


@needs_cc
def test_float_precision_error_is_measured_and_bounded(tmp_path):
    results = _check_all(["ex2-s2"], tmp_path, N_QUICK, CC, precision="float")
    res, export = results["ex2-s2"]
    print(f"float, ex2-s2: {res.text()}")
    assert "typedef float" in export.files[f"{export.name}_estimator.h"]
    assert 0 < res.worst < 1e-2  # measured: x̂ 3e-5, μ̂ 7e-4 of their ranges (5000 samples)


@needs_cc
@pytest.mark.skipif(CLANG is None, reason="clang is not installed")
def test_clang_compiles_the_export_warning_free_and_agrees(tmp_path):
    results = _check_all(["ex2-s2"], tmp_path, N_QUICK, CLANG)
    assert results["ex2-s2"][0].worst <= 1e-12


@needs_cc
def test_the_fast_flags_give_the_same_bits(tmp_path):
    """-O3 -fno-math-errno (the Makefile's faster variant) shares sin/cos calls: same bits."""
    results = _check_all(["ex2-s2"], tmp_path, N_QUICK, CC, flags=FAST_FLAGS)
    res = results["ex2-s2"][0]
    assert res.worst == 0.0 and res.same_bits == 1.0


@pytest.fixture(scope="module")
def ex2(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ex2")
    return folder, *_export_and_log("ex2-s2", folder, 400)


def test_embedded_rules_hold_in_the_module(ex2):
    _folder, export, _plan, *_ = ex2
    src = export.files["ex2_s2_estimator.c"]
    head = export.files["ex2_s2_estimator.h"]
    includes = set(re.findall(r"#include <([^>]+)>", src + head))
    assert includes == {"math.h", "stdint.h"}
    for word in ("malloc", "calloc", "free(", "stdio", "printf"):
        assert word not in src
    # every file-scope variable is const (no global mutable state)
    for line in src.splitlines():
        if re.match(r"^(static )?(double|float|int64_t|int) [A-Za-z_]\w*(\[| =)", line):
            assert "const" in line, line
    # loop bounds are constants of the translation
    ends = re.findall(r"const int64_t end_\d+ = ([^;]+);", src)
    assert ends and all(re.fullmatch(r"-?\d+", e) for e in ends), set(ends) - {"1"}
    # no recursion: no translated function calls itself
    for name, body in re.findall(r"static \w+ (\w+)\([^)]*\)\n\{(.*?)\n\}", src, re.S):
        assert f"{name}(" not in body, name
    assert f"#define EX2_S2_FLOPS_PER_STEP {export.flops.arith}" in head
    assert export.flops.arith > 0 and export.flops.calls > 0
    readme = export.files["README.md"]
    for part in ("Sample time 0.0001 s", "floating-point operations", "## Gains",
                 "## Certificate", "Validity region", "tsfault 0."):  # fmt: skip
        assert part in readme, part


@needs_cc
def test_a_bad_sample_is_reported_and_leaves_the_state_unchanged(ex2, tmp_path):
    folder, _export, _plan, _log, log_path = ex2
    exe = build(CC, [folder / "ex2_s2" / "ex2_s2_main.c", folder / "ex2_s2" / "ex2_s2_estimator.c"],
                tmp_path / "drv")  # fmt: skip
    lines = log_path.read_text().splitlines()
    bad = [*lines[:50], lines[50].replace(lines[50].split(",")[1], "nan", 1), *lines[50:]]
    (tmp_path / "bad.csv").write_text("\n".join(bad) + "\n")
    done = subprocess.run([str(exe), str(tmp_path / "bad.csv"), str(tmp_path / "o.csv")],
                          capture_output=True, text=True, check=False)  # fmt: skip
    assert done.returncode == 0 and "line 51: NaN or inf in u or y" in done.stderr
    out = read_rows(tmp_path / "o.csv")
    ref, _d = run_driver([str(exe)], log_path, tmp_path / "ref.csv")
    np.testing.assert_array_equal(out, ref)  # the skipped row changed nothing


class LeakyTestObserver(TSLuenbergerObserver):
    """A new kind for the test: the T–S Luenberger observer with a leak ``−0.1 tanh(x̂)``,
    its own emitted lines (a loop and a math call) and nothing else."""

    kind = "leaky-test"
    description = "test kind: a leaky T–S Luenberger observer"

    def emit_dynamics(self, w, dims) -> None:
        super().emit_dynamics(w, dims)
        w.line(f"for r in range({dims.n}):")
        w.line(f"    {w.at(Names.dxs, 'r')} -= 0.1 * math.tanh({w.at(Names.xs, 'r')})")


class UnexportableTestObserver(TSLuenbergerObserver):
    kind = "unexportable-test"
    description = "test kind: emits a numpy call"

    def emit_dynamics(self, w, dims) -> None:
        super().emit_dynamics(w, dims)
        w.line(f"{w.at(Names.dxs, 0)} += np.sum(wk[0:2])")


def _as(cls, setup):
    est = setup.estimator
    new = cls(**{f.name: getattr(est, f.name) for f in fields(est) if f.init})
    return replace(setup, estimator=new)


@needs_cc
def test_a_new_kind_exports_with_no_code_beyond_its_module(tmp_path):
    setup = _as(LeakyTestObserver, build_case("ex1-luenberger", t_final=0.2))
    export, plan = export_setup(setup, name="leaky", source="leaky-test")
    assert "tanh(" in export.files["leaky_estimator.c"]
    write_export(export, tmp_path)
    log = case_log(plan, 1000)
    path = write_log(log, tmp_path / "log.csv", plan.layout.m, plan.layout.p)
    exe = build(CC, [tmp_path / "leaky_main.c", tmp_path / "leaky_estimator.c"], tmp_path / "l")
    out, diverged = run_driver([str(exe)], path, tmp_path / "o.csv")
    res = compare(out, plan, reference(plan, log), CC, diverged)
    assert res.n == log.t.size and res.worst <= 1e-12


def test_a_kind_that_cannot_be_exported_says_why_by_name():
    setup = _as(UnexportableTestObserver, build_case("ex1-luenberger", t_final=0.2))
    with pytest.raises(NotApplicableError, match=r"kind 'unexportable-test' cannot be exported "
                       r"to C: rhs, line \d+: the name 'np' has no C translation"):  # fmt: skip
        export_setup(setup, name="bad", source="unexportable-test")


@needs_cc
def test_cli_export_check(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["export", "examples/dc_motor_s2.toml".replace("examples", str(ROOT / "examples")),
                 "--lang", "c", "--out", str(out), "--check", "--check-samples", "300"]) == 0
    text = capsys.readouterr().out
    assert "flops per step" in text and re.search(r"check: 300 samples.*error x̂ 0", text)
    assert {p.name for p in out.iterdir()} >= {"dc_motor_s2_estimator.c", "dc_motor_s2_main.c",
                                               "Makefile", "README.md"}  # fmt: skip
    if shutil.which("make"):
        done = subprocess.run(["make", "-C", str(out)], capture_output=True, text=True,
                              check=False)  # fmt: skip
        assert done.returncode == 0, done.stderr
        assert math.isfinite(read_rows(out / "check_estimates.csv")[-1, -1])


def test_cli_export_json(tmp_path, capsys):
    import json

    assert main(["export", "ex1-luenberger", "--out", str(tmp_path), "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["name"] == "ex1_luenberger" and record["flops_per_step"] > 0


def test_cli_refuses_a_bad_name(tmp_path):
    assert main(["export", "ex2-s2", "--out", str(tmp_path), "--name", "a-b"]) != 0


@needs_cc
@pytest.mark.slow
def test_every_registered_kind_exports_and_matches(tmp_path):
    """Each registered kind's default design on the bench's mass-spring-damper (every kind
    applies there): exported, compiled in one run, equal to OnlineEstimator to 1e-12; the
    EKF steps at its own sample time (1 ms; the case's step is 0.1 ms)."""
    from tsfault.app.cases import CaseSetup
    from tsfault.bench.cases import resolve_case
    from tsfault.bench.study import design
    from tsfault.estimators import registry

    case = resolve_case("mass-spring-damper", t_final=0.3)
    sc = case.scenario_at(0.0)
    made = {}
    for kind in registry.kinds():
        est, status, reason, _ = design(kind, case, sc)
        assert est is not None, (kind, status, reason)
        setup = CaseSetup(plant=case.plant, scenario=sc, estimator=est,
                          controller=case.controller, xhat0=case.xhat0)  # fmt: skip
        name = "k_" + c_identifier(kind)
        export, plan = export_setup(setup, name=name, source=f"mass-spring-damper/{kind}")
        write_export(export, tmp_path / name)
        log = case_log(plan, 300)
        made[kind] = (export, plan, log, write_log(log, tmp_path / name / "log.csv",
                                                   plan.layout.m, plan.layout.p))  # fmt: skip
    folders = {e.name: tmp_path / e.name for e, *_ in made.values()}
    exe = build_many(CC, folders, tmp_path / "k")
    if CLANG is not None:  # warning-free under clang too (-Werror)
        build_many(CLANG, folders, tmp_path / "k-clang")
    for kind, (export, plan, log, path) in made.items():
        out, diverged = run_driver([str(exe), export.name], path, tmp_path / f"{kind}.csv")
        res = compare(out, plan, reference(plan, log), CC, diverged)
        print(f"{kind}: {res.text()}; {export.flops.arith} flops")
        assert res.n >= 2 and res.worst <= 1e-12, (kind, res)
