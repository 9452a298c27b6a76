"""System identification: polynomial models (MATLAB ``idpoly``), estimators, search, validation.

Modules: :mod:`.polymodel` (the :class:`PolyModel` type), :mod:`.arx` (QR least squares),
:mod:`.pem` (prediction-error family: armax, oe, bj, ararx, pem), :mod:`.iv` (iv4),
:mod:`.criteria` (fit %, FPE, AIC, AICc, BIC), :mod:`.search` (order search),
:mod:`.validation` (residual tests, compare, spectra, pole-stability diagram).
"""

from axlebox.process.sysid.arx import arx
from axlebox.process.sysid.criteria import CRITERIA, aic, aicc, bic, fit_percent, fpe
from axlebox.process.sysid.iv import iv4
from axlebox.process.sysid.pem import ESTIMATORS, ararx, armax, bj, oe, pem
from axlebox.process.sysid.polymodel import Dynamics, FreqResponse, PoleInfo, PolyModel, damp
from axlebox.process.sysid.report import FitReport
from axlebox.process.sysid.search import (
    ORDER_NAMES,
    Candidate,
    SearchResult,
    arx_search,
    delay_estimate,
    pem_search,
)
from axlebox.process.sysid.validation import (
    Comparison,
    ResidualAnalysis,
    Spectrum,
    StabilityDiagram,
    compare,
    resid,
    residual_spectrum,
    stability_diagram,
)

__all__ = [
    "CRITERIA",
    "ESTIMATORS",
    "ORDER_NAMES",
    "Candidate",
    "Comparison",
    "Dynamics",
    "FitReport",
    "FreqResponse",
    "PoleInfo",
    "PolyModel",
    "ResidualAnalysis",
    "SearchResult",
    "Spectrum",
    "StabilityDiagram",
    "aic",
    "aicc",
    "ararx",
    "armax",
    "arx",
    "arx_search",
    "bic",
    "bj",
    "compare",
    "damp",
    "delay_estimate",
    "fit_percent",
    "fpe",
    "iv4",
    "oe",
    "pem",
    "pem_search",
    "resid",
    "residual_spectrum",
    "stability_diagram",
]
