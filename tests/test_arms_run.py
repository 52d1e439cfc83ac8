"""n joints through the core: an arm of plant.arm in run, validate, sweep and tune, its
per-joint keys checked against its joints, and the FPGA commands refusing it."""

from __future__ import annotations

import csv
import json
import shutil

import numpy as np
import pytest

from pumactl import spec
from pumactl.batch import runner
from tests.conftest import CONFIGS

from .record_log import as_legacy

ARMS = CONFIGS / "arms"
SHORT = "sim.duration=0.5"


@pytest.mark.slow  # four whole `pumactl run`s with plots (the fast loop keeps the others)
@pytest.mark.parametrize("name", ["puma560_6dof", "puma560_6dof_fuzzy", "ur5", "ur5_fuzzy"])
def test_each_shipped_arm_scenario_runs_and_writes_six_joints(name, cli, tmp_path):
    result = cli("run", ARMS / f"{name}.yaml", "--set", SHORT, "--out", tmp_path)
    assert result.returncode == 0, result.stderr
    assert "joint 6" in result.stdout and "status: ok" in result.stdout
    folder = next(tmp_path.iterdir())
    header = next(csv.reader((folder / "timeseries.csv").open()))
    assert [h for h in header if h.startswith("q") and h[1:].isdigit()] == \
        [f"q{j}" for j in range(1, 7)]
    metrics = json.loads((folder / "metrics.json").read_text())
    assert all(len(v) == 6 for v in metrics["joints"].values())
    record = json.loads((folder / "run.json").read_text())
    assert record["arm"]["joints"] == [f"joint{j}" for j in range(1, 7)]
    assert {p.name for p in (folder / "figures").iterdir()} >= {"tracking.png", "torque.png"}


def test_a_per_joint_key_of_the_wrong_length_is_one_line(cli, tmp_path):
    result = cli("validate", ARMS / "puma560_6dof.yaml", "--set", "controller.K=[1,2,3]")
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "controller.K: expected a scalar or 6 per-joint values (the arm has 6 joints), " \
        "got 3 values" in result.stderr


def test_validate_names_the_arm(cli):
    result = cli("validate", ARMS / "ur5.yaml")
    assert result.returncode == 0
    assert "arm ur5, 6 joints" in result.stdout


def test_the_paper_defaults_extend_to_an_arm():
    s = spec.from_dict({"plant": {"arm": "puma560_6dof"}})
    assert s.controller.lambda_ == (3.0, 6.0, 6.0, 6.0, 6.0, 6.0)  # the last joint's value
    assert s.controller.K == (30.0,) * 6 and s.sim.qd0 == (0.0,) * 6
    paper = spec.from_dict({})
    assert paper.controller.lambda_ == (3.0, 6.0, 6.0)
    # the arm keys stay out of the paper's arm's resolved config (and so of its hash)
    assert "arm" not in spec.resolved_dict(paper)["plant"]


def test_an_arm_goes_to_the_chip_only_under_a_law_with_a_datapath(cli, tmp_path):
    # the arm is served (configs/fpga_6dof.yaml); its boundary-layer SMC has no datapath
    result = cli("export-vhdl", ARMS / "puma560_6dof.yaml", "--out", tmp_path / "x",
                 "--no-synth")
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "controller.type: the FPGA design is the model-free fuzzy SMC" in result.stderr
    assert not (tmp_path / "x").exists()


def test_an_arm_takes_a_box_but_not_the_akb_corners():
    with pytest.raises(spec.ConfigError, match="plant.uncertainty.mode: 'corner' names the "
                       "AKB constants' corners"):
        spec.from_dict({"plant": {"arm": "ur5", "uncertainty": {"mode": "corner"}}})
    with pytest.raises(spec.ConfigError, match="plant.uncertainty.fraction: 1: an arm's box "
                       "is a relative half-width, below 1"):
        spec.from_dict({"plant": {"arm": "ur5", "uncertainty": {"mode": "uniform",
                                                                  "fraction": 1.0}}})


@pytest.mark.slow  # the numpy chain's loop: 4 s
def test_the_compiled_chain_loop_is_the_numpy_loop():
    s = spec.load(ARMS / "puma560_6dof.yaml", [SHORT])
    fast = runner.run_scenario(s).result
    ref = runner.run_scenario(spec.load(ARMS / "puma560_6dof.yaml",
                                        [SHORT, "sim.engine=numpy"])).result
    assert np.abs(fast.q - ref.q).max() < 1e-10
    assert np.abs(fast.tau - ref.tau).max() < 1e-7


