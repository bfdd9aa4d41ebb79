"""Deploy an estimator: a dependency-free C99 module, checked step for step against Python.

:func:`export_setup` plans the export of a setup's estimator (:mod:`tsfault.export.plan`: as
:class:`~tsfault.sim.online.OnlineEstimator` runs it on a log of ``t, u, y``), translates its
compiled loop into C (:mod:`tsfault.export.pyc`, :mod:`tsfault.export.cmodule`) and returns the
files (:mod:`tsfault.export.package`); :func:`write_export` writes them and
:func:`check_export` compiles them and compares with Python (:mod:`tsfault.export.check`).
"""

from __future__ import annotations

from tsfault.export.check import CheckResult, check_export, compilers
from tsfault.export.package import CFLAGS, Export, c_identifier, export_c, write_export
from tsfault.export.plan import Plan, plan


def export_setup(setup, *, name: str, source: str, precision: str = "double",
                 method: str | None = None) -> tuple[Export, Plan]:  # fmt: skip
    """The C export of ``setup``'s estimator as the module ``name`` and its plan."""
    p = plan(setup, name=source, method=method)
    return export_c(p, name=name, source=source, precision=precision), p


__all__ = [
    "CFLAGS",
    "CheckResult",
    "Export",
    "Plan",
    "c_identifier",
    "check_export",
    "compilers",
    "export_c",
    "export_setup",
    "plan",
    "write_export",
]
