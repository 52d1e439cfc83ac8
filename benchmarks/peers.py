"""The same law in a peer tool and in pumactl, in one process: wall time per simulated second.

The peer is Robotics Toolbox for Python (``roboticstoolbox-python``, the optional
``[peers]`` extra: ``pip install -e '.[peers]'``). Without it this prints a message
and exits 0.

The scenario is the one a user would write in each tool: the model-based
boundary-layer SMC ``tau = M^ qdd_r + C^ qd_r + G^ - A s - K sat(s / phi)`` (data1
gains: lambda 3, 6, 6; K 30; A 30; phi 0.1) on a 1 rad step of joints 1 to 3,
without noise.

- **Robotics Toolbox:** its 6-DOF ``Puma560`` (Corke's DH parameters; joints 4-6 held
  at 0 by the same law), without friction, through ``fdyn`` (scipy's adaptive RK45);
  the law calls ``inertia``, ``coriolis`` and ``gravload`` at every right-hand-side
  evaluation, as a continuous controller must there. Its simulated horizon is short
  (``--peer-seconds``, default 0.2 s): it costs tens of seconds per simulated second.
- **pumactl:** ``configs/step.yaml`` (the AKB plant, joints 1 to 3, the law sampled at
  1 kHz with RK4), 10 s, ``run_scenario`` (build, simulate, metrics).

The two are not the same plant (6 joints against 3, other constants), so the ratio
is the cost a user meets for the same experiment, not a like-for-like kernel
comparison. Each side is timed ``--repeat`` times (median and range).

    python benchmarks/peers.py --repeat 5

``--batch`` (the fast peers' table) instead times run-steps per second of a batch of
``--runs`` runs of ``--seconds`` each, against pumactl's own batch, alternating the
sides within each repetition:

- **pumactl**: ``configs/step_noise.yaml`` (boundary-layer SMC with the model's M, C and
  G, 40 % band-limited torque noise, RK4 at 1 kHz), one ``simulate()`` of the batch;
- **MuJoCo ``Batch``** (its C++ thread pool, one thread per core): RK4 at 1 kHz, the
  boundary layer closed in numpy across the batch every period, with MuJoCo's own bias
  forces (C qd + G) for the model terms and the same kind of held noise;
- **MuJoCo ``rollout``**, open loop (a precomputed torque sequence): the upper bound of
  its stepping;
- **Pinocchio** ``abaInParallel`` (its thread pool): RK4 by hand, one batched ABA per
  stage, the law and the gravity (``rneaInParallel``) once per period.

The peers' arm is `benchmarks/peer_arm.py` (one URDF read by both; what differs
from pumactl's plant is said there). The peers' law skips M qdd_r, so they do less
work per period than pumactl does. All three need the ``[peers]`` extra.

    python benchmarks/peers.py --batch --repeat 5

``--arm`` times the full 6-DOF PUMA 560 (``configs/arms/puma560_6dof.yaml``: the
boundary-layer SMC with the model term, 2 % torque noise, RK4 at 1 kHz) the same way:
pumactl's loop (the numpy loop with the chain compiled in numba) and its whole
``run_batch``, against Pinocchio's ``abaInParallel`` (RK4 by hand, ``rneaInParallel`` for
the law's model term) and MuJoCo's ``Batch`` (its bias forces for the model term). The
peers' arm is ``benchmarks/peer_chain.py``.

    python benchmarks/peers.py --arm --runs 1000 --seconds 1 --repeat 3
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
LAMBDA = np.array([3.0, 6.0, 6.0, 3.0, 3.0, 3.0])
K, A, PHI = 30.0, 30.0, 0.1


def peer_seconds_per_simulated_second(horizon: float) -> tuple[float, int]:
    """Robotics Toolbox: wall time over simulated time, and right-hand-side calls."""
    import roboticstoolbox as rtb

    robot = rtb.models.DH.Puma560().nofriction()
    q_d = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    calls = [0]

    def law(r, t, q, qd):
        calls[0] += 1
        e, ed = q - q_d, qd
        s = ed + LAMBDA * e
        qd_r, qdd_r = -LAMBDA * e, -LAMBDA * ed
        tau = (r.inertia(q) @ qdd_r + r.coriolis(q, qd) @ qd_r + r.gravload(q)
               - A * s - K * np.clip(s / PHI, -1.0, 1.0))
        return tau

    start = time.perf_counter()
    robot.fdyn(horizon, np.zeros(6), law)
    return (time.perf_counter() - start) / horizon, calls[0]


def pumactl_seconds_per_simulated_second() -> float:
    from pumactl import spec
    from pumactl.batch import runner

    base = spec.read_yaml(ROOT / "configs" / "step.yaml")
    runner.run_scenario(spec.from_dict({**base, "sim": {"duration": 0.01}}))  # load kernel
    scenario = spec.from_dict({**base, "sim": {"duration": 10.0}})
    start = time.perf_counter()
    runner.run_scenario(scenario)
    return (time.perf_counter() - start) / 10.0


STEP = 1e-3          # 1 kHz, as the law
Q_D = np.array([1.0, 1.0, 1.0])
LAM3, SIGMA, HOLD = LAMBDA[:3], 0.4 * 37.2, 100  # noise: sigma 14.88 N m, held 0.1 s


def _law(q, qd, bias, noise):
    """Boundary layer across the batch, (n, 3) arrays: the peer's bias forces for the
    model terms, then -A s - K sat(s / phi), plus the held noise."""
    s = qd + LAM3 * (q - Q_D)
    return bias - A * s - K * np.clip(s / PHI, -1.0, 1.0) + noise


def _mujoco_closed_loop(model, n: int, seconds: float, law, sigma) -> float:
    """MuJoCo's Batch stepping ``model`` (one thread per core), the loop closed in numpy
    every period by ``law(q, qd, bias, noise)``, the noise (sd ``sigma`` per joint) held
    ``HOLD`` periods: run-steps/s."""
    import mujoco.batch

    batch = mujoco.batch.Batch(model, nsim=n, nthread=os.cpu_count() or 1)
    q, qd, force = batch.bind("qpos"), batch.bind("qvel"), batch.bind("qfrc_applied")
    bias = batch.bind("qfrc_bias")
    rng = np.random.default_rng(0)
    steps = round(seconds / STEP)
    start = time.perf_counter()
    for k in range(steps):
        if k % HOLD == 0:
            noise = rng.normal(0.0, sigma, (n, model.nv))
        force[:] = law(q, qd, bias, noise)
        batch.step()
    return n * steps / (time.perf_counter() - start)


def mujoco_batch(n: int, seconds: float) -> float:
    """MuJoCo's Batch, closed loop in numpy every period: run-steps/s."""
    import peer_arm  # beside this script

    return _mujoco_closed_loop(peer_arm.mujoco_model(STEP), n, seconds, _law, SIGMA)


