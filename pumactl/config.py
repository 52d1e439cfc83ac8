"""The scenario schema, and loading a YAML scenario with ``--set`` overrides.

A scenario holds ``name``, ``seed``, ``plant``, ``trajectory``, ``disturbance``,
``controller``, ``sim``, ``metrics`` and ``output``. Every key has a default, so
an empty file is a valid scenario (boundary-layer SMC, data1 gains, step to
the default pose). Gains use the paper's symbols and take a scalar or three
per-joint values. Units are SI: s, Hz, rad, rad/s, N m.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml

from pumactl.errors import ConfigError
from pumactl.plant.params import PARAMETER_NAMES
from pumactl.schema import (
    Joint3,
    JointFlags,
    at_least,
    build,
    nonnegative,
    option,
    positive,
    section,
    to_plain,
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


@dataclass(frozen=True)
class Uncertainty:
    """How a set of PUMA 560 constants departs from the published nominal values."""

    mode: Literal["nominal", "uniform", "corner", "scale", "plant"] = option(
        "nominal", doc="nominal; uniform in the +/- box; a fixed corner; a scale factor; "
        "plant (controller model only: the plant's true constants)")
    fraction: float = option(1.0, check=nonnegative,
                             doc="size of the box as a fraction of the published tolerances")
    corner: str | dict[str, float] = option(
        "upper", check=_corner, doc="upper, lower, or a mapping of constant to -1/0/+1")
    scale: float = option(1.0, check=positive, doc="factor on every constant (mode scale)")
    seed: int | None = option(None, doc="seed for mode uniform; default: from the scenario seed")
    overrides: dict[str, float] = option({}, check=_parameter_names,
                                         doc="exact values for named constants, applied last")


@dataclass(frozen=True)
class PlantSpec:
    uncertainty: Uncertainty = section(Uncertainty)
    viscous: Joint3 = option((0.0, 0.0, 0.0), check=nonnegative, doc="viscous friction, N m s/rad")
    coulomb: Joint3 = option((0.0, 0.0, 0.0), check=nonnegative, doc="Coulomb friction, N m")
    coulomb_velocity: float = option(1e-3, check=positive,
                                     doc="tanh smoothing velocity of Coulomb friction, rad/s")
    torque_limit: Joint3 | None = option(None, check=positive,
                                         doc="actuator limit |tau| per joint, N m; null: none")

    def __post_init__(self) -> None:
        if self.uncertainty.mode == "plant":
            raise ValueError("uncertainty.mode: 'plant' is only meaningful for controller.model")


# --- trajectories -------------------------------------------------------------------------
@dataclass(frozen=True)
class _PointToPointSpec:
    """A move from ``start`` to ``final`` that begins at ``t0``."""

    start: Joint3 = option((0.0, 0.0, 0.0), doc="initial position, rad")
    final: Joint3 = option(DEFAULT_FINAL, doc="final position, rad")
    t0: float = option(0.0, check=nonnegative, doc="time the move (or the step) starts, s")


@dataclass(frozen=True)
class StepSpec(_PointToPointSpec):
    type: Literal["step"] = "step"


@dataclass(frozen=True)
class SmoothStepSpec(_PointToPointSpec):
    type: Literal["smooth_step"] = "smooth_step"
    time_constant: float = option(0.2, check=positive,
                                  doc="critically damped 2nd-order filter time constant, s")


@dataclass(frozen=True)
class QuinticSpec(_PointToPointSpec):
    type: Literal["quintic"] = "quintic"
    duration: float = option(2.0, check=positive, doc="duration of the move, s")


@dataclass(frozen=True)
class SineSpec:
    type: Literal["sine"] = "sine"
    offset: Joint3 = option((0.0, 0.0, 0.0), doc="centre, rad")
    amplitude: Joint3 = option((0.5, 0.5, 0.5), doc="amplitude, rad")
    frequency: Joint3 = option((0.5, 0.5, 0.5), check=positive, doc="frequency, Hz")
    phase: Joint3 = option((0.0, 0.0, 0.0), doc="phase, rad")


TrajectorySpec = StepSpec | SmoothStepSpec | QuinticSpec | SineSpec


# --- disturbances ---------------------------------------------------------------------------
@dataclass(frozen=True)
class NoDisturbance:
    type: Literal["none"] = "none"


@dataclass(frozen=True)
class BandLimitedNoiseSpec:
    """Simulink's band-limited white noise: Gaussian samples held for ``sample_time``."""

    type: Literal["band_limited_noise"] = "band_limited_noise"
    sample_time: float = option(0.1, check=positive, doc="Ts, s; also the correlation time")
    relative_amplitude: float = option(0.4, check=nonnegative,
                                       doc="r in '40 % relative to the input amplitude'")
    reading: Literal["sigma", "peak", "power"] = option(
        "sigma", doc="sigma: sd = r A; peak: 3 sd = r A; power: P = r A^2")
    amplitude: Joint3 | None = option(
        None, check=nonnegative, doc="A per joint (N m for torque, rad for position); null: "
        "37.2 N m (|g1|, joint 2 gravity scale) for torque, the reference excursion for position")
    power: Joint3 | None = option(None, check=nonnegative,
                                  doc="noise power P (PSD height); overrides the relative form")
    inject: Literal["torque", "position"] = option("torque", doc="joint torque or measured q")
    joints: JointFlags = option((True, True, True), doc="per-joint enable")
    seed: int | None = option(None, doc="noise seed; default: from the scenario seed")


