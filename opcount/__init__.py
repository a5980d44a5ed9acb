"""opcount: what a model-based controller of a planar N-R arm costs to compute,
and how well that cost splits across per-joint controllers.

Python API (the CLI is a thin layer over it)::

    >>> import opcount
    >>> r = opcount.analyze(3, form="paper")
    >>> round(r.eta_d, 2)
    0.66
    >>> arm = opcount.PlanarArm([10, 10, 10], [5, 6, 5])
    >>> tau = arm.inverse_dynamics([0.1, 0.2, 0.3], [0, 0, 0], [0, 0, 0])
"""

from .analysis.analyze import AnalysisResult, analyze
from .analysis.sweep import SweepResult, parse_dof_range, sweep
from .counting.forms import FORMS
from .counting.ops import OpCount
from .dynamics.newton_euler import derive_program
from .errors import InvalidInputError, OpcountError
from .model.arm import MAX_DOF, PlanarArm, default_arm, load_params

__all__ = [
    "AnalysisResult",
    "analyze",
    "MAX_DOF",
    "PlanarArm",
    "default_arm",
    "load_params",
    "OpCount",
    "OpcountError",
    "InvalidInputError",
    "FORMS",
    "derive_program",
    "SweepResult",
    "sweep",
    "parse_dof_range",
    "FitComparison",
    "ModelFit",
    "fit_models",
    "fit_sweep",
]

_COSTFIT = ("FitComparison", "ModelFit", "fit_models", "fit_sweep")


def __getattr__(name: str):
    # opcount.costfit needs scipy (about a second to import): load it on first use only.
    if name in _COSTFIT:
        from .analysis import costfit as costfit

        return getattr(costfit, name)
    raise AttributeError(f"module 'opcount' has no attribute {name!r}")

from .version import __version__  # noqa: E402
