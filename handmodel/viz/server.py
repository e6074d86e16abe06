"""A meshcat server that listens on the loopback interface only.

meshcat's own server (``meshcat-server``, ``meshcat.Visualizer()``) binds its ZeroMQ
socket to 127.0.0.1 but its HTTP/WebSocket server to every interface (0.0.0.0). The
server started here runs meshcat's own bridge in a child process with *both* sockets
bound to the given host (127.0.0.1 by default), and adds three things:

* a busy HTTP port is reported as :class:`~handmodel.exceptions.ViewerError` naming the
  port and the fix, instead of silently moving to the next port;
* a ``set_property`` replaces the stored value of the same property instead of being
  appended, so a long live session does not grow the scene a new browser replays;
* a ``clients`` request answers the number of connected browsers at once (meshcat's
  ``wait`` blocks the whole server until a browser connects; it is not used);
* only this session gets in: HTTP and WebSocket requests must send a ``Host`` header
  naming the bound address and carry the session's random token in their path (the
  :attr:`MeshcatServer.web_url` printed, ``http://127.0.0.1:PORT/<token>/static/``), see
  :mod:`._guard`; a ZeroMQ command must carry the token as its first frame, else it is
  answered ``error: bad token`` and ignored. The ZeroMQ port is also chosen at random.

Every request from Python carries a timeout, so no call blocks forever when the server
is gone, and the child process exits when the process that started it does.

The child is ``python -m handmodel.viz.server --host H --port P``, with the token in
its environment (``HANDMODEL_VIEWER_TOKEN``: not on its command line, which every user
of the machine can read); it prints ``zmq_url=...`` and ``web_url=...`` once both sockets
are bound, or ``error=port-busy:P`` and exits with status 3.
"""

from __future__ import annotations

import argparse
import atexit
import hmac
import math
import os
import queue
import secrets
import subprocess
import sys
import threading
from collections.abc import Sequence
from typing import IO, cast

from ..exceptions import OptionalDependencyError, ViewerError
from . import _guard

#: meshcat's first HTTP port; with ``port=None`` the first free one from here is used.
DEFAULT_HTTP_PORT = 7000
#: How many ports meshcat tries upward from :data:`DEFAULT_HTTP_PORT`.
PORT_ATTEMPTS = 1000
_BUSY_EXIT = 3
#: Environment variable that hands the session token to the child process.
TOKEN_ENV = "HANDMODEL_VIEWER_TOKEN"
_BAD_TOKEN = b"error: bad token"


def _check_timeout(timeout, what: str = "timeout") -> float:
    """``timeout`` [s] as a positive finite float.

    Raises:
        ViewerError: It is not a number, not finite, or not positive.
    """
    try:
        value = float(timeout)
    except (TypeError, ValueError):
        value = math.nan
    if isinstance(timeout, bool) or not (math.isfinite(value) and value > 0):
        raise ViewerError(f"{what} must be a positive finite number of seconds, got {timeout!r}")
    return value


def _import_meshcat():
    """Import meshcat (its package imports its server, which warns about a pyzmq alias)."""
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat  # noqa: F401
        import umsgpack
        import zmq
    except ImportError as e:  # pragma: no cover - meshcat is a dependency
        raise OptionalDependencyError("meshcat", "all", "the browser viewer") from e
    return zmq, umsgpack


# ---------------------------------------------------------------------- scene record
def _replace_property(tree, frames: Sequence[bytes]) -> None:
    """Before meshcat stores a ``set_property``, drop the earlier value of that property."""
    import umsgpack
    from meshcat.servers.tree import find_node

    if frames[0] != b"set_property" or len(frames) != 3:
        return
    path = [p for p in frames[1].decode("utf-8").split("/") if p]
    node = find_node(tree, path)
    key = umsgpack.unpackb(frames[2]).get("property")
    node.properties = [p for p in node.properties if umsgpack.unpackb(p).get("property") != key]


class SceneRecord:
    """An in-process copy of the scene a meshcat server keeps.

    It runs meshcat's own server-side handler on the same command frames the server
    receives, so :meth:`static_html` is the page meshcat's ``static_html`` makes (viewer
    script inlined), without a server.
    """

    def __init__(self) -> None:
        _import_meshcat()
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()
        self.websocket_pool: set = set()
        self.zmq_socket = self  # meshcat's handler replies through zmq_socket.send
        self._reply = b""

    # the two attributes meshcat's handler uses on its bridge
    def send(self, data: bytes) -> None:
        self._reply = data

    def forward_to_websockets(self, frames) -> None:
        pass

    def handle(self, frames: Sequence[bytes]) -> bytes:
        """Apply one command (``[type, path, msgpack data]``); returns the reply."""
        from meshcat.servers.zmqserver import ZMQWebSocketBridge

        _replace_property(self.tree, frames)
        ZMQWebSocketBridge.handle_zmq(self, list(frames))
        return self._reply

    def static_html(self) -> str:
        """The self-contained HTML page of the recorded scene."""
        return self.handle([b"get_scene"]).decode("utf-8")


