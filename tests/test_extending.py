"""docs/extending.md stays true: each block marked with a file is that file's text, its
python blocks run in order in one namespace, and its sh blocks run (from the checkout,
with $TMP a fresh folder). They need the example plugin the README installs."""

from __future__ import annotations

import os
import re
import subprocess

import pytest

from .conftest import ROOT, TIMEOUT

PAGE = ROOT / "docs" / "extending.md"
BLOCK = re.compile(r"^```(\w+)(?: file=(\S+))?\n(.*?)^```$", re.S | re.M)


def blocks(kind: str | None = None, with_file: bool = False):
    for lang, path, text in BLOCK.findall(PAGE.read_text(encoding="utf-8")):
        if (kind is None or lang == kind) and bool(path) == with_file:
            yield lang, path, text


def test_every_quoted_block_is_its_files_text():
    quoted = list(blocks(with_file=True))
    assert len(quoted) >= 5
    for _lang, path, text in quoted:
        assert text in (ROOT / path).read_text(encoding="utf-8"), f"{path} no longer holds:\n{text}"


def test_the_python_blocks_run():
    pytest.importorskip("pumactl_super_twisting", reason="the example plugin is not installed")
    namespace: dict = {}
    code = [text for _lang, _path, text in blocks("python")]
    assert len(code) >= 2
    for text in code:
        exec(compile(text, str(PAGE), "exec"), namespace)  # noqa: S102 - our own page


def test_the_shell_blocks_run(tmp_path):
    pytest.importorskip("pumactl_super_twisting", reason="the example plugin is not installed")
    lines = [line for _lang, _path, text in blocks("sh") for line in text.splitlines()
             if line.strip() and not line.startswith("pip install")]  # installed already
    assert len(lines) >= 2
    for line in lines:
        done = subprocess.run(["bash", "-c", line], cwd=ROOT, capture_output=True, text=True,
                              timeout=TIMEOUT, env={**os.environ, "TMP": str(tmp_path)},
                              check=False)
        assert done.returncode == 0, f"{line}\n{done.stdout}\n{done.stderr}"