def mujoco_rollout(n: int, seconds: float) -> float:
    """MuJoCo's rollout, open loop on its thread pool: run-steps/s."""
    import mujoco
    import peer_arm  # beside this script
    from mujoco import rollout

    model = peer_arm.mujoco_model(STEP)
    threads = os.cpu_count() or 1
    data = [mujoco.MjData(model) for _ in range(threads)]
    steps = round(seconds / STEP)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.zeros((n, mujoco.mj_stateSize(model, spec)))
    torque = np.random.default_rng(0).normal(0.0, SIGMA, (n, steps, model.nv))
    with rollout.Rollout(nthread=threads) as pool:
        start = time.perf_counter()
        pool.rollout(model, data, state0, torque,
                     control_spec=mujoco.mjtState.mjSTATE_QFRC_APPLIED)
        wall = time.perf_counter() - start
    return n * steps / wall


def _pinocchio_rk4(model, n: int, seconds: float, law, sigma, term) -> float:
    """Pinocchio's ``abaInParallel`` on ``model`` (its thread pool), RK4 by hand, the law
    ``law(q, qd, term, noise)`` once per period around ``term(threads, pool, q, v)`` (the
    model term, by ``rneaInParallel``), the noise held ``HOLD`` periods: run-steps/s."""
    import pinocchio as pin

    threads = os.cpu_count() or 1
    pool = pin.ModelPool(model, threads)
    q, v = np.zeros((model.nq, n), order="F"), np.zeros((model.nv, n), order="F")
    rng = np.random.default_rng(0)
    steps = round(seconds / STEP)
    h = STEP

    def acc(qq, vv, tau):
        return pin.abaInParallel(threads, pool, np.asfortranarray(qq),
                                 np.asfortranarray(vv), tau)

    start = time.perf_counter()
    for k in range(steps):
        if k % HOLD == 0:
            noise = rng.normal(0.0, sigma, (n, model.nv))
        tau = np.asfortranarray(law(q.T, v.T, term(threads, pool, q, v).T, noise).T)
        k1v, k1a = v, acc(q, v, tau)
        k2v, k2a = v + 0.5 * h * k1a, acc(q + 0.5 * h * k1v, v + 0.5 * h * k1a, tau)
        k3v, k3a = v + 0.5 * h * k2a, acc(q + 0.5 * h * k2v, v + 0.5 * h * k2a, tau)
        k4v, k4a = v + h * k3a, acc(q + h * k3v, v + h * k3a, tau)
        q = np.asfortranarray(q + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v))
        v = np.asfortranarray(v + h / 6.0 * (k1a + 2 * k2a + 2 * k3a + k4a))
    return n * steps / (time.perf_counter() - start)


