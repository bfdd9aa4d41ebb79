"""What the simulation loop asks of a controller: the :class:`Controller` protocol.

A controller is an immutable value that writes the source of ``u`` into the generated,
compiled time loop (it is never called per step from Python).
:class:`~tsfault.control.pdc.PDCController`, :class:`~tsfault.control.pdc.ExpressionController`
and the fault-tolerant :class:`~tsfault.control.ftc.Compensated` implement it; a class of your
own does by having the three members below (no base class needed).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal, Protocol, runtime_checkable

if TYPE_CHECKING:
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