DisturbanceSpec = NoDisturbance | BandLimitedNoiseSpec


# --- controllers ----------------------------------------------------------------------------
@dataclass(frozen=True)
class _SampledControllerSpec:
    """Keys every controller has: its sample rate, velocity source and model."""

    rate: float = option(1000.0, check=positive, doc="controller sample rate, Hz")
    velocity: Literal["measured", "difference"] = option(
        "measured", doc="qd from the encoder velocity, or a backward difference of q")
    model: Uncertainty = section(Uncertainty)


def _ordered_range(value: Any) -> str | None:
    if value is not None and not value[0] < value[1]:
        return f"must be [low, high] with low < high, got {list(value)}"
    return None


@dataclass(frozen=True)
class TuningSpec:
    """Model-free online tuning of lambda (eqs. 104 to 106); see docs/model.md."""

    enabled: bool = option(False, doc="tune lambda online")
    rate: float = option(10.0, check=positive, doc="update rate, Hz (below the controller rate)")
    r_min: float = option(1.0, check=positive, doc="r_v,min of eq. 105")
    alpha_min: float = option(0.95, check=positive, doc="lower clamp of alpha per update")
    alpha_max: float = option(1.05, check=positive, doc="upper clamp of alpha per update")
    lambda_min: Joint3 = option((1.0, 2.0, 2.0), check=positive, doc="lower clamp of lambda, 1/s")
    lambda_max: Joint3 = option((30.0, 60.0, 60.0), check=positive,
                                doc="upper clamp of lambda, 1/s")

    def __post_init__(self) -> None:
        if not self.alpha_min <= 1.0 <= self.alpha_max:
            raise ValueError("alpha_min: the clamp [alpha_min, alpha_max] must contain 1")
        if any(lo > hi for lo, hi in zip(self.lambda_min, self.lambda_max, strict=True)):
            raise ValueError("lambda_min: must not exceed lambda_max")


@dataclass(frozen=True)
class _SurfaceSpec(_SampledControllerSpec):
    """The sliding surface s = edot + lambda e, and its optional online tuning."""

    lambda_: Joint3 = option((3.0, 6.0, 6.0), check=positive, doc="sliding slope, 1/s")
    tuning: TuningSpec = section(TuningSpec)


@dataclass(frozen=True)
class _SlidingSpec(_SurfaceSpec):
    """Gains of the model-based sliding-mode laws, in the paper's symbols."""

    K: Joint3 = option((30.0, 30.0, 30.0), check=positive, doc="switching gain, N m")
    A: Joint3 = option((30.0, 30.0, 30.0), check=nonnegative,
                       doc="linear surface gain, N m s/rad")


