"""What a simulation returns: the recorded series, one row per control period."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# The per-joint signals every run records and writes to timeseries.csv (after t);
# the controller's own signals (SimResult.extras) follow them.
RECORDED_SIGNALS = ("q_d", "q", "qd", "e", "s", "tau", "disturbance")


@dataclass(frozen=True)
class SimResult:
    """The series, one row per control period.

    Arrays are time-major, shape (T, N, 3): ``x[k]`` is the batch at ``t[k]``.
    Torque ``tau[k]`` is the (limited) controller output held over
    ``[t_k, t_{k+1})``; ``disturbance[k]`` is the disturbance over the same period.
    Samples after a run diverged are NaN.

    Attributes
    ----------
    t : (T,) s
    q, qd : true joint position (rad) and velocity (rad/s)
    q_d, qd_d : reference position and velocity, (T, 3) or (T, N, 3)
    tau : applied controller torque, N m
    s : the controller's sliding variable, rad/s
    disturbance : torque (N m) or position (rad) disturbance, per ``inject``
    status : (N,) "ok" or "diverged"
    diverged_time : (N,) s, NaN when the run did not diverge
    diverged_joint : (N,) joint number 1..3, 0 when the run did not diverge
    valid : (N,) number of valid samples in each run
    extras : name -> (T, N, 3), the controller's own signals (e.g. ``lambda`` when
        it is tuned, the estimator output ``F`` and ``theta_norm``)
    measured : (accumulators (N, 3, SLOTS), HF torque RMS (N, 3)) or None
        The metrics the compiled loop accumulated while it ran
        (:mod:`pumactl.sim.measure`); None when it was not asked to, or the Python
        loop ran.

    A loop asked to keep no series (``simulate(keep_series=False)``) leaves ``q``, ``qd``,
    ``tau``, ``s``, ``disturbance`` as None: then only ``measured``, the status and
    the divergence are there, and no per-period array was ever allocated.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_d: np.ndarray
    qd_d: np.ndarray
    tau: np.ndarray
    s: np.ndarray
    disturbance: np.ndarray
    inject: str
    status: np.ndarray
    diverged_time: np.ndarray
    diverged_joint: np.ndarray
    valid: np.ndarray
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    measured: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def batch_size(self) -> int:
        return self.status.shape[0]

    @property
    def has_series(self) -> bool:
        """Whether the time series are here (see ``simulate(keep_series=...)``)."""
        return self.q is not None

    def divergence(self, run: int) -> dict | None:
        """Where and when run ``run`` diverged, ``{"time": s, "joint": 1..3}``, or None."""
        if self.status[run] != "diverged":
            return None
        return {"time": float(self.diverged_time[run]), "joint": int(self.diverged_joint[run])}

    def timeseries(self, run: int = 0) -> np.ndarray:
        """Run ``run``'s signals as a (T, 22 + 3 x extras) table, columns per
        :func:`timeseries_header` with this result's extras."""
        q_d = self.q_d if self.q_d.ndim == 2 else self.q_d[:, run]
        q = self.q[:, run]
        return np.column_stack([self.t, q_d, q, self.qd[:, run], q - q_d, self.s[:, run],
                                self.tau[:, run], self.disturbance[:, run],
                                *(x[:, run] for x in self.extras.values())])


def timeseries_header(extras: tuple[str, ...] = (), joints: int = 3) -> list[str]:
    """Column names: t, the recorded signals per joint, then the controller's own signals."""
    names = RECORDED_SIGNALS + tuple(extras)
    return ["t"] + [f"{name}{j}" for name in names for j in range(1, joints + 1)]


def sample_times(duration: float, rate: float) -> np.ndarray:
    """Controller sample instants 0, 1/rate, ..., up to ``duration`` (s)."""
    n = int(round(duration * rate))
    return np.arange(n + 1) / rate
