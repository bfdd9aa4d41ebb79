"""The proportional-integral (PI) observer with an exo-model of the fault (``kind = "pi"``).

The fault is a state: ``x̄ = [x; ξ]`` with ``f = H ξ`` and ``ξ' = S ξ`` (:func:`exo_model`:
``"constant"``, ``"polynomial"``, ``"sinusoid"``, ``"harmonic"``). Gains ``L_i`` (L, n + q, p)
come from the LMIs of :mod:`tsfault.design.pi_lmi` (``L_i = P⁻¹ W_i``). Two forms:

* ``form = "nonlinear"`` (the default; the plant is known): the predictor of Remark 4 on the
  plant's own ``f`` and ``h``, ``x̂' = f(x̂, u + μ̂) + Σ h_i L_i^x (y − h(x̂))``,
  ``ξ̂' = S ξ̂ + Σ h_i L_i^ξ (y − h(x̂))``;
* ``form = "ts"``: ``x̄̂' = Σ h_i [Ā_i x̄̂ + B̄_i u + L_i (y − Σ h_j C̄_j x̄̂)]`` (``+ [a_i; 0]``
  for an affine model, :mod:`tsfault.estimators.affine`).

Fault coordinates: ``"input"`` estimates ``f = μ`` itself (``Ā_i`` carries ``B_i H``);
``"acceleration"`` estimates ``φ = G μ``, the fault as it enters the ``m`` state rows ``R`` it
drives (``B_i = E G_i``, ``E = I[:, R]``; for the robot ``G = M(q)⁻¹`` and ``φ`` is an angular
acceleration), so that ``Ā_i`` carries the constant ``E H`` and the common-P design no longer
has to cover a fault input matrix that changes sign across rules. Then
``μ̂ = G⁻¹ H ξ̂`` with ``G`` the rows ``R`` of ``∂f/∂u`` at ``(x̂, u)`` (nonlinear form; for a
plant affine in ``u`` the predictor's fault term is then exactly ``E H ξ̂``) or
``Σ h_i G_i`` (T–S form). ``"auto"`` picks acceleration coordinates when the decomposition
exists and an entry of ``G_i`` changes sign between rules (:func:`sign_changes`).
See docs/methods/pi.md.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from tsfault.design.pi_model import (
    EXO_MODELS,
    augment,
    exo_disturbance,
    exo_model,
    fault_rows,
    pi_conditions,
    slowest_zero_rate,
)
from tsfault.errors import InvalidValueError, NotApplicableError, ShapeError
from tsfault.estimators.affine import emit_blended_constant
from tsfault.estimators.base import Design, Dims, Estimator, Names, Param
from tsfault.estimators.luenberger import check_premise_source, with_choice
from tsfault.model.codegen import CodeWriter
from tsfault.model.ts_model import TSModel

if TYPE_CHECKING:
    from tsfault.model.plant import NonlinearPlant
    from tsfault.model.tape import Tape

#: Default decay-rate cap of :meth:`PIObserver.default` (1/s), as the other LMI designs.
DEFAULT_ALPHA = 5.0


def default_rate(model: TSModel, alpha: float) -> float:
    """The pole-disk radius of a robust design without ``max_rate``: ``max(5 α, ρ)``, ``ρ`` the
    largest ``|λ(A_i)|`` (the plant's fastest local mode)."""
    rho = max(float(np.max(np.abs(np.linalg.eigvals(a)))) for a in model.A)
    return max(5.0 * alpha, rho)


def default_alpha(model: TSModel) -> float:
    """The cap of the default search: ``α = min(5, ½ · the decay rate of the slowest stable
    invariant zero of (A_i, B_i, C_i))`` (a common-P decay cannot beat a zero); model only."""
    zr = slowest_zero_rate(model.A, model.B, model.C)
    return DEFAULT_ALPHA if zr is None else min(DEFAULT_ALPHA, 0.5 * zr)


def default_options(model: TSModel, alpha: float | None = None, method: str = "robust") -> dict:
    """The default design's options at decay rate ``alpha`` (default :func:`default_alpha`):
    for the robust design every pole in ``|s| <= max(5 α, ρ)`` (:func:`default_rate`; at
    α = 0 and a plant without nonzero modes, the rate of the cap)."""
    cap = default_alpha(model)
    a = cap if alpha is None else float(alpha)
    if method != "robust":
        return {"method": method, "alpha": a}
    rate = default_rate(model, a)
    if rate <= a:
        rate = default_rate(model, max(a, cap))
    return {"method": "robust", "alpha": a, "max_rate": rate}


def sign_changes(G: np.ndarray, tol: float = 1e-9) -> bool:
    """True if some entry of the ``G_i`` (L, m, m) is positive in one rule and negative in
    another (the robot's ``M(q_i)⁻¹``: the off-diagonal ``−cos(q1 − q2)`` is −1, 0 and 1)."""
    scale = tol * max(1.0, float(np.max(np.abs(G))))
    return bool(np.any((G.max(axis=0) > scale) & (G.min(axis=0) < -scale)))


def resolve_coordinates(model: TSModel, coords: str):
    """``(coordinates, rows R, G_i (L, m, m) or None)`` for ``"input"``, ``"acceleration"`` or
    ``"auto"``; NotApplicableError if acceleration coordinates are asked for but impossible."""
    if coords not in ("auto", "input", "acceleration"):
        raise InvalidValueError(
            f"fault_coordinates = {coords!r}; expected 'auto', 'input' or 'acceleration'"
        )
    if coords == "input":
        return "input", (), None
    rows, G = fault_rows(model.B)
    if rows is None:
        if coords == "acceleration":
            raise NotApplicableError(f"fault_coordinates = 'acceleration': {G}")
        return "input", (), None
    if coords == "auto" and not sign_changes(G):
        return "input", (), None
    return "acceleration", rows, G


def augmented(model: TSModel, S, H, coords: str, rows):
    """``(Ā, C̄, E)`` of the model in the given fault coordinates."""
    if coords == "input":
        E = model.B
    else:
        E = np.eye(model.n_states)[:, list(rows)]
    Ab, Cb = augment(model.A, E, model.C, S, H)
    return Ab, Cb, E


def _exo(params) -> tuple[np.ndarray, np.ndarray]:
    m = params["m"]
    omega = params.get("omega")
    return exo_model(params.get("exo", "constant"), m, order=params.get("exo_order", 1),
                     omega=None if omega is None else float(omega))  # fmt: skip


PARAMETERS = MappingProxyType(
    {
        "exo": Param("choice", "constant", choices=EXO_MODELS, help="fault exo-model"),
        "exo_order": Param("number", 1, minimum=0, help="polynomial order (exo = polynomial)"),
        "omega": Param("number", positive=True, help="rad/s (exo = sinusoid or harmonic)"),
        "form": Param("choice", "nonlinear", choices=("nonlinear", "ts")),
        "fault_coordinates": Param(
            "choice",
            "auto",
            choices=("auto", "input", "acceleration"),
            help="estimate mu (input) or G mu, the fault in the rows it drives (acceleration)",
        ),
    }
)

DESIGN_OPTIONS = MappingProxyType(
    {
        "method": Param("choice", "robust", choices=("robust", "decay")),
        "alpha": Param("number", 1.0, minimum=0.0, help="decay rate, 1/s"),
        "margin": Param("number", 1e-3, positive=True),
        "cond_weight": Param("number", 1e-3, positive=True),
        "max_rate": Param(
            "number",
            positive=True,
            help="every pole in |s| <= max_rate, 1/s (robust: default max(5 alpha, max |eig A_i|))",
        ),
        "backoff": Param("number", 0, minimum=0, help="halvings of alpha after a refusal"),
    }
)


@dataclass(frozen=True)
class PIObserver(Estimator):
    """PI observer with gains ``L_i`` (L, n + q, p) on the augmented state ``[x̂; ξ̂]``.

    ``plant`` supplies ``f`` and ``h`` (form ``"nonlinear"``); ``model`` the weights ``h_i``
    and, for the T–S form and the design, ``A_i``, ``B_i``, ``C_i``.
    """

    plant: NonlinearPlant
    model: TSModel
    gains: np.ndarray
    exo: str = "constant"
    exo_order: int = 1
    omega: float | None = None
    form: str = "nonlinear"
    fault_coordinates: str = "auto"
    premise_source: str = "state"
    name: str = "pi"
    tunables = ("gains",)
    #: ``tsfault tune``: the exo-model, its ω and order, and the design's decay rate
    search_space = MappingProxyType({"exo": ("choice", EXO_MODELS),
        "exo_order": ("int", 1, 2, {"exo": ("polynomial",)}),
        "omega": ("log", 0.1, 100.0, {"exo": ("sinusoid", "harmonic")}),
        "design.alpha": ("log", 0.05, 20.0)})  # fmt: skip
    gains_rows_own = True  # (rules, n + dim ξ, outputs), checked in __post_init__
    kind = "pi"
    description = "PI observer with a fault exo-model (augmented state, LMI gains)"
    linear_reduction = True
    ts_form = "form"
    parameters = PARAMETERS
    design_options = DESIGN_OPTIONS
    if TYPE_CHECKING:  # set in __post_init__ (typed for mypy only: at run time no fields)
        S: np.ndarray = field(init=False, repr=False, compare=False)
        H: np.ndarray = field(init=False, repr=False, compare=False)
        A_bar: np.ndarray = field(init=False, repr=False, compare=False)
        C_bar: np.ndarray = field(init=False, repr=False, compare=False)
        G: np.ndarray | None = field(init=False, repr=False, compare=False)
        coords: str = field(init=False, repr=False, compare=False)
        rows: tuple[int, ...] = field(init=False, repr=False, compare=False)
        g_tape: Tape | None = field(init=False, repr=False, compare=False)

    # -- construction ------------------------------------------------------------------------
    def __post_init__(self) -> None:
        m = self.model
        check_premise_source(self.premise_source)
        if self.form not in ("nonlinear", "ts"):
            raise InvalidValueError(f"form = {self.form!r}; expected 'nonlinear' or 'ts'")
        if self.form == "nonlinear" and self.plant is None:
            raise InvalidValueError("form = 'nonlinear' needs the plant (its f and h)")
        S, H = _exo({"m": m.n_inputs, "exo": self.exo, "exo_order": self.exo_order,
                     "omega": self.omega})  # fmt: skip
        coords, rows, G = resolve_coordinates(m, self.fault_coordinates)
        Ab, Cb, E = augmented(m, S, H, coords, rows)
        reason = pi_conditions(m.A, E, m.C, S, H)
        if reason is not None:
            raise NotApplicableError(f"PI observer (exo = {self.exo!r}): {reason}")
        N, p, L = Ab.shape[1], m.n_outputs, m.n_rules
        g = np.asarray(self.gains, dtype=float)
        if g.ndim == 2 and g.shape == (N, p):
            g = np.repeat(g[None], L, axis=0)
        if g.shape != (L, N, p):
            raise ShapeError(
                f"PI observer gains L have shape {g.shape}; expected ({L}, {N}, {p}) = (rules, "
                f"n + dim ξ, outputs) or ({N}, {p})"
            )
        if not np.all(np.isfinite(g)):
            raise InvalidValueError("PI observer gains L have non-finite entries")
        g = np.ascontiguousarray(g)
        g.setflags(write=False)
        set_ = object.__setattr__
        set_(self, "gains", g)
        for k, v in (("S", S), ("H", H), ("A_bar", Ab), ("C_bar", Cb), ("G", G)):
            if v is not None:
                v = np.ascontiguousarray(v)
                v.setflags(write=False)
            set_(self, k, v)
        set_(self, "coords", coords)
        set_(self, "rows", rows)
        set_(self, "g_tape", self._g_tape() if coords != "input" and self.form != "ts" else None)

    def _g_tape(self):
        """Tape of ``G = (∂f/∂u)[R]`` (m × m, row-major) over ``[x, u]``."""
        from tsfault.model.tape import compile_tape

        plant = self.plant
        _fx, fu, _hx = plant.jacobian_exprs()
        exprs = [fu[r, a] for r in self.rows for a in range(plant.n_inputs)]
        return compile_tape(exprs, (*plant.states, *plant.inputs))

    @classmethod
    def applies_to(cls, plant, model, params=None) -> str | None:
        """The conditions with the constant exo-model (``λ = 0``); the configured exo-model is
        checked again when the observer is designed or built."""
        S, H = exo_model("constant", model.n_inputs)
        reason = pi_conditions(model.A, model.B, model.C, S, H)
        return None if reason is None else f"PI observer: {reason}"

    def applicability(self, plant) -> str | None:
        if self.form != "nonlinear":
            return None
        own = self.plant
        if (own.state_names, own.input_names, own.n_outputs) != (
            plant.state_names, plant.input_names, plant.n_outputs,
        ):  # fmt: skip
            return (
                f"the PI observer's model {own.name!r} has states {own.state_names}, inputs "
                f"{own.input_names}, {own.n_outputs} output(s); the plant {plant.name!r} has "
                f"{plant.state_names}, {plant.input_names}, {plant.n_outputs}"
            )
        return None

    @classmethod
    def design(cls, plant, model, params, options, *, label: str = "") -> Design:
        """LMI gains (:func:`~tsfault.design.pi_lmi.design_pi_gains`) for the exo-model and
        coordinates of ``params``; NotApplicableError if the conditions fail."""
        from tsfault.design.pi_lmi import design_pi_gains

        S, H = _exo({"m": model.n_inputs, **params})
        coords, rows, _G = resolve_coordinates(model, params.get("fault_coordinates", "auto"))
        Ab, Cb, E = augmented(model, S, H, coords, rows)
        reason = pi_conditions(model.A, E, model.C, S, H)
        if reason is not None:
            raise NotApplicableError(f"PI observer (exo = {params.get('exo')!r}): {reason}")
        opts = {k: v for k, v in dict(options).items() if v is not None}
        opts["backoff"] = int(opts.get("backoff", 0))
        if opts.get("method", "robust") == "robust" and "max_rate" not in opts:
            opts["max_rate"] = default_rate(model, float(opts.get("alpha", 1.0)))
        name = f"{label}: PI observer ({coords} coordinates)" if label else "PI observer"
        n = model.n_states
        Nx = exo_disturbance(params.get("exo", "constant"), model.n_inputs,
                             order=int(params.get("exo_order", 1)))  # fmt: skip
        Nb = np.vstack([np.zeros((n, Nx.shape[1])), Nx])
        Cf = np.hstack([np.zeros((H.shape[0], n)), H])
        res = design_pi_gains(Ab, Cb, n_plant=n, Nb=Nb, Cf=Cf, name=name, **opts)
        return Design(res.gains, {}, res)

    @classmethod
    def design_backoff(cls, plant, model, params, options, *, cap: float, label: str = "", **kw):
        """:func:`search_design` (robust, then decay) from ``cap``."""
        return search_design(cls, plant, model, params, options, cap, label)

    @classmethod
    def build(cls, plant, model, gains, *, name: str, premise_source: str, **params):
        if "exo_order" in params:
            order = float(params["exo_order"])
            if order != int(order):
                raise InvalidValueError(f"exo_order = {order:g}; expected an integer >= 0")
            params["exo_order"] = int(order)
        return cls(plant, model, gains, premise_source=premise_source, name=name, **params)

    @classmethod
    def default(cls, plant, model, scenario):
        """The documented default: constant exo-model, nonlinear form, ``fault_coordinates =
        "auto"``, premises measured, gains by :func:`search_design` from
        :func:`default_alpha`. Never looks at the fault."""
        reason = cls.applies_to(plant, model)
        if reason is not None:
            raise NotApplicableError(reason)
        params = {"exo": "constant", "form": "nonlinear", "fault_coordinates": "auto"}
        d = search_design(cls, plant, model, params, {}, default_alpha(model), "default")
        est = cls.build(plant, model, d.gains, name=cls.kind, premise_source="state", **params)
        object.__setattr__(est, "design_result", d.result)
        return with_choice(est, d)

    # -- reports -------------------------------------------------------------------------------
    def certificate(self, result=None) -> str:
        head = (
            f"PI observer: exo = {self.exo!r} (dim ξ = {self.S.shape[0]}), form = {self.form!r}, "
            f"{self.coords} coordinates"
        )
        if result is not None:
            return head + "\n" + result.message
        L = self.model.n_rules
        worst = max(
            float(np.max(np.linalg.eigvals(self.A_bar[i] - self.gains[i] @ self.C_bar[j]).real))
            for i in range(L)
            for j in range(L)
        )
        return head + (
            f"\ngiven gains: max Re eig(Ā_i - L_i C̄_j) = {worst:.4g} "
            f"({'all Hurwitz' if worst < 0 else 'NOT Hurwitz'}); no common-P certificate"
        )

    # -- states --------------------------------------------------------------------------------
    def state_names(self, plant) -> tuple[str, ...]:
        q = self.S.shape[0]
        return (*(f"estimate of {s}" for s in plant.state_names),
                *(f"exo-model state ξ_{k + 1}" for k in range(q)))  # fmt: skip

    def initial_state(self, plant, x0, xhat0) -> np.ndarray:
        """``[x̂(0); ξ̂(0) = 0]``."""
        xh = super().initial_state(plant, x0, xhat0)
        return np.concatenate([xh, np.zeros(self.S.shape[0])])

    def estimate(self, states: np.ndarray) -> np.ndarray:
        return states[:, : self.model.n_states]

    def fault(self, states: np.ndarray) -> np.ndarray:
        """``H ξ̂`` (n_t, m) from recorded states: ``μ̂`` in input coordinates, ``φ̂``
        otherwise."""
        return states[:, self.model.n_states :] @ self.H.T

    # -- code ----------------------------------------------------------------------------------
    def emit_estimate(self, w: CodeWriter, dims: Dims) -> None:
        w.line(f"for b in range({dims.n}):")
        w.line(f"    {w.at(Names.xe, 'b')} = {w.at(Names.xs, 'b')}")

    def emit_fault_estimate(self, w: CodeWriter, dims: Dims) -> None:
        """``μ̂ = H ξ̂`` (input coordinates) or ``μ̂ = G⁻¹ H ξ̂`` (acceleration coordinates,
        ``G`` from the plant's ``∂f/∂u`` at ``(x̂, u)`` or ``Σ h_i G_i``)."""
        n, m, at = dims.n, dims.m, w.at
        q = self.S.shape[0]
        H = w.param("pi_H", self.H)
        phi = Names.muhat if self.coords == "input" else w.work("pi_phi", m)
        w.comment(f"PI observer: fault estimate H ξ̂ ({self.coords} coordinates)")
        w.line(f"for a in range({m}):")
        w.line("    pi_acc = 0.0")
        w.line(f"    for k in range({q}):")
        w.line(f"        pi_acc += {at(H, 'a', 'k')} * {at(Names.xs, f'{n} + k')}")
        w.line(f"    {at(phi, 'a')} = pi_acc")
        if self.coords == "input":
            return
        G = w.work("pi_G", (m, m))
        if self.form == "ts":
            Gi = w.param("pi_Gi", self.G)
            w.line(f"for a in range({m}):")
            w.line(f"    for c in range({m}):")
            w.line("        pi_acc = 0.0")
            w.line(f"        for i in range({dims.L}):")
            w.line(f"            pi_acc += {at(Names.h, 'i')} * {at(Gi, 'i', 'a', 'c')}")
            w.line(f"        {at(G, 'a', 'c')} = pi_acc")
        else:
            xin = [at(Names.xs, b) for b in range(n)] + [at(Names.u, a) for a in range(m)]
            outs = [at(G, a, c) for a in range(m) for c in range(m)]
            # acceleration coordinates, plant form: __post_init__ set g_tape
            assert self.g_tape is not None
            w.tape(self.g_tape, "pig_", xin, outs)
        emit_solve(w, G, phi, Names.muhat, m)

    def emit_dynamics(self, w: CodeWriter, dims: Dims) -> None:
        if self.form == "ts":
            self._emit_ts(w, dims)
        else:
            self._emit_nonlinear(w, dims)

    def _emit_nonlinear(self, w: CodeWriter, dims: Dims) -> None:
        """``x̂' = f(x̂, u + μ̂) + Σ h_i L_i^x e``, ``ξ̂' = S ξ̂ + Σ h_i L_i^ξ e``,
        ``e = y − h(x̂)``."""
        n, m, p, at = dims.n, dims.m, dims.p, w.at
        q = self.S.shape[0]
        N = n + q
        Lg = w.param("pi_L", self.gains)
        S = w.param("pi_S", self.S)
        e = w.work("pi_e", p)
        drift = w.work("pi_d", N)
        xin = [at(Names.xs, b) for b in range(n)]
        w.comment("PI observer, nonlinear form: predictor on the plant's f and h")
        w.tape(self.plant.h_tape(), "pih_", xin, [at(e, j) for j in range(p)])
        w.line(f"for jj in range({p}):")
        w.line(f"    {at(e, 'jj')} = {at(Names.y, 'jj')} - {at(e, 'jj')}")
        vin = [f"{at(Names.u, a)} + {at(Names.muhat, a)}" for a in range(m)]
        w.tape(self.plant.f_tape(), "pif_", xin + vin, [at(drift, r) for r in range(n)])
        w.line(f"for k in range({q}):")
        w.line("    pi_acc = 0.0")
        w.line(f"    for c in range({q}):")
        w.line(f"        pi_acc += {at(S, 'k', 'c')} * {at(Names.xs, f'{n} + c')}")
        w.line(f"    {at(drift, f'{n} + k')} = pi_acc")
        w.line(f"for r in range({N}):")
        w.line(f"    pi_acc = {at(drift, 'r')}")
        w.line(f"    for i in range({dims.L}):")
        w.line(f"        if {at(Names.h, 'i')} != 0.0:")
        w.line(f"            for jj in range({p}):")
        w.line(f"                pi_acc += {at(Names.h, 'i')} * {at(Lg, 'i', 'r', 'jj')} * "
               f"{at(e, 'jj')}")  # fmt: skip
        w.line(f"    {at(Names.dxs, 'r')} = pi_acc")

    def _emit_ts(self, w: CodeWriter, dims: Dims) -> None:
        """``x̄̂' = Σ h_i [Ā_i x̄̂ + B̄_i u + L_i (y − Σ h_j C̄_j x̄̂)]``."""
        n, m, p, at, h = dims.n, dims.m, dims.p, w.at, Names.h
        N = n + self.S.shape[0]
        Ab = w.param("pi_Ab", self.A_bar)
        Bb = np.zeros((dims.L, N, m))
        Bb[:, :n] = self.model.B
        B = w.param("pi_Bb", Bb)
        C = w.param("pi_C", self.model.C)
        Lg = w.param("pi_L", self.gains)
        e = w.work("pi_e", p)
        xs = Names.xs
        w.comment("PI observer, T–S form")
        w.line(f"for jj in range({p}):")
        w.line("    pi_acc = 0.0")
        w.line(f"    for i in range({dims.L}):")
        w.line(f"        if {at(h, 'i')} != 0.0:")
        w.line(f"            for b in range({n}):")
        w.line(f"                pi_acc += {at(h, 'i')} * {at(C, 'i', 'jj', 'b')} * {at(xs, 'b')}")
        w.line(f"    {at(e, 'jj')} = {at(Names.y, 'jj')} - pi_acc")
        w.line(f"for r in range({N}):")
        w.line("    pi_acc = 0.0")
        w.line(f"    for i in range({dims.L}):")
        w.line(f"        if {at(h, 'i')} != 0.0:")
        w.line("            pi_ai = 0.0")
        w.line(f"            for b in range({N}):")
        w.line(f"                pi_ai += {at(Ab, 'i', 'r', 'b')} * {at(xs, 'b')}")
        w.line(f"            for a in range({m}):")
        w.line(f"                pi_ai += {at(B, 'i', 'r', 'a')} * {at(Names.u, 'a')}")
        w.line(f"            for jj in range({p}):")
        w.line(f"                pi_ai += {at(Lg, 'i', 'r', 'jj')} * {at(e, 'jj')}")
        w.line(f"            pi_acc += {at(h, 'i')} * pi_ai")
        w.line(f"    {at(Names.dxs, 'r')} = pi_acc")
        if self.model.is_affine:  # the x rows of the augmented model get a_i
            ab = np.zeros((dims.L, N))
            ab[:, :n] = self.model.affine
            emit_blended_constant(w, dims, "pi_a", ab, Names.dxs)


def search_design(cls, plant, model, params, options, cap: float, label: str) -> Design:
    """The PI design with the largest certified α <= ``cap``
    (:func:`~tsfault.design.backoff.largest_certified`): the robust design (poles also in
    ``|s| <= max(5 α, ρ)``, :func:`default_options`) first, the plain decay design if no α
    certifies a robust one (:func:`~tsfault.design.backoff.first_certified`). ``options``: the
    user's other design options (``method`` given: only that method). The Design's
    ``choice`` names the method in its ``detail``."""
    from tsfault.design.backoff import first_certified, largest_certified

    given = {k: v for k, v in dict(options).items() if v is not None and k != "backoff"}
    methods = [given.pop("method")] if "method" in given else ["robust", "decay"]

    def search(method):
        def at(a):
            o = {**default_options(model, a, method), **given, "alpha": a}
            return cls.design(plant, model, params, o, label=label)

        return lambda: largest_certified(at, cap, label=f"{label}: PI observer ({method})")

    d, choice, what = first_certified([(f"{m} design", search(m)) for m in methods], label=label)
    return dataclasses.replace(d, choice=dataclasses.replace(choice, detail=what))


def emit_solve(w: CodeWriter, G: str, rhs: str, out: str, m: int) -> None:
    """``out = G⁻¹ rhs`` for the work blocks ``G`` (m, m) and ``rhs`` (m,), by Gauss–Jordan
    elimination with partial pivoting (both are overwritten)."""
    at = w.at
    if m == 1:
        w.line(f"{at(out, 0)} = {at(rhs, 0)} / {at(G, 0, 0)}")
        return
    w.line(f"for pc in range({m}):")
    w.line("    pi_piv = pc")
    w.line(f"    pi_big = abs({at(G, 'pc', 'pc')})")
    w.line(f"    for pr in range(pc + 1, {m}):")
    w.line(f"        if abs({at(G, 'pr', 'pc')}) > pi_big:")
    w.line(f"            pi_big = abs({at(G, 'pr', 'pc')})")
    w.line("            pi_piv = pr")
    w.line("    if pi_piv != pc:")
    w.line(f"        for pk in range({m}):")
    w.line(f"            pi_t = {at(G, 'pc', 'pk')}")
    w.line(f"            {at(G, 'pc', 'pk')} = {at(G, 'pi_piv', 'pk')}")
    w.line(f"            {at(G, 'pi_piv', 'pk')} = pi_t")
    w.line(f"        pi_t = {at(rhs, 'pc')}")
    w.line(f"        {at(rhs, 'pc')} = {at(rhs, 'pi_piv')}")
    w.line(f"        {at(rhs, 'pi_piv')} = pi_t")
    w.line(f"    for pr in range({m}):")
    w.line("        if pr != pc:")
    w.line(f"            pi_f = {at(G, 'pr', 'pc')} / {at(G, 'pc', 'pc')}")
    w.line(f"            for pk in range({m}):")
    w.line(f"                {at(G, 'pr', 'pk')} -= pi_f * {at(G, 'pc', 'pk')}")
    w.line(f"            {at(rhs, 'pr')} -= pi_f * {at(rhs, 'pc')}")
    w.line(f"for pr in range({m}):")
    w.line(f"    {at(out, 'pr')} = {at(rhs, 'pr')} / {at(G, 'pr', 'pr')}")
