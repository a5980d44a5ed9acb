"""opcount: what a model-based controller of a robot arm costs to compute,
and how well that cost splits across per-joint controllers.

Python API (the CLI is a thin layer over it)::

    >>> import opcount
    >>> r = opcount.analyze(3, form="paper")
    >>> round(r.eta_d, 2)
    0.66
    >>> arm = opcount.PlanarArm([10, 10, 10], [5, 6, 5])
    >>> tau = opcount.inverse_dynamics(arm, [0.1, 0.2, 0.3], [0, 0, 0], [0, 0, 0])
    >>> chain = opcount.family_chain("spatial", 6)   # or opcount.chain_from_urdf(path, tip=...)
    >>> r = opcount.analyze(chain, form="recursive")  # numeric geometry, symbolic inertia

Names load on first use: ``import opcount`` (and ``opcount --help``) stays light, and
sympy, pandas and scipy are imported only by the stage that needs them.
"""

from __future__ import annotations

from importlib import import_module

from .errors import InvalidInputError, OpcountError
from .version import __version__

#: Public name -> the module that defines it, in pipeline order.
_API = {
    "MAX_DOF": "model.arm",
    "PlanarArm": "model.arm",
    "default_arm": "model.arm",
    "load_params": "model.arm",
    "Chain": "model.chain",
    "Joint": "model.chain",
    "chain_from_urdf": "model.urdf",
    "chain_from_dh": "model.dh",
    "family_chain": "model.families",
    "derive_program": "dynamics.newton_euler",
    "inverse_dynamics": "dynamics.evaluate",
    "chain_inverse_dynamics": "dynamics.spatial",
    "derive_chain": "dynamics.spatial",
    "FORMS": "dynamics.programs",
    "OpCount": "counting.ops",
    "AnalysisResult": "analysis.analyze",
    "analyze": "analysis.analyze",
    "SweepResult": "analysis.sweep",
    "sweep": "analysis.sweep",
    "parse_dof_range": "analysis.sweep",
    "FitComparison": "analysis.costfit",
    "ModelFit": "analysis.costfit",
    "fit_models": "analysis.costfit",
    "fit_sweep": "analysis.costfit",
}

__all__ = ["OpcountError", "InvalidInputError", "__version__", *_API]


def __getattr__(name: str):
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'opcount' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value  # later lookups skip this hook
    return value


def __dir__():
    return sorted(set(globals()) | set(_API))
