"""The output-folder policy (pumactl/io/files.py, pumactl/io/jobs.py): safe names, no
overwrite, atomic writes, plan stamps."""

from __future__ import annotations

import pytest

from pumactl.io import files, jobs
from pumactl.spec import PumactlError


@pytest.mark.parametrize("name", ["../../../../escaped", "/abs/path", "a/b\\c", "..", "",
                                  "x" * 300, ".hidden", "ok-name_1.2"])
def test_a_default_folder_never_leaves_its_root(tmp_path, name):
    folder = jobs.default_folder(tmp_path, "sweeps", name)
    assert folder.parent == tmp_path / "sweeps"
    assert folder.resolve().is_relative_to((tmp_path / "sweeps").resolve())
    assert len(folder.name) <= 16 + 1 + files.MAX_NAME + 3
    assert not folder.name.startswith(".")


def test_two_default_folders_in_one_second_differ(tmp_path):
    a = jobs.default_folder(tmp_path, "sweeps", "same")
    a.mkdir(parents=True)
    b = jobs.default_folder(tmp_path, "sweeps", "same")
    assert a != b and b.name.startswith(a.name)


def test_claim_refuses_content_and_files_but_takes_empty_folders(tmp_path):
    (tmp_path / "empty").mkdir()
    assert jobs.claim(tmp_path / "empty") == tmp_path / "empty"
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("mine")
    with pytest.raises(PumactlError, match="not empty"):
        jobs.claim(tmp_path / "full")
    (tmp_path / "file").write_text("mine")
    with pytest.raises(PumactlError, match="not a folder"):
        jobs.claim(tmp_path / "file")


KIND = jobs.Kind(name="sweep", results="sweeps", work="sweep", resolved="x.resolved.yaml",
                 changed="its spec", made=("runs",))


def test_a_job_folder_is_stamped_and_resumed_only_by_its_own_plan(tmp_path):
    folder = tmp_path / "job"
    job = jobs.open_job(folder, KIND, "abc", "name: x\n", resume=False)
    assert not job.resumed and not job.existed
    first = (folder / KIND.resolved).read_text().splitlines()[0]
    assert first == jobs.PLAN_HASH + "abc"
    with pytest.raises(PumactlError, match="not empty; use --resume to continue that sweep"):
        jobs.open_job(folder, KIND, "abc", "", resume=False)
    assert jobs.open_job(folder, KIND, "abc", "", resume=True).resumed
    with pytest.raises(PumactlError, match="holds a different sweep \\(its spec changed"):
        jobs.open_job(folder, KIND, "other", "", resume=True)
    with pytest.raises(PumactlError, match="no sweep to resume there"):
        jobs.open_job(tmp_path / "missing", KIND, "abc", "", resume=True)
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "mine.txt").write_text("x")
    with pytest.raises(PumactlError, match="not a pumactl sweep folder"):
        jobs.open_job(tmp_path / "foreign", KIND, "abc", "", resume=True)
    assert (tmp_path / "foreign" / "mine.txt").read_text() == "x"


def test_an_abandoned_job_removes_what_it_made_and_nothing_else(tmp_path):
    new = jobs.open_job(tmp_path / "new", KIND, "h", "", resume=False)
    (new.folder / "runs").mkdir()
    new.abandon()
    assert not (tmp_path / "new").exists()
    (tmp_path / "given").mkdir()  # an empty --out the user made stays
    given = jobs.open_job(tmp_path / "given", KIND, "h", "", resume=False)
    (given.folder / "runs").mkdir()
    given.abandon()
    assert (tmp_path / "given").is_dir() and not any((tmp_path / "given").iterdir())
    again = jobs.open_job(tmp_path / "given", KIND, "h", "", resume=False)
    (again.folder / "notes.txt").write_text("someone else's")  # not ours: kept, and the folder
    again.abandon()
    assert (tmp_path / "given" / "notes.txt").exists()
    jobs.open_job(tmp_path / "kept", KIND, "h", "", resume=False)
    resumed = jobs.open_job(tmp_path / "kept", KIND, "h", "", resume=True)
    resumed.abandon()  # a resumed job's folder is never cleaned
    assert (tmp_path / "kept" / KIND.resolved).exists()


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
