"""Hardware in the loop: the simulated plant on the host, the controller on the board.

:class:`Link` speaks the frame format of :mod:`hdl_gen.design.regmap` over a serial port
(pyserial, or anything with ``read(n)``, ``write(b)`` and ``reset_input_buffer()``):
one request, one reply, checked by CRC, sequence number, command and word count,
retried on a bad or missing reply. :class:`BoardController` is a
:class:`~pumactl.control.base.Controller` whose torques come from the board: each
control period it quantises the measured state exactly as the integer model does,
writes a changed lambda (online tuning) through the gain registers, and sends one
``SAMPLE``. :func:`run` closes the loop with ``pumactl run``'s plant, reference,
disturbance and metrics, in lockstep: the plant waits for the board, so the loop
needs no real-time host.

The same code drives the real board (``pumactl hil``) and the cosimulated board top
(:mod:`hdl_gen.checks.board_cosim`, a pty in place of the USB serial port).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from hdl_gen.design import regmap as rm
from pumactl.spec import PumactlError

DEFAULT_BAUD = 1_000_000
DEFAULT_TIMEOUT = 0.5   # s for one reply on a real board
DEFAULT_RETRIES = 5


class BoardLost(PumactlError):
    """No valid reply after every retry: the board is gone, or not a pumactl board."""


class DesignMismatch(PumactlError):
    """The board runs another design than the config's (another bitstream)."""


@dataclass
class LinkStats:
    """What the link counted: requests, retries and their causes, round-trip times (s)."""

    frames: int = 0
    retries: int = 0
    timeouts: int = 0
    reply_crc_errors: int = 0      # replies that arrived with a bad CRC
    request_crc_errors: int = 0    # requests the board received with a bad CRC (ERR_CRC)
    stale_replies: int = 0         # replies to an earlier try, skipped
    malformed_replies: int = 0     # a valid CRC, but the wrong command, word count or values
    # from writing a request's first byte to reading its reply's last (s)
    round_trips: list[float] = field(default_factory=list)
    # from one SAMPLE request to the next: what one control period costs the host (s)
    periods: list[float] = field(default_factory=list)

    def summary(self) -> dict:
        def stats(values) -> dict:
            ms = np.asarray(values) * 1e3
            pct = (lambda p: float(np.percentile(ms, p))) if ms.size else (lambda p: None)
            return {"median": pct(50), "p99": pct(99), "max": pct(100)}

        return {"frames": self.frames, "retries": self.retries, "timeouts": self.timeouts,
                "reply_crc_errors": self.reply_crc_errors,
                "request_crc_errors": self.request_crc_errors,
                "stale_replies": self.stale_replies,
                "malformed_replies": self.malformed_replies,
                "round_trip_ms": stats(self.round_trips),
                "period_ms": stats(self.periods)}


