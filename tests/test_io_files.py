"""The output-folder policy (pumactl/io/files.py): safe names, no overwrite, atomic writes."""

from __future__ import annotations

import pytest

from pumactl.io import files
from pumactl.spec import PumactlError


@pytest.mark.parametrize("name", ["../../../../escaped", "/abs/path", "a/b\\c", "..", "",
                                  "x" * 300, ".hidden", "ok-name_1.2"])
def test_a_default_folder_never_leaves_its_root(tmp_path, name):
    folder = files.default_folder(tmp_path, "sweeps", name)
    assert folder.parent == tmp_path / "sweeps"
    assert folder.resolve().is_relative_to((tmp_path / "sweeps").resolve())
    assert len(folder.name) <= 16 + 1 + files.MAX_NAME + 3
    assert not folder.name.startswith(".")


def test_two_default_folders_in_one_second_differ(tmp_path):
    a = files.default_folder(tmp_path, "sweeps", "same")
    a.mkdir(parents=True)
    b = files.default_folder(tmp_path, "sweeps", "same")
    assert a != b and b.name.startswith(a.name)


def test_claim_refuses_content_and_files_but_takes_empty_folders(tmp_path):
    (tmp_path / "empty").mkdir()
    assert files.claim_folder(tmp_path / "empty") == tmp_path / "empty"
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("mine")
    with pytest.raises(PumactlError, match="not empty"):
        files.claim_folder(tmp_path / "full")
    (tmp_path / "file").write_text("mine")
    with pytest.raises(PumactlError, match="not a folder"):
        files.claim_folder(tmp_path / "file")


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "table.csv"
    target.write_text("old")

    def broken(tmp):
        tmp.write_text("half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        files.write_with(target, broken)
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["table.csv"]


def test_a_staged_folder_appears_whole_or_not_at_all(tmp_path):
    final = tmp_path / "out"
    with pytest.raises(RuntimeError), files.staged_folder(final) as tmp:
        (tmp / "a").write_text("1")
        raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []
    with files.staged_folder(final) as tmp:
        (tmp / "a").write_text("1")
    assert [p.name for p in final.iterdir()] == ["a"] and len(list(tmp_path.iterdir())) == 1
