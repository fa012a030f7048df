"""The manuals live in docs/: module docstrings stay short, and the links between the README and
the pages of docs/ lead somewhere (a file that exists, a heading it has)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: The longest module docstring, in lines: a summary and where the manual is.
MAX_DOCSTRING_LINES = 25
#: Modules whose long docstring is being rewritten on another branch (generic.py and server.py
#: on wt-drake, robustness.py on wt-push): moved to docs/ once that branch is merged, then
#: taken off this list.
PENDING = {"ocra_drake/robots/generic.py", "ocra_drake/robustness.py", "ocra_drake/server.py"}
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]


def module_docstring_lines(path: Path) -> int:
    docstring = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")), clean=False)
    return 0 if docstring is None else docstring.count("\n") + 1


def test_no_module_docstring_is_a_manual():
    long = {
        str(path.relative_to(REPO)): lines
        for path in sorted((REPO / "ocra_drake").rglob("*.py"))
        if (lines := module_docstring_lines(path)) > MAX_DOCSTRING_LINES
    }
    assert set(long) <= PENDING, {k: v for k, v in long.items() if k not in PENDING}


def github_anchor(heading: str) -> str:
    """The anchor GitHub gives a Markdown heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)
    return {github_anchor(m.group(1)) for m in re.finditer(r"^#+ (.*)$", text, re.M)}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_the_links_of_a_page_lead_to_a_file_and_a_heading(page):
    text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)
    links = [m.group(1) for m in re.finditer(r"\]\(([^)\s]+)\)", text)]
    broken = []
    for link in links:
        if re.match(r"[a-z]+:", link):
            continue  # a URL
        path, _, anchor = link.partition("#")
        target = (page.parent / path).resolve() if path else page
        if not target.exists():
            broken.append(f"{link}: no such file")
        elif anchor and target.suffix == ".md" and anchor not in anchors(target):
            broken.append(f"{link}: no such heading in {target.name}")
    assert not broken, broken


def test_every_page_of_docs_is_linked_from_the_readme():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    unlinked = [p.name for p in PAGES[1:] if f"](docs/{p.name}" not in readme]
    assert not unlinked, unlinked
