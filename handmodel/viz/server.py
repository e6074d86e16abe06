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
  ``wait`` blocks the whole server until a browser connects; it is not used).

Every request from Python carries a timeout, so no call blocks forever when the server
is gone, and the child process exits when the process that started it does.

The child is ``python -m handmodel.viz.server --host H --port P``; it prints
``zmq_url=...`` and ``web_url=...`` once both sockets are bound, or
``error=port-busy:P`` and exits with status 3.
"""

from __future__ import annotations

import argparse
import atexit
import os
import queue
import subprocess
import sys
import threading
from collections.abc import Sequence

from ..exceptions import OptionalDependencyError, ViewerError

#: meshcat's first HTTP port; with ``port=None`` the first free one from here is used.
DEFAULT_HTTP_PORT = 7000
#: How many ports meshcat tries upward from :data:`DEFAULT_HTTP_PORT`.
PORT_ATTEMPTS = 1000
_BUSY_EXIT = 3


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
def _serve(host: str, port: int | None, parent: int) -> int:  # pragma: no cover - child
    import tornado.ioloop
    import zmq
    from meshcat.servers import zmqserver

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen = app.listen
            app.listen = lambda p, **kw: listen(p, address=self.host, **kw)
            return app

        def handle_zmq(self, frames):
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
        bridge = LoopbackBridge(zmq_url=f"tcp://{host}:*", host=host, port=port)
    except OSError as e:  # tornado: the given port is taken
        print(f"error=port-busy:{port}:{e}", flush=True)
        return _BUSY_EXIT
    except Exception as e:  # meshcat: no free port in the range tried
        last = DEFAULT_HTTP_PORT + PORT_ATTEMPTS - 1
        print(f"error=no-port:{DEFAULT_HTTP_PORT}-{last}:{e}", flush=True)
        return _BUSY_EXIT
    bridge.zmq_url = bridge.zmq_socket.getsockopt_string(zmq.LAST_ENDPOINT)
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
    return _serve(a.host, a.port, a.parent)


# ---------------------------------------------------------------------- parent side
class MeshcatServer:
    """A meshcat server process bound to ``host`` only; stopped by :meth:`close`.

    Args:
        host: Interface to listen on, both HTTP/WebSocket and ZeroMQ. The default
            127.0.0.1 is reachable from this machine only.
        port: HTTP port; ``None`` takes the first free one from 7000.
        timeout: Seconds to wait for the server to come up [s].

    Attributes:
        web_url: The page to open in a browser (``http://HOST:PORT/static/``).
        zmq_url: Where Python sends the scene commands.
        port: The HTTP port in use.

    Raises:
        ViewerError: The port is busy, or the server did not start within ``timeout``.
    """

    def __init__(self, host: str = "127.0.0.1", port: int | None = None, timeout: float = 10.0):
        _import_meshcat()
        if port is not None and (
            isinstance(port, bool) or not isinstance(port, int) or not 0 < port < 65536
        ):
            raise ViewerError(f"port must be an integer in 1..65535 or None, got {port!r}")
        self.host = str(host)
        args = [sys.executable, "-u", "-m", "handmodel.viz.server", "--host", self.host]
        args += ["--parent", str(os.getpid())]
        if port is not None:
            args += ["--port", str(int(port))]
        try:
            self.process = subprocess.Popen(
                args,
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
        self.port = int(self.web_url.rsplit(":", 1)[1].split("/")[0])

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
        for raw in self.process.stdout:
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
    """

    def __init__(self, zmq_url: str, timeout: float = 2.0) -> None:
        zmq, _ = _import_meshcat()
        self._zmq = zmq
        self.zmq_url = zmq_url
        self.timeout = float(timeout)
        self._socket = zmq.Context.instance().socket(zmq.REQ)
        ms = max(1, int(self.timeout * 1000))
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.setsockopt(zmq.RCVTIMEO, ms)
        self._socket.setsockopt(zmq.SNDTIMEO, ms)
        self._socket.connect(zmq_url)

    def request(self, frames: Sequence[bytes]) -> bytes:
        """Send one request and return the reply.

        Raises:
            ViewerError: No reply within the timeout (the connection is then closed).
        """
        if self._socket is None:
            raise ViewerError("the connection to the meshcat server is closed")
        try:
            self._socket.send_multipart(list(frames))
            return self._socket.recv()
        except self._zmq.ZMQError as e:
            self.close()
            raise ViewerError(
                f"the meshcat server at {self.zmq_url} did not answer within "
                f"{self.timeout} s ({e})"
            ) from e

    def close(self) -> None:
        """Close the socket (idempotent)."""
        if self._socket is not None:
            self._socket.close(linger=0)
            self._socket = None


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
