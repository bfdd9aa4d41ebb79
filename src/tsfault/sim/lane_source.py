"""The lane form of a generated right-hand side: the same operations on ``LANES`` runs at once.

:mod:`tsfault.sim.specialise` generates ``rhs(t, t_step, s, ds, rec, pf, pi, wk, sig)`` for one
run: scalar code on the flat vectors ``s``, ``ds``, ``rec``, ``pf``, ``wk`` and the signal
tables. :func:`lane_rhs` rewrites that function (as Python syntax, :mod:`ast`; the generated
code is the input, never anything a user wrote) into ``rhs(t, t_step, M, pi, sig)`` on one
lane buffer ``M``: every per-run vector is a block of rows of ``LANES`` runs in ``M``, so
``s[3]`` becomes ``M[(3 + ROW_S) * LANES + ln_]``, and the straight-line statements run inside
loops ``for ln_ in range(LANES)``, the innermost loops of the function, which LLVM can
vectorise across the runs (one buffer with literal offsets: it sees that no two blocks
overlap). A branch that depends on the run gets a lane loop of its own, so that the
arithmetic around it stays free of control flow.

Per run: ``s``, ``ds``, ``rec``, ``wk``, ``pf`` (plant parameters may differ between runs),
the held noise samples of ``W`` and ``V`` (copied into ``M`` once per evaluation) and the fault
parameters ``FP``. Shared by all runs: the time, ``pi``, the fault kinds and channels, the
tables' sample times (so the held-noise row and every loop bound are the same in every lane).

Each lane performs exactly the operations of the scalar function, in the same order: the
results are those of one run at a time, to the bit. A local value used in more than one lane
loop is kept in a row of ``M``. A function with anything else — a helper called with an array
view (e.g. the sliding-mode observer's ``rsmo_rhs``, recorded data, known signals), a loop
whose bound differs between runs — is refused (:class:`NotLaneable`), and its runs go one at a
time.
"""

from __future__ import annotations

import ast
import copy
from dataclasses import dataclass
from typing import TypeVar

_S = TypeVar("_S", bound=ast.stmt)

#: The loop variable of the lane loops (no generated name starts with it).
LANE = "ln_"
#: Arrays with one column per run (the signals among them: fields of the signal tuple).
PER_RUN = frozenset({"s", "ds", "rec", "wk", "pf", "W", "V", "FP"})


class NotLaneable(ValueError):
    """The right-hand side holds a construct the lane form does not take (the message says
    which); its runs go one at a time."""


@dataclass(frozen=True)
class LaneRhs:
    """The lane function's source, how many rows its shared locals take and the first row of
    every block of ``M`` (:func:`layout`)."""

    source: str
    n_extra: int
    rows: dict[str, int]


def _reads(node: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}


def _per_run(node: ast.AST, varying: set[str]) -> bool:
    """Whether ``node`` reads a per-run array element or a per-run local (``V.shape`` is
    shared)."""
    for n in ast.walk(node):
        if isinstance(n, ast.Subscript) and isinstance(n.value, ast.Name):
            if n.value.id in PER_RUN:
                return True
        elif isinstance(n, ast.Name) and n.id in varying and isinstance(n.ctx, ast.Load):
            return True
    return False


def _targets(st: ast.stmt) -> list[ast.expr]:
    if isinstance(st, ast.Assign):
        return list(st.targets)
    if isinstance(st, ast.AugAssign):
        return [st.target]
    return []


def _target_per_run(target: ast.expr, varying: set[str]) -> bool:
    if isinstance(target, ast.Name):
        return target.id in varying
    if isinstance(target, ast.Subscript) and isinstance(target.value, ast.Name):
        return target.value.id in PER_RUN
    raise NotLaneable(f"assignment to {ast.unparse(target)!r}")


def _varying_locals(body: list[ast.stmt]) -> set[str]:
    """Locals that differ between runs: assigned from a per-run value, or under a per-run
    condition (to a fixpoint)."""
    varying: set[str] = set()

    def visit(stmts: list[ast.stmt], under: bool) -> bool:
        changed = False
        for st in stmts:
            if isinstance(st, ast.Assign | ast.AugAssign):
                value_varies = under or _per_run(st.value, varying)
                if isinstance(st, ast.AugAssign):
                    value_varies = value_varies or _per_run(st.target, varying)
                for t in _targets(st):
                    if isinstance(t, ast.Name) and value_varies and t.id not in varying:
                        varying.add(t.id)
                        changed = True
            elif isinstance(st, ast.For):
                if _per_run(st.iter, varying):
                    raise NotLaneable(f"a loop bound differs between runs: {ast.unparse(st.iter)}")
                changed |= visit(st.body, under)
            elif isinstance(st, ast.If):
                inner = under or _per_run(st.test, varying)
                changed |= visit(st.body, inner) | visit(st.orelse, inner)
        return changed

    while visit(body, False):
        pass
    return varying


