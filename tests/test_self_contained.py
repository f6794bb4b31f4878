"""The repository stands alone: no file points at notes or paths outside it.

Every text file the repository holds (git's tracked and not-ignored files, or a
walk of the tree where git is not available) is read once and checked for:

- mentions of places outside the repository (a sibling ``shared`` folder, the
  machine's work tree) and of design notes kept outside it;
- paths of pages under ``docs/`` that do not exist in the repository;
- section references (a page under ``docs/``, or the README, then a comma or a
  space and a section name in double quotes, more joined by "and") whose
  section is not a heading of that page.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SKIP_DIRS = {".git", "runs", "build", "dist", "node_modules", ".venv", "venv", "__pycache__", ".pytest_cache",
             ".mypy_cache", ".ruff_cache", ".tox", ".eggs"}

# Spelled in pieces so that this file does not mention what it forbids.
FORBIDDEN = (
    ("a sibling shared folder", re.compile(re.escape("..") + "/" + "shared"), "/" + "shared"),
    ("the machine's work tree", re.compile(r"(?<![\w.-])/" + "work" + "/"), "/" + "work"),
    ("notes kept outside the repository", re.compile("DESIGN" + r"\.md"), "DESIGN"),
    ("notes kept outside the repository", re.compile("PAPER" + "_MODEL"), "_MODEL"),
    ("notes kept outside the repository", re.compile("PX4" + "_PROFILE"), "_PROFILE"),
)
# A page under docs/, unless it is the tail of a longer path or URL (another project's docs/ folder, named as such).
DOCS_PATH = re.compile(r"(?<![\w./:-])(docs/[\w./-]*?\.md)(?![\w/-])")
QUOTED = r'"([^"\n]+)"'
SECTIONS = rf'`?(?:,\s*|\s+){QUOTED}((?:\s*(?:,|and)\s*{QUOTED})*)'
SECTION_REF = re.compile(r"(?<![\w./:-])(docs/[\w./-]*?\.md|README(?:\.md)?)" + SECTIONS)
HEADING = re.compile(r"^#{1,6}\s+(.+?)\s*#*\s*$", re.MULTILINE)


def repository_files(root: Path = ROOT) -> list[Path]:
    """The files the repository holds: tracked and untracked-but-not-ignored, else a walk of the tree."""
    if (root / ".git").exists() and shutil.which("git"):
        listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                                cwd=root, capture_output=True, check=True).stdout
        return [root / name for name in sorted(set(listed.decode().split("\0"))) if name]
    found = []
    for path in sorted(root.rglob("*")):
        parts = path.relative_to(root).parts
        if path.is_file() and not any(p in SKIP_DIRS or p.endswith(".egg-info") for p in parts):
            found.append(path)
    return found


def text_of(path: Path) -> str | None:
    try:
        data = path.read_bytes()
    except OSError:  # deleted in the working tree but still tracked
        return None
    if b"\0" in data:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def headings(root: Path, name: str, cache: dict[str, set[str] | None]) -> set[str] | None:
    if name not in cache:
        target = root / ("README.md" if name.startswith("README") else name)
        text = text_of(target) if target.is_file() else None
        cache[name] = None if text is None else {h.strip("*_` ") for h in HEADING.findall(text)}
    return cache[name]


def violations(root: Path = ROOT, files: list[Path] | None = None) -> list[str]:
    found: list[str] = []
    cache: dict[str, set[str] | None] = {}
    for path in repository_files(root) if files is None else files:
        text = text_of(path)
        if text is None:
            continue
        where = path.relative_to(root).as_posix()

        def line_of(offset: int) -> int:
            return text.count("\n", 0, offset) + 1

        for what, pattern, hint in FORBIDDEN:
            if hint not in text:  # a substring test first: the patterns cost 20x more on the large data files
                continue
            for match in pattern.finditer(text):
                found.append(f"{where}:{line_of(match.start())}: {what}: {match.group(0)!r}")
        if "docs/" not in text and "README" not in text:
            continue
        for match in DOCS_PATH.finditer(text):
            if not (root / match.group(1)).is_file():
                found.append(f"{where}:{line_of(match.start())}: no such file in the repository: {match.group(1)}")
        for match in SECTION_REF.finditer(text):
            target = match.group(1)
            titles = headings(root, target, cache)
            if titles is None:
                continue  # a missing docs file is reported above
            names = [match.group(2), *re.findall(QUOTED, match.group(3) or "")]
            for name in names:
                if name not in titles:
                    found.append(f"{where}:{line_of(match.start())}: {target} has no section {name!r}")
    return found


def test_no_file_points_outside_the_repository():
    assert violations() == []


def test_it_looked_at_the_repository():
    files = repository_files()
    names = {f.relative_to(ROOT).as_posix() for f in files}
    assert {"README.md", "docs/paper-model.md", "docs/design.md", "sim/config.py"} <= names
    assert not any(name.startswith(".git/") for name in names)


def ref(page: str, *sections: str) -> str:
    """A section reference as a module would write it (built here, so this file holds none)."""
    return page + ", " + " and ".join(f'"{name}"' for name in sections)


@pytest.mark.parametrize("line, reason", [
    ("see " + ".." + "/shared/notes.txt", "shared folder"),
    ("# (" + "DESIGN" + '.md, "MAVLink profile")', "outside the repository"),
    ("PAPER" + "_MODEL.md says so", "outside the repository"),
    ("PX4" + "_PROFILE.md", "outside the repository"),
    ("read /" + "work/shared/x", "work tree"),
    ("see docs/" + "no-such-page.md", "no such file"),
    (ref("docs/paper-model.md", "No such section"), "has no section"),
    (ref("docs/design.md", "Layers", "Nor this one"), "has no section"),
    (ref("README", "Not a heading of the README"), "has no section"),
])
def test_a_violation_is_found(tmp_path, line, reason):
    for name in ("README.md", "docs/paper-model.md", "docs/design.md"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes((ROOT / name).read_bytes())
    bad = tmp_path / "module.py"
    bad.write_text(f'"""A module."""\n\n# {line}\n')
    found = violations(tmp_path, [bad])
    assert len(found) >= 1 and all(reason in f for f in found), found
    assert found[0].startswith("module.py:3: ")


@pytest.mark.parametrize("line", [
    ref("docs/paper-model.md", "Case-study world"),
    ref("`docs/design.md`", "Import direction"),
    ref("docs/paper-model.md", "What the authors' code actually computed", "Calibration"),
    ref("README", "Reproducing the paper"),
    "README" + ' "Reproducing the paper"',
    "PX4's page (`PX4-Autopilot/docs/en/flight_modes/offboard.md`)",
    "https://example.org/docs/anything.md",
    "the design.md of another project, docs/px4.md",
])
def test_a_good_reference_passes(tmp_path, line):
    for name in ("README.md", "docs/paper-model.md", "docs/design.md", "docs/px4.md"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes((ROOT / name).read_bytes())
    good = tmp_path / "module.py"
    good.write_text(f"# {line}\n")
    assert violations(tmp_path, [good]) == []
