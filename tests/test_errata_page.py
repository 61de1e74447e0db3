"""docs/errata.md stays true to the repository: every test, module and file it names exists,
every reference to one of its sections (the page's path, '#', the section's id) in the code,
the tests and the README exists, and nothing points at the reading notes the repository does
not ship."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "errata.md"
TEXT = PAGE.read_text()
SECTIONS = set(re.findall(r'<a id="([\w-]+)"></a>', TEXT))


def repository_texts() -> dict[Path, str]:
    files = [ROOT / "README.md", *ROOT.glob("config/**/*.yaml"),
             *(p for d in ("uarm_ros", "uarm_msgs_py", "tests", "bench") for p in
               (ROOT / d).rglob("*.py"))]
    return {p: p.read_text() for p in files}


def test_every_test_the_page_names_exists():
    named, current = [], None
    for file, func in re.findall(r"`(tests/[\w/]+\.py)?::(\w+)`", TEXT):
        current = file or current
        named.append((current, func))
    assert len(named) >= 50                      # the pattern finds them (60 today)
    missing = [f"{f}::{n}" for f, n in named
               if f"def {n}(" not in (ROOT / f).read_text()]
    assert missing == []


def test_every_module_and_file_the_page_names_exists():
    paths = set(re.findall(r"`((?:uarm_ros|config|tests)/[\w/.]+\.(?:py|yaml))", TEXT))
    assert len(paths) > 20
    assert sorted(p for p in paths if not (ROOT / p).exists()) == []


def test_every_reference_to_the_page_points_at_one_of_its_sections():
    refs = {(path.relative_to(ROOT).as_posix(), anchor)
            for path, text in repository_texts().items()
            for anchor in re.findall(r"docs/errata\.md#([\w-]+)", text)}
    assert len(refs) >= 10
    assert sorted(r for r in refs if r[1] not in SECTIONS) == []
    inner = set(re.findall(r"\]\(#([\w-]+)\)", TEXT))
    assert inner <= SECTIONS and len(SECTIONS) == TEXT.count('<a id="')


def test_nothing_points_at_the_reading_notes_outside_the_repository():
    pointing = sorted(path.relative_to(ROOT).as_posix()
                      for path, text in repository_texts().items()
                      if "SEED-NOTES" in text and path != Path(__file__).resolve())
    assert pointing == []
