"""The live server answers this session only; the viewer refuses bad input up front."""

from __future__ import annotations

import math
import socket

import numpy as np
import pytest

import handmodel as hm
from handmodel.viz import ArrowStyle, ForceViewer, MeshcatServer
from handmodel.viz import server as _server
from handmodel.viz._guard import allowed_hosts, host_ok


def _request(host: str, port: int, path: str, host_header: str, websocket: bool = False):
    """Status code and body of a raw HTTP/1.1 GET (an upgrade request for a WebSocket)."""
    lines = [f"GET {path} HTTP/1.1", f"Host: {host_header}", "Connection: close"]
    if websocket:
        lines[-1] = "Connection: Upgrade"
        lines += [
            "Upgrade: websocket",
            "Sec-WebSocket-Version: 13",
            "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==",
            f"Origin: http://{host_header}",
        ]
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family) as s:
        s.settimeout(5)
        s.connect((host, port))
        s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        data = b""
        while b"\r\n\r\n" not in data or (not websocket and not data.endswith(b"</html>\n")):
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
            if websocket and b"\r\n\r\n" in data:
                break
    head, _, body = data.partition(b"\r\n\r\n")
    return int(head.split()[1]), body


@pytest.fixture(scope="module")
def server():
    with MeshcatServer() as s:
        yield s


def test_the_printed_url_carries_the_token_and_serves_the_viewer(server):
    assert server.web_url == f"http://127.0.0.1:{server.port}/{server.token}/static/"
    assert len(server.token) >= 32
    status, body = _request(
        "127.0.0.1", server.port, f"/{server.token}/static/", f"127.0.0.1:{server.port}"
    )
    assert status == 200
    assert f"/{server.token}/ws".encode() in body  # the page opens its WebSocket there
    status, _ = _request(
        "127.0.0.1", server.port, f"/{server.token}/static/", f"localhost:{server.port}"
    )
    assert status == 200
    status, _ = _request(
        "127.0.0.1", server.port, f"/{server.token}/ws", f"127.0.0.1:{server.port}", True
    )
    assert status == 101  # positive control of the WebSocket refusals below


@pytest.mark.parametrize("host", ["evil.example", "127.0.0.1.evil.example", "192.168.1.5"])
def test_a_dns_rebinding_request_with_a_foreign_host_gets_403(server, host):
    for path, ws in ((f"/{server.token}/static/", False), (f"/{server.token}/ws", True)):
        status, body = _request("127.0.0.1", server.port, path, f"{host}:{server.port}", ws)
        assert status == 403, (path, status)
        assert b"MeshCat" not in body


def test_a_request_without_the_token_gets_403(server):
    hp = f"127.0.0.1:{server.port}"
    for path, ws in (("/static/", False), ("/", True), ("/ws", True), ("/x/static/", False)):
        assert _request("127.0.0.1", server.port, path, hp, ws)[0] == 403, path
    wrong = server.token[:-1] + ("A" if server.token[-1] != "A" else "B")
    assert _request("127.0.0.1", server.port, f"/{wrong}/static/", hp)[0] == 403
    assert _request("127.0.0.1", server.port, f"/{wrong}/ws", hp, True)[0] == 403


def test_a_zeromq_command_without_the_token_is_refused(server):
    import umsgpack
    import zmq

    sock = zmq.Context.instance().socket(zmq.REQ)
    sock.setsockopt(zmq.RCVTIMEO, 3000)
    sock.setsockopt(zmq.LINGER, 0)
    sock.connect(server.zmq_url)
    cmd = {"type": "set_property", "path": "/intruder", "property": "visible", "value": True}
    sock.send_multipart([b"set_property", b"/intruder", umsgpack.packb(cmd)])
    assert sock.recv() == b"error: bad token"
    sock.close()
    conn = _server.Connection(server.zmq_url, 2.0, server.token)
    try:
        assert b"intruder" not in conn.request([b"get_scene"])  # nothing was stored
    finally:
        conn.close()
    wrong = _server.Connection(server.zmq_url, 2.0, "not-the-token")
    try:
        with pytest.raises(hm.ViewerError, match="refused the session token"):
            wrong.request([b"clients"])
    finally:
        wrong.close()


