"""``--resume`` trusts nothing it did not check: sweep records carry a checksum and every
field is validated on read; a tune checkpoint line is validated past its checksum. A
damaged record is run again with one line; a damaged checkpoint is refused in one line.
Nothing damaged reaches ``summary.csv`` or ``history.csv``."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from pumactl.analysis.objective import Score
from pumactl.app import sweep
from pumactl.io.store import LOG, check_record, read_log, read_record
from pumactl.io.tune_files import CHECKPOINT, Generation, _checksum, read_checkpoint
from pumactl.spec import PumactlError

from .record_log import as_legacy, record_lines, recorded_ids
from .test_sweep import SMALL, write_spec


def _rechecksummed(record: dict) -> str:
    """A record edited and its checksum recomputed, as a careful vandal would."""
    body = {k: v for k, v in record.items() if k != "sha256"}
    text = json.dumps(body, separators=(",", ":"))
    return f'{text[:-1]},"sha256":"{hashlib.sha256(text.encode()).hexdigest()}"}}\n'


def _a_record(tmp_path) -> tuple[dict, str]:
    spec = write_spec(tmp_path, SMALL.replace("samples: 2", "samples: 1"))
    plan = sweep.load(spec)
    out = tmp_path / "one"
    sweep.run_sweep(plan, out, executor="serial", plots=False)
    record = json.loads(record_lines(out)[0])
    return record, record["run_id"]


def test_every_field_is_checked_past_the_checksum(tmp_path):
    record, rid = _a_record(tmp_path)
    assert check_record(record, rid) == ""

    def edited(change) -> str:
        r = json.loads(json.dumps(record))
        change(r)
        return check_record(json.loads(_rechecksummed(r)), rid)

    def nan(r):
        r["metrics"]["rms_error"] = float("nan")
    assert "is not a finite number" in edited(nan)

    def lots(r):
        r["status"] = r["metrics"]["status"] = "lots"
    assert "status 'lots'" in edited(lots)

    def short(r):
        r["metrics"]["joints"]["iae"] = r["metrics"]["joints"]["iae"][:2]
    assert "has 2 joints" in edited(short)

    def words(r):
        r["metrics"]["joints"]["iae"] = ["a", "b", "c"]
    assert "not a list of finite numbers" in edited(words)
    assert "names run" in edited(lambda r: r.update(run_id="0" * 16))
    assert "no checksum" in check_record({k: v for k, v in record.items() if k != "sha256"},
                                         rid)
    tampered = dict(record, index=record["index"] + 1)
    assert "checksum does not match" in check_record(tampered, rid)


def test_damaged_records_of_an_older_pumactl_are_run_again_and_the_summary_is_the_undamaged_one(
        tmp_path):
    spec = write_spec(tmp_path, SMALL)
    plan = sweep.load(spec)
    clean = tmp_path / "clean"
    sweep.run_sweep(plan, clean, executor="serial", plots=False)
    out = tmp_path / "damaged"
    sweep.run_sweep(plan, out, executor="serial", plots=False)
    paths = as_legacy(out)   # one record file per run, as an older pumactl wrote them
    records = [json.loads(p.read_text()) for p in paths]
    r0 = records[0]
    r0["metrics"]["rms_error"] = float("nan")
    paths[0].write_text(_rechecksummed(r0))
    r1 = records[1]
    r1["status"] = r1["metrics"]["status"] = "lots"
    paths[1].write_text(_rechecksummed(r1))
    old = {k: v for k, v in records[2].items() if k != "sha256"}  # an older pumactl's
    paths[2].write_text(json.dumps(old))
    paths[3].write_text("[" * 100_000 + "]" * 100_000)  # deeper than the parser recurses
    paths[4].write_text(paths[4].read_text()[:100])  # torn
    (out / "summary.csv").unlink()
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        outcome = sweep.run_sweep(plan, out, resume=True, executor="serial", plots=False)
    assert outcome is not None
    line = err.getvalue()
    assert "5 record(s) or chunk(s)" in line and "failed verification" in line, line
    assert (out / "summary.csv").read_bytes() == (clean / "summary.csv").read_bytes()
    assert (out / "aggregate.json").read_bytes() == (clean / "aggregate.json").read_bytes()
    assert sorted(recorded_ids(out)) == sorted(p.stem for p in paths[:5])  # redone, in the log


def _rechunked(log_text: str, change) -> str:
    """The log with ``change(records of chunk 1)`` applied and every record's and footer's
    checksum recomputed, as a careful vandal would."""
    out, block, index = [], [], 0
    for line in log_text.splitlines(keepends=True):
        if not line.startswith('{"chunk":'):
            block.append(line)
            continue
        if index == 1:
            records = [json.loads(x) for x in block]
            change(records)
            block = [_rechecksummed(r) for r in records]
        data = "".join(block)
        footer = json.loads(line)
        footer["chunk"]["sha256"] = hashlib.sha256(data.encode()).hexdigest()
        out += [data, json.dumps(footer, separators=(",", ":")) + "\n"]
        block, index = [], index + 1
    return "".join(out + block)


def _resumed(plan, out) -> str:
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        sweep.run_sweep(plan, out, resume=True, executor="serial", plots=False)
    return err.getvalue()


def test_a_damaged_chunk_is_run_again_whole_and_a_cut_off_one_is_dropped(tmp_path):
    spec = write_spec(tmp_path, SMALL)   # 16 runs in chunks of at most 3
    plan = sweep.load(spec)
    clean = tmp_path / "clean"
    sweep.run_sweep(plan, clean, executor="serial", plots=False)
    chunks, _, failed = read_log(clean / LOG)
    assert not failed and sum(map(len, chunks)) == len(plan.runs) and len(chunks) > 3

    def same_tables(folder):
        for name in ("summary.csv", "aggregate.json"):
            assert (folder / name).read_bytes() == (clean / name).read_bytes(), name

    # one byte of chunk 1 changed (its digest no longer matches), and the log cut off
    # in the middle of its last chunk, as a sweep killed while writing it leaves it
    out = tmp_path / "damaged"
    sweep.run_sweep(plan, out, executor="serial", plots=False)
    text = (out / LOG).read_text()
    lines = text.splitlines(keepends=True)
    second = len(chunks[0]) + 1                      # chunk 1's first record line
    lines[second] = lines[second].replace('"status":"ok"', '"status":"ok" ', 1)
    cut = "".join(lines)
    cut = cut[:cut.rindex('{"chunk":') - 40]         # inside the last chunk's last record
    (out / LOG).write_text(cut)
    (out / "summary.csv").unlink()
    said = _resumed(plan, out)
    assert "2 record(s) or chunk(s)" in said and "chunk 1: its checksum does not match" in said
    same_tables(out)
    assert not read_log(out / LOG)[2]               # only verified chunks are left
    assert sorted(recorded_ids(out)) == sorted(r.run_id for r in plan.runs)

    # a chunk whose record and footer were re-checksummed after a NaN went in: refused by
    # what it says, the whole chunk run again
    out = tmp_path / "vandal"
    sweep.run_sweep(plan, out, executor="serial", plots=False)

    def nan(records):
        records[0]["metrics"]["rms_error"] = float("nan")
    (out / LOG).write_text(_rechunked((out / LOG).read_text(), nan))
    (out / "summary.csv").unlink()
    said = _resumed(plan, out)
    assert "chunk 1: run" in said and "is not a finite number" in said, said
    same_tables(out)


def test_one_runs_record_reads_back_from_the_log(tmp_path):
    spec = write_spec(tmp_path, SMALL.replace("samples: 2", "samples: 1"))
    plan = sweep.load(spec)
    out = tmp_path / "one"
    sweep.run_sweep(plan, out, executor="serial", plots=False)
    rid = plan.runs[3].run_id
    record = read_record(out, rid)
    assert record["run_id"] == rid and record["index"] == 3 and "sha256" not in record
    with pytest.raises(PumactlError, match="no verified record of run 'nope'"):
        read_record(out, "nope")
    assert len(record_lines(out)) == len(plan.runs)


def _generation(index: int, **score) -> Generation:
    s = {"objectives": np.array([0.5]), "terms": {"rms_error": 0.5}, "violation": 0.0,
         "diverged": 0, **score}
    return Generation(index, np.array([[0.25, 0.75], [0.5, 0.5]]),
                      [Score(**s), Score(**s)])


def _line(content: dict) -> str:
    content.pop("sha256", None)
    return json.dumps({**content, "sha256": _checksum(content)})


@pytest.mark.parametrize("change, said", [
    (lambda d: d.update(generation=999), "it says generation 999, where line 2 holds "
     "generation 1"),
    (lambda d: d["scores"][0].update(diverged="lots"), "diverged 'lots' is not a count"),
    (lambda d: d["scores"][0].update(violation=-1), "violation -1 is not a finite number"),
    (lambda d: d["scores"][0].update(objectives=[float("nan")]), "are not finite numbers"),
    (lambda d: d["scores"][0].update(diverged=3), "3 diverged samples in a feasible score"),
    (lambda d: d.update(u=[[0.25, 7.0], [0.5, 0.5]]), "not rows of numbers in the unit box"),
    (lambda d: d.update(u=[[0.25], [0.5]]), "have 1 parameters, the first generation's 2"),
    (lambda d: d.update(generation=True), "generation True is not a count"),
])
def test_a_rechecksummed_checkpoint_line_that_no_search_could_write_is_refused(
        tmp_path, change, said):
    first = _generation(0).to_json()
    second = json.loads(_generation(1).to_json())
    change(second)
    (tmp_path / CHECKPOINT).write_text(first + "\n" + _line(second) + "\n")
    with pytest.raises(PumactlError) as caught:
        read_checkpoint(tmp_path)
    assert "line 2 is not a finished generation" in str(caught.value)
    assert said in str(caught.value), str(caught.value)


def test_an_intact_checkpoint_reads_back_exactly(tmp_path):
    lines = [_generation(0).to_json(), _generation(1, violation=0.5, diverged=1,
                                                   objectives=np.array([np.nan])).to_json()]
    (tmp_path / CHECKPOINT).write_text("\n".join(lines) + "\n")
    done = read_checkpoint(tmp_path)
    assert [g.index for g in done] == [0, 1] and done[1].scores[0].diverged == 1
    assert [g.to_json() for g in done] == lines


def test_a_checkpoint_nested_past_the_parser_is_one_line(tmp_path):
    (tmp_path / CHECKPOINT).write_text("[" * 100_000 + "\n")
    with pytest.raises(PumactlError, match="line 1 is not a finished generation"):
        read_checkpoint(tmp_path)
