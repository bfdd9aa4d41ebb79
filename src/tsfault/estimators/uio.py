"""The T–S unknown-input observer (UIO) with fault reconstruction (the notes' section (d)).

``ζ' = Σ_i h_i [N_i ζ + L_i y]``, ``x̂ = ζ + H y``, ``N_i = T A_i − K_i C``,
``L_i = K_i (I − C H) + T A_i H``, ``H = R̄ (C R̄)^+``, ``T = I − H C``, ``R̄ = [B_1 … B_L]``
(:mod:`tsfault.design.uio_lmi`): the fault does not enter the error ``x − x̂``. The fault is
reconstructed from the output derivative ``ẏ_e`` of a derivative estimator (the filter (45)
by default, order 1): ``μ̂ = (C B(z))^+ (ẏ_e − C A(z) x̂) − u`` (``predictor = "ts"``); an
affine model adds ``Σ h_i T a_i`` to ``ζ'`` and ``− C a(z)`` to the residual
(:mod:`tsfault.estimators.affine`).

``predictor = "nonlinear"`` (where the plant allows it) replaces the T–S blend by the plant:
``ζ' = T f(x̂, u) − Σ_i h_i K_i (C x̂ − y)`` and ``μ̂ = (C G(x̂))^+ (ẏ_e − C f(x̂, u))`` with
``G = ∂f/∂u``; on the T–S model both forms are the same observer. It needs ``y = C x``, ``f``
affine in ``u`` and ``T G(x) = 0`` on the plant's region.

``x̂ = ζ + H y`` reads the measured ``y``: the loop computes ``y`` before ``emit_estimate``,
which writes the exact ``x̂`` (premises, controller, fault estimate and dynamics all see it),
and the recorded ``x̂`` is :meth:`UnknownInputObserver.estimate_from` of the recorded states
and outputs (docs/methods/uio.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from types import MappingProxyType
from typing import TYPE_CHECKING, cast

import numpy as np

from tsfault.design.uio_lmi import (
    RANK_TOL,
    UIODesign,
    check_uio_gains,
    design_uio_gains,
    observer_matrices,
    uio_structure,
)
from tsfault.errors import InvalidValueError, NotApplicableError, ShapeError, TsfaultError
from tsfault.estimators.affine import emit_blended_constant
from tsfault.estimators.base import Design, Dims, Estimator, Names, Param
from tsfault.estimators.derivative import (
    DERIVATIVE_PARAMS,
    FilteredDerivatives,
    derivative_fields,
)
from tsfault.estimators.luenberger import (
    DEFAULT_ALPHA,
    LMI_DESIGN_OPTIONS,
    PremiseSource,
    default_design,
    init_observer,
    with_choice,
)
from tsfault.model.codegen import CodeWriter
from tsfault.model.plant import NonlinearPlant
from tsfault.model.scaling import equilibrate, relative_rank
from tsfault.model.tape import compile_tape
from tsfault.model.ts_model import TSModel

if TYPE_CHECKING:
    from tsfault.design.uio_lmi import UIOStructure

PREDICTORS = ("ts", "nonlinear")

PARAMETERS = MappingProxyType(
    {
        "tau": Param("number", 0.005, positive=True, help="filter (45) time constant, s"),
        **DERIVATIVE_PARAMS,
        "predictor": Param(
            "choice", "ts", choices=PREDICTORS, help="'ts' (T–S blend) or 'nonlinear' (plant f)"
        ),
    }
)


def _cb_refusal(model: TSModel, C: np.ndarray) -> str | None:
    """``None`` if ``C B(z)`` has full column rank ``m`` at the rules and at sampled blends
    (the vertices, every pair's midpoint, 200 Dirichlet points), else the reason."""
    L, _n, m = model.B.shape
    CB = np.einsum("pn,inm->ipm", C, model.B)
    rng = np.random.default_rng(0)
    pts = [np.eye(L), *(0.5 * (np.eye(L)[i] + np.eye(L)[j])[None] for i in range(L)
                        for j in range(i + 1, L)), rng.dirichlet(np.ones(L), 200)]  # fmt: skip
    for h in np.concatenate(pts):
        M = np.tensordot(h, CB, axes=1)
        sv = np.linalg.svd(M, compute_uv=False)
        if M.shape[0] < m or relative_rank(equilibrate(M), RANK_TOL) < m:
            return (
                f"{model.name or 'T–S model'}: the fault reconstruction (C B(z))^+ (ẏ − C A(z) "
                f"x̂) needs C B(z) of full column rank m = {m}; at the weights h = "
                f"{np.round(h, 4).tolist()} its singular values are {np.round(sv, 6).tolist()}"
            )
    return None


@lru_cache(maxsize=16)
def _fu_tape(plant: NonlinearPlant):
    """``∂f/∂u`` (n, m) row-major, compiled over ``[x, u]``."""
    _fx, fu, _hx = plant.jacobian_exprs()
    return compile_tape(list(fu), [*plant.states, *plant.inputs])


def nonlinear_refusal(plant, model: TSModel, samples: int = 200) -> str | None:
    """``None`` if the nonlinear predictor applies to ``plant``, else the reason: ``y = C x``
    with the model's ``C``, ``f`` affine in ``u``, and on ``samples`` points of the plant's
    region ``T ∂f/∂u = 0`` and ``C ∂f/∂u`` of full column rank."""
    from tsfault.inverse.nonlinear import sample_region

    if not isinstance(plant, NonlinearPlant):
        return "predictor = 'nonlinear' needs the plant (a NonlinearPlant)"
    st = uio_structure(model)
    n, m = plant.n_states, plant.n_inputs
    _fx, fu, hx = plant.jacobian_exprs()
    states, inputs = set(plant.states), set(plant.inputs)
    hx_num = np.array(hx.tolist(), dtype=float) if not hx.free_symbols else None
    if hx_num is None or np.max(np.abs(plant.output(np.zeros(n)))) > 0:
        return f"plant {plant.name!r}: the UIO needs a linear output y = C x; h = {plant.h}"
    if hx_num.shape != st.C.shape or np.max(np.abs(hx_num - st.C)) > 1e-9 * float(
        np.max(np.abs(st.C))
    ):
        return (
            f"plant {plant.name!r}: its output matrix {hx_num.tolist()} is not the T–S "
            f"model's C = {st.C.tolist()}"
        )
    if fu.free_symbols & inputs:
        return f"plant {plant.name!r}: f is not affine in the input (∂f/∂u = {fu.tolist()})"
    if fu.free_symbols - states:
        return f"plant {plant.name!r}: ∂f/∂u has unexpected symbols {fu.free_symbols - states}"
    tape = _fu_tape(plant)
    for x in sample_region(plant, samples, 0):
        G = tape(np.concatenate([x, np.zeros(m)])).reshape(n, m)
        scale = float(np.max(np.abs(G)))
        where = np.array2string(x, precision=4)
        if not np.all(np.isfinite(G)):
            return f"plant {plant.name!r}: ∂f/∂u is not finite at x = {where}"
        if np.max(np.abs(st.T @ G)) > 1e-8 * scale:
            return (
                f"plant {plant.name!r}: the fault direction ∂f/∂u = {G.ravel().tolist()} at x = "
                f"{where} leaves the T–S fault directions R̄ (‖T ∂f/∂u‖ = "
                f"{np.max(np.abs(st.T @ G)):.3g}): the nonlinear predictor would not decouple it"
            )
        if relative_rank(equilibrate(st.C @ G), RANK_TOL) < m:
            return f"plant {plant.name!r}: C ∂f/∂u is rank deficient at x = {where}"
    return None


def _emit_least_squares(w: CodeWriter, M: str, r: str, m: int, p: int) -> None:
    """``muhat = (Mᵀ M)^-1 Mᵀ r`` for work blocks ``M`` (p, m), ``r`` (p,), unrolled Cholesky."""
    at, mh = w.at, Names.muhat
    G, b, Lc = w.work("uio_G", (m, m)), w.work("uio_b", m), w.work("uio_Lc", (m, m))
    for i in range(m):
        w.line(f"{at(b, i)} = " + " + ".join(f"{at(M, j, i)} * {at(r, j)}" for j in range(p)))
        for k in range(i + 1):
            w.line(f"{at(G, i, k)} = " + " + ".join(f"{at(M, j, i)} * {at(M, j, k)}"
                                                    for j in range(p)))  # fmt: skip
    if m == 1:
        w.line(f"{at(mh, 0)} = {at(b, 0)} / {at(G, 0, 0)}")
        return
    for i in range(m):  # G = Lc Lcᵀ
        for k in range(i + 1):
            acc = " - ".join([at(G, i, k), *(f"{at(Lc, i, q)} * {at(Lc, k, q)}" for q in range(k))])
            if i == k:
                w.line(f"uio_s = {acc}")
                w.line(f"{at(Lc, i, i)} = math.sqrt(uio_s) if uio_s > 0.0 else math.nan")
            else:
                w.line(f"{at(Lc, i, k)} = ({acc}) / {at(Lc, k, k)}")
    for i in range(m):  # forward: Lc z = b (z in muhat)
        acc = " - ".join([at(b, i), *(f"{at(Lc, i, q)} * {at(mh, q)}" for q in range(i))])
        w.line(f"{at(mh, i)} = ({acc}) / {at(Lc, i, i)}")
    for i in reversed(range(m)):  # backward: Lcᵀ μ̂ = z
        acc = " - ".join([at(mh, i), *(f"{at(Lc, q, i)} * {at(mh, q)}" for q in range(i + 1, m))])
        w.line(f"{at(mh, i)} = ({acc}) / {at(Lc, i, i)}")


@dataclass(frozen=True)
class UnknownInputObserver(FilteredDerivatives, Estimator):
    """T–S UIO with fault reconstruction; gains ``K_i`` (L, n, p).

    States: ``ζ`` (n); ``x̂ = ζ + H y``. ``plant`` is needed for ``predictor = "nonlinear"``.
    """

    model: TSModel
    gains: np.ndarray
    tau: float = 0.005
    predictor: str = "ts"
    plant: NonlinearPlant | None = None
    premise_source: PremiseSource = "state"
    name: str = "uio"
    derivative_kind: str = "filter"
    derivative_params: tuple[tuple[str, float], ...] = ()
    tunables = ("gains", "tau")
    #: ``tsfault tune``: (kind, low, high) per TOML key (``design.*``: [estimator.design])
    search_space = MappingProxyType({"tau": ("log", 5e-4, 5e-2), "derivative": ("derivative",),
                                     "design.alpha": ("log", 0.05, 20.0)})  # fmt: skip
    kind = "uio"
    description = "unknown-input observer (T–S) + fault reconstruction from y'"
    linear_reduction = True
    ts_form = "predictor"
    parameters = PARAMETERS
    design_options = LMI_DESIGN_OPTIONS
    if TYPE_CHECKING:  # set in __post_init__ (typed for mypy only: at run time no field)
        _st: UIOStructure = field(init=False, repr=False, compare=False)

    # -- construction ----------------------------------------------------------------------
    @classmethod
    def applies_to(cls, plant, model, params=None) -> str | None:
        try:
            st = uio_structure(model)
        except TsfaultError as exc:
            return str(exc)
        return _cb_refusal(model, st.C)

    @classmethod
    def design(cls, plant, model, params, options, *, label: str = "") -> Design:
        res = design_uio_gains(model, **dict(options), name=f"{label}: UIO T A_i - K_i C")
        return Design(res.gains, {}, res)

    @classmethod
    def build(cls, plant, model, gains, *, name: str, premise_source: str, **params):
        derivative_fields(params)
        source = cast(PremiseSource, premise_source)  # a str; the class checks it
        return cls(model, gains, plant=plant, premise_source=source, name=name, **params)

    @classmethod
    def default(cls, plant, model, scenario):
        """Gains by the LMI at the largest certified decay ``<= α_0`` (the back-off search)
        with ``α_0 = min(5, ½ |Re z|)`` of the slowest invariant zero ``z`` (model only);
        τ = 5 ms, the
        filter (45), premises measured; the nonlinear predictor where it applies
        (:func:`nonlinear_refusal`), else the T–S one."""
        reason = cls.applies_to(plant, model)
        if reason is not None:
            raise NotApplicableError(reason)
        slow = uio_structure(model).slowest_zero
        alpha = min(DEFAULT_ALPHA, 0.5 * -slow) if np.isfinite(slow) else DEFAULT_ALPHA
        d = default_design(lambda o: cls.design(plant, model, {}, o, label="default"), alpha)
        pred = "nonlinear" if nonlinear_refusal(plant, model) is None else "ts"
        est = cls.build(plant, model, d.gains, name=cls.kind, premise_source="state",
                        tau=0.005, predictor=pred)  # fmt: skip
        return with_choice(est, d)

    def __post_init__(self) -> None:
        init_observer(self, with_tau=True)
        self.check_derivative()
        if self.predictor not in PREDICTORS:
            raise InvalidValueError(f"predictor = {self.predictor!r}; expected one of {PREDICTORS}")
        st = uio_structure(self.model)  # NotApplicableError with the reason
        reason = _cb_refusal(self.model, st.C)
        if reason is None and self.predictor == "nonlinear":
            reason = nonlinear_refusal(self.plant, self.model)
        if reason is not None:
            raise NotApplicableError(reason)
        object.__setattr__(self, "_st", st)

    @property
    def structure(self):
        """The :class:`~tsfault.design.uio_lmi.UIOStructure` (``H``, ``T``, zeros …)."""
        return self._st

    @property
    def order(self) -> int:
        return 1

    def applicability(self, plant) -> str | None:
        own = self.plant
        if self.predictor != "nonlinear" or own is None:
            return None
        if (own.state_names, own.input_names, own.n_outputs) != (
            plant.state_names, plant.input_names, plant.n_outputs,
        ):  # fmt: skip
            return (
                f"the UIO's nonlinear predictor uses the plant {own.name!r} (states "
                f"{own.state_names}, inputs {own.input_names}); the plant {plant.name!r} has "
                f"{plant.state_names}, {plant.input_names}"
            )
        return None

    def certificate(self, result=None) -> str:
        if isinstance(result, UIODesign):
            return result.summary()
        return "given gains:\n" + check_uio_gains(self._st, self.gains).summary()

    # -- states --------------------------------------------------------------------------------
    def state_names(self, plant) -> tuple[str, ...]:
        return tuple(f"UIO state ζ of {s} (x̂ = ζ + H y)" for s in plant.state_names)

    def initial_state(self, plant, x0, xhat0) -> np.ndarray:
        """``ζ(0) = x̂(0) − H y(0)`` with ``y(0) = h(x0)`` (so that ``x̂(0)`` is the given
        initial estimate when ``y(0)`` is noise-free)."""
        xhat0 = super().initial_state(plant, x0, xhat0)
        return xhat0 - self._st.H @ plant.output(np.asarray(x0, float))

    def estimate(self, states: np.ndarray) -> np.ndarray:
        """Refused: ``x̂ = ζ + H y`` needs the measured outputs (:meth:`estimate_from`)."""
        raise InvalidValueError(
            "the UIO estimate x̂ = ζ + H y needs the measured outputs y: call "
            "estimate_from(states, y)"
        )

    def estimate_from(self, states: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``x̂ = ζ + H y`` (n_t, n) from recorded states (n_t, n) and outputs (n_t, p)."""
        states, y = np.asarray(states, float), np.asarray(y, float)
        n, p = self.model.n_states, self._st.H.shape[1]
        if states.ndim != 2 or states.shape[1] != n or y.shape != (states.shape[0], p):
            raise ShapeError(
                f"UIO estimate_from: states have shape {states.shape}, outputs {y.shape}; "
                f"expected (n_t, {n}) and (n_t, {p}) with the same n_t"
            )
        return states + y @ self._st.H.T

    # -- code ----------------------------------------------------------------------------------
    def emit_estimate(self, w: CodeWriter, dims: Dims) -> None:
        """``xe = ζ + H y`` (the loop has computed ``y``)."""
        H, at = w.param("uio_H", self._st.H), w.at
        w.comment("UIO: x̂ = ζ + H y")
        for r in range(dims.n):
            terms = [at(Names.xs, r), *(f"{at(H, r, j)} * {at(Names.y, j)}" for j in range(dims.p))]
            w.line(f"{at(Names.xe, r)} = {' + '.join(terms)}")

    def emit_fault_estimate(self, w: CodeWriter, dims: Dims) -> None:
        n, m, p, L = dims.n, dims.m, dims.p, dims.L
        at, h = w.at, Names.h
        w.comment("UIO: the fault from y'_e and x̂")
        M, res = w.work("uio_M", (p, m)), w.work("uio_r", p)
        if self.predictor == "ts":
            CA = w.param("uio_CA", np.einsum("pn,ink->ipk", self._st.C, self.model.A))
            CB = w.param("uio_CB", np.einsum("pn,inm->ipm", self._st.C, self.model.B))
            w.line(f"for jj in range({p}):")
            w.line(f"    {at(res, 'jj')} = {at(Names.d, 1, 'jj')}")
            w.line(f"    for a in range({m}):")
            w.line(f"        {at(M, 'jj', 'a')} = 0.0")
            w.line(f"for i in range({L}):")
            w.line(f"    if {at(h, 'i')} != 0.0:")
            w.line(f"        for jj in range({p}):")
            w.line("            acc = 0.0")
            w.line(f"            for b in range({n}):")
            w.line(f"                acc += {at(CA, 'i', 'jj', 'b')} * {at(Names.xe, 'b')}")
            w.line(f"            {at(res, 'jj')} -= {at(h, 'i')} * acc")
            w.line(f"            for a in range({m}):")
            w.line(f"                {at(M, 'jj', 'a')} += {at(h, 'i')} * {at(CB, 'i', 'jj', 'a')}")
            if self.model.is_affine:  # y' = C (A x + B v + a): the residual loses C a(z)
                affine = cast(np.ndarray, self.model.affine)  # TSModel.__post_init__ sets it
                Ca = np.einsum("pn,in->ip", self._st.C, affine)
                emit_blended_constant(w, dims, "uio_Ca", Ca, res, subtract=True)
            _emit_least_squares(w, M, res, m, p)
            for a in range(m):
                w.line(f"{at(Names.muhat, a)} -= {at(Names.u, a)}")
            return
        fx, G = w.work("uio_fx", n), w.work("uio_Gx", (n, m))
        C = w.param("uio_C", self._st.C)
        xin = [at(Names.xe, b) for b in range(n)] + [at(Names.u, a) for a in range(m)]
        # predictor "nonlinear": __post_init__ refused it without a NonlinearPlant
        assert self.plant is not None
        w.tape(self.plant.f_tape(), "uf_", xin, [at(fx, r) for r in range(n)])
        w.tape(_fu_tape(self.plant), "ufu_", xin, [at(G, r, a) for r in range(n) for a in range(m)])
        w.line(f"for jj in range({p}):")
        w.line(f"    acc = {at(Names.d, 1, 'jj')}")
        w.line(f"    for b in range({n}):")
        w.line(f"        acc -= {at(C, 'jj', 'b')} * {at(fx, 'b')}")
        w.line(f"    {at(res, 'jj')} = acc")
        w.line(f"    for a in range({m}):")
        w.line("        acc = 0.0")
        w.line(f"        for b in range({n}):")
        w.line(f"            acc += {at(C, 'jj', 'b')} * {at(G, 'b', 'a')}")
        w.line(f"        {at(M, 'jj', 'a')} = acc")
        _emit_least_squares(w, M, res, m, p)

    def emit_dynamics(self, w: CodeWriter, dims: Dims) -> None:
        n, p, L = dims.n, dims.p, dims.L
        at, h, xs, dxs, y = w.at, Names.h, Names.xs, Names.dxs, Names.y
        if self.predictor == "ts":
            Nm, Lm = observer_matrices(self._st, self.gains)
            N, Lg = w.param("uio_N", Nm), w.param("uio_L", Lm)
            w.comment("UIO zeta' = sum_i h_i (N_i zeta + L_i y)")
            w.line(f"for r in range({n}):")
            w.line("    acc = 0.0")
            w.line(f"    for i in range({L}):")
            w.line(f"        if {at(h, 'i')} != 0.0:")
            w.line("            ai = 0.0")
            w.line(f"            for b in range({n}):")
            w.line(f"                ai += {at(N, 'i', 'r', 'b')} * {at(xs, 'b')}")
            w.line(f"            for jj in range({p}):")
            w.line(f"                ai += {at(Lg, 'i', 'r', 'jj')} * {at(y, 'jj')}")
            w.line(f"            acc += {at(h, 'i')} * ai")
            w.line(f"    {at(dxs, 'r')} = acc")
            if self.model.is_affine:  # zeta' gains T a(z); it cancels in the error
                affine = cast(np.ndarray, self.model.affine)  # TSModel.__post_init__ sets it
                Ta = np.einsum("nk,ik->in", self._st.T, affine)
                emit_blended_constant(w, dims, "uio_Ta", Ta, dxs)
            return
        T, K = w.param("uio_T", self._st.T), w.param("uio_K", self.gains)
        innov = w.work("uio_innov", p)
        w.comment("UIO, nonlinear predictor: zeta' = T f(x̂, u) - sum_i h_i K_i (C x̂ - y)")
        w.line(f"for jj in range({p}):")
        w.line(f"    acc = -{at(y, 'jj')}")
        w.line(f"    for b in range({n}):")
        w.line(f"        acc += {at('uio_C', 'jj', 'b')} * {at(Names.xe, 'b')}")
        w.line(f"    {at(innov, 'jj')} = acc")
        w.line(f"for r in range({n}):")
        w.line("    acc = 0.0")
        w.line(f"    for b in range({n}):")
        w.line(f"        acc += {at(T, 'r', 'b')} * {at('uio_fx', 'b')}")
        w.line(f"    for i in range({L}):")
        w.line(f"        if {at(h, 'i')} != 0.0:")
        w.line(f"            for jj in range({p}):")
        w.line(f"                acc -= {at(h, 'i')} * {at(K, 'i', 'r', 'jj')} * {at(innov, 'jj')}")
        w.line(f"    {at(dxs, 'r')} = acc")
