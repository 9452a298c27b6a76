"""One Parquet file read as a table, the one way axlebox reads a file it wrote.

The file's own reader (:class:`pyarrow.parquet.ParquetFile`), not ``pyarrow.parquet.read_table``:
that goes through pyarrow's dataset layer, which imports pandas on first use (~0.25 s of every
ride's export and of the batch's report) and reads a hive path's ``key=value`` parts as
columns.
"""

from __future__ import annotations

from collections.abc import Sequence
from os import PathLike

import pyarrow as pa
import pyarrow.parquet as pq

__all__ = ["read_parquet_file"]


def read_parquet_file(path: str | PathLike[str], columns: Sequence[str] | None = None) -> pa.Table:
    """The file's rows (``columns`` only, when given), with its schema's metadata.

    Raises
    ------
    FileNotFoundError, pyarrow.ArrowInvalid, OSError
        As pyarrow: no such file, not Parquet, a missing column.
    """
    with pq.ParquetFile(path) as f:
        return f.read(columns=None if columns is None else list(columns))
