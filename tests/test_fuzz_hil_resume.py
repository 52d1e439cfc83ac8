"""Fuzz: random damage to what the board sends ``hil`` and to the files ``--resume`` reads.

- ``hil`` replies: a valid reply frame as the board emulator makes it, then bit flips,
  cuts, inserted bytes, or a changed command, count, sequence or word with the CRC made
  valid again. The link either returns words that are this design's outputs (the right
  count, every torque inside its format) or raises :class:`BoardLost`; never anything
  else.
- sweep records and tune checkpoint lines: a real one, then byte damage, or a leaf
  replaced by a random value with the checksum recomputed. A record is either refused
  with a reason or holds only what a sweep writes (a known status, finite numbers or
  null); a checkpoint is either refused in one line or holds only valid scores.

CI runs ``PUMACTL_FUZZ_EXAMPLES`` examples of each (default 40); the closing figures are
``PUMACTL_FUZZ_EXAMPLES=2000 python -m pytest tests/test_fuzz_hil_resume.py -n 0``.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hdl_gen.design import regmap as rm
from hdl_gen.design.fixed import from_scenario
from hdl_gen.host import hil
from pumactl.io.store import STATUSES, check_record
from pumactl.io.tune_files import CHECKPOINT, Generation, _checksum, read_checkpoint
from pumactl.spec import PumactlError, load

from .conftest import CONFIGS
from .test_verified_resume import _a_record, _generation, _rechecksummed

EXAMPLES = int(os.environ.get("PUMACTL_FUZZ_EXAMPLES", "40"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=False,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

SPEC = from_scenario(load(CONFIGS / "fpga.yaml", ["controller.arithmetic=fixed"]))
TAU = SPEC.formats["tau"]


class ScriptedPort:
    """A serial port whose every write is answered with the next scripted reply bytes."""

    def __init__(self, replies: list[bytes]) -> None:
        self.replies = list(replies)
        self.pending = b""

    def write(self, data: bytes) -> None:
        if self.replies:
            self.pending += self.replies.pop(0)

    def read(self, n: int) -> bytes:
        out, self.pending = self.pending[:n], self.pending[n:]
        return out

    def reset_input_buffer(self) -> None:
        self.pending = b""


def _emulator_reply(seq: int, tau: list[int], samples: int) -> bytes:
    """A SAMPLE reply as the board emulator sends it."""
    status = samples & 0xFF
    return rm.frame(rm.SYNC_REPLY, rm.SAMPLE, seq, rm.OUTPUT_BASE, [*tau, status])


def _recrc(frame: bytes) -> bytes:
    return frame[:-1] + bytes([rm.crc8(frame[1:-1])])


damage = st.one_of(
    st.tuples(st.just("flip"), st.integers(0, 200), st.integers(0, 7)),
    st.tuples(st.just("cut"), st.integers(0, 40), st.just(0)),
    st.tuples(st.just("insert"), st.integers(0, 40), st.integers(0, 255)),
    st.tuples(st.just("field"), st.integers(1, 4), st.integers(0, 255)),   # cmd seq addr count
    st.tuples(st.just("word"), st.integers(0, 3), st.integers(-(1 << 23), (1 << 23) - 1)),
)


def _damage(frame: bytes, how) -> bytes:
    kind, at, value = how
    b = bytearray(frame)
    if not b:
        return frame  # cut to nothing already
    if kind == "flip":
        b[at % len(b)] ^= 1 << value
        return bytes(b)
    if kind == "cut":
        return bytes(b[:at % len(b)])
    if kind == "insert":
        b.insert(at % (len(b) + 1), value)
        return bytes(b)
    if kind == "field":
        if len(b) < at + 2:
            return frame
        b[at] = value
        return _recrc(bytes(b))
    k = 5 + 3 * at
    if len(b) < k + 4:
        return frame
    b[k:k + 3] = (value & 0xFFFFFF).to_bytes(3, "big")
    return _recrc(bytes(b))


@FUZZ
@given(tau=st.lists(st.integers(TAU.lo_int, TAU.hi_int), min_size=3, max_size=3),
       hows=st.lists(damage, min_size=1, max_size=3), clean_retry=st.booleans())
def test_a_damaged_reply_is_retried_or_one_line_never_taken_wrong(tau, hows, clean_retry):
    seq = 0
    good = _emulator_reply(seq, tau, 1)
    bad = good
    for how in hows:
        bad = _damage(bad, how)
    replies = [bad, good if clean_retry else bad]
    link = hil.Link(ScriptedPort(replies), timeout=0.002, retries=1)
    board = hil.BoardController.__new__(hil.BoardController)
    board.spec = SPEC
    try:
        words = link.request(rm.SAMPLE, rm.INPUT_BASE, [0] * 15, check=board._check_outputs)
    except hil.BoardLost as err:
        assert str(err) and "\n" not in str(err)
        return
    assert len(words) == len(rm.OUTPUT_BLOCK)
    assert all(TAU.lo_int <= w <= TAU.hi_int for w in words[:3])


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    return _a_record(tmp_path_factory.mktemp("record"))


def _leaves(node, path=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _leaves(v, (*path, i))
    else:
        yield path


def _set(node, path, value):
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value


junk = st.one_of(st.none(), st.booleans(), st.integers(-10**9, 10**9),
                 st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=6),
                 st.lists(st.floats(allow_nan=True), max_size=4), st.just({}))


def _valid_record_values(body: dict) -> None:
    assert body["status"] in STATUSES
    m = body["metrics"]
    for x in [m["rms_error"], *(v for vs in m["joints"].values() for v in vs)]:
        assert x is None or (isinstance(x, int | float) and math.isfinite(x))


@FUZZ
@given(data=st.data())
def test_a_damaged_sweep_record_is_refused_or_valid(record, data):
    body, rid = record
    kind = data.draw(st.sampled_from(["bytes", "leaf"]))
    if kind == "bytes":
        text = _rechecksummed(body) if data.draw(st.booleans()) else json.dumps(body)
        at = data.draw(st.integers(0, len(text) - 1))
        text = text[:at] + data.draw(st.text(max_size=3)) + text[at + 1:]
        try:
            parsed = json.loads(text)
        except (ValueError, RecursionError):
            return
    else:
        parsed = json.loads(json.dumps(body))
        leaves = list(_leaves(parsed))
        _set(parsed, data.draw(st.sampled_from(leaves)), data.draw(junk))
        parsed = json.loads(_rechecksummed(parsed))
    why = check_record(parsed, rid)
    assert isinstance(why, str)
    if not why:
        _valid_record_values(parsed)


@FUZZ
@given(data=st.data())
def test_a_damaged_checkpoint_is_refused_in_one_line_or_valid(tmp_path_factory, data):
    folder = tmp_path_factory.mktemp("ck")
    lines = [_generation(0).to_json(), _generation(1, violation=0.5, diverged=1,
                                                   objectives=np.array([np.nan])).to_json()]
    k = data.draw(st.integers(0, 1))
    if data.draw(st.booleans()):
        at = data.draw(st.integers(0, len(lines[k]) - 1))
        lines[k] = lines[k][:at] + data.draw(st.text(max_size=3)) + lines[k][at + 1:]
    else:
        content = json.loads(lines[k])
        content.pop("sha256")
        _set(content, data.draw(st.sampled_from(list(_leaves(content)))), data.draw(junk))
        lines[k] = json.dumps({**content, "sha256": _checksum(content)})
    (folder / CHECKPOINT).write_text("\n".join(lines) + "\n")
    try:
        done = read_checkpoint(folder)
    except PumactlError as err:
        assert "\n" not in str(err) and "is not a finished generation" in str(err) \
            or "is not UTF-8" in str(err)
        return
    for i, g in enumerate(done):
        assert isinstance(g, Generation) and g.index == i
        assert np.all((g.u >= 0) & (g.u <= 1))
        for s in g.scores:
            assert math.isfinite(s.violation) and s.violation >= 0 and s.diverged >= 0
            assert s.violation > 0 or np.all(np.isfinite(s.objectives))
