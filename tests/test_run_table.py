"""The parent's compact forms of a sweep: the run table (metrics in a file, by column),
the plan's run sequence (later Monte Carlo samples kept by id) and the plan stamp
hashed as it is written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pumactl.app import sweep
from pumactl.batch.records import Chunk, RunTable, summary_cells
from pumactl.batch.runs import Runs, Subset
from pumactl.spec import config_hash
from pumactl.spec.schema import to_plain

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _chunk(rng, n, width=7):
    metrics = rng.normal(size=(n, width))
    metrics[rng.random((n, width)) < 0.1] = np.nan
    diverged = rng.random(n) < 0.2
    times, joints = np.where(diverged, rng.random(n), np.nan), np.where(
        diverged, rng.integers(1, 4, n), 0)
    cells = "".join(summary_cells(*row) + "\n" for row in zip(
        diverged.tolist(), times.tolist(), joints.tolist(), metrics.tolist(), strict=True))
    return Chunk(b"", metrics, diverged, times, joints, (), cells.encode())


def test_rows_put_in_any_order_and_stretch_read_back_by_column_and_cells(tmp_path):
    rng = np.random.default_rng(3)
    n = 101
    expected = np.full((n, 7), np.nan)
    cells = [""] * n
    with RunTable(n, tmp_path) as table:
        order = rng.permutation(n)
        for part in np.array_split(order, 9):   # scattered rows, several stretches each
            chunk = _chunk(rng, len(part))
            table.put(part, chunk)
            expected[part] = chunk.metrics
            for k, line in zip(part, chunk.cells.decode().splitlines(), strict=True):
                cells[k] = line
        assert table.cells(0, n) == cells
        assert cells[0].startswith(("ok,,,", "diverged,"))
        assert table.filled.all()
        for c in range(7):
            np.testing.assert_array_equal(table.column(c), expected[:, c])
        assert table.cells(17, 60) == cells[17:60]
    assert list(tmp_path.iterdir()) == []   # the table's file has no name: nothing is left


def test_a_chunk_of_another_width_is_refused(tmp_path):
    rng = np.random.default_rng(0)
    with RunTable(10, tmp_path) as table:
        table.put(range(5), _chunk(rng, 5))
        with pytest.raises(ValueError, match="one joint count"):
            table.put(range(5, 10), _chunk(rng, 5, width=9))


def test_the_compact_runs_are_the_runs_and_the_stamp_is_the_hash_of_every_id(tmp_path):
    spec = tmp_path / "mc.yaml"
    spec.write_text(f"name: mc\nbase: {CONFIGS / 'step_noise.yaml'}\n"
                    "grid: {controller.K: [20, 30]}\n"
                    "monte_carlo: {samples: 40, seed: 5, plant: true, noise: true}\n")
    plan = sweep.load(spec)
    full = sweep.load(spec, fast=False)
    assert isinstance(plan.runs, Runs) and len(plan.runs) == 80
    listed = list(plan.runs)
    for k in (0, 1, 39, 40, 41, 79, -1):
        a, b = plan.runs[k], full.runs[k]
        assert (a.index, a.group, a.sample, a.values, a.run_id) == \
            (b.index, b.group, b.sample, b.values, b.run_id)
        assert a.scenario == b.scenario and a.batch_key == b.batch_key
        assert listed[k].run_id == a.run_id
    assert [r.run_id for r in plan.runs[38:43]] == [r.run_id for r in full.runs[38:43]]
    with pytest.raises(IndexError):
        plan.runs[80]
    sub = Subset(plan.runs, [1, 40, 79])
    assert [r.index for r in sub] == [1, 40, 79] and sub[1].run_id == full.runs[40].run_id
    stamp = config_hash({"spec": to_plain(plan.spec), "runs": [r.run_id for r in full.runs]})
    assert sweep.plan_hash(plan) == stamp
