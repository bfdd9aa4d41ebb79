"""Fault profiles and band-limited white noise, as data for the compiled loop.

A fault profile is a sum of terms; each term drives one actuator channel over a time window.
Term shapes, with ``τ = t − t_ref`` and the term active for ``t_on ≤ t < t_off``:

=============  ==============================  =========================
shape          value                           parameters
=============  ==============================  =========================
``constant``   ``A``                           amplitude
``sine``       ``A sin(ω τ + φ)``              amplitude, omega, phase
``exp_rise``   ``A (1 − exp(−a τ))``           amplitude, rate
``ramp``       ``A τ``                         amplitude (slope)
=============  ==============================  =========================

Noise follows Simulink's *Band-Limited White Noise* block, which the paper names ("band-limited
white noise with power 0.001"): a sequence of independent normal samples held over the sample
time ``T_s`` with variance ``power / T_s``, so that its spectral density is ``power``.

Disturbance inputs ``d(t)`` (signals that enter the plant but are neither actuated nor faulted)
are profiles of the same terms on their own channels (:func:`with_disturbances`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from tsfault.errors import InvalidValueError, ShapeError

SHAPES = {"constant": 0, "sine": 1, "exp_rise": 2, "ramp": 3}


@dataclass(frozen=True)
class FaultTerm:
    """One term of a fault profile on actuator ``channel`` (0-based)."""

    shape: str
    channel: int = 0
    amplitude: float = 1.0
    t_on: float = 0.0
    t_off: float = math.inf
    t_ref: float = 0.0
    omega: float = 0.0
    phase: float = 0.0
    rate: float = 0.0

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise InvalidValueError(
                f"fault term shape {self.shape!r} is unknown; expected one of {sorted(SHAPES)}"
            )
        for name in ("amplitude", "t_on", "t_ref", "omega", "phase", "rate"):
            if not math.isfinite(getattr(self, name)):
                raise InvalidValueError(f"fault term {name} = {getattr(self, name)} is not finite")
        if not self.t_off > self.t_on:
            raise InvalidValueError(
                f"fault term t_off = {self.t_off} must exceed t_on = {self.t_on}"
            )
        if self.channel < 0:
            raise InvalidValueError(f"fault term channel = {self.channel} must be >= 0")

    def value(self, t: np.ndarray) -> np.ndarray:
        """The term at times ``t`` (n_t,), zero outside its window (reference evaluation)."""
        t = np.asarray(t, dtype=float)
        tau = t - self.t_ref
        if self.shape == "constant":
            v = np.full_like(t, self.amplitude)
        elif self.shape == "sine":
            v = self.amplitude * np.sin(self.omega * tau + self.phase)
        elif self.shape == "exp_rise":
            v = self.amplitude * (1.0 - np.exp(-self.rate * tau))
        else:
            v = self.amplitude * tau
        return np.where((t >= self.t_on) & (t < self.t_off), v, 0.0)


@dataclass(frozen=True)
class FaultProfile:
    """The actuator fault ``μ(t)`` (paper (2)): a sum of :class:`FaultTerm` on ``n_channels``."""

    n_channels: int
    terms: tuple[FaultTerm, ...] = ()
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "terms", tuple(self.terms))
        for term in self.terms:
            if term.channel >= self.n_channels:
                raise InvalidValueError(
                    f"fault profile {self.name or '(unnamed)'}: a term drives channel "
                    f"{term.channel}, but there are {self.n_channels} channel(s)"
                )

    def __add__(self, other: FaultProfile) -> FaultProfile:
        if other.n_channels != self.n_channels:
            raise ShapeError(
                f"cannot add fault profiles with {self.n_channels} and {other.n_channels} channels"
            )
        name = f"{self.name}+{other.name}" if self.name and other.name else self.name or other.name
        return FaultProfile(self.n_channels, self.terms + other.terms, name)

    def values(self, t) -> np.ndarray:
        """``μ`` at times ``t`` (n_t,): shape (n_t, n_channels)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((t.shape[0], self.n_channels))
        for term in self.terms:
            out[:, term.channel] += term.value(t)
        return out

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(shape codes (T,), channels (T,), params (T, 8))`` for the compiled loop.

        params columns: amplitude, t_on, t_off, t_ref, omega, phase, rate, unused.
        """
        n = len(self.terms)
        kinds = np.array([SHAPES[t.shape] for t in self.terms], dtype=np.int64).reshape(n)
        chans = np.array([t.channel for t in self.terms], dtype=np.int64).reshape(n)
        par = np.zeros((n, 8))
        for k, t in enumerate(self.terms):
            par[k, :7] = (t.amplitude, t.t_on, t.t_off, t.t_ref, t.omega, t.phase, t.rate)
        return kinds, chans, par


def no_fault(n_channels: int) -> FaultProfile:
    """The fault-free profile ``μ ≡ 0``."""
    return FaultProfile(n_channels, (), "none")


def step_fault(
    amplitude: float, t_on: float, *, channel: int = 0, n_channels: int = 1, t_off: float = math.inf
) -> FaultProfile:
    """``μ = amplitude`` for ``t_on ≤ t < t_off``, else 0."""
    term = FaultTerm("constant", channel, amplitude, t_on=t_on, t_off=t_off)
    return FaultProfile(n_channels, (term,), f"step {amplitude:g} at {t_on:g}")


def sine_fault(
    amplitude: float,
    omega: float,
    t_on: float,
    *,
    t_ref: float = 0.0,
    phase: float = 0.0,
    channel: int = 0,
    n_channels: int = 1,
    t_off: float = math.inf,
) -> FaultProfile:
    """``μ = amplitude · sin(ω (t − t_ref) + φ)`` for ``t_on ≤ t < t_off``."""
    term = FaultTerm(
        "sine", channel, amplitude, t_on=t_on, t_off=t_off, t_ref=t_ref, omega=omega, phase=phase
    )
    return FaultProfile(n_channels, (term,), f"sine {amplitude:g} at {t_on:g}")


def exp_rise_fault(
    amplitude: float,
    rate: float,
    t_on: float,
    *,
    channel: int = 0,
    n_channels: int = 1,
    t_off: float = math.inf,
) -> FaultProfile:
    """``μ = amplitude · (1 − exp(−rate (t − t_on)))`` for ``t_on ≤ t < t_off``."""
    term = FaultTerm("exp_rise", channel, amplitude, t_on=t_on, t_off=t_off, t_ref=t_on, rate=rate)
    return FaultProfile(n_channels, (term,), f"exp rise {amplitude:g} at {t_on:g}")


@dataclass(frozen=True)
class NoiseSpec:
    """Band-limited white noise (Simulink convention) on some channels.

    ``power`` is the block's *noise power* (the height of the flat spectral density), so each
    held sample has variance ``power / sample_time``. ``channels`` are 0-based indices of the
    states (process noise, added to ``ẋ``) or outputs (measurement noise, added to ``y``).
    ``powers`` (optional): one power per channel (a σ per sensor); ``power`` is then their
    largest, and :attr:`channel_powers` what each channel gets.
    """

    power: float
    sample_time: float
    channels: tuple[int, ...]
    powers: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "channels", tuple(int(c) for c in self.channels))
        if self.powers is not None:
            powers = tuple(float(p) for p in self.powers)
            if len(powers) != len(self.channels):
                raise InvalidValueError(
                    f"noise powers has {len(powers)} entries; expected one per channel "
                    f"({len(self.channels)})"
                )
            if not all(math.isfinite(p) and p >= 0 for p in powers):
                raise InvalidValueError(f"noise powers = {powers}; expected finite values >= 0")
            object.__setattr__(self, "powers", powers)
            object.__setattr__(self, "power", max(powers, default=0.0))
        if not (math.isfinite(self.power) and self.power >= 0):
            raise InvalidValueError(f"noise power = {self.power}; expected a finite value >= 0")
        if not (math.isfinite(self.sample_time) and self.sample_time > 0):
            raise InvalidValueError(f"noise sample_time = {self.sample_time}; expected > 0")
        if len(set(self.channels)) != len(self.channels) or any(c < 0 for c in self.channels):
            raise InvalidValueError(f"noise channels {self.channels} must be distinct and >= 0")

    @property
    def std(self) -> float:
        """Standard deviation of one held sample: ``sqrt(power / sample_time)``."""
        return math.sqrt(self.power / self.sample_time)

    @property
    def channel_powers(self) -> tuple[float, ...]:
        """The power of each channel of :attr:`channels`."""
        return self.powers if self.powers is not None else (self.power,) * len(self.channels)

    @property
    def channel_stds(self) -> tuple[float, ...]:
        """The standard deviation of one held sample on each channel of :attr:`channels`."""
        return tuple(math.sqrt(p / self.sample_time) for p in self.channel_powers)

    def scaled_to(self, power: float) -> NoiseSpec:
        """The same channels (and ratios between them) with largest power ``power``."""
        if self.powers is None or self.power == 0:
            return replace(self, power=power, powers=None)
        ratio = power / self.power
        return replace(self, power=power, powers=tuple(p * ratio for p in self.powers))

    def describe(self, names: Sequence[str]) -> dict:
        """``{channel name: {"power", "sigma"}}`` (what the run used; JSON-ready)."""
        return {
            names[c]: {"power": p, "sigma": s}
            for c, p, s in zip(self.channels, self.channel_powers, self.channel_stds, strict=True)
        }

    def samples(self, t_final: float, width: int, rng: np.random.Generator) -> np.ndarray:
        """Held samples, shape (n_samples, width), zero outside ``channels``."""
        if self.channels and max(self.channels) >= width:
            raise InvalidValueError(
                f"noise channel {max(self.channels)} does not exist; there are {width} channel(s)"
            )
        n = math.floor(t_final / self.sample_time + 1e-9) + 1
        out = np.zeros((n, width))
        if self.channels and self.power > 0:
            std = np.asarray(self.channel_stds)
            out[:, list(self.channels)] = std * rng.standard_normal((n, len(self.channels)))
        return out


def noise_table(
    spec: NoiseSpec | None, t_final: float, width: int, rng: np.random.Generator
) -> tuple[np.ndarray, float]:
    """``(samples (n, width), sample_time)`` for the kernel; one zero row when ``spec`` is None."""
    if spec is None:
        return np.zeros((1, width)), math.inf
    return spec.samples(t_final, width, rng), spec.sample_time


def with_disturbances(
    fault: FaultProfile, disturbance: FaultProfile | Sequence[FaultTerm] | None, n_dist: int
) -> FaultProfile:
    """One signal table for the compiled loop: the fault on channels ``0 .. m - 1`` and the
    disturbance inputs ``d`` (a profile on ``n_dist`` channels) on ``m .. m + n_dist - 1``.

    ``fault`` itself when the plant has no disturbance inputs; ShapeError for a disturbance
    profile without them or with another number of channels."""
    if disturbance is None and n_dist == 0:
        return fault
    if n_dist == 0:
        raise ShapeError(
            "the scenario gives a disturbance, but the plant declares no disturbance inputs "
            '(in TOML: disturbances = ["d"] in [plant]; in Python: NonlinearPlant(..., '
            "disturbances=(d,)))"
        )
    disturbance = as_profile(disturbance, n_dist, what="disturbance", inputs="disturbance input")
    m = fault.n_channels
    shifted = tuple(replace(t, channel=t.channel + m) for t in disturbance.terms)
    return FaultProfile(m + n_dist, fault.terms + shifted, fault.name)


def as_profile(
    profile: FaultProfile | Sequence[FaultTerm] | None,
    n_channels: int,
    *,
    what: str = "fault",
    inputs: str = "input",
) -> FaultProfile:
    """Validate ``profile`` against the plant's number of inputs (of disturbance inputs, with
    ``what = "disturbance"``, ``inputs = "disturbance input"``); ``None`` is zero."""
    if profile is None:
        return no_fault(n_channels)
    if not isinstance(profile, FaultProfile):
        profile = FaultProfile(n_channels, tuple(profile))
    if profile.n_channels != n_channels:
        raise ShapeError(
            f"{what} profile has {profile.n_channels} channel(s); "
            f"the plant has {n_channels} {inputs}(s)"
        )
    return profile


class Signals(NamedTuple):
    """The kernel's signals: fault terms (kinds, channels, parameters, see
    :meth:`FaultProfile.arrays`), held process and measurement noise with their sample times,
    and recorded data (start time, spacing, ``u`` (n_d, m), ``y`` (n_d, p), ``x`` (n_d, n))."""

    FK: np.ndarray
    FC: np.ndarray
    FP: np.ndarray
    W: np.ndarray
    V: np.ndarray
    dt_w: float
    dt_v: float
    d_t0: float = 0.0
    d_dt: float = 1.0
    DU: np.ndarray = np.zeros((1, 1))
    DY: np.ndarray = np.zeros((1, 1))
    DX: np.ndarray = np.zeros((1, 1))
    SG: np.ndarray = np.zeros((1, 1))
    dt_sg: float = 1.0

    @classmethod
    def make(
        cls, fault: FaultProfile, W, V, dt_w: float, dt_v: float, SG=None, dt_sg: float = 1.0
    ) -> Signals:
        kinds, chans, par = fault.arrays()
        c = np.ascontiguousarray
        SG = np.zeros((1, 1)) if SG is None else SG
        return cls(
            c(kinds, dtype=np.int64), c(chans, dtype=np.int64), c(par, dtype=float),
            c(W, dtype=float), c(V, dtype=float), float(dt_w), float(dt_v),
            SG=c(SG, dtype=float), dt_sg=float(dt_sg),
        )  # fmt: skip

    def with_data(self, t0: float, dt: float, U, Y, X) -> Signals:
        c = np.ascontiguousarray
        return self._replace(
            d_t0=float(t0), d_dt=float(dt), DU=c(U, dtype=float), DY=c(Y, dtype=float),
            DX=c(X, dtype=float),
        )  # fmt: skip
