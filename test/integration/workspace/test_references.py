"""The project stands alone: every document it points to is in the repository."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

#: Names of notes that live outside the repository; none may be cited.
OUTSIDE = re.compile(r"reading notes|paper-notes|\.\./shared/|design/architecture")
#: A path to a document of the repository, as code and docs cite them.
DOC_PATH = re.compile(r"(?<![\w/.-])((?:docs|src/[\w]+)/[\w./-]+\.(?:md|yaml|txt))")
#: A relative Markdown link target.
MD_LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def _tracked_text_files(root: Path) -> list[Path]:
    out = subprocess.run(["git", "ls-files", "-z"], cwd=root, capture_output=True,
                         check=True).stdout.decode().split("\0")
    files = []
    for name in filter(None, out):
        path = root / name
        if path.is_file() and path.suffix in {".py", ".md", ".yaml", ".cfg", ".txt", ".sh",
                                              ".xml", ".ini", ".toml", ""}:
            files.append(path)
    return files


@pytest.fixture(scope="module")
def texts(repo_root: Path) -> dict[Path, str]:
    result = {}
    for path in _tracked_text_files(repo_root):
        try:
            result[path] = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
    return result


def test_no_reference_to_notes_outside_the_repository(texts, repo_root):
    this = Path(__file__).resolve()
    found = [f"{p.relative_to(repo_root)}:{n}: {line.strip()}"
             for p, text in texts.items() if p.resolve() != this
             for n, line in enumerate(text.splitlines(), 1) if OUTSIDE.search(line)]
    assert not found, "references to documents outside the repository:\n" + "\n".join(found)


def test_every_cited_document_path_exists(texts, repo_root):
    missing = []
    for path, text in texts.items():
        for n, line in enumerate(text.splitlines(), 1):
            for cited in DOC_PATH.findall(line):
                cited = cited.rstrip(".")
                if "<" in cited or "*" in cited:
                    continue
                if not (repo_root / cited).exists():
                    missing.append(f"{path.relative_to(repo_root)}:{n}: {cited}")
    assert not missing, "cited documents that are not in the repository:\n" + "\n".join(missing)


def test_every_relative_markdown_link_resolves(texts, repo_root):
    missing = []
    for path, text in texts.items():
        if path.suffix != ".md":
            continue
        for n, line in enumerate(text.splitlines(), 1):
            for target in MD_LINK.findall(line):
                if re.match(r"^[a-z]+:", target):
                    continue  # a URL
                if not (path.parent / target).exists():
                    missing.append(f"{path.relative_to(repo_root)}:{n}: {target}")
    assert not missing, "Markdown links to files that do not exist:\n" + "\n".join(missing)


def test_the_patterns_catch_what_they_are_for():
    assert OUTSIDE.search("see the reading notes §4")
    assert OUTSIDE.search("(paper-notes §11)")
    assert DOC_PATH.findall("(docs/paper-errata.md §3)") == ["docs/paper-errata.md"]
    assert MD_LINK.findall("[x](paper-errata.md#s3)") == ["paper-errata.md"]
