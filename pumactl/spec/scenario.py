"""The scenario schema: typed, frozen sections with defaults, units and checks.

A scenario holds ``name``, ``seed``, ``plant``, ``trajectory``, ``disturbance``,
``controller``, ``sim``, ``metrics`` and ``output``. Every key has a default, so
an empty file is a valid scenario (boundary-layer SMC, data1 gains, step to
the default pose). Gains use the paper's symbols and take a scalar or three
per-joint values. Units are SI: s, Hz, rad, rad/s, N m.

Plugins add controller types, sections (``hdl``, from :mod:`hdl_gen`) and
arithmetics (``controller.arithmetic: fixed``) through :mod:`pumactl.spec.registry`;
this module never names them. The core's own controller types register the same way
(:mod:`pumactl.control.builtin`): this module holds their specs. A field marked
``batch="per_run"`` may differ between the members of one vectorised batch; every other
field must be shared
(:func:`pumactl.spec.schema.batch_key`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import field
from typing import Any, Literal

from pumactl.spec import registry
from pumactl.spec.constants import PARAMETER_NAMES, max_box_fraction
from pumactl.spec.errors import FieldError
from pumactl.spec.schema import (
    PER_RUN,
    PER_RUN_IF_SET,
    Joint3,
    JointFlags,
    Schema,
    at_least,
    between,
    extension_sections,
    nonnegative,
    option,
    positive,
    registered,
    schema,
    section,
    tagged,
)

# The default final pose of the step: 1 rad on each of joints 1 to 3, from home
# (0, 0, 0). The paper does not give its final position.
DEFAULT_FINAL: Joint3 = (1.0, 1.0, 1.0)


def _parameter_names(value: Any) -> str | None:
    if isinstance(value, dict):
        unknown = sorted(set(value) - set(PARAMETER_NAMES))
        if unknown:
            return f"unknown PUMA 560 constant(s) {', '.join(unknown)}"
    return None


def box_fraction(value: Any) -> str | None:
    """A tolerance-box fraction: zero or more, and small enough that no constant flips sign."""
    problem = nonnegative(value)
    if problem:
        return problem
    limit, name = max_box_fraction()
    if value >= limit:
        return (f"must be below {limit:.3g}: a box {value:g} times the published "
                f"tolerances flips the sign of {name} and, further out, of the inertias")
    return None


box_fraction.json = {"minimum": 0, "exclusiveMaximum": max_box_fraction()[0]}


def _corner(value: Any) -> str | None:
    if isinstance(value, str):
        if value not in ("upper", "lower"):
            return f"must be 'upper', 'lower' or a mapping of constant to -1/0/+1, got {value!r}"
        return None
    problem = _parameter_names(value)
    if problem:
        return problem
    bad = {k: v for k, v in value.items() if v not in (-1.0, 0.0, 1.0)}
    if bad:
        return f"corner signs must be -1, 0 or +1, got {bad}"
    return None


@schema
class Uncertainty(Schema):
    """How a set of PUMA 560 constants departs from the published nominal values."""

    mode: Literal["nominal", "uniform", "corner", "scale", "plant"] = option(
        "nominal", doc="nominal; uniform in the +/- box; a fixed corner; a scale factor; "
        "plant (controller model only: the plant's true constants)")
    fraction: float = option(1.0, check=box_fraction,
                             doc="size of the box as a fraction of the published tolerances "
                             "(below the fraction that flips a constant's sign, 1.98)")
    corner: str | dict[str, float] = option(
        "upper", check=_corner, doc="upper, lower, or a mapping of constant to -1/0/+1")
    scale: float = option(1.0, check=positive, doc="factor on every constant (mode scale)")
    seed: int | None = option(None, check=nonnegative,
                              doc="seed for mode uniform; default: from the scenario seed")
    overrides: dict[str, float] = option({}, check=_parameter_names,
                                         doc="exact values for named constants, applied last")


@schema
class PlantSpec(Schema):
    # quiet: left out of the resolved config (and its hash) while at their defaults,
    # so a scenario of the paper's arm resolves as it did before arms existed
    arm: str | None = option(
        None, quiet=True, doc="the arm: null for the paper's (PUMA 560 joints 1 to 3, AKB "
        "model); a shipped arm (puma560_6dof, ur5), a URDF or a DH table (YAML), its path "
        "relative to this file (docs/arms.md)")
    locked: list[str] = option(
        [], quiet=True, doc="joints of the arm held at 0 (merged into the body before them)")
    armature: Joint3 | None = option(
        None, check=nonnegative, quiet=True,
        doc="an arm's reflected rotor inertia per joint, kg m^2; null: the arm file's")
    coulomb_backward: Joint3 | None = option(
        None, check=nonnegative, quiet=True,
        doc="an arm's Coulomb level moving backward, N m; null: as coulomb")
    uncertainty: Uncertainty = section(Uncertainty, batch=PER_RUN)
    viscous: Joint3 = option((0.0, 0.0, 0.0), check=nonnegative, doc="viscous friction, N m s/rad",
                             batch=PER_RUN)
    coulomb: Joint3 = option((0.0, 0.0, 0.0), check=nonnegative, doc="Coulomb friction, N m",
                             batch=PER_RUN)
    coulomb_velocity: float = option(1e-3, check=positive,
                                     doc="tanh smoothing velocity of Coulomb friction, rad/s")
    torque_limit: Joint3 | None = option(None, check=positive,
                                         doc="actuator limit |tau| per joint, N m; null: none",
                                         batch=PER_RUN_IF_SET)

    def __post_init__(self) -> None:
        if self.uncertainty.mode == "plant":
            raise FieldError("uncertainty.mode",
                             "'plant' is only meaningful for controller.model")
        if self.arm is None:
            for key in ("locked", "armature", "coulomb_backward"):
                if getattr(self, key):
                    raise FieldError(key, "is for an arm (plant.arm); the paper's arm "
                                     "takes its constants from the AKB model")
        elif self.uncertainty.mode == "corner":
            raise FieldError("uncertainty.mode", "'corner' names the AKB constants' "
                             "corners; an arm takes nominal, uniform (a box over its link "
                             "parameters) or scale")
        elif self.uncertainty.mode == "uniform" and self.uncertainty.fraction >= 1.0:
            raise FieldError("uncertainty.fraction", f"{self.uncertainty.fraction:g}: an "
                             "arm's box is a relative half-width, below 1 (a factor 1 - f "
                             "on a mass stays positive)")


# --- trajectories -------------------------------------------------------------------------
@schema
class _PointToPointSpec(Schema):
    """A move from ``start`` to ``final`` that begins at ``t0``."""

    start: Joint3 = option((0.0, 0.0, 0.0), doc="initial position, rad", batch=PER_RUN)
    final: Joint3 = option(DEFAULT_FINAL, doc="final position, rad", batch=PER_RUN)
    t0: float = option(0.0, check=nonnegative, doc="time the move (or the step) starts, s",
                       batch=PER_RUN)


@schema
class StepSpec(_PointToPointSpec):
    type: Literal["step"] = "step"


@schema
class SmoothStepSpec(_PointToPointSpec):
    type: Literal["smooth_step"] = "smooth_step"
    time_constant: float = option(0.2, check=positive,
                                  doc="critically damped 2nd-order filter time constant, s",
                                  batch=PER_RUN)


@schema
class QuinticSpec(_PointToPointSpec):
    type: Literal["quintic"] = "quintic"
    duration: float = option(2.0, check=positive, doc="duration of the move, s", batch=PER_RUN)
    via: list[Joint3] = option([], quiet=True, batch=PER_RUN,
                               doc="positions the move passes through (rad), in order, "
                               "stopping at each: a quintic from point to point")
    via_times: list[float] = option([], quiet=True, batch=PER_RUN,
                                    doc="when the move is at each via point, s after t0 "
                                    "(increasing, inside the duration); [] spaces them "
                                    "evenly")

    def __post_init__(self) -> None:
        if self.via_times and len(self.via_times) != len(self.via):
            raise FieldError("via_times", f"{len(self.via_times)} times for "
                             f"{len(self.via)} via points")
        times = [0.0, *self.via_times, self.duration] if self.via_times else []
        if any(not a < b for a, b in zip(times, times[1:], strict=False)):
            raise FieldError("via_times", "must increase strictly, after 0 and before the "
                             f"duration ({self.duration:g} s)")

    def points(self) -> tuple[list[tuple[float, ...]], list[float]]:
        """The move's knots: positions start, via..., final and their times from t0."""
        knots = [self.start, *self.via, self.final]
        if self.via_times:
            times = [0.0, *self.via_times, self.duration]
        else:
            times = [self.duration * k / (len(knots) - 1) for k in range(len(knots))]
        return knots, times