def test_host_header_parsing():
    names = allowed_hosts("127.0.0.1")
    assert names == {"127.0.0.1", "localhost"}
    assert host_ok("127.0.0.1:7000", names, 7000) and host_ok("LOCALHOST:7000", names, 7000)
    assert not host_ok("127.0.0.1:7001", names, 7000)  # another port
    assert not host_ok("127.0.0.1", names, 7000) and not host_ok(None, names, 7000)
    assert not host_ok("evil.example:7000", names, 7000)
    v6 = allowed_hosts("::1")
    assert v6 == {"[::1]", "localhost"}
    assert host_ok("[::1]:7000", v6, 7000) and not host_ok("[::2]:7000", v6, 7000)
    assert allowed_hosts("192.0.2.1") == {"192.0.2.1"}  # not loopback: no "localhost"


def _ipv6_loopback() -> bool:
    try:
        with socket.socket(socket.AF_INET6) as s:
            s.bind(("::1", 0))
        return True
    except OSError:
        return False


@pytest.mark.skipif(not _ipv6_loopback(), reason="this machine has no IPv6 loopback (::1)")
def test_ipv6_loopback_serves_with_a_bracketed_url():
    with MeshcatServer("::1") as s:
        assert s.web_url == f"http://[::1]:{s.port}/{s.token}/static/"
        assert _request("::1", s.port, f"/{s.token}/static/", f"[::1]:{s.port}")[0] == 200
        assert _request("::1", s.port, f"/{s.token}/static/", f"evil:{s.port}")[0] == 403


# ---------------------------------------------------------------------- viewer input
@pytest.mark.parametrize("timeout", [math.nan, math.inf, -math.inf, 0.0, -1.0, "abc", True])
def test_bad_timeouts_are_refused_before_any_server_starts(softhand_finger, monkeypatch, timeout):
    def no_start(*a, **k):  # pragma: no cover - reached only by the bug
        raise AssertionError("a server process was started")

    monkeypatch.setattr(_server.subprocess, "Popen", no_start)
    with pytest.raises(hm.ViewerError, match="timeout must be a positive finite"):
        ForceViewer(softhand_finger, timeout=timeout)
    with pytest.raises(hm.ViewerError, match="timeout must be a positive finite"):
        MeshcatServer(timeout=timeout)


@pytest.fixture
def recorder(softhand_finger):
    with ForceViewer(softhand_finger, serve=False) as v:
        yield v


@pytest.mark.parametrize(
    ("q", "forces", "pattern"),
    [
        (None, "abc", "forces must be real numbers"),
        ("abc", None, "q must be real numbers"),
        (None, [1 + 1j, 0, 0], "forces must be real numbers.*complex"),
        (None, [[1.0], [1.0, 2.0]], "forces must be an array of real numbers"),
        (None, {"x": 1}, "finger"),
    ],
)
def test_show_with_non_numbers_is_an_input_error(recorder, softhand_finger, q, forces, pattern):
    q = np.zeros(softhand_finger.n) if q is None else q
    with pytest.raises(hm.HandModelError, match=pattern):
        recorder.show(q, forces)


def test_animate_with_no_frames_is_an_input_error(recorder, softhand_finger):
    n, m = softhand_finger.n, softhand_finger.m
    with pytest.raises(hm.InputError, match="no frames; give at least one"):
        recorder.animate(np.zeros((0, n)), np.zeros((0, m)), 0.1)
    recorder.animate(np.zeros((2, n)), np.zeros((2, m)), 0.1)  # positive control


def test_an_arrow_scale_of_1e200_is_refused_and_nothing_nan_is_written(recorder, softhand_finger):
    with pytest.raises(hm.ParameterError, match=r"scale must be at most 1000"):
        ArrowStyle(scale=1e200)
    with pytest.raises(hm.ParameterError, match=r"scale \* max_force"):
        ArrowStyle(scale=10.0, max_force=1e3)
    before = recorder.static_html()
    q = np.zeros(softhand_finger.n)
    for forces in (np.full(softhand_finger.m, 1e300), np.array([1e308, 0.0, 0.0])):
        with pytest.raises(hm.InputError, match="longer than 1000 m"):
            recorder.show(q, forces)
    with pytest.raises(hm.InputError, match="longer than 1000 m"):
        recorder.show(q, np.ones(softhand_finger.m), std=np.full(softhand_finger.m, 1e300))
    assert recorder.static_html() == before  # refused before anything was drawn
    recorder.show(q, np.ones(softhand_finger.m))  # positive control
    assert recorder.static_html() != before
