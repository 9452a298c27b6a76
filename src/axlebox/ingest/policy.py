"""What to do with a problem in a file: raise it, or record it and go on.

=====================  ===========  ===========  ============
problem                default      ``strict``   ``lenient``
=====================  ===========  ===========  ============
truncated file         salvage      raise        salvage
summary ≠ data         record       raise        record
CRC mismatch           raise        raise        skip chunk
corrupt record         raise        raise        skip / stop
missing schema         raise        raise        skip channel
unknown encoding       raise        raise        skip channel
undecodable message    raise        raise        drop message
=====================  ===========  ===========  ============

Empty files (no messages), non-MCAP files and missing required topics always raise: nothing can
be salvaged. "summary ≠ data" (:class:`IndexMismatchError`): the summary fails the Footer's
CRC, or its chunk index, statistics or definitions, or the message indexes, disagree with what
was read. A data section CRC mismatch (DataEnd) is a CRC mismatch.
Every problem that does not raise is kept as a :class:`Problem` and goes into the ingest report.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from os import PathLike

from axlebox.errors import InputError
from axlebox.ingest.errors import (
    IndexMismatchError,
    IngestError,
    IngestWarning,
    TruncatedFileError,
)

__all__ = ["Policy", "Problem"]

#: Problems the default mode records instead of raising (salvage is the useful default for
#: files cut short by a power loss; a summary that disagrees with the data is read past, since
#: the data section is what the table is made of; everything else is a sign of a bad copy or a
#: bad writer).
TOLERATED_BY_DEFAULT: tuple[type[IngestError], ...] = (TruncatedFileError, IndexMismatchError)


@dataclass(frozen=True)
class Problem:
    """A problem that was worked around: ``kind`` is the error class name."""

    kind: str
    message: str

    def to_dict(self) -> dict[str, str]:
        """JSON-ready form for the ingest report."""
        return {"kind": self.kind, "message": self.message}


class Policy:
    """Raise or record problems of one file, following the table in the module docstring.

    Parameters
    ----------
    path : path-like
        The file being read (named in messages).
    strict : bool
        Raise on every problem, truncation included.
    lenient : bool
        Record every recoverable problem (and emit an :class:`IngestWarning`) instead of raising.
    """

    def __init__(self, path: str | PathLike[str], *, strict: bool, lenient: bool) -> None:
        if strict and lenient:
            raise InputError("strict and lenient exclude each other, got both")
        self.path = path
        self.strict = strict
        self.lenient = lenient
        self.problems: list[Problem] = []

    def handle(self, err: IngestError) -> None:
        """Raise ``err`` or record it, according to the mode."""
        if self.strict:
            raise err
        if not self.lenient and not isinstance(err, TOLERATED_BY_DEFAULT):
            raise err
        self.problems.append(Problem(type(err).__name__, str(err)))
        warnings.warn(str(err), IngestWarning, stacklevel=3)

    def note(self, kind: str, message: str) -> None:
        """Record an observation that is never an error (e.g. unmapped topics)."""
        self.problems.append(Problem(kind, f"{self.path}: {message}"))
