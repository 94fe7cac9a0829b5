"""Every relative link in the repository's Markdown files resolves: to a file or directory of
the repository, and, where it names a heading (`file.md#heading`, `#heading`), to a heading of
that file. A clone holds everything its documents point to."""

import re
import subprocess
from pathlib import Path

import pytest

from conftest import REPO

# [text](target "title") and ![alt](target); the target ends at a space or the parenthesis.
INLINE = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
# [label]: target
REFERENCE = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$", re.MULTILINE)
FENCE = re.compile(r"^\s{0,3}(```|~~~).*?^\s{0,3}\1", re.MULTILINE | re.DOTALL)
CODE_SPAN = re.compile(r"(`+).+?\1", re.DOTALL)
EXTERNAL = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")  # http:, https:, mailto:, …


def markdown_files():
    listed = subprocess.run(["git", "ls-files", "-z", "--", "*.md"], cwd=REPO,
                            capture_output=True, text=True)
    if listed.returncode == 0:
        return sorted(REPO / name for name in listed.stdout.split("\0") if name)
    # Not a git checkout (an unpacked archive): every Markdown file outside the build output.
    skip = {"target", ".git", ".venv"}
    return sorted(p for p in REPO.rglob("*.md") if not skip & set(p.relative_to(REPO).parts))


def prose(text):
    """The text without code blocks and code spans, where brackets are not links."""
    return CODE_SPAN.sub("", FENCE.sub("", text))


def slug(heading):
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = CODE_SPAN.sub(lambda m: m.group(0).strip("`"), heading.strip()).lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(path):
    text = FENCE.sub("", path.read_text(encoding="utf-8"))
    found, seen = set(), {}
    for heading in re.findall(r"^\s{0,3}#{1,6}\s+(.*?)\s*#*\s*$", text, re.MULTILINE):
        base = slug(heading)
        # Repeated headings get -1, -2, … in order.
        n = seen.get(base, 0)
        seen[base] = n + 1
        found.add(base if n == 0 else f"{base}-{n}")
    return found


def links(path):
    text = prose(path.read_text(encoding="utf-8"))
    return INLINE.findall(text) + REFERENCE.findall(text)


def broken_links(path):
    broken, repo = [], REPO.resolve()
    for link in links(path):
        if EXTERNAL.match(link):
            continue
        target, _, anchor = link.partition("#")
        resolved = (path.parent / target).resolve() if target else path
        if not resolved.exists():
            broken.append(f"{link}: no such file")
        elif repo not in (resolved, *resolved.parents):
            broken.append(f"{link}: outside the repository")
        elif anchor and resolved.suffix == ".md" and anchor not in anchors(resolved):
            broken.append(f"{link}: no heading #{anchor} in {resolved.relative_to(repo)}")
    return broken


@pytest.mark.parametrize("path", markdown_files(), ids=lambda p: str(p.relative_to(REPO)))
def test_relative_links_resolve(path):
    assert broken_links(path) == []


def test_the_checker_finds_broken_links(tmp_path, monkeypatch):
    repo = tmp_path / "repo"
    monkeypatch.setitem(globals(), "REPO", repo)
    (repo / "docs").mkdir(parents=True)
    (repo / "docs" / "SPEC.md").write_text("# Spec\n## The `run` command, twice\n## Spec\n")
    (tmp_path / "shared").mkdir()
    (tmp_path / "shared" / "SPEC.md").write_text("# Spec\n")
    page = repo / "README.md"
    page.write_text(
        "[ok](docs/SPEC.md) [ok](docs/SPEC.md#the-run-command-twice) [ok](docs/SPEC.md#spec-1)\n"
        "[ok](#spec) [ok](https://example.org/x.md) `[code](nowhere.md)` ![img](docs/)\n"
        "```\n[fenced](nowhere.md)\n```\n"
        "[gone](docs/MISSING.md) [far](../shared/SPEC.md) [bad](docs/SPEC.md#nope)\n"
        "# Spec\n\n[ref]: docs/missing.txt\n")
    assert broken_links(page) == [
        "docs/MISSING.md: no such file",
        "../shared/SPEC.md: outside the repository",
        "docs/SPEC.md#nope: no heading #nope in docs/SPEC.md",
        "docs/missing.txt: no such file",
    ]
