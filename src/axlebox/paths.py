"""Where outputs go: ids made into file names, the output-tree rule, inputs never overwritten.

Three rules every writer of axlebox follows (the simulator, export, the batch, the CLI verbs):

- An id read from a file or an option (vehicle, ride, route) becomes a path component only
  through :func:`safe_name`: letters, digits, ``.``, ``_`` and ``-``, beginning with a letter or
  digit — never ``/``, ``..``, or a leading ``.`` or ``_``, which pyarrow, DuckDB and Polars
  take for hidden files and silently skip when they read a dataset.
- An output path inside an output directory is made by :func:`output_path`, which refuses a
  symbolic link anywhere below that directory (the directory itself may be one): nothing is
  written through a link into another tree.
- No verb writes over one of its own inputs (:func:`check_not_inputs`).
"""

from __future__ import annotations

import contextlib
import hashlib
import re
from collections.abc import Iterable, Iterator
from os import PathLike
from pathlib import Path

from axlebox.errors import InputError

__all__ = ["check_not_inputs", "clash_names", "output_path", "safe_name"]

_SAFE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")
_UNSAFE_CHAR = re.compile(r"[^A-Za-z0-9._-]")


def safe_name(value: object, *, what: str) -> str:
    """A file- and partition-safe form of an id (unchanged when it already is safe).

    Safe: 1 to 100 of ``[A-Za-z0-9._-]``, the first a letter or digit. Anything else is
    cleaned (other characters become ``_``, leading ``.``, ``_`` and ``-`` are dropped, cut to
    80 characters) and gets ``-<8 hex digits of its SHA-256>`` appended, so distinct ids stay
    distinct names. Safe names map to themselves (cleaning twice changes nothing).

    Parameters
    ----------
    value : object
        The id (``str()`` of it is used).
    what : str
        What it is, for the error message (``"ride id"``).

    Raises
    ------
    InputError
        If the id is missing, empty or only white space.

    Examples
    --------
    >>> safe_name("fals-01", what="vehicle id")
    'fals-01'
    >>> safe_name("../../etc", what="ride id")
    'etc-74ccf3c5'
    >>> safe_name("_hidden", what="ride id")
    'hidden-7a1f9c09'
    """
    text = "" if value is None else str(value)
    if not text.strip():
        raise InputError(f"{what} is empty; cannot name a file after it")
    if _SAFE.fullmatch(text):
        return text
    cleaned = _UNSAFE_CHAR.sub("_", text).lstrip("._-")[:80] or "id"
    digest = hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()[:8]
    return f"{cleaned}-{digest}"


def clash_names(ride_id: str, sha256: str) -> Iterator[str]:
    """The ids a ride whose id is taken by other content is renamed to, in order of preference.

    ``<ride id>-<8 hex digits of its SHA-256>``, then 16, 32 and all 64 digits: the first that is
    free (or already holds this content) is the ride's, stable from run to run. The batch and
    ``export --on-conflict rename`` name clashes alike.
    """
    for n in (8, 16, 32, 64):
        yield f"{ride_id}-{sha256[:n]}"


def output_path(root: str | PathLike[str], *parts: str) -> Path:
    """``root/part/…``, checked to be a path a writer may use inside the output tree ``root``.

    Each part must be one plain name (no separator, not ``.`` or ``..``), and no part that
    exists may be a symbolic link (nor the file itself): writing through a link would put
    outputs outside ``root`` (or over files of another tree). ``root`` itself may be a link.
    Directories are not created.

    Raises
    ------
    InputError
        On a part that is not a plain name, or a symbolic link below ``root``.
    """
    base = Path(root)
    path = base
    for part in parts:
        if part in ("", ".", "..") or "/" in part or "\\" in part or "\x00" in part:
            raise InputError(f"refusing to write under {base}: {part!r} is not a plain file name")
        path = path / part
        if path.is_symlink():
            raise InputError(
                f"refusing to write {base.joinpath(*parts)}: {path} is a symbolic link inside "
                f"the output directory {base}"
            )
    return path


def check_not_inputs(
    outputs: Iterable[str | PathLike[str]], inputs: Iterable[str | PathLike[str] | None]
) -> None:
    """Refuse when any output path is one of the inputs (the same file, by any path).

    Every verb calls it with what it is about to write and everything it reads, before any
    work starts.

    Raises
    ------
    InputError
        ``<output>: would write over the input <input>; choose another output``.
    """
    ins = [Path(p) for p in inputs if p is not None]
    by_path = {p.resolve(): p for p in ins}
    by_inode = {}
    for p in ins:
        with contextlib.suppress(OSError):
            st = p.stat()
            by_inode[(st.st_dev, st.st_ino)] = p
    for o in outputs:
        out = Path(o)
        hit = by_path.get(out.resolve())
        if hit is None:
            with contextlib.suppress(OSError):
                st = out.stat()
                hit = by_inode.get((st.st_dev, st.st_ino))
        if hit is not None:
            raise InputError(f"{out}: would write over the input {hit}; choose another output")