@dataclass(frozen=True)
class BoundaryLayerSpec(_SlidingSpec):
    """Boundary-layer SMC, eqs. 72 and 77: sat(s / phi) in place of sgn(s)."""

    type: Literal["boundary_layer"] = "boundary_layer"
    phi: Joint3 = option((0.1, 0.1, 0.1), check=positive, doc="boundary-layer width, rad/s")


@dataclass(frozen=True)
class SmcSpec(_SlidingSpec):
    """Classical SMC with sgn(s), eq. 65."""

    type: Literal["smc"] = "smc"


@dataclass(frozen=True)
class PdGravitySpec(_SampledControllerSpec):
    """PD plus gravity compensation: tau = G^(q) - Kp e - Kd edot."""

    type: Literal["pd_gravity"] = "pd_gravity"
    Kp: Joint3 = option((30.0, 30.0, 30.0), check=positive,
                        doc="N m/rad (the paper quotes Kp = Kv = 30)")
    Kd: Joint3 = option((30.0, 30.0, 30.0), check=positive, doc="N m s/rad")


@dataclass(frozen=True)
class ComputedTorqueSpec(_SampledControllerSpec):
    """Computed torque: tau = M^(qdd_d - Kd edot - Kp e) + C^ qd + G^."""

    type: Literal["computed_torque"] = "computed_torque"
    Kp: Joint3 = option((100.0, 100.0, 100.0), check=positive, doc="1/s^2 (omega_n = 10 rad/s)")
    Kd: Joint3 = option((20.0, 20.0, 20.0), check=positive, doc="1/s (critically damped)")


@dataclass(frozen=True)
class FuzzySetsSpec:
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


def _estimator_names(value: Any) -> str | None:
    bad = [v for v in value if v not in ("F1", "F2", "F3")]
    if bad or len(set(value)) != len(value):
        return f"must be a list of distinct F1, F2, F3 ([] for none), got {value}"
    return None


@dataclass(frozen=True)
class FuzzySmcSpec(_SurfaceSpec):
    """MIMO adaptive fuzzy-estimator SMC, eqs. 91 to 95."""

    type: Literal["fuzzy_smc"] = "fuzzy_smc"
    KD: Joint3 = option((30.0, 30.0, 30.0), check=nonnegative,
                        doc="linear gain K_D on s, N m s/rad")
    W: Joint3 = option((30.0, 30.0, 30.0), check=nonnegative,
                       doc="switching gain W, N m")
    phi: Joint3 = option((0.1, 0.1, 0.1), check=positive, doc="boundary-layer width, rad/s")
    Gamma: Joint3 = option((50.0, 50.0, 50.0), check=nonnegative,
                           doc="adaptation gain per joint, N m s^-1 per rad/s")
    sigma: float = option(0.0, check=nonnegative, doc="sigma-modification rate, 1/s")
    theta_max: float = option(200.0, check=positive, doc="bound on every |theta|, N m")
    estimators: list[str] = option(["F1", "F2", "F3"], check=_estimator_names,
                                   doc="F1 (q, qd), F2 (q, qdd_r), F3 (q, qdd)")
    fuzzy: FuzzySetsSpec = section(FuzzySetsSpec)
    accel_cutoff: float = option(20.0, check=positive,
                                 doc="low-pass cutoff of the qdd estimate, Hz")
    model_free: bool = option(False, doc="drop M^ qdd_r + C^ qd_r + G^ (only F, K_D, W)")
    adapt: bool = option(True, doc="adapt theta (false: theta stays 0)")
    arithmetic: Literal["float", "fixed"] = option(
        "float", doc="float, or the bit-true fixed-point datapath of the FPGA design "
        "(hdl_gen; needs model_free and the formats of the scenario's hdl section)")

    def __post_init__(self) -> None:
        if self.arithmetic == "fixed":
            if not self.model_free:
                raise ValueError("arithmetic: fixed is the FPGA datapath, which has no model "
                                 "M^ C^ G^; set model_free: true")
            if self.sigma != 0.0:
                raise ValueError("arithmetic: fixed has no sigma-modification; set sigma: 0")
            if self.fuzzy.membership != "triangular":
                raise ValueError("arithmetic: fixed needs fuzzy.membership: triangular "
                                 "(two active sets per input)")
        if self.sigma * max(self.Gamma) / self.rate >= 1.0:
            # the discrete sigma-modification multiplies theta by 1 - sigma Gamma / rate
            raise ValueError(f"sigma: sigma x Gamma / rate = "
                             f"{self.sigma * max(self.Gamma) / self.rate:g} must be below 1")


