"""The generated reference pages are up to date."""

from __future__ import annotations

import pytest

from pumactl.app import docs

from .conftest import ROOT


@pytest.mark.parametrize("name", sorted(docs.PAGES))
def test_generated_page_is_current(name):
    committed = (ROOT / "docs" / name).read_text(encoding="utf-8")
    assert committed == docs.PAGES[name](), f"run: python -m pumactl.app.docs  ({name} is stale)"