def pinocchio_parallel(n: int, seconds: float) -> float:
    """Pinocchio's abaInParallel, RK4 by hand, law and gravity each period: run-steps/s."""
    import peer_arm  # beside this script
    import pinocchio as pin

    zero = np.zeros((3, n), order="F")

    def gravity(threads, pool, q, _v):
        return pin.rneaInParallel(threads, pool, q, zero, zero)

    return _pinocchio_rk4(peer_arm.pinocchio_model(), n, seconds, _law, SIGMA, gravity)


def pumactl_batch(n: int, seconds: float) -> float:
    """pumactl's boundary layer with noise, a batch in one simulate(): run-steps/s."""
    from kernel_goals import scenarios, sim_time  # beside this script

    sim_time(scenarios("boundary_layer", 2, duration=0.01), keep_series=False)  # compile
    wall, _total, steps = sim_time(scenarios("boundary_layer", n, duration=seconds),
                                   keep_series=False)
    return steps / wall


def batch_table(runs: int, seconds: float, repeat: int) -> dict:
    """Every fast peer beside pumactl, alternated within each repetition."""
    cpu = _cpu()
    sides = {"pumactl": pumactl_batch, "pinocchio_aba_in_parallel": pinocchio_parallel,
             "mujoco_rollout_open_loop": mujoco_rollout, "mujoco_batch_closed_loop":
             mujoco_batch}
    rates: dict[str, list[float]] = {k: [] for k in sides}
    for _ in range(repeat):
        for name, fn in sides.items():
            rates[name].append(fn(runs, seconds))
    ours = rates["pumactl"]
    return {
        "runs": runs, "seconds_each": seconds, "repeat": repeat,
        "cpu": cpu, "threads": os.cpu_count(),
        "run_steps_per_s": {k: summary(v) for k, v in rates.items()},
        "pumactl_over_peer": {k: summary([o / p for o, p in zip(ours, v, strict=True)])
                              for k, v in rates.items() if k != "pumactl"},
    }


