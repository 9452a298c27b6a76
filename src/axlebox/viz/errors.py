"""Errors of the viz stage that are not about the data: the live viewer."""

from __future__ import annotations

from axlebox.errors import AxleboxError

__all__ = ["ViewerError"]


class ViewerError(AxleboxError, ConnectionError):
    """A Rerun viewer or server cannot be reached, spawned or streamed to.

    The message names the URL and what went wrong (refused, no answer within the timeout,
    not a Rerun gRPC server, no viewer executable).
    """
