"""A headless Rerun gRPC server for the tests: ``rerun --save FILE --port PORT``.

The viewer binary that pip's rerun-sdk installs runs without a window when told to save what
it receives: every stream that reaches it lands in FILE, which the tests read back with
Rerun's own reader (:mod:`tests.viz.rrd`).
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from axlebox.viz.errors import ViewerError
from axlebox.viz.live import check_viewer, find_viewer


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Server:
    url: str
    saved: Path
    process: subprocess.Popen[bytes]

    def stop(self) -> Path:
        """End the server (Ctrl-C, as its log says) and return the file it saved.

        First waits until the file has stopped growing: the server writes what it received
        asynchronously, and Ctrl-C drops what it has not written yet.
        """
        last, since, deadline = -1, time.monotonic(), time.monotonic() + 60
        while time.monotonic() < deadline:
            size = self.saved.stat().st_size if self.saved.exists() else -1
            if size != last:
                last, since = size, time.monotonic()
            elif time.monotonic() - since > 1.5:
                break
            time.sleep(0.1)
        # the whole process group, as Ctrl-C does: pip's `rerun` is a Python wrapper that
        # runs the real binary as its child and does not pass the signal on
        if self.process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.process.pid, signal.SIGINT)
            try:
                self.process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait(timeout=5)
        deadline = time.monotonic() + 15  # the wrapper returns at once; wait for the binary
        while time.monotonic() < deadline:
            try:
                os.killpg(self.process.pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.process.pid, signal.SIGKILL)
        return self.saved


@contextlib.contextmanager
def rerun_server(tmp_path: Path) -> Iterator[Server]:
    try:
        exe = find_viewer()
    except ViewerError:
        pytest.skip("no rerun executable")
    port = free_port()
    saved = tmp_path / "received.rrd"
    log = open(tmp_path / "server.log", "wb")  # noqa: SIM115 (closed below)
    env = {**os.environ, "RERUN_ANALYTICS": "false"}
    proc = subprocess.Popen(
        [str(exe), "--save", str(saved), "--port", str(port)],
        stdout=log,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        env=env,
        start_new_session=True,  # its own process group, ended as one by stop()
    )
    server = Server(f"rerun+http://127.0.0.1:{port}/proxy", saved, proc)
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                check_viewer(server.url, timeout_s=1.0)
                break
            except ViewerError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    log.flush()
                    text = (tmp_path / "server.log").read_text()
                    pytest.fail(f"rerun server did not start: {text}")
                time.sleep(0.1)
        yield server
    finally:
        server.stop()
        log.close()


def read_saved(path: Path):
    """:func:`tests.viz.rrd.read_all` of a file saved by the server (it has no footer)."""
    from tests.viz.rrd import read_all

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        return read_all(path)
