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
"""

from __future__ import annotations

import argparse
import json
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


def summary(xs: list[float]) -> dict:
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--peer-seconds", type=float, default=0.2,
                        help="simulated horizon of the peer's runs (s)")
    args = parser.parse_args()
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