def test_a_runs_bits_do_not_depend_on_its_batch_on_an_arm():
    noise = [SHORT, "disturbance.type=band_limited_noise", "disturbance.amplitude=0.01"]
    runs = [spec.load(ARMS / "ur5.yaml", [*noise, f"seed={k}"]) for k in (1, 2)]
    both = runner.run_batch(runs).result
    alone = runner.run_batch(runs[1:]).result
    assert list(both.status) == ["ok", "ok"]
    assert np.array_equal(both.q[:, 1], alone.q[:, 0])
    assert not np.array_equal(both.q[:, 0], both.q[:, 1])  # the seeds' noises differ


@pytest.mark.parametrize("config,engine", [("arms/ur5.yaml", "auto"),
                                           ("step_noise.yaml", "numpy")])
def test_a_loop_that_keeps_no_series_streams_the_records_metrics(config, engine):
    """The numpy loop without series folds the metrics in per period (no record is
    allocated): the same bits as the metrics of the records, with runs that diverge
    part-way and a batch in which every run diverges."""
    noise = [SHORT, f"sim.engine={engine}", "disturbance.type=band_limited_noise",
             "disturbance.amplitude=0.5"]
    for bound in ("sim.max_abs_qd=0.6", "sim.max_abs_qd=0.01"):
        runs = [spec.load(CONFIGS / config, [*noise, bound, f"seed={k}"]) for k in range(4)]
        kept = runner.run_batch(runs, keep_series=True)
        streamed = runner.run_batch(runs, keep_series=False)
        assert not streamed.result.has_series
        assert list(kept.result.status) == list(streamed.result.status)
        assert "diverged" in kept.result.status
        for name, value in kept.metrics.joints.items():
            assert np.array_equal(value, streamed.metrics.joints[name], equal_nan=True), name
        assert np.array_equal(kept.metrics.rms_error, streamed.metrics.rms_error,
                              equal_nan=True)
    assert set(streamed.result.status) == {"diverged"}


def test_an_arm_file_is_found_beside_its_scenario(cli, tmp_path):
    from tests.test_chain import ARM7

    (tmp_path / "models").mkdir()
    shutil.copy(ARM7, tmp_path / "models" / "arm7.urdf")
    (tmp_path / "arm7.yaml").write_text(
        "plant: {arm: models/arm7.urdf, locked: [j7]}\n"
        "trajectory: {type: quintic, start: 0, final: 0.2, duration: 0.3}\n"
        "controller: {type: boundary_layer, lambda: 5, K: 1, A: 2, phi: 0.2}\n"
        "sim: {duration: 0.4}\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    result = cli("run", tmp_path / "arm7.yaml", "--out", tmp_path / "out", "--no-plots",
                 cwd=elsewhere)
    assert result.returncode == 0, result.stderr
    assert "joint 6" in result.stdout and "joint 7" not in result.stdout  # j7 locked
    resolved = next((tmp_path / "out").iterdir()) / "config.resolved.yaml"
    assert str(tmp_path / "models" / "arm7.urdf") in resolved.read_text()
    again = cli("run", resolved, "--out", tmp_path / "again", "--no-plots", cwd=elsewhere)
    assert again.returncode == 0, again.stderr


@pytest.mark.slow  # 6 runs of 2 s of the 6-DOF arm, then a tune of 48 runs
def test_a_sweep_and_a_tune_on_the_six_dof_arm(cli, tmp_path):
    sweep = cli("sweep", CONFIGS / "sweeps" / "puma560_6dof.yaml", "--out", tmp_path / "s",
                "--no-progress")
    assert sweep.returncode == 0, sweep.stderr
    rows = list(csv.reader((tmp_path / "s" / "summary.csv").open()))
    assert len(rows) == 7 and len({len(r) for r in rows}) == 1
    assert "ss_error_6" in rows[0]
    # resumed after losing two records (an older pumactl's folder): the same bytes
    whole = (tmp_path / "s" / "summary.csv").read_bytes()
    for record in as_legacy(tmp_path / "s")[:2]:
        record.unlink()
    (tmp_path / "s" / "summary.csv").unlink()
    again = cli("sweep", CONFIGS / "sweeps" / "puma560_6dof.yaml", "--out", tmp_path / "s",
                "--resume", "--no-progress")
    assert again.returncode == 0 and "4 reused" in again.stdout + again.stderr
    assert (tmp_path / "s" / "summary.csv").read_bytes() == whole
    tune = cli("tune", CONFIGS / "tune" / "puma560_6dof.yaml", "--out", tmp_path / "t",
               "--no-plots")
    assert tune.returncode == 0, tune.stderr
    best = spec.load(tmp_path / "t" / "best.yaml")
    assert len(best.controller.lambda_) == 6 and best.plant.arm == "puma560_6dof"


