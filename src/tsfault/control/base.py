"""What the simulation loop asks of a controller: the :class:`Controller` protocol.

A controller is an immutable value that writes the source of ``u`` into the generated,
compiled time loop (it is never called per step from Python).
:class:`~tsfault.control.pdc.PDCController`, :class:`~tsfault.control.pdc.ExpressionController`,
:class:`~tsfault.control.pi.PIController` and the fault-tolerant
:class:`~tsfault.control.ftc.Compensated` implement it; a class of your own does by having the
three members below (no base class needed).

A controller with states of its own (an integrator) also has ``state_names(plant)`` (one name
per state) and ``initial_state(plant)`` (their values at ``t = 0``): the loop then adds them to
the augmented state (block ``xc``, after the estimator's and its derivative estimator's),
integrates them with everything else, and its ``emit`` reads them as ``xc`` and writes their
derivatives into ``dxc`` (:class:`~tsfault.control.pi.PIController` is the example).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal, Protocol, runtime_checkable

if TYPE_CHECKING:
    import numpy as np

    from tsfault.model.codegen import CodeWriter
    from tsfault.model.plant import NonlinearPlant
    from tsfault.model.ts_model import TSModel

Feedback = Literal["estimate", "state"]


@runtime_checkable
class Controller(Protocol):
    """A control law ``u = k(x_fb, h, t)`` emitted into the compiled loop.

    Attributes
    ----------
    name : str
        Shown in the metrics and reports.
    feedback : str
        ``"estimate"`` (``x_fb`` is the estimate ``x̂``) or ``"state"`` (the true state ``x``).
    """

    @property
    def name(self) -> str: ...

    @property
    def feedback(self) -> str: ...

    def emit(
        self, w: CodeWriter, plant: NonlinearPlant, model: TSModel | None, xfb: str, h: str, u: str
    ) -> None:
        """Write the statements that set the array ``u`` from the feedback state named
        ``xfb`` and the rule weights named ``h`` (names in the generated source)."""


@runtime_checkable
class StatefulController(Controller, Protocol):
    """A :class:`Controller` with states of its own (module doc), e.g. an integrator."""

    def state_names(self, plant: NonlinearPlant) -> tuple[str, ...]:
        """One name per state (block ``xc`` of the augmented state)."""

    def initial_state(self, plant: NonlinearPlant) -> np.ndarray:
        """The states at ``t = 0``, shape ``(len(state_names(plant)),)``."""


def controller_state_names(controller: Controller | None, plant: NonlinearPlant) -> tuple[str, ...]:
    """The names of a controller's own states (none for a static law or no controller)."""
    names = getattr(controller, "state_names", None)
    return tuple(names(plant)) if names is not None else ()


def controller_initial_state(controller: Controller | None, plant: NonlinearPlant):
    """A controller's own states at ``t = 0`` (an empty array for a static law)."""
    import numpy as np

    if isinstance(controller, StatefulController):
        return np.asarray(controller.initial_state(plant), dtype=np.float64).reshape(-1)
    return np.zeros(0)
