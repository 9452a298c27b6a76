"""Lazy re-exports for a package's ``__init__`` (PEP 562).

A package that re-exports its modules' public names would import every module, and every
library they use, the moment any of its modules is imported: ``axlebox.export.thresholds``
would cost scipy, pandas and pyarrow.dataset. With :func:`lazy_exports` a re-exported name is
imported from its module on first use, then kept; type checkers read the names from the
package's ``if TYPE_CHECKING:`` imports.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str,
    modules: Mapping[str, Sequence[str]] | None = None,
    *,
    renamed: Mapping[str, tuple[str, str]] | None = None,
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``: each name of ``modules[m]`` comes from
    module ``m`` when first asked for, each ``renamed[name] = (module, attribute)`` from that
    module's ``attribute``."""
    where = {n: (m, n) for m, names in (modules or {}).items() for n in names}
    where |= dict(renamed or {})

    def __getattr__(name: str) -> Any:
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module, attribute = where[name]
        value = getattr(importlib.import_module(module), attribute)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(where) | set(vars(sys.modules[package])))

    return __getattr__, __dir__
