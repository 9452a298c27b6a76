"""The estimation report attached to every identified model."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from axlebox.process.sysid.criteria import aic, aicc, bic, fit_percent, fpe

__all__ = ["FitReport", "make_report", "safe_fit"]


@dataclass(frozen=True)
class FitReport:
    """How a model was estimated and how well it fits its estimation data.

    Attributes
    ----------
    method : str
        Estimator name (``"arx"``, ``"armax"``, ``"oe"``, ``"bj"``, ``"ararx"``, ``"pem"``,
        ``"iv4"``).
    iterations : int
        Iterations of the search (0 for closed-form estimators).
    termination : str
        Why the iteration stopped (``"closed form"``, ``"tolerance"``, ``"max iterations"``,
        ``"no improvement"``, ``"small step"``).
    loss : float
        ``V = e'e/N``, the mean squared one-step prediction error on the ``N`` samples used.
    fit : float
        Simulation fit % on the estimation data, ``100·(1 − ‖y − ŷ_sim‖/‖y − ȳ‖)``.
    fit_prediction : float
        One-step-ahead prediction fit % on the estimation data.
    fpe, aic, aicc, bic : float
        Criteria with MATLAB's definitions (see :mod:`axlebox.process.sysid.criteria`).
    n_samples : int
        ``N``, the number of prediction errors in the loss.
    n_params : int
        ``d``, the number of estimated parameters.
    focus : str
        ``"prediction"`` or ``"simulation"``.
    initial : str
        Initial-condition handling (``"zero"`` or ``"drop"`` for regressions that skip the
        first max-lag samples).
    """

    method: str
    iterations: int
    termination: str
    loss: float
    fit: float
    fit_prediction: float
    fpe: float
    aic: float
    aicc: float
    bic: float
    n_samples: int
    n_params: int
    focus: str = "prediction"
    initial: str = "zero"

    @property
    def N(self) -> int:
        """Alias of :attr:`n_samples`."""
        return self.n_samples

    @property
    def d(self) -> int:
        """Alias of :attr:`n_params`."""
        return self.n_params

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-serialisable dict."""
        return {k: (float(v) if isinstance(v, float) else v) for k, v in asdict(self).items()}


def safe_fit(y: NDArray[np.float64], yhat_fn: Callable[[], NDArray[np.float64]]) -> float:
    """Fit % of ``yhat_fn()``; ``-inf`` when an unstable model's simulation overflows."""
    with np.errstate(over="ignore", invalid="ignore"):
        yhat = yhat_fn()
        if not np.all(np.isfinite(yhat)) or np.max(np.abs(yhat)) > 1e150:
            return float("-inf")
        return fit_percent(y, yhat)


def make_report(
    *,
    method: str,
    loss: float,
    n_samples: int,
    n_params: int,
    fit: float,
    fit_prediction: float,
    iterations: int = 0,
    termination: str = "closed form",
    focus: str = "prediction",
    initial: str = "zero",
) -> FitReport:
    """Build a :class:`FitReport`, computing the criteria from ``V``, ``d``, ``N``."""
    v = max(float(loss), np.finfo(float).tiny)
    return FitReport(
        method=method,
        iterations=int(iterations),
        termination=termination,
        loss=float(loss),
        fit=float(fit),
        fit_prediction=float(fit_prediction),
        fpe=fpe(v, n_params, n_samples),
        aic=aic(v, n_params, n_samples),
        aicc=aicc(v, n_params, n_samples),
        bic=bic(v, n_params, n_samples),
        n_samples=int(n_samples),
        n_params=int(n_params),
        focus=focus,
        initial=initial,
    )
