"""Rerun's own servers for a run watched in a browser (`cmr-sim2sim --web`): its gRPC server and web
viewer started from the `rerun` CLI of this environment, bound to loopback unless asked otherwise, and
never outliving the run that started them. The recorder (`record`) connects to what this starts."""

from __future__ import annotations

from pathlib import Path

from cmr_deploy.core.errors import CmrError


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now (the OS's choice)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


LOOPBACK = "127.0.0.1"


def _die_with_parent() -> None:
    """In a child before exec: on Linux, SIGTERM when the parent dies (killed too, with no chance to stop
    it), so Rerun's server never outlives the run that started it."""
    import ctypes
    import signal
    import sys

    if sys.platform == "linux":
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1


def _rerun_binary() -> str | None:
    """The viewer binary rerun-sdk ships (rerun_cli/rerun), run directly: the `rerun` launcher script
    starts it as a child of its own, which would outlive the launcher when that is stopped."""
    import importlib.util

    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or not spec.origin:
        return None
    exe = Path(spec.origin).parent / "rerun"
    return str(exe) if exe.is_file() else None


def serve_web(web: int, grpc: int, bind: str):
    """Rerun's gRPC server and web viewer (the `rerun` CLI of this environment), listening on `bind`
    (loopback unless asked otherwise: Rerun's Python servers listen on every interface); (process, URI
    the recording connects to). Waits until the gRPC port accepts connections."""
    import shutil
    import socket
    import subprocess
    import sys
    import time

    exe = _rerun_binary() or shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    if exe is None:
        raise CmrError("--web needs Rerun's CLI (rerun-sdk installs it as `rerun`), found none")
    cmd = [exe, "--serve-web", "--bind", bind, "--port", str(grpc), "--web-viewer-port", str(web)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
                            preexec_fn=_die_with_parent)
    host = "127.0.0.1" if bind in (LOOPBACK, "0.0.0.0") else bind
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise CmrError(f"--web {web}: Rerun's server exited at once (port {web} or {grpc} taken?)")
        try:
            with socket.create_connection((host, grpc), 0.2):
                break
        except OSError:
            time.sleep(0.1)
    else:
        proc.terminate()
        raise CmrError(f"--web {web}: Rerun's server did not listen within 20 s")
    return proc, f"rerun+http://{host}:{grpc}/proxy"
