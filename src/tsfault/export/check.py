"""``--check``: compile an export, run its driver on the case's own log of ``t, u, y`` and
compare ``x̂`` and ``μ̂`` with :class:`~tsfault.sim.online.OnlineEstimator`, sample by sample.

The log is the closed loop of the case's scenario (its controller, fault and noise), written
with every digit (``repr``), so the C reads the numbers Python steps on. The error of a
channel is ``max_k |C_k − Python_k|`` relative to ``max_k |Python_k|`` (absolute for a channel
that is zero throughout); the report gives the worst channel of ``x̂`` and of ``μ̂`` and how
many values are the same bits.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tsfault.errors import InvalidValueError, ToolError
from tsfault.export.package import CFLAGS, Export
from tsfault.export.plan import Plan
from tsfault.files import atomic_write
from tsfault.sim.simulate import simulate


@dataclass(frozen=True)
class Log:
    t: np.ndarray
    u: np.ndarray
    y: np.ndarray


@dataclass(frozen=True)
class CheckResult:
    """The comparison of one export with Python on ``n`` samples."""

    n: int
    xhat_rel: float
    muhat_rel: float
    same_bits: float  # fraction of the compared values that are identical
    compiler: str
    diverged: bool = False  # both stopped at the same sample with a divergence

    @property
    def worst(self) -> float:
        return max(self.xhat_rel, self.muhat_rel)

    def text(self) -> str:
        end = "; both diverge at the next sample" if self.diverged else ""
        return (
            f"{self.n} samples, {self.compiler}: max relative error x̂ {self.xhat_rel:.3g}, "
            f"μ̂ {self.muhat_rel:.3g}; {100 * self.same_bits:.1f} % of the values the same "
            f"bits{end}"
        )


def compilers() -> list[str]:
    """The C compilers on PATH: ``$CC`` or ``cc``, then ``clang`` if it is another one."""
    found: list[str] = []
    for cc in (os.environ.get("CC") or "cc", "gcc", "clang"):
        path = shutil.which(cc)
        if path and os.path.realpath(path) not in {os.path.realpath(f) for f in found}:
            found.append(path)
    return found


def case_log(plan: Plan, n_max: int | None = None) -> Log:
    """The case's own closed loop, ``t, u, y`` (up to ``n_max`` samples; the samples before
    a divergence of the simulation)."""
    from dataclasses import replace

    s = plan.setup
    sc = replace(s.scenario, record_stride=1)
    every = plan.log_stride
    if n_max is not None and sc.n_steps // every + 1 > n_max:
        sc = replace(sc, t_final=(n_max - 1) * every * sc.dt)
    r = simulate(s.plant, sc, estimator=s.estimator, controller=s.controller, xhat0=s.xhat0)
    t, u, y = r.t[::every], r.u[::every], r.y[::every]
    ok = np.all(np.isfinite(np.column_stack([u, y])), axis=1)
    k = int(np.argmin(ok)) if not ok.all() else ok.size
    if k < 1:
        raise InvalidValueError("the case's closed loop gives no finite sample")
    return Log(t[:k], u[:k], y[:k])


def write_log(log: Log, path: Path, m: int, p: int) -> Path:
    head = ",".join(["t", *[f"u{i + 1}" for i in range(m)], *[f"y{i + 1}" for i in range(p)]])
    rows = np.column_stack([log.t, log.u, log.y])
    return atomic_write(path, [head + "\n", *(",".join(map(repr, r.tolist())) + "\n"
                                              for r in rows)])  # fmt: skip


def build(cc: str, sources: list[Path], exe: Path, flags: tuple[str, ...] = ()) -> Path:
    """Compile ``sources`` into ``exe`` with the Makefile's flags; ToolError with the
    compiler's message."""
    cmd = [cc, *CFLAGS, *flags, "-o", str(exe), *map(str, sources), "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise ToolError(f"{' '.join(cmd)} failed:\n{done.stderr.strip()}")
    return exe


#: The driver's exit status when the estimator diverged (its rows until then are written).
DIVERGED_EXIT = 3


def run_driver(cmd: list[str], log_path: Path, out_path: Path) -> tuple[np.ndarray, bool]:
    """The driver's rows and whether it stopped at a divergence."""
    done = subprocess.run([*cmd, str(log_path), str(out_path)], capture_output=True,
                          text=True, check=False)  # fmt: skip
    if done.returncode not in (0, DIVERGED_EXIT):
        raise ToolError(f"{' '.join(cmd)} exited with {done.returncode}: {done.stderr.strip()}")
    return read_rows(out_path), done.returncode == DIVERGED_EXIT


def read_rows(path: Path) -> np.ndarray:
    with open(path, encoding="utf-8") as fh:
        lines = fh.read().splitlines()[1:]
    return np.array([[float(v) for v in ln.split(",")] for ln in lines if ln], dtype=float)


def reference(plan: Plan, log: Log) -> tuple[np.ndarray, np.ndarray, bool]:
    """``x̂`` and ``μ̂`` of OnlineEstimator on the log, sample by sample, and whether it
    diverged (the rows are those before)."""
    online = plan.online()
    xs = plan.premise_x(log.y)
    n, m = plan.layout.n, plan.layout.m
    xh, mh = [], []
    diverged = False
    for k in range(log.t.shape[0]):
        try:
            a, b = online.step(log.u[k], log.y[k], x=None if xs is None else xs[k])
        except InvalidValueError as exc:
            if "diverged" not in str(exc):
                raise
            diverged = True
            break
        xh.append(a)
        mh.append(b)
    return np.reshape(xh, (-1, n)), np.reshape(mh, (-1, m)), diverged


def _rel(c: np.ndarray, py: np.ndarray) -> float:
    """Worst channel of ``max |c − py| / max |py|``; NaN where both are NaN counts as equal."""
    if c.size == 0:
        return 0.0
    both = np.isnan(c) & np.isnan(py)
    d = np.where(both, 0.0, np.abs(c - py))
    d = np.where(np.isnan(d), np.inf, d)
    scale = np.max(np.where(np.isnan(py), 0.0, np.abs(py)), axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    return float(np.max(np.max(d, axis=0) / scale))


def compare(out: np.ndarray, plan: Plan, ref, cc: str, c_diverged: bool) -> CheckResult:
    """Compare the driver's rows with the reference ``(x̂, μ̂, diverged)``."""
    n, m = plan.layout.n, plan.layout.m
    xh, mh, py_diverged = ref
    if c_diverged != py_diverged:
        who = "the C module" if c_diverged else "OnlineEstimator"
        raise ToolError(f"only {who} diverged (after {out.shape[0]} C and {xh.shape[0]} "
                        "Python samples)")  # fmt: skip
    if out.shape[0] == 0 and xh.shape[0] == 0:
        return CheckResult(0, 0.0, 0.0, 1.0, Path(cc).name, c_diverged)
    if out.shape != (xh.shape[0], 1 + n + m):
        raise ToolError(f"the driver wrote {out.shape} values; expected {(xh.shape[0], 1 + n + m)}")
    cx, cm = out[:, 1 : 1 + n], out[:, 1 + n :]
    same = np.sum((cx == xh) | (np.isnan(cx) & np.isnan(xh)))
    same += np.sum((cm == mh) | (np.isnan(cm) & np.isnan(mh)))
    return CheckResult(xh.shape[0], _rel(cx, xh), _rel(cm, mh),
                       float(same / (xh.size + mh.size)), Path(cc).name, c_diverged)  # fmt: skip


def check_export(export: Export, plan: Plan, folder: Path, *, cc: str | None = None,
                 n_max: int | None = None) -> CheckResult:  # fmt: skip
    """Compile ``export`` (written in ``folder``), run it on the case's log and compare."""
    cc = cc or next(iter(compilers()), None)
    if cc is None:
        raise ToolError("no C compiler (cc, gcc or clang) on PATH: --check needs one")
    folder = Path(folder)
    name = export.name
    exe = build(cc, [folder / f"{name}_main.c", folder / f"{name}_estimator.c"],
                folder / f"{name}_main")  # fmt: skip
    log = case_log(plan, n_max)
    log_path = write_log(log, folder / "check_log.csv", plan.layout.m, plan.layout.p)
    out, diverged = run_driver([str(exe)], log_path, folder / "check_estimates.csv")
    return compare(out, plan, reference(plan, log), cc, diverged)


def build_many(cc: str, folders: dict[str, Path], exe: Path, flags: tuple[str, ...] = ()) -> Path:
    """One program holding the drivers of several exports (name -> folder): ``exe NAME IN
    OUT`` runs that export's driver; one compiler run for them all (the symbols of each
    module carry its name)."""
    lines = ["#include <stdio.h>", "#include <string.h>"]
    for name, folder in folders.items():
        lines += [f"#define {name.upper()}_NO_MAIN",
                  f'#include "{folder / f"{name}_estimator.c"}"',
                  f'#include "{folder / f"{name}_main.c"}"']  # fmt: skip
    lines += [
        "int main(int argc, char **argv)",
        "{",
        "    FILE *in, *out;",
        "    int status = 2;",
        '    if (argc != 4) { fprintf(stderr, "usage: %s NAME IN OUT\\n", argv[0]); return 2; }',
        '    in = fopen(argv[2], "r");',
        '    out = fopen(argv[3], "w");',
        "    if (in == NULL || out == NULL) { perror(argv[2]); return 2; }",
    ]
    for name in folders:
        lines.append(f'    if (strcmp(argv[1], "{name}") == 0) status = {name}_run_csv(in, out);')
    lines += ["    fclose(in);", "    fclose(out);", "    return status;", "}", ""]
    src = atomic_write(exe.with_suffix(".c"), ["\n".join(lines)])
    return build(cc, [src], exe, flags)