def _is_lane_statement(st: ast.stmt, varying: set[str]) -> bool:
    """A statement that runs per lane (inside a lane loop)."""
    if isinstance(st, ast.Assign | ast.AugAssign):
        return any(_target_per_run(t, varying) for t in _targets(st)) or _per_run(st.value, varying)
    if isinstance(st, ast.If):
        return _per_run(st.test, varying)
    if isinstance(st, ast.Expr):
        if _per_run(st.value, varying):
            raise NotLaneable(f"a call on per-run values: {ast.unparse(st)[:80]}")
        return False
    if isinstance(st, ast.For):
        return False
    raise NotLaneable(f"statement {type(st).__name__}: {ast.unparse(st)[:80]}")


def _segments(body: list[ast.stmt], varying: set[str], out: list) -> list:
    """Group ``body`` into shared statements, shared loops (recursed) and lists of lane
    statements (one lane loop each); ``out`` collects every lane segment (for liveness)."""
    result: list = []
    run: list[ast.stmt] = []
    for st in body:
        if isinstance(st, ast.If) and _is_lane_statement(st, varying):
            # a branch per lane in a loop of its own: the straight-line code around it stays
            # free of control flow, which LLVM vectorises
            if run:
                result.append(run)
                out.append(run)
            result.append([st])
            out.append([st])
            run = []
            continue
        if _is_lane_statement(st, varying):
            run.append(st)
            continue
        if run:
            result.append(run)
            out.append(run)
            run = []
        if isinstance(st, ast.For):
            result.append(("for", st, _segments(st.body, varying, out)))
        elif isinstance(st, ast.If):
            result.append(("if", st, _segments(st.body, varying, out),
                           _segments(st.orelse, varying, out)))  # fmt: skip
        else:
            result.append(st)
    if run:
        result.append(run)
        out.append(run)
    return result


class _Rewrite(ast.NodeTransformer):
    """Inside a lane loop: a per-run element ``x[i]`` becomes ``M[(i + X) * LANES + ln_]``, its
    lane's copy in the one lane buffer ``M`` (rows of ``LANES`` runs; ``X`` the array's first
    row, :class:`Rows`); a held noise sample ``V[iv, j]`` the row of ``V`` that the function
    copied in after computing ``iv``; ``FP[k, c]`` gains ``, ln_``; a shared local its row.
    One buffer with literal offsets lets LLVM see that no two of them overlap."""

    def __init__(self, rows: dict[str, int], held: dict[str, str], lanes: int) -> None:
        self.rows, self.held, self.lanes = rows, held, lanes

    def _element(self, row: ast.expr) -> ast.Subscript:
        index = ast.BinOp(ast.BinOp(row, ast.Mult(), ast.Constant(self.lanes)), ast.Add(),
                          ast.Name(LANE, ast.Load()))  # fmt: skip
        return ast.Subscript(ast.Name("M", ast.Load()), index, ast.Load())

    def _row(self, index: ast.expr, first: int) -> ast.expr:
        return ast.BinOp(index, ast.Add(), ast.Constant(first)) if first else index

    def visit_Subscript(self, node: ast.Subscript) -> ast.AST:
        if not (isinstance(node.value, ast.Name) and node.value.id in PER_RUN):
            return self.generic_visit(node)
        name = node.value.id
        index = self.visit(node.slice)
        if any(isinstance(n, ast.Slice) for n in ast.walk(index)):
            raise NotLaneable(f"an array view of per-run values: {ast.unparse(node)}")
        elts = list(index.elts) if isinstance(index, ast.Tuple) else [index]
        if name == "FP":
            node.slice = ast.Tuple(elts=[*elts, ast.Name(LANE, ast.Load())], ctx=ast.Load())
            return node
        if name in ("V", "W"):
            held = self.held.get(name)
            if len(elts) != 2 or not (isinstance(elts[0], ast.Name) and elts[0].id == held):
                raise NotLaneable(f"a noise sample other than the held one: {ast.unparse(node)}")
            elts = elts[1:]
        if len(elts) != 1:
            raise NotLaneable(f"a per-run array indexed in {len(elts)} axes: {ast.unparse(node)}")
        out = self._element(self._row(elts[0], self.rows[name]))
        out.ctx = node.ctx
        return out

    def visit_Name(self, node: ast.Name) -> ast.AST:
        if node.id in PER_RUN and isinstance(node.ctx, ast.Load):
            raise NotLaneable(f"the whole per-run array {node.id!r} is passed on")
        row = self.rows.get(f"local {node.id}")
        if row is None:
            return node
        out = self._element(ast.Constant(row))
        out.ctx = node.ctx
        return out