# --arm: the 6-DOF PUMA 560 (configs/arms/puma560_6dof.yaml's gains), every side
LAM6 = np.array([8.0, 8.0, 8.0, 10.0, 10.0, 10.0])
K6 = np.array([20.0, 20.0, 10.0, 2.0, 2.0, 2.0])
A6 = np.array([40.0, 40.0, 20.0, 4.0, 4.0, 4.0])
PHI6 = 0.2
Q6 = np.array([0.8, 0.6, -0.8, 0.5, 0.6, 0.8])   # the move's end, held (a regulation)
SIGMA6 = np.array([0.744, 0.744, 0.744, 0.04, 0.04, 0.04])  # 2 % noise, as the sweep


def _law6(q, qd, model_term, noise):
    """The boundary layer on (n, 6) arrays around the peer's model term."""
    s = qd + LAM6 * (q - Q6)
    return model_term - A6 * s - K6 * np.clip(s / PHI6, -1.0, 1.0) + noise


def arm_pumactl(n: int, seconds: float, locked: tuple[str, ...] = ()) -> tuple[float, float]:
    """pumactl's 6-DOF run-steps/s (``locked``: with those joints held, a shorter
    chain): the loop alone, and what ``run_batch`` costs (build, simulate, metrics)."""
    from kernel_goals import sim_time  # beside this script

    from pumactl import spec

    base = spec.read_yaml(ROOT / "configs" / "arms" / "puma560_6dof.yaml")
    if locked:  # the first joints' gains, the move's first joints
        keep = 6 - len(locked)
        base["plant"] = {**base["plant"], "locked": list(locked)}
        c = base["controller"]
        for key in ("lambda", "K", "A", "phi"):
            c[key] = c[key][:keep]
        t = base["trajectory"]
        for key in ("start", "final"):
            t[key] = t[key][:keep]
        t["via"] = [v[:keep] for v in t["via"]]
    base["disturbance"] = {"type": "band_limited_noise", "sample_time": 0.1,
                           "relative_amplitude": 0.02, "reading": "sigma", "inject": "torque",
                           "amplitude": [37.2, 37.2, 37.2, 2.0, 2.0, 2.0][:6 - len(locked)]}
    base["sim"] = {"duration": seconds}
    batch = [spec.from_dict({**base, "seed": i}, base=ROOT / "configs" / "arms")
             for i in range(n)]
    sim_time(batch[:2], keep_series=False)  # the compile, off the clock
    loop, total, steps = sim_time(batch, keep_series=False)
    return steps / loop, steps / total


def arm_pinocchio(n: int, seconds: float) -> float:
    """Pinocchio on the 6-DOF PUMA: RK4 by hand on abaInParallel, the law's model term
    (rneaInParallel: M qdd_r + C qd + g) once per period: run-steps/s."""
    import peer_chain  # beside this script
    import pinocchio as pin

    def model_term(threads, pool, q, v):
        qdd_r = np.asfortranarray((-LAM6 * v.T).T)
        return pin.rneaInParallel(threads, pool, q, v, qdd_r)

    return _pinocchio_rk4(peer_chain.pinocchio_model(), n, seconds, _law6, SIGMA6,
                          model_term)


def arm_mujoco(n: int, seconds: float) -> float:
    """MuJoCo's Batch on the 6-DOF PUMA, closed loop in numpy every period with its bias
    forces (C qd + g) as the model term (it skips M qdd_r): run-steps/s."""
    import peer_chain  # beside this script

    return _mujoco_closed_loop(peer_chain.mujoco_model(STEP), n, seconds, _law6, SIGMA6)


