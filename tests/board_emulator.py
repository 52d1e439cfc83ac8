"""A board top in Python, for tests: the frame protocol of hdl_gen.design.regmap over a pty,
with the integer model (hdl_gen.bittrue.model.IntegerDatapath) in place of the FPGA.

It answers as the RTL does (tests/test_board.py holds the RTL to the same frames):
ids, the design identity, ERR_CRC for a corrupted request, a repeated SAMPLE answered
without running, gain writes, the status word. ``stop_after`` samples it goes silent
(a lost board). For the hostile cases: ``design`` reads another design's identity (a
board flashed with another config), ``other_host`` runs that many extra samples before
every one of ours (another host driving the board), and ``mutate(frame, n)`` may
rewrite (or drop, with ``b""``) the n-th reply frame before it is sent.
"""

from __future__ import annotations

import os
import threading
import tty

import numpy as np

from hdl_gen.bittrue.model import IntegerDatapath
from hdl_gen.design import regmap as rm
from hdl_gen.design.datapath import INPUTS
from hdl_gen.design.fixed import GAINS


class BoardEmulator:
    def __init__(self, spec, stop_after: int | None = None, *, design: int | None = None,
                 other_host: int = 0, mutate=None) -> None:
        self.spec = spec
        self.design = rm.design_id(spec) if design is None else design
        self.other_host = other_host
        self.mutate = mutate
        self.replies = 0
        self.model = IntegerDatapath(spec, 1)
        self.layout = rm.layout(spec)
        self.n = spec.joints
        self.inputs = np.zeros(len(INPUTS) * self.n, dtype=np.int64)
        self.stop_after = stop_after
        self.samples = 0
        self.frame_errors = 0
        self.last_seq: int | None = None
        self.tau = [0] * self.n
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.port = os.ttyname(self.slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)

    def __enter__(self) -> BoardEmulator:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        os.close(self.master)
        os.close(self.slave)

    def _read(self, n: int) -> bytes | None:
        got = b""
        while len(got) < n:
            if self._stop.is_set():
                return None
            try:
                chunk = os.read(self.master, n - len(got))
            except BlockingIOError:
                chunk = b""
            if not chunk:
                self._stop.wait(0.001)
            got += chunk
        return got

    def _serve(self) -> None:
        os.set_blocking(self.master, False)
        while not self._stop.is_set():
            b = self._read(1)
            if b is None:
                return
            if b[0] != rm.SYNC_REQUEST:
                continue
            header = self._read(4)
            if header is None:
                return
            cmd, seq, addr, count = header
            body = self._read((0 if cmd == rm.READ else 3 * count) + 1)
            if body is None:
                return
            if rm.crc8(header + body[:-1]) != body[-1]:
                self.frame_errors += 1
                self._reply(rm.ERR_CRC, seq, 0, [])
                continue
            words = [rm.word_value(body[k:k + 3]) for k in range(0, len(body) - 1, 3)]
            if cmd == rm.READ:
                regs = self._outputs() + [rm.IDENT, self.design]
                self._reply(cmd, seq, addr, regs[addr - self.layout.output_base:][:count])
            elif cmd == rm.WRITE and addr >= self.layout.gain_base:
                for k, w in enumerate(words):
                    gi, j = divmod(addr - self.layout.gain_base + k, self.layout.gain_stride)
                    name = list(GAINS)[gi]
                    gains = self.model.gains[name].reshape(-1, self.n).copy()
                    gains[..., j] = w
                    self.model.gains[name] = gains.reshape(self.model.gains[name].shape)
                self._reply(cmd, seq, addr, [])
            elif cmd == rm.SAMPLE:
                if seq != self.last_seq:
                    if self.stop_after is not None and self.samples >= self.stop_after:
                        return   # the board is gone
                    self.inputs[addr:addr + len(words)] = words
                    n = self.n
                    codes = {name: self.inputs[n * k:n * k + n][None, :]
                             for k, name in enumerate(INPUTS)}
                    self.tau = [int(x) for x in self.model.sample(codes)["tau"][0]]
                    self.samples += 1 + self.other_host
                    self.last_seq = seq
                self._reply(cmd, seq, self.layout.output_base, self._outputs())
            else:
                self.frame_errors += 1
                self._reply(rm.ERR_FRAME, seq, 0, [])

    def _outputs(self) -> list[int]:
        status = (self.samples & 0xFF) | ((self.frame_errors & 0xFF) << 8)
        return [*self.tau, status]

    def _reply(self, cmd: int, seq: int, addr: int, words: list[int]) -> None:
        data = rm.frame(rm.SYNC_REPLY, cmd, seq, addr, words)
        if self.mutate is not None:
            data = self.mutate(data, self.replies)
        self.replies += 1
        if data:
            os.write(self.master, data)
