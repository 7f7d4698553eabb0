"""The repository carries its own docs: no tracked file points outside it, and the
relative links of ``docs/*.md`` resolve."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs"

# Built by concatenation so this file does not match itself.
FORBIDDEN = ("DESIGN" + ".md", "../" + "shared", "/work/" + "shared")

LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
"""A markdown link ``[text](target "title")``; images (``![...]``) are not links."""


def tracked_files() -> list[Path]:
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    out = subprocess.run(
        ["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True
    ).stdout
    return [REPO / name for name in out.decode().split("\0") if name]


def text_of(path: Path) -> str | None:
    """The file's text, or ``None`` for a binary (a NUL byte) or missing file."""
    try:
        data = path.read_bytes()
    except OSError:  # tracked but deleted in the working tree
        return None
    if b"\0" in data[:8192]:
        return None
    return data.decode("utf-8", errors="replace")


def test_no_tracked_file_points_outside_the_repository():
    offenders = []
    for path in tracked_files():
        text = text_of(path)
        if text is None:
            continue
        for lineno, line in enumerate(text.splitlines(), start=1):
            for needle in FORBIDDEN:
                if needle in line:
                    offenders.append(f"{path.relative_to(REPO)}:{lineno}: {needle}")
    assert not offenders, "references outside the repository:\n" + "\n".join(offenders)


def doc_links() -> list[tuple[Path, str]]:
    return [
        (page, target)
        for page in sorted(DOCS.glob("*.md"))
        for target in LINK.findall(page.read_text())
    ]


def test_docs_exist():
    names = {p.name for p in DOCS.glob("*.md")}
    assert {"README.md", "architecture.md", "keys.md", "evaluation.md"} <= names


def test_docs_relative_links_resolve():
    broken = []
    for page, target in doc_links():
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue  # a URL (http:, mailto:) or an anchor in the same page
        path = target.split("#", 1)[0]
        resolved = (page.parent / path).resolve()
        if not resolved.exists():
            broken.append(f"{page.relative_to(REPO)}: {target}")
        elif REPO not in resolved.parents and resolved != REPO:
            broken.append(f"{page.relative_to(REPO)}: {target} (outside the repository)")
    assert not broken, "broken links:\n" + "\n".join(broken)
