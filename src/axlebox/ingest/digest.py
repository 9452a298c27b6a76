"""SHA-256 of a ride's source: one file, or the files of a bag directory together."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from os import PathLike

__all__ = ["combined_sha256", "file_sha256"]


def file_sha256(path: str | PathLike[str]) -> str:
    """Hex SHA-256 of a file, read in 4 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(1 << 22):
            h.update(block)
    return h.hexdigest()


def combined_sha256(parts: Iterable[tuple[str, str]]) -> str:
    """Hex SHA-256 of a bag: of the lines ``<name> NUL <hex SHA-256 of the file>``, one per file
    in bag order (``metadata.yaml`` first when there is one). Renaming, reordering, adding or
    changing a file changes it."""
    h = hashlib.sha256()
    for name, digest in parts:
        h.update(f"{name}\0{digest}\n".encode())
    return h.hexdigest()
