"""``--scheduler`` is bounded and checked: a port that accepts and never speaks, an HTTP
listener, a bad port and a dead address each fail in one line within the stated time;
a real ``dask scheduler`` process passes. Every listener is on loopback."""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import threading
import time

import pytest

from pumactl.batch.executors import probe_scheduler
from pumactl.spec import PumactlError

from .conftest import CONFIGS


@pytest.fixture
def silent_port():
    """A loopback listener that accepts and never says a word."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    yield server.getsockname()[1]
    server.close()


@pytest.fixture
def http_port():
    """A loopback listener that answers like a web server (a dashboard, a proxy)."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    stop = threading.Event()

    def serve():
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
            time.sleep(0.5)
            conn.close()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield server.getsockname()[1]
    stop.set()
    thread.join(timeout=5)
    server.close()


def test_a_port_that_never_speaks_fails_in_the_stated_time(silent_port, monkeypatch):
    monkeypatch.setenv("PUMACTL_CONNECT_TIMEOUT", "0.5")
    started = time.monotonic()
    with pytest.raises(PumactlError, match="sent no Dask handshake in 0.5 s"):
        probe_scheduler(f"tcp://127.0.0.1:{silent_port}")
    assert time.monotonic() - started < 5


def test_an_http_listener_is_not_dask(http_port):
    with pytest.raises(PumactlError, match="does not speak Dask's protocol"):
        probe_scheduler(f"tcp://127.0.0.1:{http_port}", 2)


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:99999", "tcp://127.0.0.1:0",
                                     "http://127.0.0.1:8787", "tcp://127.0.0.1"])
def test_a_malformed_address_is_one_line(address):
    with pytest.raises(PumactlError, match="expected tcp://HOST:PORT"):
        probe_scheduler(address, 1)


def test_a_bad_connect_timeout_is_one_line(monkeypatch):
    monkeypatch.setenv("PUMACTL_CONNECT_TIMEOUT", "1e309")
    with pytest.raises(PumactlError, match="PUMACTL_CONNECT_TIMEOUT"):
        probe_scheduler("tcp://127.0.0.1:9")


@pytest.mark.parametrize("kind", ["silent", "http"])
def test_the_sweep_command_fails_in_one_line_and_writes_nothing(cli, tmp_path, monkeypatch,
                                                                 silent_port, http_port, kind):
    monkeypatch.setenv("PUMACTL_CONNECT_TIMEOUT", "0.5")
    port = silent_port if kind == "silent" else http_port
    out = tmp_path / "s"
    res = cli("sweep", CONFIGS / "sweeps" / "ci.yaml", "--scheduler",
              f"tcp://127.0.0.1:{port}", "--out", out, "--no-progress")
    assert res.returncode == 2, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
    assert not out.exists()


@pytest.mark.slow  # starts a real scheduler process
def test_a_real_scheduler_process_passes(tmp_path):
    dask = shutil.which("dask") or shutil.which("dask", path=str(__import__("pathlib").Path(
        sys.executable).parent))
    if dask is None:
        pytest.skip("the dask command is not installed")
    file = tmp_path / "scheduler.json"
    proc = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                             "--no-dashboard", "--scheduler-file", str(file)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        import json

        time.sleep(0.2)
        address = json.loads(file.read_text())["address"]
        probe_scheduler(address, 10)
    finally:
        proc.terminate()
        proc.wait(timeout=30)