ControllerSpec = (BoundaryLayerSpec | SmcSpec | PdGravitySpec | ComputedTorqueSpec
                  | FuzzySmcSpec)


# --- the FPGA design (hdl_gen) -----------------------------------------------------------------
@dataclass(frozen=True)
class HdlRanges:
    """Bounds of the datapath's signals (symmetric, |x| <= bound); formats derive from them."""

    q: float = option(4.0, check=positive, doc="q, q_d and e = q - q_d, rad")
    qd: float = option(8.0, check=positive, doc="qd, qd_d and edot, rad/s")
    s: float = option(16.0, check=positive, doc="s and lambda e, rad/s")
    tau: float = option(256.0, check=positive, doc="tau, F, K_D s, W sat and theta eps, N m")
    qdd: float = option(64.0, check=positive, doc="qdd_d, qdd_r, lambda edot, the qdd "
                        "estimate, rad/s^2")
    qdd_raw: float = option(1024.0, check=positive,
                            doc="the backward difference of qd (F3's filter input), rad/s^2")
    adapt: float = option(1.0, check=positive,
                          doc="Gamma dt s and Gamma dt s eps (one adaptation step), N m")


@dataclass(frozen=True)
class HdlGainRanges:
    """Bounds of the runtime gain registers (what the write port can set)."""

    lambda_: float = option(64.0, check=positive, doc="lambda, 1/s")
    KD: float = option(256.0, check=positive, doc="K_D, N m s/rad")
    W: float = option(256.0, check=positive, doc="W, N m")
    inv_phi: float = option(64.0, check=positive, doc="1 / phi, s/rad")
    gamma_dt: float = option(1.0, check=positive, doc="Gamma / rate, N m per rad/s")


def _widths(value: Any) -> str | None:
    bad = {k: v for k, v in value.items() if v != int(v) or not 2 <= v <= 31}
    return f"word lengths must be whole numbers from 2 to 31, got {bad}" if bad else None


@dataclass(frozen=True)
class HdlSpec:
    """Fixed-point formats and architecture of the exported controller (``hdl_gen``)."""

    word_length: int = option(18, check=at_least(4),
                              doc="bits of every data signal (18 fits one MULT18X18)")
    gain_word_length: int = option(18, check=at_least(4), doc="bits of every gain register")
    widths: dict[str, float] = option({}, check=_widths,
                                      doc="per-signal word lengths that override word_length, "
                                      "e.g. {theta: 24}")
    min_fraction_bits: int = option(4, check=nonnegative,
                                    doc="a format with fewer fraction bits is rejected")
    architecture: Literal["parallel", "shared"] = option(
        "parallel", doc="one datapath per joint, or one shared by the 3 joints in turn")
    pipeline: Literal["none", "multipliers", "all", "deep"] = option(
        "multipliers", doc="registers after no operator, after every multiplier, after "
        "every operator, or (deep) also on every raw product")
    gains: Literal["runtime", "constant"] = option(
        "runtime", doc="gain registers behind a write port, or constants baked in")
    ranges: HdlRanges = section(HdlRanges)
    gain_ranges: HdlGainRanges = section(HdlGainRanges)

    def __post_init__(self) -> None:
        for key, bits in (("word_length", self.word_length),
                          ("gain_word_length", self.gain_word_length)):
            if bits > 31:
                raise ValueError(f"{key}: {bits} bits; at most 31 (products must fit int64)")


