"""Live viewers: Rerun gRPC URLs, a reachability check, spawning a local viewer, ending a stream.

Rerun's SDK connects lazily: ``RecordingStream.connect_grpc`` returns at once, and a stream
to a port where nothing answers ends in log lines, or — when something accepts the TCP
connection but never answers (a frozen viewer) — in a process that cannot exit. So every
stream starts with :func:`check_viewer`: a TCP connection and an HTTP/2 hello with a timeout
(gRPC runs on HTTP/2; the server's first frame must be its SETTINGS), and ends with
:func:`finish_stream`, which waits for the stream's delivery at most a timeout.

URLs are Rerun's: ``rerun+http://host:port/proxy`` (a local viewer or ``rerun --serve-grpc``),
``rerun+https://host[:port]/proxy`` and ``rerun://host[:port]/proxy`` (an alias of
``rerun+https``, port 443 unless given).
"""

from __future__ import annotations

import os
import shutil
import socket
import ssl
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING
from urllib.parse import urlsplit

from axlebox.viz.errors import ViewerError

if TYPE_CHECKING:
    import rerun as rr

__all__ = [
    "DEFAULT_VIEWER_PORT",
    "ViewerUrl",
    "check_viewer",
    "find_viewer",
    "finish_stream",
    "parse_viewer_url",
    "spawn_viewer",
]

#: The port a spawned viewer listens on (Rerun's default).
DEFAULT_VIEWER_PORT = 9876

_TLS_SCHEMES = ("rerun+https", "rerun")
_SCHEMES = ("rerun+http", *_TLS_SCHEMES)
# HTTP/2 (RFC 9113 §3.4): the client preface, then an empty SETTINGS frame
_H2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])
_H2_SETTINGS = 0x4


@dataclass(frozen=True)
class ViewerUrl:
    """A parsed Rerun gRPC URL: ``url`` as given, ``host``, ``port``, ``tls``."""

    url: str
    host: str
    port: int
    tls: bool

    @property
    def address(self) -> str:
        """``host:port``."""
        return f"{self.host}:{self.port}"


def parse_viewer_url(url: str) -> ViewerUrl:
    """Check a Rerun gRPC URL (``rerun+http://host:port/proxy``) and split it.

    Raises
    ------
    ViewerError
        If the scheme is not ``rerun+http``, ``rerun+https`` or ``rerun``, the path is not
        ``/proxy``, the host is missing, or a ``rerun+http`` URL has no port.
    """
    form = "expected rerun+http://HOST:PORT/proxy, e.g. rerun+http://127.0.0.1:9876/proxy"
    try:
        parts = urlsplit(url)
        port = parts.port
    except ValueError as err:
        raise ViewerError(f"{url}: not a Rerun viewer URL ({err}); {form}") from None
    if parts.scheme not in _SCHEMES:
        raise ViewerError(f"{url}: not a Rerun viewer URL (scheme {parts.scheme!r}); {form}")
    if not parts.hostname:
        raise ViewerError(f"{url}: not a Rerun viewer URL (no host); {form}")
    if parts.path != "/proxy" or parts.query or parts.fragment:
        raise ViewerError(f"{url}: not a Rerun viewer URL (the path must be /proxy); {form}")
    tls = parts.scheme in _TLS_SCHEMES
    if port is None:
        if not tls:
            raise ViewerError(f"{url}: not a Rerun viewer URL (no port); {form}")
        port = 443
    return ViewerUrl(url, parts.hostname, port, tls)