@schema
class SineSpec(Schema):
    type: Literal["sine"] = "sine"
    offset: Joint3 = option((0.0, 0.0, 0.0), doc="centre, rad", batch=PER_RUN)
    amplitude: Joint3 = option((0.5, 0.5, 0.5), doc="amplitude, rad", batch=PER_RUN)
    frequency: Joint3 = option((0.5, 0.5, 0.5), check=positive, doc="frequency, Hz", batch=PER_RUN)
    phase: Joint3 = option((0.0, 0.0, 0.0), doc="phase, rad", batch=PER_RUN)


TrajectorySpec = tagged(StepSpec, SmoothStepSpec, QuinticSpec, SineSpec)


# --- disturbances ---------------------------------------------------------------------------
@schema
class NoDisturbance(Schema):
    type: Literal["none"] = "none"


@schema
class BandLimitedNoiseSpec(Schema):
    """Simulink's band-limited white noise: Gaussian samples held for ``sample_time``."""

    type: Literal["band_limited_noise"] = "band_limited_noise"
    sample_time: float = option(0.1, check=positive, doc="Ts, s; also the correlation time")
    relative_amplitude: float = option(0.4, check=nonnegative,
                                       doc="r in '40 % relative to the input amplitude'",
                                       batch=PER_RUN)
    reading: Literal["sigma", "peak", "power"] = option(
        "sigma", doc="sigma: sd = r A; peak: 3 sd = r A; power: P = r A^2", batch=PER_RUN)
    amplitude: Joint3 | None = option(
        None, check=nonnegative, doc="A per joint (N m for torque, rad for position); null: "
        "37.2 N m (|g1|, joint 2 gravity scale) for torque, the reference excursion for position",
                                      batch=PER_RUN)
    power: Joint3 | None = option(None, check=nonnegative,
                                  doc="noise power P (PSD height); overrides the relative form",
                                  batch=PER_RUN)
    inject: Literal["torque", "position"] = option("torque", doc="joint torque or measured q")
    joints: JointFlags = option((True, True, True), doc="per-joint enable", batch=PER_RUN)
    seed: int | None = option(None, check=nonnegative,
                              doc="noise seed; default: from the scenario seed",
                              batch=PER_RUN)