# --- simulation, metrics, output --------------------------------------------------------------
@dataclass(frozen=True)
class SimSpec:
    duration: float = option(10.0, check=positive, doc="horizon, s")
    integrator: Literal["rk4", "solve_ivp"] = option(
        "rk4", doc="fixed-step RK4 between samples, or scipy solve_ivp (the accuracy reference)")
    substeps: int = option(1, check=at_least(1), doc="RK4 steps per controller period")
    engine: Literal["auto", "numba", "numpy"] = option(
        "auto", doc="the compiled kernel (numba) or the numpy loop; auto: numba when the law "
        "and integrator have a kernel")
    rtol: float = option(1e-10, check=positive, doc="solve_ivp relative tolerance")
    atol: float = option(1e-12, check=positive, doc="solve_ivp absolute tolerance")
    q0: Joint3 | None = option(None, doc="initial position, rad; null: the trajectory's start")
    qd0: Joint3 = option((0.0, 0.0, 0.0), doc="initial velocity, rad/s")
    max_abs_q: float = option(20.0, check=positive, doc="divergence bound on |q|, rad")
    max_abs_qd: float = option(100.0, check=positive, doc="divergence bound on |qd|, rad/s")
    max_memory_mb: float = option(2048.0, check=positive,
                                  doc="refuse horizons whose time series would exceed this, MiB")


@dataclass(frozen=True)
class MetricsSpec:
    transient: float = option(1.0, check=nonnegative,
                              doc="chattering metrics ignore t < transient, s")
    cutoff: float = option(50.0, check=positive,
                           doc="high-frequency torque RMS counts content above this, Hz")
    settling_band: float = option(0.02, check=positive, doc="settling band, fraction of step")
    s_deadband: float = option(1e-6, check=nonnegative,
                               doc="|s| at or below this counts as zero for sign changes, rad/s")


@dataclass(frozen=True)
class OutputSpec:
    dir: str = option("results", doc="output root for run folders")
    plots: bool = option(True, doc="write figures/*.png")
    timeseries: bool = option(True, doc="write timeseries.csv")


@dataclass(frozen=True)
class Scenario:
    name: str = option("scenario", doc="used in the run folder name")
    seed: int = option(0, doc="root seed of every random stream")
    plant: PlantSpec = section(PlantSpec)
    trajectory: TrajectorySpec = option(StepSpec())
    disturbance: DisturbanceSpec = option(NoDisturbance())
    controller: ControllerSpec = option(BoundaryLayerSpec())
    sim: SimSpec = section(SimSpec)
    metrics: MetricsSpec = section(MetricsSpec)
    output: OutputSpec = section(OutputSpec)
    hdl: HdlSpec = section(HdlSpec)

    def __post_init__(self) -> None:
        c = self.controller
        if getattr(c, "arithmetic", "float") == "fixed":
            from hdl_gen.fixed import from_controller  # the formats must exist before a run

            try:
                from_controller(c, self.hdl)
            except ConfigError as err:
                raise ValueError(f"{err.key}: {err.problem}") from None
        if self.sim.engine == "numba" and (
                self.sim.integrator != "rk4" or c.type == "fuzzy_smc"
                or getattr(c, "tuning", None) is not None and c.tuning.enabled):
            raise ValueError("sim.engine: the compiled kernel runs the smc, boundary_layer, "
                             "pd_gravity and computed_torque laws with rk4 and no lambda "
                             "tuning; use engine auto or numpy")
        period = 1.0 / self.controller.rate
        if period > self.sim.duration:
            raise ValueError(
                f"controller.rate: a period of {period:g} s is longer than sim.duration "
                f"{self.sim.duration:g} s")
        d = self.disturbance
        if isinstance(d, BandLimitedNoiseSpec):
            ratio = d.sample_time / period
            if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
                # The noise must switch on controller samples only, so that no
                # integrator step crosses a discontinuity of the torque.
                raise ValueError(
                    f"disturbance.sample_time: {d.sample_time:g} s is not a whole multiple of "
                    f"the controller period {period:g} s")


class _Loader(yaml.SafeLoader):
    """Safe YAML with YAML 1.2 floats: PyYAML alone reads ``1e-10`` as a string."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$""", re.X),
    list("-+0123456789"),
)