def _held(st: ast.stmt) -> tuple[str, str] | None:
    """``(table, name)`` for ``name = held_index(table.shape[0], ...)``, else None."""
    if not (isinstance(st, ast.Assign) and len(st.targets) == 1):
        return None
    call, target = st.value, st.targets[0]
    if not (isinstance(call, ast.Call) and isinstance(call.func, ast.Name)):
        return None
    if call.func.id != "held_index" or not isinstance(target, ast.Name):
        return None
    table = call.args[0]
    if isinstance(table, ast.Subscript) and isinstance(table.value, ast.Attribute):
        if isinstance(table.value.value, ast.Name) and table.value.value.id in ("V", "W"):
            return table.value.value.id, target.id
    return None


def _copy_held(table: str, held: str, first: int, lanes: int) -> ast.stmt:
    """The loop that copies the held row ``held`` of ``table`` into its rows of ``M``."""
    return ast.parse(
        f"for q_ in range({table}.shape[1]):\n"
        f"    for {LANE} in range({lanes}):\n"
        f"        M[(q_ + {first}) * {lanes} + {LANE}] = {table}[{held}, q_, {LANE}]"
    ).body[0]


def _emit(parts: list, rewrite: _Rewrite, lanes: int) -> list[ast.stmt]:
    out: list[ast.stmt] = []
    for part in parts:
        if isinstance(part, list):
            body: list[ast.stmt] = [rewrite.visit(_copy(st)) for st in part]
            loop = ast.For(
                target=ast.Name(LANE, ast.Store()),
                iter=ast.Call(ast.Name("range", ast.Load()), [ast.Constant(lanes)], []),
                body=body,
                orelse=[],
            )
            out.append(loop)
        elif isinstance(part, tuple) and part[0] == "for":
            st = _copy(part[1])
            st.body = _emit(part[2], rewrite, lanes) or [ast.Pass()]
            out.append(st)
        elif isinstance(part, tuple):
            st = _copy(part[1])
            st.body = _emit(part[2], rewrite, lanes) or [ast.Pass()]
            st.orelse = _emit(part[3], rewrite, lanes)
            out.append(st)
        else:
            out.append(part)
            held = _held(part)
            if held is not None:
                out.append(_copy_held(held[0], held[1], rewrite.rows[held[0]], lanes))
    return out


def _copy(st: _S) -> _S:
    """A fresh copy of ``st`` (the rewrite changes nodes in place)."""
    return copy.deepcopy(st)


@dataclass(frozen=True)
class Rows:
    """The sizes of the per-run blocks of ``M``: parameters, work (the scalar ``wk``),
    augmented state, its derivative, record, measurement and process noise samples."""

    pf: int
    wk: int
    s: int
    rec: int
    v: int
    w: int


def lane_rhs(source: str, *, lanes: int, rows: Rows) -> LaneRhs:
    """The lane form ``rhs(t, t_step, M, pi, sig)`` of the function ``rhs`` in a generated
    module's ``source``, on the lane buffer ``M`` (:func:`layout`). NotLaneable if it holds a
    construct the lane form does not take."""
    tree = ast.parse(source)
    fn = next(f for f in tree.body if isinstance(f, ast.FunctionDef) and f.name == "rhs")
    body = list(fn.body)
    varying = _varying_locals(body)
    segments: list[list[ast.stmt]] = []
    parts = _segments(body, varying, segments)
    used: dict[str, set[int]] = {}
    for k, seg in enumerate(segments):
        for st in seg:
            for name in _reads(st) & varying:
                used.setdefault(name, set()).add(k)
    shared = sorted(name for name, where in used.items() if len(where) > 1)
    first = layout(rows, len(shared))
    held = {}
    for node in ast.walk(fn):
        h = _held(node) if isinstance(node, ast.stmt) else None
        if h is not None:
            held[h[0]] = h[1]
    first.update({f"local {name}": first["extra"] + i for i, name in enumerate(shared)})
    fn.body = _emit(parts, _Rewrite(first, held, lanes), lanes)
    fn.args = ast.parse("lambda t, t_step, M, pi, sig: 0", mode="eval").body.args  # type: ignore[attr-defined]
    fn.decorator_list = [ast.parse('numba.njit(cache=True, error_model="numpy", '
                                   'inline="always")', mode="eval").body]  # fmt: skip
    return LaneRhs(ast.unparse(ast.fix_missing_locations(fn)), len(shared), first)


def layout(rows: Rows, n_extra: int) -> dict[str, int]:
    """The first row of each block of ``M``: ``pf``, ``wk`` (its ``n_extra`` shared locals at
    ``extra``), ``s`` (the stage state), ``ds``, ``rec``, ``V``, ``W``; ``size`` the rows."""
    out: dict[str, int] = {}
    at = 0
    blocks = (("pf", rows.pf), ("wk", rows.wk), ("extra", n_extra), ("s", rows.s),
              ("ds", rows.s), ("rec", rows.rec), ("V", rows.v), ("W", rows.w))  # fmt: skip
    for name, size in blocks:
        out[name] = at
        at += size
    out["size"] = at
    return out