def test_a_quintic_through_via_points_stops_at_each_and_is_smooth():
    from pumactl.sim import trajectories

    s = spec.from_dict({"plant": {"arm": "puma560_6dof"}, "trajectory": {
        "type": "quintic", "start": 0, "final": 0.6, "duration": 3.0, "t0": 0.5,
        "via": [[0.3, -0.2, 0.1, 0.0, 0.2, 0.4], [0.1, 0.4, -0.3, 0.2, 0.0, 0.1]],
        "via_times": [1.0, 2.2]}})
    tr = trajectories.make(s.trajectory)
    t = np.arange(0, 4.0001, 1e-4)
    ref = tr.sample(t)
    for when, where in ((0.5, 0.0), (1.5, s.trajectory.via[0]), (2.7, s.trajectory.via[1]),
                        (3.5, 0.6), (4.0, 0.6)):
        k = int(round(when / 1e-4))
        assert np.allclose(ref[0][k], where, atol=1e-12) and np.allclose(ref[1][k], 0.0)
    # the velocity and acceleration are the position's derivatives (no jump anywhere)
    assert np.abs(np.gradient(ref[0], t, axis=0) - ref[1]).max() < 1e-3
    assert np.abs(np.gradient(ref[1], t, axis=0) - ref[2]).max() < 1e-2
    assert np.allclose(tr.excursion(), [0.6, 0.8, 0.9, 0.6, 0.6, 0.6])  # over the knots


def test_via_times_are_checked():
    with pytest.raises(spec.ConfigError, match="trajectory.via_times: must increase"):
        spec.from_dict({"trajectory": {"type": "quintic", "via": [[0.5, 0.5, 0.5]],
                                       "via_times": [3.0]}})
    with pytest.raises(spec.ConfigError, match="1 times for 2 via points"):
        spec.from_dict({"trajectory": {"type": "quintic", "via": [[0.5] * 3, [0.2] * 3],
                                       "via_times": [1.0]}})


def test_a_box_over_the_link_parameters_draws_physical_arms_per_seed():
    from pumactl.plant import arm_path, from_dh
    from pumactl.plant.chain_uncertainty import perturbed, uniform_factors
    from pumactl.plant.urdf import inertia_problem

    ur5 = from_dh(arm_path("ur5"))
    rng = np.random.default_rng(5)
    for _ in range(200):  # even a 90 % box: the spreads scale, the triangle holds
        arm = perturbed(ur5, uniform_factors(6, 0.9, rng), "strict", "test")
        for j in arm.joints:
            assert inertia_problem(j.body.mass, j.body.inertia, "strict") is None
        assert np.linalg.eigvalsh(arm.inertia(np.zeros(6)))[0] > 0
    one = spec.load(ARMS / "ur5.yaml", ["plant.uncertainty.mode=uniform",
                                        "plant.uncertainty.fraction=0.2", "seed=4"])
    again = runner.arm_plants([one])[0]
    other = runner.arm_plants([spec.load(ARMS / "ur5.yaml", [
        "plant.uncertainty.mode=uniform", "plant.uncertainty.fraction=0.2", "seed=5"])])[0]
    masses = [j.body.mass for j in again.chain.joints]
    assert masses == [j.body.mass for j in runner.arm_plants([one])[0].chain.joints]
    assert masses != [j.body.mass for j in other.chain.joints]
    nominal = [j.body.mass for j in ur5.joints]
    assert all(0.8 * m0 <= m <= 1.2 * m0 for m, m0 in zip(masses, nominal, strict=True))


def test_a_batch_of_drawn_arms_gives_each_run_its_own_bits():
    draws = ["plant.uncertainty.mode=uniform", "plant.uncertainty.fraction=0.2", SHORT]
    runs = [spec.load(ARMS / "puma560_6dof.yaml", [*draws, f"seed={k}"]) for k in (1, 2, 3)]
    both = runner.run_batch(runs).result
    alone = runner.run_batch(runs[2:]).result
    assert list(both.status) == ["ok"] * 3
    assert np.array_equal(both.q[:, 2], alone.q[:, 0])
    assert not np.array_equal(both.q[:, 0], both.q[:, 1])


def test_an_unphysical_draw_is_refused():
    """The guard behind the construction: factors that no box draws (a spread scaled to
    zero on two axes) leave link 2 a rod with no moment about its length: refused."""
    from pumactl.plant import arm_path, from_dh
    from pumactl.plant.chain_uncertainty import DrawError, perturbed, uniform_factors

    ur5 = from_dh(arm_path("ur5"))
    factors = uniform_factors(6, 0.0, np.random.default_rng(0))
    factors["inertia"][1] = [0.0, 0.0, 1.0]
    with pytest.raises(DrawError, match=r"seed 7 makes link 2 \(joint2\) no rigid body: "
                       "the inertia tensor is not positive definite"):
        perturbed(ur5, factors, "strict", "the draw of seed 7")