class Link:
    """Requests and replies over ``port``.

    Parameters
    ----------
    port : serial.Serial or alike
        Opened with a read timeout (``port.timeout``, s) no longer than ``timeout``.
    timeout : float
        Seconds to wait for one reply before retrying.
    retries : int
        Tries after the first before the board counts as lost.
    """

    def __init__(self, port, timeout: float = DEFAULT_TIMEOUT,
                 retries: int = DEFAULT_RETRIES) -> None:
        self.port = port
        self.timeout = timeout
        self.retries = retries
        self.stats = LinkStats()
        self._seq = 0
        # the design's map (regmap.layout): its SAMPLE reply's length and its longest
        # frame; until a design is known (check_board sets it), the 3-joint map's
        self.layout = None

    @property
    def _sample_words(self) -> int:
        return len(rm.OUTPUT_BLOCK if self.layout is None else self.layout.output_block)

    @property
    def _max_words(self) -> int:
        return rm.MAX_WORDS if self.layout is None else self.layout.max_words

    def request(self, cmd: int, addr: int, words=(), count: int | None = None,
                check=None) -> list[int]:
        """Send one request and return the reply's words (raises :class:`BoardLost`).

        The reply must echo the request's command and carry the words the command
        replies with (none for WRITE, ``count`` for READ, the output block for SAMPLE);
        ``check(words)`` may refuse their values (a reason, or ``""``). A reply that
        fails any of it is a bad reply, and the request is tried again.
        """
        seq = self._seq
        self._seq = (seq + 1) & 0xFF
        data = rm.frame(rm.SYNC_REQUEST, cmd, seq, addr, [int(w) for w in words], count)
        expect = {rm.WRITE: 0, rm.READ: count or 0, rm.SAMPLE: self._sample_words}[cmd]
        self.stats.frames += 1
        causes = []
        for attempt in range(self.retries + 1):
            if attempt:
                self.stats.retries += 1
                self.port.reset_input_buffer()
            sent = time.perf_counter()
            self.port.write(data)
            outcome = self._reply(seq, sent + self.timeout)
            if isinstance(outcome, tuple):
                rcmd, reply = outcome
                why = ""
                if rcmd != cmd:
                    why = f"a reply of command {_name(rcmd)} to {_name(cmd)}"
                elif len(reply) != expect:
                    why = f"{len(reply)} words where {_name(cmd)} replies with {expect}"
                elif check is not None:
                    why = check(reply)
                if not why:
                    self.stats.round_trips.append(time.perf_counter() - sent)
                    return reply
                self.stats.malformed_replies += 1
                outcome = f"malformed reply ({why})"
            causes.append(outcome)
            if outcome == "refused":
                raise BoardLost(f"the board refused a {_name(cmd)} of {len(data)} bytes at "
                                f"address 0x{addr:02X} (ERR_FRAME): not this design's map?")
        raise BoardLost(f"no valid reply from the board to {_name(cmd)} #{seq} after "
                        f"{self.retries + 1} tries ({', '.join(causes)}); is it connected, "
                        "flashed with this design and at this baud rate?")

    def _reply(self, seq: int, deadline: float):
        """``(command, words)`` of the reply to ``seq``, or why there is none ("timeout",
        "only stale replies", "bad crc", "board saw a bad crc", "refused")."""
        stale = False
        while True:
            head = self._read_until_sync(deadline)
            header = None if head is None else self._read(4, deadline)
            if header is None:
                if stale:  # late replies to earlier tries, then nothing: not a timeout
                    return "only stale replies"
                self.stats.timeouts += 1
                return "timeout"
            cmd, rseq, _addr, count = header
            body = self._read(rm.WORD_BYTES * count + 1, deadline) if count <= self._max_words \
                else None
            if body is None:
                self.stats.reply_crc_errors += 1   # a count no reply has: a corrupted header
                return "bad crc"
            if rm.crc8(header + body[:-1]) != body[-1]:
                self.stats.reply_crc_errors += 1
                return "bad crc"
            if cmd == rm.ERR_CRC:
                self.stats.request_crc_errors += 1
                return "board saw a bad crc"
            if rseq != seq:          # a late reply to an earlier try: read on
                self.stats.stale_replies += 1
                stale = True
                continue
            if cmd == rm.ERR_FRAME:
                return "refused"
            return cmd, [rm.word_value(body[k:k + rm.WORD_BYTES])
                         for k in range(0, rm.WORD_BYTES * count, rm.WORD_BYTES)]

    def _read_until_sync(self, deadline: float):
        while time.perf_counter() < deadline:
            b = self.port.read(1)
            if b and b[0] == rm.SYNC_REPLY:
                return b
        return None

    def _read(self, n: int, deadline: float) -> bytes | None:
        got = b""
        while len(got) < n and time.perf_counter() < deadline:
            got += self.port.read(n - len(got))
        return got if len(got) == n else None


def _name(cmd: int) -> str:
    return {v: k for k, v in rm.COMMANDS.items()}.get(cmd, f"0x{cmd:02X}")


class BoardController:
    """A controller whose torques come from the board, one ``SAMPLE`` per period.

    Parameters
    ----------
    model : FixedPointController
        The design's integer model: only its input quantiser, formats and lambda tuner
        are used (the datapath runs on the board).
    link : Link
    """

    def __init__(self, model, link: Link, samples: int = 0) -> None:
        self.model = model
        self.spec = model.spec
        self.rate = model.rate
        self.link = link
        self.samples = samples  # the board's sample counter, as last read (modulo 256)
        self._last_sample: float | None = None
        self.tuner = model.tuner
        self.statuses: list[int] = []
        self.tau_codes: list[np.ndarray] = []
        self._lambda_written: np.ndarray | None = None
        self._q_prev = None
        self.layout = rm.layout(self.spec)
        self._lambda_addr = self.layout.gain_address(list(self.spec.law.gains).index("lambda"),
                                                     0)

    @property
    def joints(self) -> int:
        return self.spec.joints

    def reset(self, n: int) -> None:
        if n != 1:
            raise ValueError("one board closes the loop of one plant")
        self.model.reset(1)
        self._q_prev = None
        self._lambda = self.model.datapath.gains["lambda"].reshape(-1)[-self.joints:] \
            .astype(float) \
            * self.spec.gain_formats["lambda"].lsb

    def step(self, t, q, qd, q_d, qd_d, qdd_d):
        from pumactl.control import ControlOutput

        if self.tuner is not None:   # as FixedPointController.step: lambda through the port
            v = qd if self.spec.velocity == "measured" else (
                np.zeros_like(q) if self._q_prev is None else (q - self._q_prev) * self.rate)
            self._q_prev = np.array(q, copy=True)
            code, _ = self.spec.gain_formats["lambda"].quantize(
                self.tuner.update(q - q_d, v - qd_d))
            code = np.asarray(code).reshape(-1)[-self.joints:]
            if self._lambda_written is None or np.any(code != self._lambda_written):
                self.link.request(rm.WRITE, self._lambda_addr, code.tolist())
                self._lambda_written = code.copy()
            self._lambda = code * self.spec.gain_formats["lambda"].lsb
        codes = self.model.quantize_inputs(q, qd, q_d, qd_d, qdd_d)
        words = [int(codes[name][0, j]) for name in self.spec.law.inputs
                 for j in range(self.joints)]
        now = time.perf_counter()
        if self._last_sample is not None:
            self.link.stats.periods.append(now - self._last_sample)
        self._last_sample = now
        reply = self.link.request(rm.SAMPLE, rm.INPUT_BASE, words, check=self._check_outputs)
        status = int(reply[self.joints]) & 0xFFFFFF
        counter = rm.status_fields(status)["samples"]
        if counter != (self.samples + 1) & 0xFF:
            raise BoardLost(f"the board's sample counter went from {self.samples} to "
                            f"{counter} over one sample: another host is driving it, or it "
                            "was reset mid-run")
        self.samples = counter
        tau = np.array(reply[:self.joints], dtype=np.int64)
        self.tau_codes.append(tau)
        self.statuses.append(status)
        f = self.spec.formats
        # s is not a port of the core: the host's s of the same quantised state
        deq = {k: f[self.spec.law.input_formats[k]].to_float(v) for k, v in codes.items()}
        s = (deq["qd"] - deq["qd_d"]) + self._lambda * (deq["q"] - deq["q_d"])
        return ControlOutput(f["tau"].to_float(tau[None]), s)

    def _check_outputs(self, words: list[int]) -> str:
        """Why a SAMPLE reply's words cannot be this design's outputs (``""`` if they can):
        a torque outside its format's range, a status word wider than 24 bits."""
        f = self.spec.formats["tau"]
        for j, w in enumerate(words[:self.joints]):
            if not f.lo_int <= w <= f.hi_int:
                return (f"torque {j} code {w} is outside its format {f.describe()} "
                        f"({f.lo_int} to {f.hi_int})")
        return ""

    def signals(self) -> dict:
        return {}

    def kernel_law(self) -> None:
        """The torques come over the link, one period at a time: the Python loop runs it."""
        return None

    def compiled_loop(self) -> None:
        return None

    def saturation_counts(self) -> dict:
        """The host's input quantiser's clamps (the board counts torque saturations)."""
        return dict(self.model.input_saturations)