def arm_table(runs: int, seconds: float, repeat: int) -> dict:
    """The 6-DOF PUMA: pumactl against Pinocchio and MuJoCo, alternated."""
    from kernel_goals import scenarios, sim_time  # beside this script

    rates: dict[str, list[float]] = {"pumactl_loop": [], "pumactl_run_batch": [],
                                     "pinocchio_aba_in_parallel": [],
                                     "mujoco_batch_closed_loop": [],
                                     "pumactl_3_joint_chain_loop": [],
                                     "pumactl_3_joint_akb_kernel_loop": []}
    sim_time(scenarios("boundary_layer", 2, duration=0.01), keep_series=False)  # compile
    for _ in range(repeat):
        loop, total = arm_pumactl(runs, seconds)
        rates["pumactl_loop"].append(loop)
        rates["pumactl_run_batch"].append(total)
        rates["pumactl_3_joint_chain_loop"].append(
            arm_pumactl(runs, seconds, ("joint4", "joint5", "joint6"))[0])
        wall, _total, steps = sim_time(scenarios("boundary_layer", runs, duration=seconds),
                                       keep_series=False)
        rates["pumactl_3_joint_akb_kernel_loop"].append(steps / wall)
        rates["pinocchio_aba_in_parallel"].append(arm_pinocchio(runs, seconds))
        try:
            rates["mujoco_batch_closed_loop"].append(arm_mujoco(runs, seconds))
        except (ImportError, AttributeError):
            rates.pop("mujoco_batch_closed_loop", None)
    ours = rates["pumactl_run_batch"]
    return {
        "arm": "puma560_6dof", "runs": runs, "seconds_each": seconds, "repeat": repeat,
        "cpu": _cpu(), "threads": os.cpu_count(),
        "run_steps_per_s": {k: summary(v) for k, v in rates.items()},
        "pumactl_run_batch_over_peer": {
            k: summary([o / p for o, p in zip(ours, v, strict=True)])
            for k, v in rates.items() if not k.startswith("pumactl")},
        "akb_kernel_over_3_joint_chain": summary([
            a / c for a, c in zip(rates["pumactl_3_joint_akb_kernel_loop"],
                                  rates["pumactl_3_joint_chain_loop"], strict=True)]),
    }


# The measured ceiling of the generated code's kind of loop: a lane loop of 16
# independent chains of multiplies and adds (no fused multiply-add: numba does not
# contract without fast-math, and the generated code is compiled the same way)
_CEILING = """
import numba
@numba.njit(error_model="numpy")
def ceiling(w, IN, OUT, reps):
    for _ in range(reps):
        for l in range(w):
{load}
{body}
{store}
"""


def _ceiling_gflops(lanes: int = 64, chains: int = 16, depth: int = 64) -> float:
    """Multiplies and adds per second, one core, of :data:`_CEILING` (GFLOP/s)."""
    load = "\n".join(f"            a{c} = IN[{c * lanes} + l]" for c in range(chains))
    body = "\n".join(f"            a{c} = a{c} * 0.999 + 0.001" for _ in range(depth)
                     for c in range(chains))
    store = "\n".join(f"            OUT[{c * lanes} + l] = a{c}" for c in range(chains))
    scope: dict = {}
    exec(_CEILING.format(load=load, body=body, store=store), scope)  # noqa: S102
    fn = scope["ceiling"]
    x, out = np.random.default_rng(0).random(chains * lanes), np.empty(chains * lanes)
    fn(lanes, x, out, 1)
    reps = 2000
    start = time.perf_counter()
    fn(lanes, x, out, reps)
    wall = time.perf_counter() - start
    return 2 * chains * depth * lanes * reps / wall / 1e9


