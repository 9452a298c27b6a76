"""The batch manifest: which ride was done with which model by which software, and what it wrote.

One JSON object per line in ``<out>/manifest.jsonl``; the last line for a key wins. A line is
appended (and fsync'ed) only after the ride's outputs are in place, so a run killed at any
moment leaves at worst a ride whose outputs exist but whose line does not: the next run redoes
it and replaces those outputs (every output write is atomic and replaces the same names). A
line torn by a kill is ignored when reading. Each run starts by compacting the file (one line
per key, written to a temporary file and renamed over the old one).

The key of a ride is the SHA-256 of its content, the model file's SHA-256, the software version
and the options that change outputs (:func:`ride_key`); a rerun skips a ride whose key has an
``ok`` line whose outputs all still exist, and redoes it otherwise (changed content, model,
software or options).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from os import PathLike
from pathlib import Path
from typing import IO, Any

from axlebox.atomic import atomic_write_text
from axlebox.batch.errors import BatchError

__all__ = ["MANIFEST_NAME", "Manifest", "ManifestEntry", "ride_key"]

MANIFEST_NAME = "manifest.jsonl"


def ride_key(sha256: str, model_sha256: str, software: str, options: Mapping[str, Any]) -> str:
    """Hex SHA-256 of ride content hash, model hash, software version and output options."""
    text = json.dumps([sha256, model_sha256, software, dict(options)], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class ManifestEntry:
    """One line of the manifest."""

    key: str
    source: str
    sha256: str
    size: int
    mtime_ns: int
    model_sha256: str
    software: str
    name: str
    status: str  # "ok" | "failed"
    outputs: tuple[str, ...] = ()
    error: str | None = None
    samples: int = 0
    messages: int = 0
    finished: str = ""
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_json(self) -> str:
        """The entry as one line of JSON."""
        d = asdict(self)
        d["outputs"] = list(self.outputs)
        d["extra"] = dict(self.extra)
        return json.dumps(d, sort_keys=True, separators=(",", ":"))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ManifestEntry:
        """Inverse of :meth:`to_json` (after ``json.loads``)."""
        names = cls.__dataclass_fields__
        kw = {k: v for k, v in d.items() if k in names}
        kw["outputs"] = tuple(kw.get("outputs", ()))
        return cls(**kw)


class Manifest:
    """The manifest of one output directory, open for appending (use as a context manager).

    Parameters
    ----------
    out_dir : path-like
        The batch output directory; the manifest is ``out_dir/manifest.jsonl``.
    """

    def __init__(self, out_dir: str | PathLike[str]) -> None:
        self.out_dir = Path(out_dir)
        self.path = self.out_dir / MANIFEST_NAME
        self.entries: dict[str, ManifestEntry] = {}
        self.torn_lines = 0
        self._fh: IO[str] | None = None
        self._load()

    def _load(self) -> None:
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return
        except OSError as err:
            raise BatchError(f"{self.path}: cannot read the manifest: {err}") from err
        for line in text.splitlines():
            if not line.strip():
                continue
            try:
                entry = ManifestEntry.from_dict(json.loads(line))
            except (ValueError, TypeError):
                self.torn_lines += 1  # a line cut by a kill, or hand-edited garbage
                continue
            self.entries[entry.key] = entry

    def __enter__(self) -> Manifest:
        """Compact the file and open it for appending."""
        try:
            atomic_write_text(self.path, "".join(e.to_json() + "\n" for e in self.entries.values()))
            self._fh = open(self.path, "a", encoding="utf-8")
        except OSError as err:
            raise BatchError(f"{self.path}: cannot write the manifest: {err}") from err
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def done(self, key: str) -> ManifestEntry | None:
        """The ``ok`` entry of ``key`` if all its outputs still exist, else None."""
        e = self.entries.get(key)
        if e is None or e.status != "ok":
            return None
        if not all((self.out_dir / o).is_file() for o in e.outputs):
            return None
        return e

    def record(self, entry: ManifestEntry) -> None:
        """Append ``entry`` (one line, flushed and fsync'ed)."""
        if self._fh is None:
            raise BatchError(f"{self.path}: the manifest is not open for writing")
        try:
            self._fh.write(entry.to_json() + "\n")
            self._fh.flush()
            os.fsync(self._fh.fileno())
        except OSError as err:
            raise BatchError(f"{self.path}: cannot append to the manifest: {err}") from err
        self.entries[entry.key] = entry

    def hash_cache(self) -> dict[str, tuple[int, int, str]]:
        """``source → (size, mtime_ns, sha256)`` from every entry, for :func:`.discover`."""
        return {e.source: (e.size, e.mtime_ns, e.sha256) for e in self.entries.values()}
