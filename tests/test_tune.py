"""`pumactl tune`: the spec, the scores, the optimisers' replay, the outputs, the errors."""

from __future__ import annotations

import filecmp
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from pumactl.analysis import objective as obj
from pumactl.app import tune
from pumactl.batch import optimizers, search
from pumactl.spec import ConfigError
from pumactl.spec.tune import OptimizerSpec, ParameterSpec

from .conftest import CONFIGS, sigint_default

SMALL = {
    "name": "small",
    "base": str(CONFIGS / "step_noise.yaml"),
    "set": {"sim.duration": 0.5, "metrics.transient": 0.1},
    "parameters": {
        "controller.lambda": {"low": [1, 2, 2], "high": [30, 60, 60], "scale": "log",
                              "per_joint": True},
        "controller.K": {"low": 3, "high": 300, "scale": "log"},
        "controller.A": {"low": 0, "high": 100},
    },
    "objective": {"terms": {"rms_error": 1.0, "tv_rate": 1e-5}},
    "monte_carlo": {"samples": 2, "seed": 1, "plant": True, "noise": True},
    "optimizer": {"method": "cmaes", "population": 6, "generations": 3, "seed": 0},
    "held_out": {"samples": 3, "seed": 9},
}


def write_spec(tmp_path: Path, name: str = "spec.yaml", **changes) -> Path:
    data = yaml.safe_load(yaml.safe_dump(SMALL))
    for key, value in changes.items():
        node = data
        *parents, last = key.split("__")
        for part in parents:
            node = node.setdefault(part, {})
        if value is None:
            node.pop(last, None)
        else:
            node[last] = value
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


# --- the scores ------------------------------------------------------------------------
def test_risk_measures():
    x = np.array([1.0, 5.0, 2.0, 4.0, 3.0])
    assert obj.aggregate(x, "mean") == 3.0
    assert obj.aggregate(x, "worst") == 5.0
    assert obj.aggregate(x, {"cvar": 0.6}) == 4.5    # the worst 40 %: 5 and 4
    assert obj.aggregate(x, {"cvar": 0.0}) == 3.0    # alpha 0 is the mean
    assert obj.aggregate(x, {"cvar": 0.99}) == 5.0   # at least one sample


def record(status="ok", rms=0.1, tv=(1.0, 2.0, 3.0), overshoot=(0.0, 1.0, 0.0)):
    return {"status": status, "metrics": {"rms_error": rms, "joints": {
        "tv_rate": list(tv), "overshoot": list(overshoot)}}}


def test_a_score_is_the_weighted_sum_per_sample_then_aggregated():
    recs = [record(rms=0.1), record(rms=0.3, tv=(2.0, 2.0, 2.0))]
    s = obj.score(recs, {"rms_error": 1.0, "tv_rate": 0.01}, "worst", "sum", {})
    # per sample: 0.1 + 0.06 and 0.3 + 0.06; worst 0.36
    assert s.feasible and s.objectives[0] == pytest.approx(0.36)
    assert s.terms == {"rms_error": pytest.approx(0.3), "tv_rate": pytest.approx(6.0)}
    m = obj.score(recs, ["rms_error", "tv_rate_3"], "mean", "sum", {})
    np.testing.assert_allclose(m.objectives, [0.2, 2.5])


def test_divergence_and_broken_bounds_are_infeasible_by_how_far():
    recs = [record(overshoot=(0.0, 12.0, 0.0)), record(status="diverged")]
    s = obj.score(recs, {"rms_error": 1.0}, "mean", "sum", {"overshoot": 10.0})
    assert not s.feasible and s.diverged == 1
    assert s.violation == pytest.approx(1.0 + 0.2)   # one diverged + 20 % over the bound
    assert np.isnan(s.objectives).all()
    assert s.optimiser_values()[0] == pytest.approx(obj.PENALTY * 2.2)
    worse = obj.score(recs[:1] * 2, {"rms_error": 1.0}, "mean", "sum", {"overshoot": 1.0})
    assert worse.optimiser_values()[0] > s.optimiser_values()[0]
    # an undefined term (NaN) is infeasible too, not a silently good score
    nan = obj.score([record(rms=None)], {"rms_error": 1.0}, "mean", "sum", {})
    assert not nan.feasible