def roofline(runs: int = 1000, periods: int = 300) -> dict:
    """The 6-DOF plant's generated code against the ceiling, on one thread: its
    operations per run-step (RK4's four forward dynamics and the law's model term, from
    the generated text), the seconds per run-step of the two calls, with and without
    friction (whose tanh is scalar), and the fraction of the ceiling they reach."""
    import peer_chain  # beside this script

    from pumactl.plant import chain_codegen, chain_loop

    chain = peer_chain.physical_chain()
    ops = chain_codegen.operation_counts(chain_codegen.geometry(chain))
    per_step = 4 * ops["aba"] + ops["model"]
    rng = np.random.default_rng(0)
    q, v, tau = (rng.uniform(-1, 1, (runs, 6)) for _ in range(3))
    out = {"operations": ops, "operations_per_run_step": per_step}
    for friction in (False, True):
        plant = chain_loop.CompiledChain(chain, friction=friction, threads=1)
        step = plant.rk4_stepper(STEP, 1)
        step(0, q, v, tau)
        plant.model_torque(q, v, v, tau)
        start = time.perf_counter()
        for _ in range(periods):
            step(0, q, v, tau)
            plant.model_torque(q, v, v, tau)
        ns = (time.perf_counter() - start) / periods / runs * 1e9
        out["friction" if friction else "no_friction"] = {
            "ns_per_run_step_one_core": ns, "gflops": per_step / ns}
    ceiling = _ceiling_gflops()
    out["ceiling_gflops_one_core"] = ceiling
    out["fraction_of_ceiling"] = out["no_friction"]["gflops"] / ceiling
    return out


def _cpu() -> str:
    import platform

    try:  # the model name, where Linux gives it
        return next(line.split(":", 1)[1].strip() for line in
                    Path("/proc/cpuinfo").read_text().splitlines()
                    if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def summary(xs: list[float]) -> dict:
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--peer-seconds", type=float, default=0.2,
                        help="simulated horizon of the peer's runs (s)")
    parser.add_argument("--batch", action="store_true",
                        help="the fast peers' table: MuJoCo and Pinocchio, batched")
    parser.add_argument("--runs", type=int, default=1000, help="--batch: runs in a batch")
    parser.add_argument("--seconds", type=float, default=1.0,
                        help="--batch: simulated seconds of each run")
    parser.add_argument("--arm", action="store_true",
                        help="the 6-DOF PUMA 560 against Pinocchio and MuJoCo, batched")
    args = parser.parse_args()
    if args.arm:
        try:
            import pinocchio  # noqa: F401
        except ImportError:
            print("benchmarks/peers.py --arm: Pinocchio is not installed; "
                  "pip install -e '.[peers]' to compare (skipped)")
            return
        table = arm_table(args.runs, args.seconds, args.repeat)
        table["roofline"] = roofline(args.runs)
        print(json.dumps(table, indent=2))
        return
    if args.batch:
        try:
            import mujoco  # noqa: F401
            import pinocchio  # noqa: F401
        except ImportError:
            print("benchmarks/peers.py --batch: MuJoCo or Pinocchio is not installed; "
                  "pip install -e '.[peers]' to compare (skipped)")
            return
        print(json.dumps(batch_table(args.runs, args.seconds, args.repeat), indent=2))
        return
    try:
        import roboticstoolbox  # noqa: F401
    except ImportError:
        print("benchmarks/peers.py: Robotics Toolbox for Python is not installed; "
              "pip install -e '.[peers]' to compare (skipped)")
        return
    peer, ours, calls = [], [], 0
    for _ in range(args.repeat):  # alternated, so that a noisy spell hits both
        wall, calls = peer_seconds_per_simulated_second(args.peer_seconds)
        peer.append(wall)
        ours.append(pumactl_seconds_per_simulated_second())
    ratios = [p / o for p, o in zip(peer, ours, strict=True)]
    print(json.dumps({
        "scenario": "model-based boundary-layer SMC, data1 gains, 1 rad step, no noise",
        "robotics_toolbox_s_per_simulated_s": summary(peer),
        "robotics_toolbox_rhs_calls": calls,
        "robotics_toolbox_horizon_s": args.peer_seconds,
        "pumactl_s_per_simulated_s": summary(ours),
        "ratio_peer_over_pumactl": summary(ratios),
        "runs": args.repeat,
    }, indent=2))


if __name__ == "__main__":
    main()