# ---------------------------------------------------------------------- child process
def _serve(host: str, port: int | None, parent: int, token: str) -> int:  # pragma: no cover
    import tornado.ioloop
    import zmq
    from meshcat.servers import zmqserver

    key = token.encode()

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self):
            app = _guard.make_app(self, token, _guard.allowed_hosts(host))
            listen = app.listen
            app.listen = lambda p, **kw: listen(p, address=self.host, **kw)
            return app

        def setup_zmq(self, url):
            socket = self.context.socket(zmq.REP)
            if ":" in host:  # an IPv6 address
                socket.setsockopt(zmq.IPV6, 1)
            socket.bind(url)
            stream = zmqserver.ZMQStream(socket)
            stream.on_recv(self.handle_zmq)
            return socket, stream, url

        def handle_zmq(self, frames):
            if not frames or not hmac.compare_digest(frames[0], key):
                self.zmq_socket.send(_BAD_TOKEN)
                return
            frames = frames[1:]
            if not frames:
                self.zmq_socket.send(b"error: empty command")
                return
            cmd = frames[0]
            if cmd == b"clients":
                self.zmq_socket.send(str(len(self.websocket_pool)).encode())
                return
            if cmd in (b"wait", b"capture_image"):
                self.zmq_socket.send(b"error: not supported by this server")
                return
            _replace_property(self.tree, frames)
            super().handle_zmq(frames)

    import socket

    try:  # is host an address of this machine at all?
        family = socket.getaddrinfo(host, None)[0][0]
        with socket.socket(family) as probe:
            probe.bind((host, 0))
    except OSError as e:
        print(f"error=bad-host:{e}", flush=True)
        return _BUSY_EXIT
    try:
        bridge = LoopbackBridge(zmq_url=f"tcp://{_guard.url_host(host)}:*", host=host, port=port)
    except OSError as e:  # tornado: the given port is taken
        print(f"error=port-busy:{port}:{e}", flush=True)
        return _BUSY_EXIT
    except Exception as e:  # meshcat: no free port in the range tried
        last = DEFAULT_HTTP_PORT + PORT_ATTEMPTS - 1
        print(f"error=no-port:{DEFAULT_HTTP_PORT}-{last}:{e}", flush=True)
        return _BUSY_EXIT
    bridge.zmq_url = bridge.zmq_socket.getsockopt_string(zmq.LAST_ENDPOINT)
    bridge.web_url = f"http://{_guard.url_host(host)}:{bridge.fileserver_port}/{token}/static/"
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)

    def watch_parent():
        if os.getppid() != parent:
            tornado.ioloop.IOLoop.current().stop()

    tornado.ioloop.PeriodicCallback(watch_parent, 500).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


def main(argv: Sequence[str] | None = None) -> int:  # pragma: no cover - child
    """Entry point of the server's child process."""
    p = argparse.ArgumentParser(description="meshcat server bound to one host (loopback)")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=None)
    p.add_argument("--parent", type=int, default=os.getppid())
    a = p.parse_args(argv)
    token = os.environ.get(TOKEN_ENV, "")
    if not token:
        print(f"error=no-token:set {TOKEN_ENV}", flush=True)
        return _BUSY_EXIT
    return _serve(a.host, a.port, a.parent, token)


