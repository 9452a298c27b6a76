"""The dependency bounds, the lock (constraints.txt) and the lowest set agree with each other."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_REQ = re.compile(r"^([A-Za-z0-9_.-]+)(\[[^\]]*\])?(.*)$")


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _version(text: str) -> tuple[int, ...]:
    return tuple(int(p) for p in re.findall(r"\d+", text.split("+")[0])[:4])


def _bounds() -> dict[str, tuple[str, str, bool]]:
    """name → (lower, upper, runtime) from pyproject.toml."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    out = {}
    groups = [(project["dependencies"], True), (project["optional-dependencies"]["dev"], False)]
    for reqs, runtime in groups:
        for req in reqs:
            m = _REQ.match(req)
            assert m, req
            spec = dict(re.findall(r"(>=|<)\s*([^,\s]+)", m.group(3)))
            assert set(spec) == {">=", "<"}, f"{req}: needs a tested lower and an upper bound"
            out[_norm(m.group(1))] = (spec[">="], spec["<"], runtime)
    return out


def _pins(name: str) -> dict[str, str]:
    pins = {}
    for line in (ROOT / name).read_text().splitlines():
        pkg, sep, version = line.split("#")[0].strip().partition("==")
        if sep:
            pins[_norm(pkg)] = version.strip()
    return pins


def test_every_dependency_has_both_bounds() -> None:
    bounds = _bounds()
    assert {"rerun-sdk", "numba", "pyarrow", "mcap"} <= set(bounds)
    for name, (low, high, _) in bounds.items():
        assert _version(low) < _version(high), name


def test_the_lock_pins_every_dependency_inside_its_bounds() -> None:
    lock = _pins("constraints.txt")
    for name, (low, high, _) in _bounds().items():
        assert name in lock, f"constraints.txt lacks {name}: run `make lock`"
        assert _version(low) <= _version(lock[name]) < _version(high), (
            f"constraints.txt has {name}=={lock[name]}, outside >={low},<{high}: run `make lock`"
        )
    assert "pip" in lock  # the set-up's own pip is part of the tested set


def test_the_oldest_set_is_the_lower_bounds() -> None:
    oldest = _pins("constraints-oldest.txt")
    runtime = {n: b for n, b in _bounds().items() if b[2]}
    assert set(oldest) == set(runtime)
    for name, (low, _, _) in runtime.items():
        pinned, bound = _version(oldest[name]), _version(low)
        assert pinned[: len(bound)] == bound, f"{name}: oldest {oldest[name]} vs >={low}"


@pytest.mark.parametrize("name", ["constraints.txt", "constraints-oldest.txt"])
def test_constraint_files_hold_only_exact_pins(name: str) -> None:
    for line in (ROOT / name).read_text().splitlines():
        line = line.split("#")[0].strip()
        assert not line or re.fullmatch(r"[A-Za-z0-9_.-]+==[A-Za-z0-9_.+!-]+", line), line
