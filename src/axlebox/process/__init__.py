"""axlebox.process stage: forces, system identification, inversion, metrics."""

from axlebox.process.sysid import (
    CRITERIA,
    FitReport,
    PolyModel,
    ararx,
    armax,
    arx,
    bj,
    iv4,
    oe,
    pem,
)

__all__ = [
    "CRITERIA",
    "FitReport",
    "PolyModel",
    "ararx",
    "armax",
    "arx",
    "bj",
    "iv4",
    "oe",
    "pem",
]