# ---------------------------------------------------------------------- parent side
class MeshcatServer:
    """A meshcat server process bound to ``host`` only; stopped by :meth:`close`.

    Args:
        host: Interface to listen on, both HTTP/WebSocket and ZeroMQ. The default
            127.0.0.1 is reachable from this machine only.
        port: HTTP port; ``None`` takes the first free one from 7000.
        timeout: Seconds to wait for the server to come up [s].

    Attributes:
        web_url: The page to open in a browser (``http://HOST:PORT/<token>/static/``;
            requests without the token, or naming another host, get 403).
        zmq_url: Where Python sends the scene commands.
        port: The HTTP port in use.
        token: This session's secret (in ``web_url``; first frame of every ZeroMQ
            command, see :class:`Connection`).

    Raises:
        ViewerError: ``port`` or ``timeout`` is invalid (before anything starts), the
            port is busy, or the server did not start within ``timeout``.
    """

    def __init__(self, host: str = "127.0.0.1", port: int | None = None, timeout: float = 10.0):
        timeout = _check_timeout(timeout)
        if port is not None and (
            isinstance(port, bool) or not isinstance(port, int) or not 0 < port < 65536
        ):
            raise ViewerError(f"port must be an integer in 1..65535 or None, got {port!r}")
        _import_meshcat()
        self.host = str(host)
        self.token = secrets.token_urlsafe(24)
        args = [sys.executable, "-u", "-m", "handmodel.viz.server", "--host", self.host]
        args += ["--parent", str(os.getpid())]
        if port is not None:
            args += ["--port", str(int(port))]
        try:
            self.process = subprocess.Popen(
                args,
                env={**os.environ, TOKEN_ENV: self.token},
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
        except OSError as e:
            raise ViewerError(f"cannot start the meshcat server ({e})") from e
        self._lines: queue.Queue[str | None] = queue.Queue()
        threading.Thread(target=self._drain, daemon=True).start()
        atexit.register(self.close)
        try:
            info = self._started(timeout)
        except ViewerError:
            self.close()
            raise
        self.zmq_url = info["zmq_url"]
        self.web_url = info["web_url"]
        self.port = int(self.web_url.split("]")[-1].rsplit(":", 1)[1].split("/")[0])

    def _started(self, timeout: float) -> dict[str, str]:
        """The child's ``key=value`` start-up lines, up to its ``web_url``.

        Raises:
            ViewerError: It reported an error, exited, or said nothing within ``timeout``.
        """
        info: dict[str, str] = {}
        while "web_url" not in info:
            try:
                line = self._lines.get(timeout=timeout)
            except queue.Empty:
                raise ViewerError(
                    f"the meshcat server did not start within {timeout} s on {self.host}; "
                    "check that the host is an address of this machine"
                ) from None
            if line is None:
                raise ViewerError(
                    f"the meshcat server exited at start (status {self.process.wait()}); "
                    f"check that {self.host!r} is an address of this machine"
                )
            key, _, value = line.partition("=")
            if key == "error":
                raise self._start_error(value)
            info[key] = value
        return info

    def _start_error(self, value: str) -> ViewerError:
        """The error the child reported as ``error=<value>``, with its fix."""
        if value.startswith("bad-host"):
            return ViewerError(
                f"cannot listen on host {self.host!r} ({value.split(':', 1)[1]}); "
                "give an address of this machine (default 127.0.0.1)"
            )
        if value.startswith("no-port"):
            span = value.split(":")[1]
            return ViewerError(
                f"no free port in {span} on {self.host}; pass a free port=... (--port)"
            )
        if value.startswith("port-busy"):
            busy = value.split(":")[1]
            return ViewerError(
                f"port {busy} on {self.host} is already in use; pass another "
                f"port=... (--port), or port=None to take the first free one, or "
                f"stop the program listening there (ss -ltnp 'sport = :{busy}')"
            )
        return ViewerError(f"the meshcat server failed to start ({value})")

    def _drain(self) -> None:
        stdout = cast(IO[bytes], self.process.stdout)  # started with stdout=PIPE
        for raw in stdout:
            self._lines.put(raw.decode("utf-8", "replace").strip())
        self._lines.put(None)

    @property
    def running(self) -> bool:
        """Whether the server process is alive."""
        return self.process.poll() is None

    def close(self, timeout: float = 5.0) -> None:
        """Stop the server process (idempotent)."""
        proc = getattr(self, "process", None)
        if proc is None:
            return
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout)
        if proc.stdout is not None:
            proc.stdout.close()
        atexit.unregister(self.close)

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Connection:
    """A ZeroMQ request socket to a meshcat server, every request with a timeout.

    Args:
        zmq_url: The server's ZeroMQ address.
        timeout: Seconds to wait for each reply [s].
        token: The server's :attr:`MeshcatServer.token`, sent as every command's first
            frame.

    Raises:
        ViewerError: ``timeout`` is not a positive finite number.
    """

    def __init__(self, zmq_url: str, timeout: float = 2.0, token: str = "") -> None:
        self.timeout = _check_timeout(timeout)
        zmq, _ = _import_meshcat()
        self._zmq = zmq
        self.zmq_url = zmq_url
        self._token = token.encode()
        self._socket = zmq.Context.instance().socket(zmq.REQ)
        ms = max(1, int(self.timeout * 1000))
        self._socket.setsockopt(zmq.IPV6, 1)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.setsockopt(zmq.RCVTIMEO, ms)
        self._socket.setsockopt(zmq.SNDTIMEO, ms)
        self._socket.connect(zmq_url)

    def request(self, frames: Sequence[bytes]) -> bytes:
        """Send one request and return the reply.

        Raises:
            ViewerError: No reply within the timeout (the connection is then closed), or
                the server refused the token.
        """
        if self._socket is None:
            raise ViewerError("the connection to the meshcat server is closed")
        try:
            self._socket.send_multipart([self._token, *frames])
            reply = self._socket.recv()
        except self._zmq.ZMQError as e:
            self.close()
            raise ViewerError(
                f"the meshcat server at {self.zmq_url} did not answer within "
                f"{self.timeout} s ({e})"
            ) from e
        if reply == _BAD_TOKEN:
            raise ViewerError(
                f"the meshcat server at {self.zmq_url} refused the session token; connect "
                "with the token of the MeshcatServer that started it"
            )
        return reply

    def close(self) -> None:
        """Close the socket (idempotent)."""
        if self._socket is not None:
            self._socket.close(linger=0)
            self._socket = None


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
