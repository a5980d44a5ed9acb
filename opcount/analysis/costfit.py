"""Cost models: least-squares fits of operation counts against N, judged on held-out N.

The paper fits a quartic to five points (N = 2..6, its Eq. 3). A degree-4 polynomial
has five coefficients, so that fit is an exact interpolation: R^2 = 1 by
construction, and it says nothing about how the count grows. Here every model is
fitted on one set of N and judged by how well it predicts counts it has not seen
(by default fitted on 2..6, judged on 7..12).

Models
------
* ``poly<d>``: ``numpy.polynomial.Polynomial.fit`` of degree d (default 4, Eq. 3's
  form), unweighted least squares; coefficients are reported in the plain power basis.
* ``exp``: ``a * b**N + c`` by ``scipy.optimize.curve_fit`` (unweighted least squares,
  started from the log-linear fit). When c is not identifiable (three points or fewer,
  no convergence, or no finite covariance) it falls back to ``a * b**N`` fitted
  log-linearly (least squares on log y), and its ``method`` says so.

Error measures
--------------
* R^2 on the fit set, in linear y.
* Held-out relative error ``|predicted - actual| / actual`` and ratio ``actual / predicted``.
* The best extrapolating model has the smallest geometric-mean miss factor on the
  held-out set, ``exp(mean |ln(predicted / actual)|)``: symmetric, so predicting ten
  times too few is as bad as ten times too many (a relative error cannot exceed 1
  from below). A model predicting zero or less misses by an infinite factor.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from numbers import Real

import numpy as np
import pandas as pd
from numpy.polynomial import Polynomial
from scipy.optimize import OptimizeWarning, curve_fit

from ..arguments import flag, items, text, whole
from ..errors import InvalidInputError, shown
from .sweep import QUANTITIES, SweepResult

__all__ = [
    "check_enough_points",
    "ModelFit",
    "FitComparison",
    "fit_polynomial",
    "fit_exponential",
    "fit_models",
    "fit_sweep",
    "format_polynomial",
    "DEFAULT_DEGREE",
]

DEFAULT_DEGREE = 4


def _num(x: float) -> str:
    return f"{x:.5g}"


#: An exponential with |ln b| x (largest fitted N) below this is indistinguishable from a line.
STRAIGHT_LINE_BASE = 0.01

#: A fitted term contributing less than this fraction of the largest term (at the largest fitted N)
#: is rounding noise: the printed formula drops it (``params`` keep every coefficient).
NEGLIGIBLE = 1e-9


def format_polynomial(coefficients: Sequence[float], lhs: str = "N_Arith", var: str = "N",
                      largest_n: float | None = None) -> str:
    """Eq. 3's layout: ``N_Arith = a4 N^4 + a3 N^3 + a2 N^2 + a1 N + a0``.

    `coefficients` are in ascending powers (a0 first), as numpy stores them. With `largest_n`,
    terms whose size at that N is below `NEGLIGIBLE` times the largest term's are left out (a
    fitted 1e-13 N^4 prints as nothing, not as "0 N^4").

    Examples
    --------
    >>> format_polynomial([2605, 3424, 1676.9, 370.5, 35.583])
    'N_Arith = 35.583 N^4 + 370.5 N^3 + 1676.9 N^2 + 3424 N + 2605'
    """
    terms = []
    sizes = [abs(float(a)) * (largest_n ** k if largest_n else 1) for k, a in enumerate(coefficients)]
    keep = [largest_n is None or s >= NEGLIGIBLE * max(sizes) for s in sizes]
    if not any(keep):
        keep = [True] * len(sizes)
    for power in range(len(coefficients) - 1, -1, -1):
        if not keep[power]:
            continue
        a = float(coefficients[power])
        mono = "" if power == 0 else f" {var}" if power == 1 else f" {var}^{power}"
        sign = "-" if a < 0 else "+"
        terms.append((sign, f"{_num(abs(a))}{mono}"))
    first_sign, first = terms[0]
    text = ("-" if first_sign == "-" else "") + first
    for sign, body in terms[1:]:
        text += f" {sign} {body}"
    return f"{lhs} = {text}"


@dataclass(frozen=True)
class ModelFit:
    """One fitted model of y against N.

    Attributes
    ----------
    name : str
        ``"poly4"``, ``"exp"``, ...
    kind : str
        ``"polynomial"`` or ``"exponential"``.
    params : tuple of float
        Polynomial: coefficients in ascending powers (a0, a1, ...); exponential:
        (a, b, c) or, log-linear, (a, b).
    method : str
        How it was fitted, in words (which exponential variant, which solver).
    exact_interpolation : bool
        Fewer or as many points as parameters: the fit passes through every point
        whatever the data, so its R^2 of 1 proves nothing.
    """

    name: str
    kind: str
    quantity: str
    params: tuple[float, ...]
    param_names: tuple[str, ...]
    method: str
    fit_dofs: tuple[int, ...]
    r2: float
    exact_interpolation: bool

    def __post_init__(self) -> None:
        for name in ("name", "kind", "quantity", "method"):
            text(f"ModelFit {name}", getattr(self, name))
        set_ = object.__setattr__
        params = items("ModelFit params", self.params)
        if not all(isinstance(p, Real) and not isinstance(p, bool) for p in params):
            raise InvalidInputError(f"ModelFit params must be numbers, got {shown(self.params)}")
        set_(self, "params", params)
        names = items("ModelFit param_names", self.param_names)
        if len(names) != len(self.params) or not all(isinstance(n, str) for n in names):
            raise InvalidInputError(f"ModelFit param_names must be {len(self.params)} names, one per parameter, "
                                    f"got {shown(self.param_names)}")
        set_(self, "param_names", names)
        set_(self, "fit_dofs", tuple(whole("ModelFit fit_dofs: each N", n) for n in items("ModelFit fit_dofs",
                                                                                         self.fit_dofs)))
        if isinstance(self.r2, bool) or not isinstance(self.r2, Real):  # NaN allowed: R^2 of constant data
            raise InvalidInputError(f"ModelFit r2 must be a number, got {shown(self.r2)}")
        set_(self, "exact_interpolation", flag("ModelFit exact_interpolation", self.exact_interpolation))

    @property
    def n_points(self) -> int:
        return len(self.fit_dofs)

    @property
    def n_params(self) -> int:
        return len(self.params)

    def predict(self, dofs: Sequence[float] | np.ndarray) -> np.ndarray:
        """Model values at `dofs` (floats)."""
        n = np.asarray(dofs, dtype=float)
        if self.kind == "polynomial":
            return Polynomial(self.params)(n)
        a, b, *c = self.params
        with np.errstate(over="ignore"):
            return a * np.power(b, n) + (c[0] if c else 0.0)

    @property
    def formula(self) -> str:
        """The model with its numbers, e.g. ``N_Arith = 7.7228 * 4.3644^N - 143.57``."""
        lhs = QUANTITIES.get(self.quantity, self.quantity)
        if self.kind == "polynomial":
            return format_polynomial(self.params, lhs, largest_n=max(self.fit_dofs, default=None))
        a, b, *c = self.params
        text = f"{lhs} = {_num(a)} * {_num(b)}^N"
        if c:
            text += f" {'-' if c[0] < 0 else '+'} {_num(abs(c[0]))}"
        return text

    @property
    def straight_line(self) -> bool:
        """An exponential whose base is within `STRAIGHT_LINE_BASE` of 1 over the fitted N: a*b^N + c
        is then a straight line in disguise (a ln b N + a + c), not exponential growth."""
        if self.kind != "exponential":
            return False
        b = self.params[1]
        span = max(self.fit_dofs, default=0)
        return b > 0 and abs(math.log(b)) * span < STRAIGHT_LINE_BASE

    @property
    def warning(self) -> str | None:
        """The exact-interpolation or straight-line warning, if one applies."""
        if self.straight_line:
            a, b, *_ = self.params
            return (f"{self.name}: b = {b:.6g} is 1 to within {abs(b - 1):.2g}: a*b^N + c is a straight line "
                    f"in disguise (slope a ln b = {a * math.log(b):.4g} per N), not exponential growth")
        if not self.exact_interpolation:
            return None
        return (f"{self.name}: {self.n_points} points for {self.n_params} parameters is an exact "
                f"interpolation (R^2 = 1 whatever the data); it proves nothing about growth")

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "kind": self.kind,
            "quantity": self.quantity,
            "formula": self.formula,
            "method": self.method,
            "params": dict(zip(self.param_names, self.params, strict=True)),
            "n_points": self.n_points,
            "n_params": self.n_params,
            "fit_dofs": list(self.fit_dofs),
            "r2": self.r2,
            "exact_interpolation": self.exact_interpolation,
        }


def _as_arrays(dofs, values, names: tuple[str, str] = ("dofs", "values")
               ) -> tuple[tuple[int, ...], np.ndarray, np.ndarray]:
    """(N as ints, N as floats, values as floats); anything else is an `InvalidInputError` naming
    the argument (`names`: what the caller calls the N and the values)."""
    dname, vname = names
    for name, seq in ((dname, dofs), (vname, values)):
        if isinstance(seq, (str, bytes, dict)) or not hasattr(seq, "__len__") or not hasattr(seq, "__iter__"):
            raise InvalidInputError(f"{name}: the N and values to fit must be sequences of numbers, got {shown(seq)}")
    if not all(isinstance(n, (int, np.integer)) and not isinstance(n, bool) for n in dofs):
        bad = next(n for n in dofs if not isinstance(n, (int, np.integer)) or isinstance(n, bool))
        raise InvalidInputError(f"{dname}: each N to fit must be a whole number, got {shown(bad)}")
    dofs = tuple(int(n) for n in dofs)
    if len(dofs) != len(values):
        raise InvalidInputError(f"{dname} and {vname}: {len(dofs)} N values but {len(values)} y values")
    if len(set(dofs)) != len(dofs):
        raise InvalidInputError(f"{dname}: each N may appear only once in a fit set")
    y = []
    for v in values:
        try:
            if isinstance(v, (bool, str, bytes, complex)):
                raise TypeError
            y.append(float(v))
        except (TypeError, ValueError):
            raise InvalidInputError(f"{vname}: values to fit must be real numbers, got {shown(v)}") from None
        except OverflowError:  # an int beyond 1.8e308
            raise InvalidInputError(f"{vname}: value to fit {shown(v)} is too large for a float (limit 1.8e308)"
                                    ) from None
    y = np.array(y, dtype=float)
    if not np.all(np.isfinite(y)):
        raise InvalidInputError(f"{vname}: values to fit must be finite")
    if np.any(np.abs(y) > 1e300):  # the fits square and sum them: keep clear of overflow
        raise InvalidInputError(f"{vname}: values to fit must be below 1e300 in size")
    return dofs, np.asarray(dofs, dtype=float), y


def _r2(y: np.ndarray, pred: np.ndarray) -> float:
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    ss_res = float(np.sum((y - pred) ** 2))
    return float("nan") if ss_tot == 0 else 1.0 - ss_res / ss_tot


def check_enough_points(count: int, degree: int) -> None:
    """A degree-`degree` polynomial needs at least degree + 1 distinct N; callers check before sweeping."""
    if count < degree + 1:
        raise InvalidInputError(
            f"a degree-{degree} polynomial has {degree + 1} coefficients; {count} "
            f"{'point' if count == 1 else 'points'} cannot fix them (lower the degree or give more N)"
        )


def fit_polynomial(dofs: Sequence[int], values: Sequence[Real], degree: int = DEFAULT_DEGREE,
                   quantity: str = "n_arith") -> ModelFit:
    """Least-squares polynomial of `degree` in N (``numpy.polynomial.Polynomial.fit``).

    Raises
    ------
    InvalidInputError
        If there are fewer points than coefficients (the fit would not be unique).
    """
    if isinstance(degree, bool) or not isinstance(degree, int) or degree < 0:
        raise InvalidInputError(f"polynomial degree must be a whole number >= 0, got {degree!r}")
    dofs, n, y = _as_arrays(dofs, values)
    check_enough_points(len(dofs), degree)
    # Polynomial.fit works in a scaled domain (well conditioned); convert() maps back to powers of N.
    poly = Polynomial.fit(n, y, degree).convert()
    coef = np.pad(poly.coef, (0, degree + 1 - len(poly.coef)))
    # Round-off residue (e.g. 5e-15 N^4 on quadratic data): a term worth less than 1e-12 of the
    # data's scale anywhere on the fit range is zero.
    scale = float(np.max(np.abs(y))) or 1.0
    reach = np.abs(coef) * float(np.max(np.abs(n))) ** np.arange(degree + 1)
    coef = tuple(0.0 if r < 1e-12 * scale else float(c) for c, r in zip(coef, reach, strict=True))
    model = ModelFit(
        name=f"poly{degree}", kind="polynomial", quantity=quantity, params=coef,
        param_names=tuple(f"a{k}" for k in range(degree + 1)),
        method=f"numpy Polynomial.fit, degree {degree}, unweighted least squares",
        fit_dofs=dofs, r2=0.0, exact_interpolation=len(dofs) <= degree + 1,
    )
    return _with_r2(model, n, y)


def _with_r2(model: ModelFit, n: np.ndarray, y: np.ndarray) -> ModelFit:
    return ModelFit(**{**model.__dict__, "r2": _r2(y, model.predict(n))})


def fit_exponential(dofs: Sequence[int], values: Sequence[Real], quantity: str = "n_arith") -> ModelFit:
    """``a * b**N + c`` by ``curve_fit``, or ``a * b**N`` log-linearly when c is not identifiable.

    Raises
    ------
    InvalidInputError
        With fewer than two points, or a value <= 0 (no logarithm to start from).
    """
    dofs, n, y = _as_arrays(dofs, values)
    if len(dofs) < 2:
        raise InvalidInputError(f"an exponential needs at least 2 points, got {len(dofs)}")
    if np.any(y <= 0):
        raise InvalidInputError("an exponential model needs positive values")
    slope, intercept = np.polyfit(n, np.log(y), 1)
    a0, b0 = math.exp(intercept), math.exp(slope)
    loglinear = ModelFit(
        name="exp", kind="exponential", quantity=quantity, params=(a0, b0), param_names=("a", "b"),
        method="log-linear least squares on ln y: a * b^N (c not identifiable: {why})",
        fit_dofs=dofs, r2=0.0, exact_interpolation=len(dofs) <= 2,
    )
    if len(dofs) <= 3:
        return _with_r2(_reason(loglinear, f"{len(dofs)} points for 3 parameters"), n, y)
    with warnings.catch_warnings():
        warnings.simplefilter("error", OptimizeWarning)
        try:
            popt, pcov = curve_fit(lambda x, a, b, c: a * np.power(b, x) + c, n, y,
                                   p0=(a0, b0, 0.0), maxfev=20000)
        except (RuntimeError, OptimizeWarning, ValueError, FloatingPointError) as exc:
            return _with_r2(_reason(loglinear, f"curve_fit failed: {str(exc).splitlines()[0]}"), n, y)
    if not np.all(np.isfinite(pcov)) or not np.all(np.isfinite(popt)) or popt[1] <= 0:
        return _with_r2(_reason(loglinear, "curve_fit gave no finite covariance"), n, y)
    model = ModelFit(
        name="exp", kind="exponential", quantity=quantity, params=tuple(float(p) for p in popt),
        param_names=("a", "b", "c"),
        method="scipy curve_fit of a * b^N + c, unweighted least squares (started from the log-linear fit)",
        fit_dofs=dofs, r2=0.0, exact_interpolation=False,
    )
    return _with_r2(model, n, y)


def _reason(model: ModelFit, why: str) -> ModelFit:
    return ModelFit(**{**model.__dict__, "method": model.method.format(why=why)})


def _miss_factor(pred: float, actual: float) -> float:
    if pred <= 0 or not math.isfinite(pred):
        return float("inf")
    return math.exp(abs(math.log(pred / actual)))


@dataclass(frozen=True)
class FitComparison:
    """Models fitted on one set of N and judged on a held-out set.

    Attributes
    ----------
    label : str
        What was fitted, e.g. the form name.
    quantity : str
        ``"n_arith"`` or ``"cost"``.
    fit_dofs, fit_actual : tuple
        The fit set and its exact values.
    holdout_dofs, holdout_actual : tuple
        The held-out set (may be empty) and its exact values.
    models : tuple of ModelFit
    """

    label: str
    quantity: str
    fit_dofs: tuple[int, ...]
    fit_actual: tuple[Real, ...]
    holdout_dofs: tuple[int, ...]
    holdout_actual: tuple[Real, ...]
    models: tuple[ModelFit, ...]
    extra_notes: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        text("FitComparison label", self.label)
        text("FitComparison quantity", self.quantity)
        set_ = object.__setattr__
        for name in ("fit_dofs", "fit_actual", "holdout_dofs", "holdout_actual"):
            set_(self, name, items(f"FitComparison {name}", getattr(self, name)))
        models = items("FitComparison models", self.models)
        if not all(isinstance(m, ModelFit) for m in models):
            raise InvalidInputError(f"FitComparison models must be ModelFit objects, got {shown(self.models)}")
        set_(self, "models", models)
        notes = items("FitComparison extra_notes", self.extra_notes)
        for note in notes:
            text("FitComparison extra_notes: each note", note)
        set_(self, "extra_notes", notes)

    def model(self, name: str) -> ModelFit:
        for m in self.models:
            if m.name == name:
                return m
        raise KeyError(name)

    def holdout_errors(self, name: str) -> dict:
        """Held-out figures of one model: per-N relative errors and ratios, their summaries."""
        m = self.model(name)
        pred = m.predict(self.holdout_dofs) if self.holdout_dofs else np.array([])
        actual = [float(v) for v in self.holdout_actual]
        rel = [abs(p - a) / a for p, a in zip(pred, actual, strict=True)]
        miss = [_miss_factor(p, a) for p, a in zip(pred, actual, strict=True)]
        worst = int(np.argmax(miss)) if miss else None
        return {
            "rel_errors": rel,
            "mean_rel_error": float(np.mean(rel)) if rel else float("nan"),
            "max_rel_error": max(rel) if rel else float("nan"),
            "geo_mean_miss": (math.exp(float(np.mean([math.log(x) for x in miss])))
                              if miss and all(math.isfinite(x) for x in miss) else
                              (float("inf") if miss else float("nan"))),
            "worst_miss": miss[worst] if miss else float("nan"),
            "worst_miss_dof": self.holdout_dofs[worst] if miss else None,
        }

    @property
    def best(self) -> str | None:
        """The model with the smallest geometric-mean held-out miss factor (None without a held-out set);
        ties go to the smaller mean relative error."""
        if not self.holdout_dofs:
            return None
        def key(m: ModelFit) -> tuple[float, float]:  # ties (e.g. both infinite) go to the mean relative error
            e = self.holdout_errors(m.name)
            return e["geo_mean_miss"], e["mean_rel_error"]

        return min(self.models, key=key).name

    @property
    def notes(self) -> tuple[str, ...]:
        return tuple(w for m in self.models if (w := m.warning)) + self.extra_notes

    def to_pandas(self) -> pd.DataFrame:
        """Predicted against actual: one row per N (fit set, then held-out), per model its
        prediction, relative error and ratio actual/predicted (> 1: the model predicts too few)."""
        dofs = self.fit_dofs + self.holdout_dofs
        actual = self.fit_actual + self.holdout_actual
        frame = pd.DataFrame({
            "N": list(dofs),
            "set": ["fit"] * len(self.fit_dofs) + ["held-out"] * len(self.holdout_dofs),
            "actual": list(actual),
        })
        frame["actual"] = frame["actual"].astype(object)  # exact ints, however large
        for m in self.models:
            pred = m.predict(dofs)
            a = np.array([float(v) for v in actual])
            frame[m.name] = pred
            frame[f"{m.name}_rel_err"] = np.abs(pred - a) / a
            with np.errstate(divide="ignore"):
                frame[f"{m.name}_ratio"] = a / pred
        return frame

    def summary(self) -> dict:
        """Flat figures for a terminal: formulas, R^2, held-out errors, the best model."""
        out: dict = {}
        for m in self.models:
            out[f"{m.name}"] = m.formula
            out[f"{m.name} method"] = m.method
            out[f"{m.name} R^2 (fit set)"] = f"{m.r2:.6g}" + (" (exact interpolation)" if m.exact_interpolation else "")
            if self.holdout_dofs:
                e = self.holdout_errors(m.name)
                out[f"{m.name} held-out mean rel. error"] = e["mean_rel_error"]
                out[f"{m.name} held-out geo-mean miss"] = (
                    f"x{e['geo_mean_miss']:.4g}" if math.isfinite(e["geo_mean_miss"]) else "prediction <= 0")
                worst, at = e["worst_miss"], e["worst_miss_dof"]
                out[f"{m.name} held-out worst miss"] = (f"x{worst:.4g} at N={at}" if math.isfinite(worst)
                                                        else f"prediction <= 0 at N={at}")
        if self.holdout_dofs:
            out["best extrapolating model"] = self.best
            out["best chosen by"] = "smallest held-out geo-mean miss"
        return out

    def to_dict(self) -> dict:
        models = []
        for m in self.models:
            d = m.to_dict()
            if self.holdout_dofs:
                e = self.holdout_errors(m.name)
                d["holdout"] = {
                    "mean_rel_error": e["mean_rel_error"], "max_rel_error": e["max_rel_error"],
                    "geo_mean_miss": e["geo_mean_miss"], "worst_miss": e["worst_miss"],
                    "worst_miss_dof": e["worst_miss_dof"],
                }
            models.append(d)
        points = self.to_pandas().to_dict("records")
        return {
            "label": self.label,
            "quantity": self.quantity,
            "fit_dofs": list(self.fit_dofs),
            "holdout_dofs": list(self.holdout_dofs),
            "models": models,
            "best": self.best,
            "points": points,
            "notes": list(self.notes),
        }


def fit_models(dofs: Sequence[int], values: Sequence[Real], holdout_dofs: Sequence[int] = (),
               holdout_values: Sequence[Real] = (), degree: int = DEFAULT_DEGREE,
               quantity: str = "n_arith", label: str = "") -> FitComparison:
    """Fit the polynomial and the exponential model on (dofs, values); judge them on the held-out set.

    Parameters
    ----------
    dofs, values : sequences
        The fit set.
    holdout_dofs, holdout_values : sequences
        Counts the models do not see; their predictions there rank the models.
    degree : int
        Polynomial degree (Eq. 3: 4).
    quantity, label : str
        What the values are (for formulas and tables).

    Returns
    -------
    FitComparison

    Examples
    --------
    >>> c = fit_models([1, 2, 3, 4], [2, 4, 8, 16], [5, 6], [32, 64], degree=2)
    >>> c.best
    'exp'
    """
    text("quantity", quantity)
    text("label", label)
    fit_dofs, _, _ = _as_arrays(dofs, values)
    hold, _, _ = _as_arrays(holdout_dofs, holdout_values, ("holdout_dofs", "holdout_values"))
    if overlap := sorted(set(fit_dofs) & set(hold)):
        raise InvalidInputError(f"N {', '.join(map(str, overlap))} in both the fit and the held-out set")
    if any(float(v) <= 0 for v in holdout_values):  # numbers: checked by _as_arrays
        raise InvalidInputError("holdout_values must be positive (errors are relative)")
    models = [fit_polynomial(fit_dofs, values, degree, quantity)]
    extra: list[str] = []
    try:
        models.append(fit_exponential(fit_dofs, values, quantity))
    except InvalidInputError as exc:
        extra.append(f"exponential model not fitted: {exc}")
    return FitComparison(label, quantity, fit_dofs, tuple(values), hold, tuple(holdout_values),
                         tuple(models), tuple(extra))


def _dof_list(name: str, dofs) -> tuple:
    if isinstance(dofs, (str, bytes)) or not hasattr(dofs, "__iter__"):
        raise InvalidInputError(f"{name} must be a sequence of whole numbers, got {shown(dofs)}")
    dofs = tuple(dofs)
    try:
        hash(dofs)
    except TypeError:
        raise InvalidInputError(f"{name} must be a sequence of whole numbers, got {shown(dofs)}") from None
    return dofs


def fit_sweep(result: SweepResult, form: str, quantity: str = "n_arith",
              fit_dofs: Sequence[int] | None = None, holdout_dofs: Sequence[int] = (),
              degree: int = DEFAULT_DEGREE) -> FitComparison:
    """`fit_models` on one form of a sweep; `fit_dofs` defaults to every swept N not held out.

    Every N in `fit_dofs` and `holdout_dofs` must have been swept.
    """
    if not isinstance(result, SweepResult):
        raise InvalidInputError(f"result must be a SweepResult (from opcount.sweep), got {type(result).__name__}")
    if not isinstance(quantity, str) or quantity not in QUANTITIES:
        raise InvalidInputError(f"unknown quantity {shown(quantity)}; choose from {', '.join(QUANTITIES)}")
    if not isinstance(form, str) or form not in result.forms:
        raise InvalidInputError(f"form {form!r} was not swept")
    swept, values = result.values(form, quantity)
    table = dict(zip(swept, values, strict=True))
    holdout_dofs = _dof_list("holdout_dofs", holdout_dofs)
    fit_dofs = None if fit_dofs is None else _dof_list("fit_dofs", fit_dofs)
    if fit_dofs is None:
        fit_dofs = tuple(n for n in swept if n not in holdout_dofs)
    if missing := sorted((set(fit_dofs) | set(holdout_dofs)) - set(swept)):
        raise InvalidInputError(f"N {', '.join(map(str, missing))} not in the sweep")
    return fit_models(fit_dofs, [table[n] for n in fit_dofs], holdout_dofs, [table[n] for n in holdout_dofs],
                      degree, quantity, form)
