"""The generated reference pages are up to date."""

from __future__ import annotations

import pytest

from pumactl.app import docs

from .conftest import ROOT


@pytest.mark.parametrize("name", sorted(docs.PAGES))
def test_generated_page_is_current(name):
    committed = (ROOT / "docs" / name).read_text(encoding="utf-8")
    assert committed == docs.PAGES[name](), f"run: python -m pumactl.app.docs  ({name} is stale)"


def test_every_module_over_400_lines_says_why_in_the_architecture_page():
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    page = (root / "docs" / "architecture.md").read_text()
    section = page.split("## Modules over 400 lines, and why", 1)[1].split("\n## ", 1)[0]
    listed = dict(re.findall(r"^\| `([^`]+)` \| (\d+) \|", section, re.M))
    long = {str(p.relative_to(root)): len(p.read_text().splitlines())
            for package in ("pumactl", "hdl_gen") for p in (root / package).rglob("*.py")}
    long = {k: n for k, n in long.items() if n > 400}
    assert sorted(long) == sorted(listed), "docs/architecture.md: modules over 400 lines"
    # the figures stay within 10 % of the files (a line count that drifts is re-measured)
    assert all(abs(long[k] - int(listed[k])) <= 0.1 * long[k] for k in long), (long, listed)


def test_the_architecture_page_names_every_module():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    page = (root / "docs" / "architecture.md").read_text()
    modules = sorted(p for package in ("pumactl", "hdl_gen")
                     for p in (root / package).rglob("*.py") if p.name != "__init__.py")
    missing = [str(p.relative_to(root)) for p in modules if p.name not in page]
    assert missing == [], f"add to docs/architecture.md's layout: {missing}"
