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

from .version import __version__  # noqa: F401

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

# Where each name lives: loaded on first use (PEP 562), so `import opcount` is quick and the console
# entry point (opcount.entry) can handle Ctrl-C before sympy, pandas and scipy are imported.
_HOME = {
    "AnalysisResult": "analysis.analyze", "analyze": "analysis.analyze",
    "SweepResult": "analysis.sweep", "parse_dof_range": "analysis.sweep", "sweep": "analysis.sweep",
    "FORMS": "counting.forms", "OpCount": "counting.ops", "derive_program": "dynamics.newton_euler",
    "InvalidInputError": "errors", "OpcountError": "errors",
    "MAX_DOF": "model.arm", "PlanarArm": "model.arm", "default_arm": "model.arm", "load_params": "model.arm",
    "FitComparison": "analysis.costfit", "ModelFit": "analysis.costfit", "fit_models": "analysis.costfit",
    "fit_sweep": "analysis.costfit",
}


def __getattr__(name: str):
    if name in _HOME:
        import importlib

        value = getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'opcount' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