DisturbanceSpec = tagged(NoDisturbance, BandLimitedNoiseSpec)


# --- controllers ----------------------------------------------------------------------------
@schema
class ControllerBase(Schema):
    """Keys every controller has: its control rate, velocity source and model. A
    controller type's spec (:class:`pumactl.spec.registry.ControllerType`) subclasses it,
    or :class:`SurfaceBase` for a law on the sliding surface."""

    # not a field: the arithmetic of a law that has no other (a law that has one, the
    # fuzzy SMC, declares the field)
    arithmetic = "float"
    rate: float = option(1000.0, check=positive,
                         doc="control rate, Hz: one control period is 1 / rate s")
    velocity: Literal["measured", "difference"] = option(
        "measured", doc="qd from the encoder velocity, or a backward difference of q")
    model: Uncertainty = section(Uncertainty, batch=PER_RUN)


def _ordered_range(value: Any) -> str | None:
    if value is not None and not value[0] < value[1]:
        return f"must be [low, high] with low < high, got {list(value)}"
    return None


@schema
class TuningSpec(Schema):
    """Model-free online tuning of lambda (eqs. 104 to 106); see docs/model.md."""

    enabled: bool = option(False, doc="tune lambda online")
    rate: float = option(10.0, check=positive, doc="update rate, Hz (below the controller rate)")
    r_min: float = option(1.0, check=positive, doc="r_v,min of eq. 105")
    alpha_min: float = option(0.95, check=positive, doc="lower clamp of alpha per update")
    alpha_max: float = option(1.05, check=positive, doc="upper clamp of alpha per update")
    lambda_min: Joint3 = option((1.0, 2.0, 2.0), check=positive, doc="lower clamp of lambda, 1/s",
                                batch=PER_RUN)
    lambda_max: Joint3 = option((30.0, 60.0, 60.0), check=positive,
                                doc="upper clamp of lambda, 1/s", batch=PER_RUN)

    def __post_init__(self) -> None:
        if not self.alpha_min <= 1.0 <= self.alpha_max:
            raise FieldError("alpha_min", "the clamp [alpha_min, alpha_max] must contain 1")
        if any(lo > hi for lo, hi in zip(self.lambda_min, self.lambda_max, strict=True)):
            raise FieldError("lambda_min", "must not exceed lambda_max")


