"""The one exception family of axlebox, and its warning class.

Every error a user can cause is an :class:`AxleboxError`. Subclasses are also the matching
built-in exception, so ``except ValueError`` keeps working for callers who do not know us.
Messages name the file, signal or parameter and say what was expected and what was found.
"""

from __future__ import annotations

__all__ = [
    "AxleboxError",
    "AxleboxWarning",
    "ClashError",
    "ConfigError",
    "DataError",
    "InputError",
    "OrderError",
]


class AxleboxError(Exception):
    """Root of every error axlebox raises on purpose."""


class InputError(AxleboxError, ValueError):
    """A function was given an argument it cannot use (shape, range, type of value)."""


class ConfigError(AxleboxError, ValueError):
    """A configuration file (vehicle TOML, mapping TOML, model JSON) is missing or invalid."""


class DataError(AxleboxError, ValueError):
    """A data file (MCAP, Parquet) is unreadable, corrupt or lacks what is required."""


class ClashError(AxleboxError, FileExistsError):
    """An output's key (a ride id in a dataset) is taken by other content; nothing was written."""


class OrderError(AxleboxError, ValueError):
    """Model orders or delays that are invalid or that the data cannot support."""


class AxleboxWarning(UserWarning):
    """Something worth knowing that does not stop the work (filterable, testable)."""