def test_the_front_keeps_only_non_dominated_distinct_points():
    v = np.array([[1, 5], [2, 2], [3, 3], [5, 1], [2, 2], [np.nan, 0], [1, 6]], float)
    assert obj.non_dominated(v).tolist() == [True, True, False, True, False, False, False]


# --- the space -------------------------------------------------------------------------
def test_the_unit_box_maps_to_the_bounds_linear_and_log():
    space = search.Space(("a", "b"), (
        ParameterSpec(low=(1.0, 10.0, 100.0), high=(10.0, 100.0, 1000.0), scale="log",
                      per_joint=True),
        ParameterSpec(low=(0.0, 0.0, 0.0), high=(4.0, 4.0, 4.0))))
    assert space.columns == ["a[1]", "a[2]", "a[3]", "b"]
    v = space.values(np.array([0.5, 0.0, 1.0, 0.25]))
    np.testing.assert_allclose(v["a"], [math.sqrt(10), 10, 1000])
    assert v["b"] == 1.0
    np.testing.assert_allclose(space.unit(v), [0.5, 0.0, 1.0, 0.25], atol=1e-12)
    assert space.unit({"a": 1e6, "b": "x"}).tolist() == [1.0, 1.0, 1.0, 0.5]  # clipped


def test_the_search_starts_from_the_base_gains(tmp_path):
    plan = search.load(write_spec(tmp_path))
    np.testing.assert_allclose(plan.space.values(plan.start)["controller.lambda"], [3, 6, 6])
    assert plan.space.values(plan.start)["controller.K"] == pytest.approx(30)
    assert plan.space.values(plan.start)["controller.A"] == pytest.approx(30)


def test_held_out_samples_are_not_the_search_samples(tmp_path):
    plan = search.load(write_spec(tmp_path))
    seeds = {d["plant.uncertainty.seed"] for d in plan.samples}
    held = {d["plant.uncertainty.seed"] for d in plan.held_out}
    assert len(held) == 3 and not seeds & held