@schema
class SurfaceBase(ControllerBase):
    """The sliding surface s = edot + lambda e, and its optional online tuning."""

    lambda_: Joint3 = option((3.0, 6.0, 6.0), check=positive, doc="sliding slope, 1/s",
                             batch=PER_RUN)
    tuning: TuningSpec = section(TuningSpec)


@schema
class _SlidingSpec(SurfaceBase):
    """Gains of the model-based sliding-mode laws, in the paper's symbols."""

    K: Joint3 = option((30.0, 30.0, 30.0), check=positive, doc="switching gain, N m", batch=PER_RUN)
    A: Joint3 = option((30.0, 30.0, 30.0), check=nonnegative,
                       doc="linear surface gain, N m s/rad", batch=PER_RUN)


@schema
class BoundaryLayerSpec(_SlidingSpec):
    """Boundary-layer SMC, eqs. 72 and 77: sat(s / phi) in place of sgn(s)."""

    type: Literal["boundary_layer"] = "boundary_layer"
    phi: Joint3 = option((0.1, 0.1, 0.1), check=positive, doc="boundary-layer width, rad/s",
                         batch=PER_RUN)


@schema
class SmcSpec(_SlidingSpec):
    """Classical SMC with sgn(s), eq. 65."""

    type: Literal["smc"] = "smc"


@schema
class PdGravitySpec(ControllerBase):
    """PD plus gravity compensation: tau = G^(q) - Kp e - Kd edot."""

    type: Literal["pd_gravity"] = "pd_gravity"
    Kp: Joint3 = option((30.0, 30.0, 30.0), check=positive,
                        doc="N m/rad (the paper quotes Kp = Kv = 30)", batch=PER_RUN)
    Kd: Joint3 = option((30.0, 30.0, 30.0), check=positive, doc="N m s/rad", batch=PER_RUN)


@schema
class ComputedTorqueSpec(ControllerBase):
    """Computed torque: tau = M^(qdd_d - Kd edot - Kp e) + C^ qd + G^."""

    type: Literal["computed_torque"] = "computed_torque"
    Kp: Joint3 = option((100.0, 100.0, 100.0), check=positive, doc="1/s^2 (omega_n = 10 rad/s)",
                        batch=PER_RUN)
    Kd: Joint3 = option((20.0, 20.0, 20.0), check=positive, doc="1/s (critically damped)",
                        batch=PER_RUN)


@schema
class FuzzySetsSpec(Schema):
    """The fuzzy partitions of the estimators' inputs (n sets over each universe)."""

    sets: int = option(5, check=at_least(2), doc="fuzzy sets per input")
    q_sets: int | None = option(None, check=at_least(2),
                                doc="sets of q (the first input); null: sets")
    x_sets: int | None = option(None, check=at_least(2),
                                doc="sets of each estimator's second input; null: sets")
    membership: Literal["triangular", "gaussian"] = option(
        "triangular", doc="triangular (a partition of unity) or gaussian")
    q_range: tuple[float, float] = option((-3.2, 3.2), check=_ordered_range,
                                          doc="universe of q, rad")
    qd_range: tuple[float, float] = option((-4.0, 4.0), check=_ordered_range,
                                           doc="universe of qd (F1), rad/s")
    qddr_range: tuple[float, float] = option((-60.0, 60.0), check=_ordered_range,
                                             doc="universe of qdd_r (F2), rad/s^2")
    qdd_range: tuple[float, float] = option((-60.0, 60.0), check=_ordered_range,
                                            doc="universe of qdd (F3), rad/s^2")