def _recv_exactly(sock: socket.socket | ssl.SSLSocket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        more = sock.recv(n - len(data))
        if not more:
            break
        data += more
    return data


def check_viewer(url: str, *, timeout_s: float = 3.0) -> ViewerUrl:
    """Check that a Rerun viewer or gRPC server answers at ``url``, within ``timeout_s``.

    Opens a TCP connection (TLS for ``rerun+https``/``rerun``), sends the HTTP/2 client
    preface and waits for the server's SETTINGS frame, which every gRPC server sends first.
    Refused connections, unknown hosts, silence (a frozen viewer, a firewall dropping
    packets) and servers that do not speak HTTP/2 are all refused here, in at most about
    ``timeout_s`` per step, instead of hanging the stream later.

    Returns
    -------
    ViewerUrl
        The parsed URL.

    Raises
    ------
    ViewerError
        ``<url>: …`` naming what failed.
    """
    target = parse_viewer_url(url)
    hint = "start one with `rerun` (a viewer) or `rerun --serve-grpc` (a server)"
    try:
        with socket.create_connection((target.host, target.port), timeout=timeout_s) as raw:
            sock: socket.socket | ssl.SSLSocket = raw
            if target.tls:
                context = ssl.create_default_context()
                context.set_alpn_protocols(["h2"])
                sock = context.wrap_socket(raw, server_hostname=target.host)
            sock.sendall(_H2_PREFACE)
            head = _recv_exactly(sock, 9)
    except TimeoutError:
        raise ViewerError(
            f"{url}: no answer from {target.address} within {timeout_s:g} s; {hint}"
        ) from None
    except socket.gaierror as err:
        raise ViewerError(f"{url}: unknown host {target.host} ({err.strerror})") from None
    except ssl.SSLError as err:
        raise ViewerError(f"{url}: TLS with {target.address} failed ({err.reason})") from None
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise ViewerError(
            f"{url}: cannot connect to {target.address} ({reason.lower()}); {hint}"
        ) from None
    if len(head) < 9 or head[3] != _H2_SETTINGS:
        raise ViewerError(
            f"{url}: {target.address} answers but is not a Rerun gRPC server (no HTTP/2)"
        )
    return target


def find_viewer() -> Path:
    """The Rerun viewer executable: ``rerun`` on ``PATH`` or next to this Python.

    Raises
    ------
    ViewerError
        If there is none.
    """
    here = str(Path(sys.executable).parent)
    path = os.pathsep.join(p for p in (os.environ.get("PATH", ""), here) if p)
    exe = shutil.which("rerun", path=path)
    if exe is None:
        raise ViewerError(
            "no Rerun viewer found (`rerun` on PATH or next to this Python; pip's rerun-sdk "
            "installs it); start one yourself and use --connect"
        )
    return Path(exe)


def _has_display() -> bool:
    if sys.platform != "linux":
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def spawn_viewer(*, port: int = DEFAULT_VIEWER_PORT, timeout_s: float = 20.0) -> str:
    """Start a local Rerun viewer on ``port`` (or use the one already there); its URL.

    A viewer already answering on ``port`` is used as it is. Otherwise the viewer from
    :func:`find_viewer` is started, detached (it stays open after axlebox exits), and waited
    for at most ``timeout_s``.

    Raises
    ------
    ViewerError
        No display (Linux without ``DISPLAY``/``WAYLAND_DISPLAY``), no viewer executable, or
        no viewer answering within ``timeout_s``.
    """
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    try:
        check_viewer(url, timeout_s=1.0)
        return url
    except ViewerError:
        pass
    if not _has_display():
        raise ViewerError(
            "--spawn needs a display to open the viewer on (DISPLAY and WAYLAND_DISPLAY are "
            "not set); stream to a viewer elsewhere with --connect, or write files with --out"
        )
    exe = find_viewer()
    import rerun as rr

    try:
        rr.spawn(port=port, connect=False, executable_path=str(exe))
    except Exception as err:  # the SDK's own error types differ between releases
        raise ViewerError(f"cannot start the Rerun viewer {exe}: {err}") from err
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return check_viewer(url, timeout_s=1.0).url
        except ViewerError:
            if time.monotonic() > deadline:
                raise ViewerError(
                    f"the Rerun viewer {exe} did not answer at {url} within {timeout_s:g} s"
                ) from None
            time.sleep(0.2)


def finish_stream(rec: rr.RecordingStream, url: str, *, timeout_s: float) -> None:
    """Flush and close a live stream, waiting at most ``timeout_s`` for the viewer to take it.

    The SDK's flush hands the data to its network sink; closing the sink waits until the
    viewer has it — without a bound when the viewer stopped answering. So the close runs in
    a helper thread, joined with ``timeout_s``.

    Raises
    ------
    ViewerError
        If the flush failed or the viewer did not take the stream within ``timeout_s``.
    """
    errors: list[BaseException] = []

    def close() -> None:
        try:
            rec.flush(timeout_sec=timeout_s)
        except Exception as err:  # the SDK raises a plain exception on a flush timeout
            errors.append(err)
        finally:
            rec.disconnect()

    closer = threading.Thread(target=close, name="axlebox-viewer-close", daemon=True)
    closer.start()
    closer.join(timeout_s)
    if closer.is_alive():
        raise ViewerError(f"{url}: the viewer did not take the stream within {timeout_s:g} s")
    if errors:
        raise ViewerError(f"{url}: streaming failed ({' '.join(str(errors[0]).split())})")
