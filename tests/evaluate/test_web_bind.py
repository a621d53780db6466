"""`cmr-sim2sim --web` listens on loopback unless --bind-all says otherwise (read from /proc/net/tcp)."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time

import pytest
from support.helpers import contract_for_tests
from support.onnx_models import linear_policy


def listening(port: int) -> set[str]:
    """Local IPv4 addresses with a socket listening on `port`."""
    out = set()
    for line in open("/proc/net/tcp").read().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        ip, p = local.split(":")
        if state == "0A" and int(p, 16) == port:
            out.add(socket.inet_ntoa(bytes.fromhex(ip)[::-1]))
    return out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.process
@pytest.mark.parametrize("bind_all", [False, True])
def test_web_viewer_listens_on_loopback_unless_asked(tmp_path, bind_all):
    pol = linear_policy(tmp_path / "zero.onnx", contract_for_tests())
    port = free_port()
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.sim2sim import main; main()", "--policy", str(pol),
           "--episodes", "1", "--duration", "0.2", "--web", str(port)]
    cmd += ["--bind-all"] if bind_all else []
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not listening(port) and p.poll() is None:
            time.sleep(0.2)
        assert listening(port) == ({"0.0.0.0"} if bind_all else {"127.0.0.1"}), p.stderr
    finally:
        p.send_signal(signal.SIGINT)
        try:
            p.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
