"""Strategy 1: the T–S robust sliding-mode observer with the nonlinear inverse (paper §3).

Local observers, one per rule, on the local states ``x_i = h_i x`` (12):

``x̂_i' = A_i x̂_i + h_i B_i u − K_i (ŷ_i − y_i) + h_i B_i ν_i``, ``ŷ_i = C_i x̂_i``,
``y_i = h_i y`` (20)–(21); sliding surface ``s_i = F_i (C_i x̂_i − y_i)`` (23); switching law

``ν_i = −(s_iᵀ M_i h_i B_i)ᵀ / ‖s_iᵀ M_i h_i B_i‖ · (ρ_i ‖s_i‖ ‖M_i h_i B_i‖ + Δ_i)``,
``Δ_i = η (1/2)^β ‖s_i‖^{2β}``, ``M_i = F_i C_i`` (24), ``ν_i = 0`` where the denominator is 0;

``x̂ = Σ_i x̂_i`` (34), and the fault ``μ̂ = g_k^{-1}(x̂, y, y_e', …, y_e^{(k)}) − u`` (46)
with the derivative filter (45) and the inverse (37)–(40) of the plant.

Two named deviations a working variant may use: ``boundary_layer`` (default 0: the law as
published) replaces ``g/‖g‖`` by ``g/max(‖g‖, boundary_layer)``; ``combination="blended"``
(default ``"local"``: (20) and (34) as published) runs one observer
``x̂' = Σ h_i [A_i x̂ + B_i u − K_i (C_i x̂ − y) + B_i ν_i]`` with ``s_i = F_i (C_i x̂ − y)``
instead of the local observers, whose states ``h_i x`` do not obey (14) when ``h_i`` varies
(Lemma 1 only shows that their *sum* obeys (9)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Literal, cast

import numba
import numpy as np

from tsfault.errors import InvalidValueError, NotApplicableError, ShapeError, TsfaultError
from tsfault.estimators.affine import emit_blended_constant, emit_local_constant
from tsfault.estimators.base import (
    INVERSE_OUTPUTS,
    INVERSE_OUTPUTS_KEY,
    Design,
    Dims,
    Estimator,
    Names,
    Param,
    inverse_output_indices,
)
from tsfault.estimators.derivative import (
    DERIVATIVE_PARAMS,
    FilteredDerivatives,
    derivative_fields,
)
from tsfault.estimators.luenberger import (
    PremiseSource,
    default_design,
    init_observer,
    positive,
    with_choice,
)
from tsfault.estimators.reconstruction import NonlinearReconstruction
from tsfault.inverse.memo import inverse_of
from tsfault.inverse.nonlinear import NonlinearInverse, rank_CB
from tsfault.model.codegen import CodeWriter
from tsfault.model.plant import NonlinearPlant
from tsfault.model.premise_code import premise_tape
from tsfault.model.ts_model import TSModel


@numba.njit(cache=True, error_model="numpy")
def rsmo_rhs(
    h, y, u, xh, dxh, A, B, C, K, F, rho, eta, beta, layer, blended, ey, sv, gv, nuv
):  # pragma: no cover
    """Sliding-mode observers (20)-(24) with the switching law (24) (compiled helper).

    Local form (``blended = False``, the paper's (20)–(24)), on ``xh = [x̂_1 | … | x̂_L]``:
    ``x̂_i' = A_i x̂_i + h_i B_i u − K_i (C_i x̂_i − h_i y) + h_i B_i ν_i`` with
    ``s_i = F_i (C_i x̂_i − h_i y)``, ``M_i h_i B_i = F_i C_i h_i B_i``.
    Blended form (``blended = True``, one estimate ``x̂``):
    ``x̂' = Σ h_i [A_i x̂ + B_i u − K_i (C_i x̂ − y) + B_i ν_i]`` with ``s_i = F_i (C_i x̂ − y)``
    and ``M_i B_i`` in (24). ``‖·‖`` of a matrix is the Frobenius norm (the spectral norm for the
    paper's vector case); ``layer > 0`` replaces ``g/‖g‖`` by ``g/max(‖g‖, layer)``.
    """
    L = A.shape[0]
    n = A.shape[1]
    m = B.shape[2]
    p = C.shape[1]
    q = F.shape[1]
    if blended:
        for r in range(n):
            dxh[r] = 0.0
    for i in range(L):
        hi = h[i]
        if blended and hi == 0.0:
            continue
        o = 0 if blended else i * n
        w = 1.0 if blended else hi
        for jj in range(p):
            acc = 0.0
            for b in range(n):
                acc += C[i, jj, b] * xh[o + b]
            ey[jj] = acc - w * y[jj]
        s_norm2 = 0.0
        for k in range(q):
            acc = 0.0
            for jj in range(p):
                acc += F[i, k, jj] * ey[jj]
            sv[k] = acc
            s_norm2 += acc * acc
        s_norm = math.sqrt(s_norm2)
        # g = s^T M_i (h_i) B_i (m,), with M_i (h_i) B_i = F_i C_i (h_i) B_i (q, m)
        mhb_norm2 = 0.0
        for a in range(m):
            gv[a] = 0.0
        for k in range(q):
            for a in range(m):
                mhb = 0.0
                for jj in range(p):
                    cb = 0.0
                    for b in range(n):
                        cb += C[i, jj, b] * B[i, b, a]
                    mhb += F[i, k, jj] * cb
                mhb *= w
                mhb_norm2 += mhb * mhb
                gv[a] += sv[k] * mhb
        g_norm2 = 0.0
        for a in range(m):
            g_norm2 += gv[a] * gv[a]
        g_norm = math.sqrt(g_norm2)
        den = g_norm if g_norm > layer else layer
        if g_norm == 0.0 or den == 0.0:
            for a in range(m):
                nuv[a] = 0.0
        else:
            gain = rho[i] * s_norm * math.sqrt(mhb_norm2)
            if eta > 0.0:
                gain += eta * 0.5**beta * s_norm ** (2.0 * beta)
            for a in range(m):
                nuv[a] = -gv[a] / den * gain
        for r in range(n):
            acc = 0.0
            for b in range(n):
                acc += A[i, r, b] * xh[o + b]
            for a in range(m):
                acc += w * B[i, r, a] * (u[a] + nuv[a])
            for jj in range(p):
                acc -= K[i, r, jj] * ey[jj]
            if blended:
                dxh[r] += hi * acc
            else:
                dxh[o + r] = acc


#: The decay rate α the default design of ``s1`` asks of ``A_i − K_i C_j`` (see
#: :meth:`SlidingModeObserver.default`).
DEFAULT_ALPHA = 0.0


def sliding_matrices(model: TSModel, rho, rate: float) -> np.ndarray:
    """``F_i = c_i (C_i B_i)^+`` (L, m, p) with ``c_i² ρ_i √m = rate``: the sliding rate.

    With ``β = 0.5`` every term of the law (24) is proportional to ``‖s_i‖``, so for
    ``M_i B_i = c_i I`` the law is the linear injection ``ν = −(ρ_i c_i √m) s_i`` (plus the
    small ``η 2^-β`` term) and the sliding variable obeys ``s_i' = −ρ_i c_i² √m s_i + …``: the
    scale of ``F_i``, which neither ``A_i^M`` (28) nor the sign of (24) depends on, sets the
    rate at which ``x̂`` rejects the fault, and a constant fault leaves a bias
    ``∝ 1 / (ρ_i ‖M_i B_i‖²)``. ``ρ_i = 0`` (no switching) leaves ``(C_i B_i)^+``."""
    L, m = model.n_rules, model.n_inputs
    rho = np.broadcast_to(np.asarray(rho, float).reshape(-1), (L,))
    out = []
    for i in range(L):
        F = np.linalg.pinv(model.C[i] @ model.B[i])
        c = math.sqrt(rate / (rho[i] * math.sqrt(m))) if rho[i] > 0 else 1.0
        out.append(c * F)
    return np.stack(out)


#: The working variant of strategy 1, the default in Python and in TOML: β = 0.5 (the proof's
#: reaching time needs 0 < β < 1) and one blended observer (docs/paper-notes.md).
WORKING_SETTING: MappingProxyType[str, Any] = MappingProxyType(
    {"beta": 0.5, "combination": "blended"}
)
#: The setting as published: β = 10 and the local observers (20) summed by (34). On Example 1
#: it overflows at the first RK4 step; use :meth:`SlidingModeObserver.published`.
PUBLISHED_SETTING: MappingProxyType[str, Any] = MappingProxyType(
    {"beta": 10.0, "combination": "local"}
)


@dataclass(frozen=True)
class SlidingModeObserver(FilteredDerivatives, Estimator):
    """Strategy 1: RSMO (20)–(24), (34) with the nonlinear inverse (46).

    ``gains`` K_i (L, n, p); ``sliding`` F_i (L, q, p) (a scalar or a (L,) vector is taken as
    q = p = 1); ``rho`` (L,) or a scalar; ``eta`` in (0, 1) and ``beta`` > 0 as in (24).
    Refuses a plant with rank(CB) < m (Assumption 1 and the paper's remark on Example 2).

    The defaults are the working variant (:data:`WORKING_SETTING`: β = 0.5, one blended
    observer), the same as a TOML ``[estimator] kind = "s1"``; the published setting (β = 10,
    local observers), which diverges on Example 1, is :meth:`published`.
    """

    plant: NonlinearPlant
    model: TSModel
    gains: np.ndarray
    sliding: np.ndarray
    rho: np.ndarray | float = 5.0
    eta: float = 0.1
    beta: float = WORKING_SETTING["beta"]
    tau: float = 0.005
    boundary_layer: float = 0.0
    combination: Literal["local", "blended"] = WORKING_SETTING["combination"]
    inverse: NonlinearInverse | None = None
    premise_source: PremiseSource = "state"
    name: str = "s1"
    derivative_kind: str = "filter"
    derivative_params: tuple[tuple[str, float], ...] = ()
    inverse_outputs: tuple[int, ...] | None = None
    tunables = ("gains", "sliding", "rho", "eta", "beta", "tau", "boundary_layer")
    #: ``tsfault tune``: (kind, low, high) per TOML key (``design.*``: [estimator.design])
    search_space = MappingProxyType({"tau": ("log", 5e-4, 5e-2), "derivative": ("derivative",),
        "rho": ("log", 0.5, 500.0), "eta": ("float", 0.01, 0.9), "beta": ("float", 0.1, 1.0),
        "boundary_layer": ("log", 1e-4, 1.0), "design.alpha": ("log", 0.05, 20.0)})  # fmt: skip
    kind = "s1"
    description = "strategy 1, sliding-mode observer (20)-(24) + nonlinear inverse"
    ts_form = True
    #: Configuration defaults: the working variant "s1" of the built-in cases (β = 0.5, one
    #: blended observer), not the published β = 10 and local observers, which diverge
    #: (docs/paper-notes.md).
    parameters = MappingProxyType(
        {
            "tau": Param("number", 0.005, positive=True, help="filter (45) time constant, s"),
            **DERIVATIVE_PARAMS,
            "F": Param("array", help="sliding matrices (rules, q, outputs) or (q, outputs)"),
            "rho": Param("array", 5.0),
            "eta": Param("number", 0.1, minimum=0.0, below=1.0),
            "beta": Param("number", WORKING_SETTING["beta"], positive=True),
            "combination": Param(
                "choice", WORKING_SETTING["combination"], choices=("local", "blended")
            ),
            "boundary_layer": Param("number", 0.0, minimum=0.0),
            INVERSE_OUTPUTS_KEY: INVERSE_OUTPUTS,
        }
    )
    design_options = MappingProxyType(
        {
            "alpha": Param("number", 0.5, minimum=0.0),
            "margin": Param("number", 1e-3, positive=True),
            "max_gain_norm": Param("number", positive=True),
            "method": Param("choice", "relaxed", choices=("relaxed", "theorem1")),
            "sliding_rate": Param("number", positive=True),
        }
    )

    @classmethod
    def published(cls, plant, model, gains, sliding, **kwargs) -> SlidingModeObserver:
        """The observer with the paper's setting (:data:`PUBLISHED_SETTING`: β = 10, the local
        observers (20) summed by (34)); other fields as for the constructor."""
        return cls(plant, model, gains, sliding, **{**PUBLISHED_SETTING, **kwargs})

    @classmethod
    def applies_to(cls, plant, model, params=None) -> str | None:
        """Assumption 1 (``rank(C_i B_i) = m``) and the nonlinear inverse (37)-(40) that
        reconstructs the fault."""
        try:
            rank_CB(model, require=True)
            inverse_of(plant, outputs=(params or {}).get("inverse_outputs"))
        except TsfaultError as exc:
            return str(exc)
        return None

    @classmethod
    def design(cls, plant, model, params, options, *, label: str = "") -> Design:
        """:func:`~tsfault.design.smo_gains.design_relaxed` (a stated deviation from Theorem 1,
        ``F_i = (C_i B_i)^+`` unless F is given; with ``sliding_rate`` and no F, scaled by
        :func:`sliding_matrices` to that rate) or ``design_theorem1``."""
        from tsfault.design.smo_gains import (
            RelaxedDesign,
            Theorem1Design,
            design_relaxed,
            design_theorem1,
        )


        res: RelaxedDesign | Theorem1Design
        d = dict(options)
        if d.pop("method", "relaxed") == "relaxed":
            rate = d.pop("sliding_rate", None)
            F = params.get("F")
            if F is None and rate is not None:
                F = sliding_matrices(model, params.get("rho", 5.0), float(rate))
            res = design_relaxed(model, F=F, **d)
        else:
            d.pop("max_gain_norm", None)
            res = design_theorem1(model, F=params.get("F"), **d)
        return Design(res.gains, {"F": res.F}, res)

    @classmethod
    def build(cls, plant, model, gains, *, name: str, premise_source: str, **params):
        derivative_fields(params)
        if params.get("F") is None:
            raise InvalidValueError(
                "gives gains but no sliding matrices F (rules, q, outputs); give F, or use "
                "design = {alpha = ...} (which takes F_i = (C_i B_i)^+)"
            )
        rho = np.asarray(params.pop("rho", 5.0), dtype=float)
        source = cast(PremiseSource, premise_source)  # a str; the class checks it
        return cls(plant, model, gains, params.pop("F"), rho=float(rho) if rho.ndim == 0 else rho,
                   premise_source=source, name=name, **params)  # fmt: skip

    @classmethod
    def default(cls, plant, model, scenario):
        """The relaxed design with the configuration defaults (the working variant: β = 0.5,
        one blended observer, ρ = 5, τ = 5 ms): ``F_i = c_i (C_i B_i)^+`` with the sliding
        rate ``ρ ‖M_i B_i‖² √m = 1/τ`` (:func:`sliding_matrices`), and ``K_i`` by the back-off
        search from :data:`DEFAULT_ALPHA` (plain quadratic stability of ``A_i − K_i C_j``:
        the sliding term rejects the fault, ``K_i`` only has to be certified, and the smallest
        certified ``K_i`` disturbs the sliding injection least). docs/paper-notes.md, "The
        default of s1"."""
        reason = cls.applies_to(plant, model)
        if reason is not None:
            raise NotApplicableError(reason)
        params = {k: p.default for k, p in cls.parameters.items() if p.default is not None}
        rate = 1.0 / float(params["tau"])
        opts = {"margin": 1e-3, "sliding_rate": rate}
        d = default_design(
            lambda o: cls.design(plant, model, params, {**o, **opts}, label="default"),
            DEFAULT_ALPHA,
        )
        params.update(d.params)
        est = cls.build(plant, model, d.gains, name=cls.kind, premise_source="state", **params)
        return with_choice(est, d)

    def certificate(self, result=None) -> str:
        from tsfault.design.smo_gains import check_theorem1

        lines = []
        if result is not None:
            if hasattr(result, "deviation"):
                lines.append(f"relaxed design: {result.message}")
                lines.append(
                    "  a deviation from Theorem 1: λ_max(A_i^s) <= 0 (29) is not required "
                    f"(it {'holds' if result.theorem1_holds else 'fails; see the check below'})"
                )
            else:
                lines.append(f"Theorem 1 design: {result.message}")
        lines.append(
            "Theorem 1 check of the K_i, F_i used (sliding-mode observer (20)-(24)):\n"
            + check_theorem1(self.model, self.gains, self.sliding).summary()
        )
        return "\n".join(lines)

    def __post_init__(self) -> None:
        m = self.model
        L, p = m.n_rules, m.n_outputs
        rank_CB(m, require=True)
        init_observer(self, with_tau=True)
        self.check_derivative()
        F = np.asarray(self.sliding, dtype=float)
        if F.ndim <= 1 and p == 1 and F.size in (1, L):
            F = np.broadcast_to(F.reshape(-1), (L,)).reshape(L, 1, 1)
        elif F.ndim == 2:  # one (q, p) matrix for every rule
            F = np.repeat(F[None], L, axis=0)
        if F.ndim != 3 or F.shape[0] != L or F.shape[2] != p:
            raise ShapeError(f"sliding matrices F have shape {F.shape}; expected ({L}, q, {p})")
        F = np.ascontiguousarray(F)
        F.setflags(write=False)
        object.__setattr__(self, "sliding", F)
        rho = np.asarray(self.rho, dtype=float).reshape(-1)
        if rho.size not in (1, L):
            raise ShapeError(f"rho has {rho.size} entries; expected 1 or {L} (one per rule)")
        rho = np.broadcast_to(rho, (L,)).copy()
        if not np.all(np.isfinite(rho)) or np.any(rho < 0):
            raise InvalidValueError(f"rho = {self.rho!r}; expected finite values >= 0")
        rho.setflags(write=False)
        object.__setattr__(self, "rho", rho)
        eta = float(self.eta)
        if not (math.isfinite(eta) and 0.0 <= eta < 1.0):  # (24): 0 < eta < 1; 0 switches Δ off
            raise InvalidValueError(f"eta = {self.eta!r}; expected a value in [0, 1)")
        object.__setattr__(self, "eta", eta)
        object.__setattr__(self, "beta", positive("beta", self.beta))
        layer = float(self.boundary_layer)
        if not (math.isfinite(layer) and layer >= 0):
            raise InvalidValueError(f"boundary_layer = {layer!r}; expected a finite value >= 0")
        object.__setattr__(self, "boundary_layer", layer)
        if self.combination not in ("local", "blended"):
            raise InvalidValueError(
                f"combination = {self.combination!r}; expected 'local' or 'blended'"
            )
        object.__setattr__(self, "inverse_outputs", inverse_output_indices(self.inverse_outputs))
        if self.inverse is None:
            inverse = inverse_of(self.plant, outputs=self.inverse_outputs)
            object.__setattr__(self, "inverse", inverse)

    @property
    def local(self) -> bool:
        return self.combination == "local"

    @property
    def n_local(self) -> int:
        """Estimator states: one local copy of the state per rule (local form), else n."""
        n = self.model.n_states
        return self.model.n_rules * n if self.local else n

    @property
    def reconstruction(self) -> NonlinearReconstruction:
        # __post_init__ sets the inverse when none was given
        return NonlinearReconstruction(cast(NonlinearInverse, self.inverse))

    def state_names(self, plant) -> tuple[str, ...]:
        if not self.local:
            return super().state_names(plant)
        names = plant.state_names
        return tuple(
            f"local estimate x̂_{i + 1} of {s}" for i in range(self.model.n_rules) for s in names
        )

    def initial_state(self, plant, x0, xhat0) -> np.ndarray:
        """``x̂(0)``, or for the local observers ``x̂_i(0) = h_i(z(0)) x̂(0)`` (12), the weights
        from the premise source."""
        xhat0 = super().initial_state(plant, x0, xhat0)
        if not self.local:
            return xhat0
        src = np.asarray(x0, float) if self.premise_source == "state" else xhat0
        z = premise_tape(self.model.premise, plant)(src)
        h = self.model.premise.weights(z)
        return (h[:, None] * xhat0[None, :]).reshape(-1)

    def estimate(self, states: np.ndarray) -> np.ndarray:
        """``x̂ = Σ_i x̂_i`` (34) for the local observers."""
        if not self.local:
            return states
        return states.reshape(states.shape[0], self.model.n_rules, -1).sum(axis=1)

    def emit_estimate(self, w: CodeWriter, dims: Dims) -> None:
        if not self.local:
            super().emit_estimate(w, dims)
            return
        xe, xs, n, at = Names.xe, Names.xs, dims.n, w.at
        w.comment("x̂ = Σ_i x̂_i (34)")
        w.line(f"for b in range({n}):")
        w.line(f"    {at(xe, 'b')} = 0.0")
        w.line(f"for i in range({dims.L}):")
        w.line(f"    for b in range({n}):")
        w.line(f"        {at(xe, 'b')} += {at(xs, f'i * {n} + b')}")

    def emit_dynamics(self, w: CodeWriter, dims: Dims) -> None:
        m = self.model
        params = [
            w.param("obs_A", m.A),
            w.param("obs_B", m.B),
            w.param("obs_C", m.C),
            w.param("obs_K", self.gains),
            w.param("smo_F", self.sliding),
            w.param("smo_rho", self.rho),
        ]
        w.param("smo_scalars", [self.eta, self.beta, self.boundary_layer])
        scal = [w.at("smo_scalars", k) for k in range(3)]
        work = [
            w.work("smo_ey", dims.p),
            w.work("smo_s", self.sliding.shape[1]),
            w.work("smo_g", dims.m),
            w.work("smo_nu", dims.m),
        ]
        N = Names
        arrays = [w.view(a) for a in (N.h, N.y, N.u, N.xs, N.dxs, *params)]
        scratch = [w.view(a) for a in work]
        fn = w.helper(rsmo_rhs)
        w.comment("sliding-mode observer (20)-(24)" + ("" if self.local else ", blended"))
        w.line(
            f"{fn}({', '.join(arrays)}, {', '.join(scal)}, {not self.local}, {', '.join(scratch)})"
        )
        if m.is_affine:  # (20) with the affine local models: x_i = h_i x receives h_i a_i
            w.comment("the affine local models' constant term (cancels in the error)")
            if self.local:
                emit_local_constant(w, dims, "smo_a", m.affine, Names.dxs)
            else:
                emit_blended_constant(w, dims, "smo_a", m.affine, Names.dxs)