def arithmetics() -> tuple[str, ...]:
    """``controller.arithmetic`` values: float, and those the plugins add."""
    return ("float", *registry.arithmetics())


def _arithmetic(value: Any) -> str | None:
    if value not in arithmetics():
        return f"must be one of {', '.join(map(repr, arithmetics()))}, got {value!r}"
    return None


_arithmetic.choices = arithmetics  # known only once the plugins are loaded


def arithmetic_option(doc: str) -> Any:
    """The ``arithmetic`` key of a controller spec whose type has a hardware law: float,
    or an arithmetic a plugin adds (``fixed``: the FPGA datapath). A spec without the
    key is float."""
    return option("float", check=_arithmetic, doc=doc)


def _estimator_names(value: Any) -> str | None:
    bad = [v for v in value if v not in ("F1", "F2", "F3")]
    if bad or len(set(value)) != len(value):
        return f"must be a list of distinct F1, F2, F3 ([] for none), got {value}"
    return None


@schema
class FuzzySmcSpec(SurfaceBase):
    """MIMO adaptive fuzzy-estimator SMC, eqs. 91 to 95."""

    type: Literal["fuzzy_smc"] = "fuzzy_smc"
    KD: Joint3 = option((30.0, 30.0, 30.0), check=nonnegative,
                        doc="linear gain K_D on s, N m s/rad", batch=PER_RUN)
    W: Joint3 = option((30.0, 30.0, 30.0), check=nonnegative,
                       doc="switching gain W, N m", batch=PER_RUN)
    phi: Joint3 = option((0.1, 0.1, 0.1), check=positive, doc="boundary-layer width, rad/s",
                         batch=PER_RUN)
    Gamma: Joint3 = option((50.0, 50.0, 50.0), check=nonnegative,
                           doc="adaptation gain per joint, N m s^-1 per rad/s", batch=PER_RUN)
    sigma: float = option(0.0, check=nonnegative, doc="sigma-modification rate, 1/s")
    theta_max: float = option(200.0, check=positive, doc="bound on every |theta|, N m")
    estimators: list[str] = option(["F1", "F2", "F3"], check=_estimator_names,
                                   doc="F1 (q, qd), F2 (q, qdd_r), F3 (q, qdd)")
    fuzzy: FuzzySetsSpec = section(FuzzySetsSpec)
    accel_cutoff: float = option(20.0, check=positive,
                                 doc="low-pass cutoff of the qdd estimate, Hz")
    model_free: bool = option(False, doc="drop M^ qdd_r + C^ qd_r + G^ (only F, K_D, W)")
    adapt: bool = option(True, doc="adapt theta (false: theta stays 0)")
    arithmetic: str = arithmetic_option(
        "float, or an arithmetic a plugin adds: fixed, the bit-true fixed-point datapath of "
        "the FPGA design (hdl_gen; needs model_free and the formats of the scenario's hdl "
        "section)")

    def __post_init__(self) -> None:
        if self.sigma * max(self.Gamma) / self.rate >= 1.0:
            # the discrete sigma-modification multiplies theta by 1 - sigma Gamma / rate
            raise FieldError("sigma", f"sigma x Gamma / rate = "
                             f"{self.sigma * max(self.Gamma) / self.rate:g} must be below 1")


# Every registered controller type's spec (the core's, pumactl.control.builtin, and the
# plugins'), told apart by ``type``; boundary_layer, the core's first, is the default.
ControllerSpec = registered(ControllerBase, registry.controller_specs)


