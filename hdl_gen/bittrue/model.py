"""The bit-true integer model of the FPGA controller, on numpy int64 over the batch axis.

:class:`NumpyOps` runs :func:`hdl_gen.design.datapath.joint_datapath` on arrays of
shape (N, n) (a batch of runs, the n joints side by side), with exactly the
rounding and saturation the RTL implements. :class:`FixedPointController`
wraps it in the :class:`pumactl.control.base.Controller` protocol, so
``simulate()`` closes the loop with the plant; ``controller.arithmetic: fixed``
selects it.

The lambda tuning law, when enabled, runs outside the datapath as a supervisor:
every ``1 / tuning.rate`` s it computes lambda in floating point from the
measured e and edot, and writes the quantised value into the lambda gain
register (in hardware: through the gain write port, from a soft core or host).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hdl_gen.design.datapath import INPUT_FORMATS, INPUTS, FuzzyRuleOps, Narrowing, Ops
from hdl_gen.design.fixed import FixedSpec, QFormat, fold_extreme
from hdl_gen.design.sqrt import NumpySqrt


@dataclass
class Fx:
    """A fixed-point value: int64 codes and their format."""

    value: np.ndarray
    fmt: QFormat


class Registers:
    """The datapath's state: the consequent memories and the per-joint registers."""

    def __init__(self, spec: FixedSpec, n: int) -> None:
        self.theta = {name: np.zeros((n, spec.joints, spec.rules), dtype=np.int64)
                      for name in spec.estimators}
        self.state: dict[str, np.ndarray] = {}
        self.n = n


class NumpyOps(Ops, FuzzyRuleOps, NumpySqrt):
    """The :class:`~hdl_gen.design.datapath.Ops` backend of the integer model.

    Parameters
    ----------
    spec : FixedSpec
    registers : Registers
        Read during the sample; written by :meth:`commit` at its end.
    inputs : name -> (N, n) int64 codes
    gains : name -> (N, n) or (n,) int64 codes
    saturations : label -> (N, n) int64, incremented where a narrowing clamps
    """

    def __init__(self, spec: FixedSpec, registers: Registers, inputs: dict, gains: dict,
                 saturations: dict, record: bool = False, extremes: dict | None = None) -> None:
        super().__init__(spec, record)
        self.registers, self.inputs, self.gains = registers, inputs, gains
        self.saturations = saturations
        self.extremes = extremes  # label -> largest |value| before narrowing (hdl-ranges)
        self.outputs: dict[str, Fx] = {}
        self._pending_state: dict[str, np.ndarray] = {}
        self._pending_rules: list[tuple[str, np.ndarray, np.ndarray]] = []
        self._shape = (registers.n, spec.joints)

    def _narrow(self, x: np.ndarray, n: Narrowing, fmt: QFormat, label: str) -> Fx:
        if self.extremes is not None:  # the exact value, before rounding and clamping
            top = float(np.max(np.abs(x))) * 2.0 ** -(fmt.frac + n.shift)
            fold_extreme(self.extremes, label, fmt, top)
        x = n.drop(x)
        clipped = np.minimum(np.maximum(x, n.lo), n.hi)
        self._saturated(label, clipped != x)
        return Fx(clipped, fmt)

    def _saturated(self, label: str, hits: np.ndarray) -> None:
        """Count the elements of ``label`` that a clamp changed (a family's op counts its
        clamps here too)."""
        if label in self.saturations:
            self.saturations[label] += hits
        else:
            self.saturations[label] = hits.astype(np.int64)

    def _mul(self, a, b, n, fmt, label):
        return self._narrow(a.value * b.value, n, fmt, label)

    def _add(self, a, b, sa, sb, subtract, n, fmt, label):
        x, y = a.value << sa, b.value << sb
        return self._narrow(x - y if subtract else x + y, n, fmt, label)

    def _split(self, u, count, t_fmt, label):
        frac = u.fmt.frac
        index = np.minimum(u.value >> frac, count - 2)
        return index, Fx(u.value - (index << frac), t_fmt)

    def _one_minus(self, t, label):
        return Fx((1 << t.fmt.frac) - t.value, t.fmt)

    def _select(self, flag, a, b, label):
        return Fx(np.where(flag.value != 0, a.value, b.value), a.fmt)

    def _input(self, name, fmt):
        return Fx(self.inputs[name], fmt)

    def _gain(self, name, fmt):
        return Fx(self.gains[name], fmt)

    def _const(self, code, fmt):
        return Fx(np.int64(code), fmt)

    def _state(self, name, fmt):
        value = self.registers.state.get(name)
        if value is None:
            value = self.registers.state[name] = np.zeros(self._shape, dtype=np.int64)
        return Fx(value, fmt)

    def _update(self, name, value):
        self._pending_state[name] = np.broadcast_to(value.value, self._shape).copy()

    def _rule_index(self, bank, iq, ix, corner):
        nx = self.spec.partitions[bank].n
        return (iq + corner[0]) * nx + (ix + corner[1])

    def _rule_read(self, bank, iq, ix, corner, fmt):
        index = self._rule_index(bank, iq, ix, corner)
        return Fx(np.take_along_axis(self.registers.theta[bank], index[..., None], -1)[..., 0],
                  fmt)

    def _rule_write(self, bank, iq, ix, corner, value):
        self._pending_rules.append((bank, self._rule_index(bank, iq, ix, corner), value.value))

    def _output(self, name, value):
        self.outputs[name] = value

    def commit(self) -> None:
        """End of the sample: the registers take their new values."""
        self.registers.state.update(self._pending_state)
        for bank, index, value in self._pending_rules:
            np.put_along_axis(self.registers.theta[bank], index[..., None], value[..., None], -1)