def yaml_load(text: str):
    """Parse YAML text the way scenario files are parsed."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass


def parse_override(text: str, source: str = "--set") -> tuple[str, Any]:
    """``"controller.K=300"`` -> ``("controller.K", 300)``; the value is read as YAML."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"{source} (--set {text})", "",
                          "expected KEY=VALUE, e.g. controller.K=300")
    try:
        value = yaml_load(raw) if raw.strip() else None
    except yaml.YAMLError as err:
        raise ConfigError(f"{source} (--set {text})", key,
                          f"value is not valid YAML: {_yaml_problem(err)}") from None
    return key, value


def apply_override(data: dict, key: str, value: Any, source: str) -> None:
    """Set dotted ``key`` in nested ``data`` in place, creating mappings on the way."""
    parts = key.split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            raise ConfigError(source, ".".join(parts[: i + 1]),
                              f"is {child!r}, not a mapping, so {key} cannot be set")
        node = child
    node[parts[-1]] = value


def read_yaml(path: Path) -> dict:
    """Read a YAML mapping from ``path``, or raise ConfigError naming the file."""
    source = str(path)
    if not path.exists():
        raise ConfigError(source, "", "no such file")
    if not path.is_file():
        raise ConfigError(source, "", "not a file")
    try:
        data = yaml_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(source, "", "not a UTF-8 text file") from None
    except yaml.YAMLError as err:
        raise ConfigError(source, "", f"malformed YAML: {_yaml_problem(err)}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(source, "",
                          f"expected a mapping of keys at the top, got {type(data).__name__}")
    return data


def _yaml_problem(err: yaml.YAMLError) -> str:
    mark = getattr(err, "problem_mark", None)
    problem = getattr(err, "problem", None) or str(err).splitlines()[0]
    if mark is not None:
        return f"{problem} (line {mark.line + 1}, column {mark.column + 1})"
    return problem


def from_dict(data: dict, source: str = "<scenario>") -> Scenario:
    """Validate plain data into a :class:`Scenario`."""
    return build(Scenario, data, source)


def load(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Load a scenario file, apply ``KEY=VALUE`` overrides, and validate it.

    Raises
    ------
    ConfigError
        One line naming the file (and the override), the key path and the problem.
    """
    path = Path(path)
    data = read_yaml(path)
    applied: dict[str, str] = {}
    for text in overrides:
        key, value = parse_override(text, str(path))
        apply_override(data, key, value, f"{path} (--set {text})")
        applied[key] = text
    try:
        scenario = from_dict(data, str(path))
        check_memory(scenario, str(path))
    except ConfigError as err:
        raise _blame_override(err, path, applied) from None
    return scenario


def _blame_override(err: ConfigError, path: Path, applied: dict[str, str]) -> ConfigError:
    """Name the ``--set`` that produced a bad value, if one did."""
    for key, text in applied.items():
        if err.key == key or err.key.startswith(key + ".") or err.key.startswith(key + "["):
            return ConfigError(f"{path} (--set {text})", err.key, err.problem)
    return err


# The per-joint signals a run records and writes to timeseries.csv (with t);
# io.py writes them, and the memory check below counts them.
TIMESERIES_SIGNALS = ("q_d", "q", "qd", "e", "s", "tau", "disturbance")
TIMESERIES_CHANNELS = 1 + 3 * len(TIMESERIES_SIGNALS)


def check_memory(scenario: Scenario, source: str) -> None:
    """Reject horizons whose recorded time series would not fit the memory budget."""
    samples = scenario.sim.duration * scenario.controller.rate + 1
    mib = samples * TIMESERIES_CHANNELS * 8 / 2**20
    if not math.isfinite(mib) or mib > scenario.sim.max_memory_mb:
        raise ConfigError(
            source, "sim.duration",
            f"{scenario.sim.duration:g} s at {scenario.controller.rate:g} Hz needs "
            f"{mib:,.0f} MiB of time series, over sim.max_memory_mb = "
            f"{scenario.sim.max_memory_mb:g}")


def resolved_dict(scenario: Scenario) -> dict:
    """The scenario with every default filled in, as plain data (for config.resolved.yaml)."""
    return to_plain(scenario)
