"""The project explains itself: no docstring or document points outside the repository, and
every reference to a section of docs/conventions.md names a section that exists."""

import re

from conftest import REPO

OUTSIDE = ("DESIGN.md", "FIELD_NOTES", "../shared")


def project_texts():
    for folder in ("satsplat_addon", "headless", "tests", "bench", "tools", "docs"):
        for path in sorted((REPO / folder).rglob("*")):
            if path.suffix in (".py", ".md") and "__pycache__" not in path.parts:
                yield path
    yield from (REPO / "README.md", REPO / "Makefile", REPO / "pyproject.toml", REPO / "blender_manifest.toml")


def test_nothing_points_outside_the_repository():
    hits = [f"{p.relative_to(REPO)}: {word}" for p in project_texts() for word in OUTSIDE
            if word in p.read_text(encoding="utf-8") and p.name != "test_docs.py"]
    assert hits == []


def test_references_to_the_conventions_name_its_sections():
    sections = set(re.findall(r"^## (.+)$", (REPO / "docs" / "conventions.md").read_text(), re.M))
    refs = {(p.relative_to(REPO), m) for p in project_texts()
            for m in re.findall(r'docs/conventions\.md, "([^"]+)"', p.read_text(encoding="utf-8"))}
    assert refs, "no references found: the pattern is wrong"
    assert {(p, m) for p, m in refs if m not in sections} == set()
