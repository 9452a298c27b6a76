"""Live streaming to a Rerun server started by the test (``rerun --save``), read back.

The server saves every stream it receives; the tests read that file with Rerun's reader and
compare it with the ``.rrd`` file of the same ride: same application and recording ids, same
entities and rows, a blueprint with the same views.
"""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest

from axlebox.viz import APPLICATION_ID, ViewerError, stream_recording, write_recording
from axlebox.viz.live import (
    check_viewer,
    find_viewer,
    parse_viewer_url,
    spawn_viewer,
)
from tests.viz.conftest import make_ride
from tests.viz.rrd import blueprint_views, read, scalars
from tests.viz.server import free_port, read_saved, rerun_server


@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_a_streamed_ride_is_the_file_ride(ride, tmp_path):
    file = write_recording(ride, tmp_path / "file" / "ride.rrd")
    with rerun_server(tmp_path) as server:
        rid = stream_recording(ride, server.url, timeout_s=30)
        saved = server.stop()
    assert rid == "syn-r001"
    got = read_saved(saved)
    app, streamed = got["syn-r001"]
    assert app == APPLICATION_ID and got["blueprints"] == [APPLICATION_ID]
    _, expected = read(file)
    assert set(streamed) == set(expected)
    for path, ent in expected.items():
        assert streamed[path].rows == ent.rows, path
        assert streamed[path].static.keys() == ent.static.keys(), path
    stamp, values, _ = scalars(streamed["/force/ws1_left/z"])
    assert np.array_equal(stamp, ride.time)
    assert np.array_equal(values[:, 0], ride.signals["ws1_left.force.z"], equal_nan=True)
    assert blueprint_views(saved, last=True) == blueprint_views(file)


def test_write_recording_can_stream_as_well(tmp_path):
    a, b = make_ride(600, ride_id="syn-a", gap=None), make_ride(600, ride_id=None, gap=None)
    with rerun_server(tmp_path) as server:
        write_recording(a, tmp_path / "a.rrd", connect=server.url)
        stream_recording(b, server.url, name="nameless")
        saved = server.stop()
    got = read_saved(saved)
    assert {"syn-a", "nameless"} <= set(got)
    assert read(tmp_path / "a.rrd")[0]["recording_id"] == "syn-a"
    assert got["syn-a"][1]["/force/ws1_left/z"].rows == 600


def _silent_listener() -> tuple[socket.socket, int]:
    """A port that accepts connections and never answers (a frozen viewer)."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(8)
    held: list[socket.socket] = []

    def accept() -> None:
        while True:
            try:
                held.append(sock.accept()[0])
            except OSError:
                return

    threading.Thread(target=accept, daemon=True).start()
    return sock, sock.getsockname()[1]


def test_nothing_listening_is_an_error_at_once(ride, tmp_path):
    url = f"rerun+http://127.0.0.1:{free_port()}/proxy"
    t0 = time.perf_counter()
    with pytest.raises(ViewerError, match=r"^rerun\+http://127\.0\.0\.1:\d+/proxy: cannot connect"):
        stream_recording(ride, url)
    with pytest.raises(ViewerError, match="connection refused"):
        write_recording(ride, tmp_path / "r.rrd", connect=url)
    assert (tmp_path / "r.rrd").is_file()  # the file is written before the stream starts
    assert time.perf_counter() - t0 < 20


def test_a_silent_listener_is_an_error_within_the_timeout(ride):
    sock, port = _silent_listener()
    try:
        t0 = time.perf_counter()
        with pytest.raises(ViewerError, match=r"no answer from 127\.0\.0\.1:\d+ within 0\.5 s"):
            check_viewer(f"rerun+http://127.0.0.1:{port}/proxy", timeout_s=0.5)
        assert time.perf_counter() - t0 < 5
    finally:
        sock.close()


def test_a_server_that_is_not_grpc_is_refused():
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(1)
    port = sock.getsockname()[1]

    def answer() -> None:
        conn, _ = sock.accept()
        conn.recv(100)
        conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
        conn.close()

    threading.Thread(target=answer, daemon=True).start()
    try:
        with pytest.raises(ViewerError, match="answers but is not a Rerun gRPC server"):
            check_viewer(f"rerun+http://127.0.0.1:{port}/proxy", timeout_s=5)
    finally:
        sock.close()


@pytest.mark.parametrize(
    ("url", "match"),
    [
        ("http://127.0.0.1:9876/proxy", r"scheme 'http'"),
        ("127.0.0.1:9876", r"scheme ''"),
        ("rerun+http://127.0.0.1:9876", r"the path must be /proxy"),
        ("rerun+http://127.0.0.1:9876/proxy?x=1", r"the path must be /proxy"),
        ("rerun+http://127.0.0.1/proxy", r"no port"),
        ("rerun+http://:9876/proxy", r"no host"),
        ("rerun+http://127.0.0.1:99999/proxy", r"not a Rerun viewer URL \(Port out of range"),
    ],
)
def test_bad_urls(url, match):
    with pytest.raises(ViewerError, match=match):
        parse_viewer_url(url)


def test_url_forms():
    assert parse_viewer_url("rerun+http://viewer:9876/proxy").address == "viewer:9876"
    tls = parse_viewer_url("rerun://viewer.example.com/proxy")
    assert tls.tls and tls.port == 443
    assert parse_viewer_url("rerun+https://h:8443/proxy").port == 8443


def test_spawn_refuses_without_a_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    with pytest.raises(ViewerError, match=r"^--spawn needs a display"):
        spawn_viewer(port=free_port())


def test_spawn_refuses_without_a_viewer_executable(monkeypatch, tmp_path):
    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setattr("sys.executable", str(tmp_path / "python"))
    with pytest.raises(ViewerError, match=r"^no Rerun viewer found"):
        find_viewer()
    with pytest.raises(ViewerError, match=r"^no Rerun viewer found"):
        spawn_viewer(port=free_port())


def test_spawn_uses_a_viewer_already_there(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)  # no display needed: nothing is started
    with rerun_server(tmp_path) as server:
        port = parse_viewer_url(server.url).port
        assert spawn_viewer(port=port) == server.url


def test_a_viewer_that_stops_mid_stream_is_an_error_within_the_timeout(ride):
    """It answers the HTTP/2 hello (the check passes), then takes nothing: the stream ends
    with an error after ``timeout_s``, not a hang."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(8)
    port = sock.getsockname()[1]
    held: list[socket.socket] = []

    def serve() -> None:
        while True:
            try:
                conn, _ = sock.accept()
            except OSError:
                return
            held.append(conn)
            try:
                conn.recv(65536)
                conn.sendall(bytes([0, 0, 0, 4, 0, 0, 0, 0, 0]))  # SETTINGS, then silence
            except OSError:
                pass

    threading.Thread(target=serve, daemon=True).start()
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    try:
        t0 = time.perf_counter()
        with pytest.raises(ViewerError, match=r"the viewer did not take the stream within 2 s$"):
            stream_recording(ride, url, timeout_s=2)
        assert time.perf_counter() - t0 < 15
    finally:
        sock.close()
        for conn in held:  # lets the SDK's sender end
            conn.close()