def check_board(link: Link, spec, config: str = "the config") -> dict:
    """Read the status, id and design words; raise :class:`BoardLost` if it is not a pumactl
    board top, :class:`DesignMismatch` if it runs another design than ``spec``'s. Returns
    the status fields (the sample counter the run continues from)."""
    lay = rm.layout(spec)
    link.layout = lay
    start = lay.output_base + len(lay.output_block) - 1   # the status word
    words = link.request(rm.READ, start, count=len(rm.IDENTITY_BLOCK))
    status, ident, design = (w & 0xFFFFFF for w in words)
    if ident != rm.IDENT:
        raise BoardLost(f"the board answered, but its id reads 0x{ident:06X}, not "
                        f"0x{rm.IDENT:06X}: not a pumactl board top")
    want = rm.design_id(spec)
    if design != want:
        raise DesignMismatch(f"the board runs design 0x{design:06X}{_shipped_name(design)}, "
                             f"but {config} is design 0x{want:06X}: flash the bitstream of "
                             f"{config} (pumactl export-vhdl {config} --board ...), or give "
                             "hil the config the board was built from")
    return rm.status_fields(status)


def _shipped_name(design: int) -> str:
    """" (the design of the shipped fpga_compact.yaml)" when a shipped config has it."""
    from hdl_gen.design.fixed import from_scenario
    from pumactl import spec as spec_mod
    from pumactl.spec import shipped

    for path in sorted(shipped.root().glob("fpga*.yaml")):
        try:
            if rm.design_id(from_scenario(spec_mod.load(path))) == design:
                return f" (the design of the shipped {path.name})"
        except (PumactlError, ValueError):
            continue
    return " (no shipped config's)"


def run(scenario, link: Link, config: str = "the config"):
    """Close the loop of ``scenario`` (fixed arithmetic) through ``link``: a RunOutcome
    as :func:`pumactl.batch.runner.run_scenario` returns, with the board's torques.
    ``config`` names the scenario's file in a design mismatch."""
    from pumactl.analysis.metrics import compute
    from pumactl.batch import runner
    from pumactl.sim import sample_times, simulate
    from pumactl.sim.measure import metric_setup

    setup = runner.build(scenario)
    status = check_board(link, setup.controller.spec, config)
    board = BoardController(setup.controller, link, samples=status["samples"])
    setup = dataclasses.replace(setup, controller=board)
    mp = metric_setup(sample_times(setup.settings.duration, board.rate), scenario.metrics,
                      setup.step, 1, board.joints)
    start = time.perf_counter()
    result = simulate(setup.plant, board, setup.reference, setup.disturbance, setup.settings,
                      setup.q0, setup.qd0, setup.torque_limit, metrics=mp)
    wall = time.perf_counter() - start
    return runner.RunOutcome(setup, result, compute(result, scenario.metrics, setup.step),
                             wall), board