# --- the optimisers replay ------------------------------------------------------------------
@pytest.mark.parametrize("method,m", [("cmaes", 1), ("de", 1), ("nsga2", 2)])
def test_every_optimiser_proposes_the_same_generations_whatever_runs_between(method, m):
    def run_once(noise_between: bool):
        seen = []

        def evaluate(u):
            seen.append(u.copy())
            if noise_between:  # another user of numpy's global stream must not matter
                np.random.seed(len(seen))  # noqa: NPY002
                np.random.rand(7)  # noqa: NPY002
            f = np.sum((u - 0.3) ** 2, axis=1)
            values = f[:, None] if m == 1 else np.column_stack([f, np.sum((u - 0.7) ** 2, 1)])
            return values, np.zeros(len(u))

        optimizers.run(method, OptimizerSpec(population=6, generations=4, seed=2),
                       np.full(3, 0.5), m, evaluate)
        return seen

    a, b = run_once(False), run_once(True)
    assert len(a) == len(b) == 4
    assert all(x.shape == (6, 3) and np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert np.array_equal(a[0][0], np.full(3, 0.5)) or method == "cmaes"  # x0 is in gen 0


def test_cmaes_improves_on_a_quadratic():
    best = []

    def evaluate(u):
        f = np.sum((u - 0.2) ** 2, axis=1)
        best.append(f.min())
        return f[:, None], np.zeros(len(u))

    optimizers.run("cmaes", OptimizerSpec(population=8, generations=40, seed=0),
                   np.full(4, 0.8), 1, evaluate)
    assert best[-1] < 1e-4 * best[0]  # the same path as cma alone: 1.0 to 3.6e-6


# --- the search, end to end ------------------------------------------------------------------
@pytest.mark.parametrize("method", ["cmaes", "de", "nsga2"])
def test_resume_after_an_interrupt_gives_the_same_history(tmp_path, method):
    changes = {"optimizer__method": method}
    if method == "nsga2":  # several objectives: auto picks NSGA-II
        changes = {"objective__terms": ["rms_error", "tv_rate"], "optimizer__method": "auto"}
    plan = tune.load(write_spec(tmp_path, **changes))
    straight = tune.run_tune(plan, tmp_path / "straight", plots=False)

    def interrupt(generation, replayed, best):
        if generation == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        tune.run_tune(plan, tmp_path / "cut", plots=False, on_generation=interrupt)
    assert len((tmp_path / "cut" / "checkpoint.jsonl").read_text().splitlines()) == 2
    resumed = tune.run_tune(plan, tmp_path / "cut", resume=True, plots=False)
    assert resumed.resumed == 2 and resumed.generations == straight.generations == 3
    for name in ("history.csv", "checkpoint.jsonl", "best.yaml", "held_out.csv"):
        assert filecmp.cmp(tmp_path / "straight" / name, tmp_path / "cut" / name,
                           shallow=False), name
    rows = (tmp_path / "straight" / "history.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 * 6


def test_the_outputs_and_best_yaml_runs_as_it_is(cli, tmp_path):
    plan = tune.load(write_spec(tmp_path))
    out = tune.run_tune(plan, tmp_path / "t")
    folder = tmp_path / "t"
    names = {p.name for p in folder.iterdir()}
    assert names == {"tune.resolved.yaml", "checkpoint.jsonl", "history.csv", "best.yaml",
                     "held_out.csv", "convergence.png", "TUNE.md"}
    report = (folder / "TUNE.md").read_text()
    assert "## Held-out check" in report and "wins" in report and "data1" in report
    # best.yaml's gains are the best feasible row of history.csv
    header, *rows = [r.split(",") for r in (folder / "history.csv").read_text().splitlines()]
    col = {h: i for i, h in enumerate(header)}
    feasible = [r for r in rows if r[col["feasible"]] == "true"]
    best_row = min(feasible, key=lambda r: float(r[col["objective"]]))
    assert float(best_row[col["controller.K"]]) == pytest.approx(out.best["controller.K"],
                                                                rel=1e-11)
    res = cli("run", folder / "best.yaml", "--out", tmp_path / "run", "--no-plots")
    assert res.returncode == 0, res.stderr
    best = yaml.safe_load((folder / "best.yaml").read_text())
    assert best["controller"]["K"] == [out.best["controller.K"]] * 3
    assert best["plant"]["uncertainty"]["mode"] == "nominal"  # the base's plant, not a draw
    # the held-out pairs are the per-sample scores in held_out.csv
    held = np.genfromtxt(folder / "held_out.csv", delimiter=",", names=True)
    pr = out.held_out.objective
    assert [r.quantity for r in out.held_out.rows][:1] == ["objective"]
    assert pr.difference == pytest.approx(np.mean(held["tuned_objective"]
                                                  - held["baseline_objective"]))


def test_a_pareto_search_writes_its_front(tmp_path):
    plan = tune.load(write_spec(
        tmp_path, objective__terms=["ss_rms_error", "tv_rate"], optimizer__method="nsga2",
        optimizer__population=16, optimizer__generations=3))
    tune.run_tune(plan, tmp_path / "p")
    front = np.genfromtxt(tmp_path / "p" / "pareto.csv", delimiter=",", names=True)
    v = np.column_stack([front["ss_rms_error"], front["tv_rate"]])
    assert len(v) >= 3 and obj.non_dominated(v).all()
    assert (tmp_path / "p" / "pareto.png").stat().st_size > 10_000


@pytest.mark.slow
@pytest.mark.parametrize("executor", ["process", "dask"])
def test_a_pool_or_dask_gives_the_same_search_as_this_process(tmp_path, executor):
    plan = tune.load(write_spec(tmp_path, optimizer__generations=2))
    tune.run_tune(plan, tmp_path / "serial", plots=False)
    tune.run_tune(plan, tmp_path / "pool", plots=False, executor=executor, workers=2)
    assert filecmp.cmp(tmp_path / "serial" / "history.csv", tmp_path / "pool" / "history.csv",
                       shallow=False)


def test_a_tune_spec_may_take_a_sweep_as_its_base(tmp_path):
    sweep = tmp_path / "mc.yaml"
    sweep.write_text(yaml.safe_dump({
        "base": str(CONFIGS / "step_noise.yaml"), "set": {"sim.duration": 0.5},
        "monte_carlo": {"samples": 3, "seed": 4, "noise": True}}))
    plan = search.load(write_spec(tmp_path, base=str(sweep), monte_carlo=None, set=None))
    assert len(plan.samples) == 3 and "plant.uncertainty.mode" not in plan.samples[0]
    assert plan.base_data["sim"]["duration"] == 0.5


# --- errors ------------------------------------------------------------------------------------
@pytest.mark.parametrize("changes,fragment", [
    ({"objective__terms": {"rms_eror": 1.0}}, "objective.terms: unknown metric(s) rms_eror"),
    ({"objective__terms": {"rms_error": -1}}, "objective.terms.rms_error: weight must be"),
    ({"objective__terms": ["rms_error", "tv_rate"], "optimizer__method": "de"},
     "optimizer.method: a list of terms"),
    ({"objective__aggregate": {"cvar": 1.5}}, "objective.aggregate: cvar must be in [0, 1)"),
    ({"parameters__controller.K": {"low": 30, "high": 3}}, "parameters.controller.K.low: "
                                                           "must be below high"),
    ({"parameters__controller.K": {"low": 0, "high": 3, "scale": "log"}},
     "must be positive for scale: log"),
    ({"parameters__controller.Kx": {"low": 1, "high": 3}},
     "(parameters controller.Kx): controller.Kx: unknown key"),
    ({"parameters__controller.phi": {"low": -1, "high": 3}},
     "(parameters controller.phi): controller.phi: must be positive"),
    ({"parameters": {}}, "parameters: names no scenario key"),
    ({"held_out__seed": 1}, "held_out.seed: equals monte_carlo.seed"),
    ({"constraints": {"overshot": 5}}, "constraints: unknown metric(s) overshot"),
    ({"optimizer__population": 2}, "optimizer.population: must be at least 4"),
    ({"max_runs": 10}, "max_runs: the search needs 42 runs"),
    ({"base": "missing.yaml"}, "base: "),
    ({"bogus": 1}, "bogus: unknown key"),
    ({"parameters__seed": {"low": 0, "high": 100}}, "parameters.seed: is set by every Monte "
                                                    "Carlo sample (seed)"),
])
def test_bad_tune_specs_get_one_line_errors_and_write_nothing(cli, tmp_path, changes, fragment):
    spec = write_spec(tmp_path, **changes)
    res = cli("tune", spec, "--out", tmp_path / "out")
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {spec}"), lines
    assert fragment in lines[0], lines[0]
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "out").exists()


def test_resume_refuses_another_search_and_a_used_folder_is_refused(cli, tmp_path):
    spec = write_spec(tmp_path, optimizer__generations=1)
    assert cli("tune", spec, "--out", tmp_path / "t", "--no-plots").returncode == 0
    again = cli("tune", spec, "--out", tmp_path / "t")
    assert again.returncode == 2 and "--resume" in again.stderr
    other = write_spec(tmp_path, "other.yaml", optimizer__seed=5, optimizer__generations=1)
    res = cli("tune", other, "--out", tmp_path / "t", "--resume")
    assert res.returncode == 2 and "holds a different search" in res.stderr
    checkpoint = tmp_path / "t" / "checkpoint.jsonl"
    checkpoint.write_text(checkpoint.read_text() + "{not json\n")
    res = cli("tune", spec, "--out", tmp_path / "t", "--resume")
    assert res.returncode == 2 and "line 2 is not a finished generation" in res.stderr
    res = cli("tune", spec, "--out", tmp_path / "nothing", "--resume")
    assert res.returncode == 2 and "no search to resume" in res.stderr
    res = cli("tune", spec, "--resume")
    assert res.returncode == 2 and "--resume needs --out" in res.stderr


@pytest.mark.slow  # a search, then two refused resumes
def test_an_edited_or_torn_last_generation_is_refused_before_it_is_trusted(cli, tmp_path):
    """A score of the last line set to 0.0001, or its scores cut short: --resume refuses,
    with the line, and best.yaml is not rewritten from it."""
    import json

    spec = write_spec(tmp_path, optimizer__generations=2)
    assert cli("tune", spec, "--out", tmp_path / "t", "--no-plots").returncode == 0
    checkpoint = tmp_path / "t" / "checkpoint.jsonl"
    lines = checkpoint.read_text().splitlines()
    best = (tmp_path / "t" / "best.yaml").read_bytes()
    last = json.loads(lines[-1])
    last["scores"][0]["objectives"][0] = 0.0001
    checkpoint.write_text("\n".join([*lines[:-1], json.dumps(last)]) + "\n")
    res = cli("tune", spec, "--out", tmp_path / "t", "--resume")
    assert res.returncode == 2, res.stderr
    assert f"line {len(lines)} is not a finished generation (its checksum does not match" \
        in res.stderr
    assert (tmp_path / "t" / "best.yaml").read_bytes() == best
    short = json.loads(lines[-1])
    short["scores"] = short["scores"][:3]
    short.pop("sha256")
    from pumactl.io.tune_files import _checksum

    short["sha256"] = _checksum(short)  # a consistent checksum, but 3 scores for 8 candidates
    checkpoint.write_text("\n".join([*lines[:-1], json.dumps(short)]) + "\n")
    res = cli("tune", spec, "--out", tmp_path / "t", "--resume")
    assert res.returncode == 2 and "3 scores for" in res.stderr, res.stderr
    assert "Traceback" not in res.stderr


def test_an_interrupted_new_search_without_a_generation_leaves_no_folder(tmp_path):
    plan = tune.load(write_spec(tmp_path))

    def stop(*_):
        raise KeyboardInterrupt

    original = search.evaluate
    try:
        search.evaluate = lambda *a, **k: stop()
        with pytest.raises(KeyboardInterrupt):
            tune.run_tune(plan, tmp_path / "t", plots=False)
    finally:
        search.evaluate = original
    assert not (tmp_path / "t").exists()


def test_the_shipped_tune_specs_load():
    for path in sorted((CONFIGS / "tune").glob("*.yaml")):
        plan = search.load(path)
        assert plan.space.dimensions >= 3, path
    with pytest.raises(ConfigError):
        search.load(CONFIGS / "step.yaml")  # a scenario is not a tune spec


def test_the_ci_spec_is_small():
    plan = search.load(CONFIGS / "tune" / "ci.yaml")
    spec = plan.spec
    runs = search.runs_needed(spec, len(plan.samples))
    assert runs * plan.base_data["sim"]["duration"] <= 2000  # run-seconds: well under 60 s


def test_validate_reads_a_tune_spec(cli):
    res = cli("validate", CONFIGS / "tune" / "boundary_layer.yaml")
    assert res.returncode == 0, res.stderr
    assert "6 dimensions" in res.stdout and "4,864 runs of 10 s" in res.stdout


def test_a_budget_in_evaluations_rounds_up_to_whole_generations(tmp_path):
    plan = tune.load(write_spec(tmp_path, optimizer__evaluations=7, optimizer__generations=9))
    out = tune.run_tune(plan, tmp_path / "t", plots=False)
    assert (plan.spec.optimizer.budget, out.generations, out.evaluations) == (2, 2, 12)


@pytest.mark.slow  # three searches in subprocesses
def test_sigint_mid_search_then_resume_gives_the_uninterrupted_history(cli, tmp_path):
    import signal
    import subprocess
    import sys
    import time

    from .conftest import ROOT

    spec = write_spec(tmp_path, optimizer__generations=6, set={"sim.duration": 2.0})
    assert cli("tune", spec, "--out", tmp_path / "straight", "--no-plots").returncode == 0
    proc = subprocess.Popen([sys.executable, "-m", "pumactl", "tune", str(spec), "--out",
                             str(tmp_path / "cut"), "--no-plots"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=sigint_default)
    checkpoint = tmp_path / "cut" / "checkpoint.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if checkpoint.exists() and checkpoint.read_text().count("\n") >= 2:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    finished = checkpoint.read_text().count("\n")
    assert proc.returncode == 130 and "--resume" in err, err
    assert 2 <= finished < 6, "the search ended before the interrupt: make it longer"
    res = cli("tune", spec, "--out", tmp_path / "cut", "--resume", "--no-plots")
    assert res.returncode == 0, res.stderr
    assert "replayed from the checkpoint" in res.stderr
    for name in ("history.csv", "checkpoint.jsonl", "best.yaml"):
        assert filecmp.cmp(tmp_path / "straight" / name, tmp_path / "cut" / name,
                           shallow=False), name


def test_a_search_where_every_candidate_diverges_says_so(cli, tmp_path):
    spec = write_spec(tmp_path, parameters={"controller.A": {"low": 1e5, "high": 1e7,
                                                             "scale": "log"}},
                      optimizer__generations=1, optimizer__method="de")
    res = cli("tune", spec, "--out", tmp_path / "t", "--no-plots")
    assert res.returncode == 3, res.stderr
    assert "no feasible candidate in 6 evaluations" in res.stdout
    text = (tmp_path / "t" / "TUNE.md").read_text()
    assert "No feasible candidate was found** in 6 evaluations: 6 had a sample that " \
           "diverged." in text
    assert "widen the box or relax the constraints; raise the budget" in text
    header, *rows = (tmp_path / "t" / "history.csv").read_text().splitlines()
    col = header.split(",").index("diverged")
    assert len(rows) == 6 and all(r.split(",")[col] == "2" for r in rows)
    assert not (tmp_path / "t" / "best.yaml").exists()


def test_ctrl_c_before_the_first_generation_says_nothing_was_written(cli, tmp_path,
                                                                     monkeypatch):
    # the folder of a new search is removed then; the message must not offer a resume
    def stop(*_a, **_k):
        raise KeyboardInterrupt

    monkeypatch.setattr(search, "evaluate", stop)
    res = cli("tune", write_spec(tmp_path), "--out", tmp_path / "t", "--no-plots")
    assert res.returncode == 130, res.stderr
    assert "nothing was written" in res.stderr and "--resume" not in res.stderr
    assert not (tmp_path / "t").exists()


@pytest.mark.parametrize(("changes", "message"), [
    ({"parameters": {"controller.K": {"low": 3, "high": 300}}},
     "optimizer.method: CMA-ES needs 2 or more dimensions and this spec searches 1"),
    ({"optimizer__method": "de", "optimizer__population": 4},
     "optimizer.population: de needs 5 or more candidates per generation"),
    ({"optimizer__seed": 2**32}, "optimizer.seed: must be at most 4,294,967,294"),
    ({"optimizer__population": 10**9, "max_runs": 10**12},
     "optimizer.population: at most 10,000 candidates per generation"),
])
def test_validate_refuses_what_the_optimiser_would_fail_on(cli, tmp_path, changes, message):
    spec = write_spec(tmp_path, **changes)
    for command in ("validate", "tune"):
        res = cli(command, spec, *(("--out", tmp_path / "t") if command == "tune" else ()))
        assert res.returncode == 2 and message in res.stderr, (command, res.stderr)
        assert len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "t").exists()


def test_auto_picks_de_for_one_dimension(tmp_path):
    spec = write_spec(tmp_path, parameters={"controller.K": {"low": 3, "high": 300}},
                      optimizer__method="auto")
    assert tune.load(spec).spec.method == "de"
