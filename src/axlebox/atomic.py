"""Atomic file writes, the one way axlebox writes an output file.

A temporary ``.<name>.<uuid>.tmp`` next to the target is written, flushed to disk and renamed
over the target (``os.replace``): a reader sees the old file or the whole new one, never a
partial one; on any error the temporary file is removed and the error goes on. A run killed in
between leaves only a ``.*.tmp`` file, which the batch removes at its next start.
"""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Iterator
from os import PathLike
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_path", "atomic_write", "atomic_write_text"]


@contextlib.contextmanager
def atomic_path(path: str | PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path to fill (by any writer); on success it replaces ``path``."""
    out = Path(path)
    tmp = out.with_name(f".{out.name}.{uuid.uuid4().hex}.tmp")
    try:
        yield tmp
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, out)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


@contextlib.contextmanager
def atomic_write(path: str | PathLike[str], *, text: bool = False) -> Iterator[IO[Any]]:
    """Yield a file object (binary, or UTF-8 text) whose content replaces ``path`` on success."""
    with (
        atomic_path(path) as tmp,
        open(tmp, "w" if text else "wb", encoding="utf-8" if text else None) as f,
    ):
        yield f


def atomic_write_text(path: str | PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` atomically; returns the path."""
    with atomic_write(path, text=True) as f:
        f.write(text)
    return Path(path)