class IntegerDatapath:
    """The datapath with its registers: one call per control period.

    Parameters
    ----------
    spec : FixedSpec
    n : int
        Batch size.
    gains : name -> (N, n) or (n,) int codes; default the spec's.
    """

    def __init__(self, spec: FixedSpec, n: int = 1, gains: dict | None = None,
                 engine: str = "numpy") -> None:
        self.spec = spec
        self.gains = {k: np.asarray(v, dtype=np.int64) for k, v in (gains or spec.gains).items()}
        self.engine = engine  # "numpy" (the reference) or "numba" (the generated compiled code)
        self._compiled = None
        self.reset(n)
        # One recorded pass proves the widths (every intermediate within int64);
        # the per-sample passes then skip the bookkeeping.
        probe = Registers(spec, 1)
        zeros = {k: np.zeros((1, spec.joints), dtype=np.int64) for k in spec.law.inputs}
        first = {k: v[:1] if v.ndim == 2 else v for k, v in self.gains.items()}  # one member
        spec.law.run(NumpyOps(spec, probe, zeros, first, {}, record=True))

    def reset(self, n: int) -> None:
        self.registers = Registers(self.spec, n)
        self.saturations: dict[str, np.ndarray] = {}
        self.n = n

    extremes: dict | None = None  # set to {} to record every narrowing's largest |value|

    def compiled(self):
        """The generated numba model bound to these registers (built on first use), or
        False without numba."""
        if self._compiled is None:
            from hdl_gen.bittrue import compiled_model

            built = compiled_model.compile_sample(self.spec)
            self._compiled = False if built is None else \
                compiled_model.CompiledDatapath(self, *built)
        return self._compiled

    def sample(self, inputs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """One control period on input codes (N, n); returns the output codes (tau, s)."""
        if self.engine == "numba" and self.extremes is None and self.compiled():
            return self._compiled.sample(inputs)
        shaped = {k: np.broadcast_to(np.asarray(inputs[k], dtype=np.int64),
                                     (self.n, self.spec.joints))
                  for k in self.spec.law.inputs}
        ops = NumpyOps(self.spec, self.registers, shaped, self.gains, self.saturations,
                       extremes=self.extremes)
        self.spec.law.run(ops)
        ops.commit()
        shape = (self.n, self.spec.joints)
        return {k: np.broadcast_to(v.value, shape).copy() for k, v in ops.outputs.items()}


class FixedPointController:
    """The integer datapath as a :class:`~pumactl.control.base.Controller`.

    Inputs are quantised to their formats (round half up, saturate; counted as
    ``<name>.in``), the datapath runs on the codes, and the torque code is
    returned as N m.

    Parameters
    ----------
    spec : FixedSpec
    gains : name -> (N, n) or (n,) gain codes
    tuner : LambdaTuner, optional
        The supervisory lambda update, written through the gain register.
    """

    def __init__(self, spec: FixedSpec, gains: dict | None = None, tuner=None) -> None:
        self.spec = spec
        self.rate = spec.rate
        self.tuner = tuner
        # the generated numba code (bit-identical to the numpy reference, tested)
        self.datapath = IntegerDatapath(spec, 1, gains, engine="numba")
        self._q_prev: np.ndarray | None = None
        self._hits_for = None   # the registers the input hit counters are bound to
        self._extremes = None   # the compiled loop's range accumulators (hdl-ranges)

    def reset(self, n: int) -> None:
        self.datapath.reset(n)
        self.input_saturations: dict[str, np.ndarray] = {}
        self._q_prev = None
        if self.tuner is not None:
            self.tuner.reset(n)

    def _compiled_inputs(self):
        """The compiled model's input path (None while extremes are recorded, or without
        numba): quantisation constants per input, and the hit counts as views."""
        dp = self.datapath
        if dp.engine != "numba" or dp.extremes is not None:
            return None
        compiled = dp.compiled()
        if not compiled:
            return None
        self._bind_hits()
        return compiled

    def _bind_hits(self) -> None:
        """The input hit counters (inputs, N, n), bound as views into ``input_saturations``
        (once per reset)."""
        dp = self.datapath
        if self._hits_for is not dp.registers:
            law = self.spec.law
            fmts = [self.spec.formats[law.input_formats[name]] for name in law.inputs]
            self._q_consts = (np.array([2.0**f.frac for f in fmts]),
                              np.array([float(f.lo_int) for f in fmts]),
                              np.array([float(f.hi_int) for f in fmts]))
            self._hits = np.zeros((len(law.inputs), dp.n, self.spec.joints), np.int64)
            for k, name in enumerate(law.inputs):
                key = f"{name}.in"
                if key in self.input_saturations:
                    self._hits[k] = self.input_saturations[key]
                self.input_saturations[key] = self._hits[k]
            self._hits_for = dp.registers

    def quantize_inputs(self, q, qd, q_d, qd_d, qdd_d) -> dict[str, np.ndarray]:
        n = self.datapath.n
        codes = {}
        for name, value in zip(INPUTS, (q, q_d, qd, qd_d, qdd_d), strict=True):
            fmt = self.spec.formats[INPUT_FORMATS[name]]
            code, hit = fmt.quantize(np.broadcast_to(value, (n, self.spec.joints)))
            codes[name] = code
            if self.datapath.extremes is not None:
                fold_extreme(self.datapath.extremes, f"{name}.in", fmt,
                             float(np.max(np.abs(value))))
            key = f"{name}.in"
            self.input_saturations[key] = self.input_saturations.get(key, 0) + hit
        return codes

    def step(self, t, q, qd, q_d, qd_d, qdd_d):
        from pumactl.control import ControlOutput

        compiled = self._compiled_inputs()
        if self.tuner is not None:
            v = qd if self.spec.velocity == "measured" else (
                np.zeros_like(q) if self._q_prev is None else (q - self._q_prev) * self.rate)
            self._q_prev = np.array(q, copy=True)
            lam = self.tuner.update(q - q_d, v - qd_d)
            code, _ = self.spec.gain_formats["lambda"].quantize(lam)
            self.datapath.gains["lambda"] = code
        if compiled:  # quantisation and datapath in compiled code
            out = compiled.sample_floats((q, q_d, qd, qd_d, qdd_d), *self._q_consts,
                                         self._hits)
        else:
            out = self.datapath.sample(self.quantize_inputs(q, qd, q_d, qd_d, qdd_d))
        f = self.spec.formats
        return ControlOutput(f["tau"].to_float(out["tau"]), f["s"].to_float(out["s"]))

    def kernel_law(self) -> None:
        """The integer datapath has no compiled float law; it brings its own compiled
        loop instead (:meth:`compiled_loop`)."""
        return None

    _own_loop = None   # the OwnLoop, built once
    _loop_fn = None    # its compiled function, loaded on first use

    def compiled_loop(self):
        """The whole closed loop compiled with this design's generated datapath
        (:mod:`hdl_gen.bittrue.compiled_loop`, a :class:`pumactl.sim.kernel.OwnLoop`), or None
        (no numba, or the numpy reference engine: the Python loop then runs the
        step). It records the range extremes too when ``datapath.extremes`` is set.
        Compiles on first use, not here."""
        from hdl_gen.bittrue import compiled_model

        if compiled_model.numba is None or self.datapath.engine != "numba":
            return None
        if self._own_loop is None:
            from hdl_gen.bittrue import compiled_loop
            from pumactl.sim.kernel import OwnLoop

            self._own_loop = OwnLoop(
                self._run_loop, self._prepare_loop,
                ("theta_norm",) if self.spec.estimators else (),
                lambda: compiled_loop.store_extremes(self))
        return self._own_loop

    def _prepare_loop(self, n: int) -> tuple:
        from hdl_gen.bittrue import compiled_loop

        if self._loop_fn is None:  # here, before the kernel's threads start: never twice
            self._loop_fn, self._loop_layout = compiled_loop.compile_loop(self.spec)
        self.reset(n)
        return compiled_loop.law_arguments(self, n)

    def _run_loop(self, *args) -> None:
        self._loop_fn(*args)

    def saturation_counts(self) -> dict[str, np.ndarray]:
        """Clamping events so far, per signal label: (N, n) counts (joints separate); a
        clamp that is the law's own function (``DatapathLaw.clamps``) is not one."""
        own = set(self.spec.law.clamps)
        return {**self.input_saturations,
                **{k: v for k, v in self.datapath.saturations.items() if k not in own}}

    def signals(self) -> dict[str, np.ndarray]:
        banks = self.datapath.registers.theta.values()
        if not banks:
            return {}
        theta = self.spec.formats["theta"]
        sq = sum(np.sum(theta.to_float(b) ** 2, axis=-1) for b in banks)
        return {"theta_norm": np.sqrt(sq)}
