"""The batch manifest: which ride was done with which model by which software, and what it wrote.

One JSON object per line in ``<out>/manifest.jsonl``, one line per key at every instant. A
line is appended (and fsync'ed) only after the ride's outputs are in place, so a run killed at
any moment leaves at worst a ride whose outputs exist but whose line does not: the next run
redoes it and replaces those outputs (every output write is atomic and replaces the same
names). A line torn by a kill is ignored when reading (and the last line for a key wins, should
a file have several). Once a run knows what it will do, it rewrites the file (a temporary file
renamed over the old one) with one line per key and without the lines of the keys it is about
to redo (rides that failed, or whose outputs are gone), so their new lines are never second
lines; killed after that, those rides have no line, and the next run redoes them.

The key of a ride is the SHA-256 of its content, the model file's SHA-256, the software version
and the options that change outputs (:func:`ride_key`); a rerun skips a ride whose key has an
``ok`` line whose outputs all still exist, and redoes it otherwise (changed content, model,
software or options).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable, Mapping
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
    hashed_ns: int = 0  # when ``sha256`` was computed (ns since the epoch): see .discover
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
    """The manifest of one output directory: read when made; :meth:`open` (or ``with``)
    compacts it and opens it for appending.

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

    def open(self, *, redo: Iterable[str] = ()) -> Manifest:
        """Rewrite the file with one line per key, none for the keys in ``redo`` (rides about to
        be done again), and open it for appending; returns ``self`` (a context manager)."""
        for key in redo:
            self.entries.pop(key, None)
        self._rewrite()
        return self

    def _rewrite(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        try:
            atomic_write_text(self.path, "".join(e.to_json() + "\n" for e in self.entries.values()))
            self._fh = self.path.open("a", encoding="utf-8")
        except OSError as err:
            raise BatchError(f"{self.path}: cannot write the manifest: {err}") from err

    def __enter__(self) -> Manifest:
        """:meth:`open` (unless already open)."""
        return self if self._fh is not None else self.open()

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
        """Append ``entry`` (one line, flushed and fsync'ed). A key that has a line already (not
        given to :meth:`open` as ``redo``) makes it rewrite the file instead: never two lines."""
        if self._fh is None:
            raise BatchError(f"{self.path}: the manifest is not open for writing")
        if entry.key in self.entries:
            self.entries[entry.key] = entry
            self._rewrite()
            return
        try:
            self._fh.write(entry.to_json() + "\n")
            self._fh.flush()
            os.fsync(self._fh.fileno())
        except OSError as err:
            raise BatchError(f"{self.path}: cannot append to the manifest: {err}") from err
        self.entries[entry.key] = entry

    def hash_cache(self) -> dict[str, tuple[int, int, str, int]]:
        """``source → (size, mtime_ns, sha256, hashed_ns)`` from every entry (the latest of a
        source), for :func:`.discover`."""
        return {
            e.source: (e.size, e.mtime_ns, e.sha256, e.hashed_ns) for e in self.entries.values()
        }
