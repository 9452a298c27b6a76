"""The output-path rules of every writer: one sanitiser, no symlinks in the tree, no input
overwritten."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from axlebox.errors import InputError
from axlebox.paths import check_not_inputs, output_path, safe_name

HOSTILE = [
    "_r1",
    ".r2",
    "__init__",
    "-rf",
    "..",
    ".",
    "../../etc/passwd",
    "/abs/path",
    "a b\\c=d\x00e",
    "_",
    "fahrzeug-ä",
    "x" * 300,
    ".hidden",
    "_" * 5 + "x",
]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("fals-01", "fals-01"),
        ("fals-01-r000", "fals-01-r000"),
        ("2026-01-01.a_b", "2026-01-01.a_b"),
        ("../../etc", "etc-74ccf3c5"),
        ("_hidden", "hidden-7a1f9c09"),
        ("..", "id-"),
        ("a/b", "a_b-"),
        (7, "7"),
    ],
)
def test_safe_name(text: object, expected: str) -> None:
    got = safe_name(text, what="ride id")
    assert got == expected if not expected.endswith("-") else got.startswith(expected)


@pytest.mark.parametrize("text", HOSTILE)
def test_safe_names_are_visible_plain_and_stable(text: str) -> None:
    name = safe_name(text, what="ride id")
    assert name[0].isascii() and name[0].isalnum()  # never ".", "_" or "-" first
    assert len(name) <= 100 and "/" not in name and name not in (".", "..")
    assert safe_name(name, what="ride id") == name  # cleaning twice changes nothing


def test_distinct_ids_stay_distinct() -> None:
    names = {safe_name(t, what="ride id") for t in [*HOSTILE, "a/b", "a_b", "r1", "_r1"]}
    assert len(names) == len(HOSTILE) + 3  # "_r1" twice


@pytest.mark.parametrize("text", ["", "   ", None, "\t\n"])
def test_an_empty_id_is_refused(text: object) -> None:
    with pytest.raises(InputError, match=r"^route id is empty; cannot name a file after it$"):
        safe_name(text, what="route id")


def test_output_path_refuses_symlinks_below_the_root(tmp_path: Path) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    root = tmp_path / "out"
    (root / "a").mkdir(parents=True)
    assert output_path(root, "a", "b", "f.parquet") == root / "a" / "b" / "f.parquet"
    (root / "a" / "link").symlink_to(elsewhere)
    with pytest.raises(InputError, match=r"link is a symbolic link inside the output directory"):
        output_path(root, "a", "link", "f.parquet")
    (root / "f.json").symlink_to(elsewhere / "f.json")
    with pytest.raises(InputError, match=r"f\.json is a symbolic link"):
        output_path(root, "f.json")
    # the root itself may be a link
    (tmp_path / "root-link").symlink_to(root)
    assert output_path(tmp_path / "root-link", "a", "x") == tmp_path / "root-link" / "a" / "x"


@pytest.mark.parametrize("part", ["..", ".", "", "a/b", "a\\b", "a\x00b"])
def test_output_path_takes_plain_names_only(tmp_path: Path, part: str) -> None:
    with pytest.raises(InputError, match="is not a plain file name"):
        output_path(tmp_path, "rides", part)


def test_check_not_inputs(tmp_path: Path) -> None:
    a = tmp_path / "a.parquet"
    a.write_bytes(b"x")
    check_not_inputs([tmp_path / "m.json"], [a, None])
    with pytest.raises(InputError, match=r"a\.parquet: would write over the input .*a\.parquet"):
        check_not_inputs([tmp_path / "sub" / ".." / "a.parquet"], [a])
    (tmp_path / "link.parquet").symlink_to(a)
    with pytest.raises(InputError, match="would write over the input"):
        check_not_inputs([a], [tmp_path / "link.parquet"])
    os.link(a, tmp_path / "hard.parquet")
    with pytest.raises(InputError, match="would write over the input"):
        check_not_inputs([tmp_path / "hard.parquet"], [a])
