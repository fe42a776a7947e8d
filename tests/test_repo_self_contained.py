"""The repository stands alone: no file refers to material outside it.

A user of the package has only the repo; what they need is in docs/ (theory.md,
architecture.md). The patterns are assembled at run time so this file does not match itself.
"""

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUTSIDE = [
    "THEORY" + ".md",
    "DESIGN" + ".md",
    "ANCHORS" + ".md",
    "../" + "shared",
    "/work/" + "shared",
]
SKIP_PARTS = {".git", ".venv", "out", "__pycache__", ".pytest_cache", ".hypothesis", ".ruff_cache"}


def _repo_files() -> list[Path]:
    try:
        listed = subprocess.run(
            ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.split()
        files = [ROOT / f for f in listed]
    except (OSError, subprocess.CalledProcessError):  # not a git checkout (an sdist)
        files = [p for p in ROOT.rglob("*") if p.is_file()]
    return [p for p in files if p.is_file() and not SKIP_PARTS & set(p.relative_to(ROOT).parts)]


def test_no_repo_file_refers_outside_the_repo():
    pattern = re.compile("|".join(re.escape(s) for s in OUTSIDE))
    hits = []
    for path in _repo_files():
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue  # binary (pictures)
        for n, line in enumerate(text.splitlines(), 1):
            if pattern.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not hits, "references outside the repo:\n" + "\n".join(hits)


def test_docs_links_point_at_files_that_exist():
    """Every relative markdown link in README.md and docs/*.md resolves inside the repo."""
    link = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
    missing = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for target in link.findall(page.read_text()):
            if "://" in target:
                continue
            if not (page.parent / target).exists():
                missing.append(f"{page.relative_to(ROOT)} -> {target}")
    assert not missing, missing