# --- simulation, metrics, output --------------------------------------------------------------
@schema
class SimSpec(Schema):
    duration: float = option(10.0, check=positive, doc="horizon, s")
    integrator: Literal["rk4", "solve_ivp"] = option(
        "rk4", doc="fixed-step RK4 between samples, or scipy solve_ivp (the accuracy reference)")
    substeps: int = option(1, check=between(1, 10_000),
                           doc="RK4 steps per controller period (at most 10,000)")
    engine: Literal["auto", "numba", "numpy"] = option(
        "auto", doc="the compiled kernel (numba) or the numpy loop; auto: numba when the law "
        "and integrator have a kernel")
    rtol: float = option(1e-10, check=positive, doc="solve_ivp relative tolerance")
    atol: float = option(1e-12, check=positive, doc="solve_ivp absolute tolerance")
    q0: Joint3 | None = option(None, doc="initial position, rad; null: the trajectory's start",
                               batch=PER_RUN)
    qd0: Joint3 = option((0.0, 0.0, 0.0), doc="initial velocity, rad/s", batch=PER_RUN)
    max_abs_q: float = option(20.0, check=positive, doc="divergence bound on |q|, rad")
    max_abs_qd: float = option(100.0, check=positive, doc="divergence bound on |qd|, rad/s")
    max_memory_mb: float = option(2048.0, check=positive,
                                  doc="refuse horizons whose time series would exceed this, MiB",
                                  batch=PER_RUN)


@schema
class MetricsSpec(Schema):
    transient: float = option(1.0, check=nonnegative,
                              doc="chattering metrics ignore t < transient, s")
    cutoff: float = option(50.0, check=positive,
                           doc="high-frequency torque RMS counts content above this, Hz")
    settling_band: float = option(0.02, check=positive, doc="settling band, fraction of step")
    s_deadband: float = option(1e-6, check=nonnegative,
                               doc="|s| at or below this counts as zero for sign changes, rad/s")


@schema
class OutputSpec(Schema):
    dir: str = option("results", doc="output root for run folders")
    plots: bool = option(True, doc="write figures/*.png")
    series: bool = option(True, doc="write the time series, timeseries.csv",
                          was="timeseries")


@schema
class Scenario(Schema):
    name: str = option("scenario", doc="used in the run folder name", batch=PER_RUN)
    seed: int = option(0, check=nonnegative, doc="root seed of every random stream",
                       batch=PER_RUN)
    plant: PlantSpec = section(PlantSpec)
    trajectory: TrajectorySpec = option(StepSpec())
    disturbance: DisturbanceSpec = option(NoDisturbance())
    controller: ControllerSpec = option(BoundaryLayerSpec())
    sim: SimSpec = section(SimSpec)
    metrics: MetricsSpec = section(MetricsSpec)
    output: OutputSpec = section(OutputSpec, batch=PER_RUN)
    # plugin sections by key (e.g. "hdl"), each with its defaults when absent;
    # written at the top level of the YAML, read as attributes (scenario.hdl)
    extensions: Mapping[str, Any] = field(default_factory=dict, hash=False)

    @staticmethod
    def __extensions__() -> dict[str, type]:
        return registry.sections()

    def __getattr__(self, name: str) -> Any:
        # only reached for names that are not fields: the plugin sections
        extensions = self.__dict__.get("extensions") or {}
        if name in extensions:
            return extensions[name]
        raise AttributeError(f"{type(self).__name__} has no attribute or section {name!r}")

    def __post_init__(self) -> None:
        if not self.extensions and registry.sections():
            # built in code, not by the loader: the plugin sections take their defaults
            object.__setattr__(self, "extensions",
                               {k: cls() for k, cls in extension_sections(Scenario).items()})
        period = 1.0 / self.controller.rate
        if period > self.sim.duration:
            raise FieldError(
                "controller.rate", f"a period of {period:g} s is longer than sim.duration "
                f"{self.sim.duration:g} s")
        d = self.disturbance
        if isinstance(d, BandLimitedNoiseSpec):
            ratio = d.sample_time / period
            if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
                # The noise must switch at control periods only, so that no
                # integrator step crosses a discontinuity of the torque.
                raise FieldError(
                    "disturbance.sample_time", f"{d.sample_time:g} s is not a whole multiple "
                    f"of the controller period {period:g} s")
        for check in registry.checks():
            check(self)


