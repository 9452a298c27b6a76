"""Errors of the batch itself (not of one ride: those are results, see :mod:`.work`)."""

from __future__ import annotations

from axlebox.errors import AxleboxError

__all__ = ["BatchError"]


class BatchError(AxleboxError, RuntimeError):
    """The batch as a whole cannot run or go on: no inputs, a locked or unwritable output
    directory, an unreachable scheduler, a dataset-level step that failed."""
