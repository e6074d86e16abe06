"""The live server's web side, open only to this session's own pages.

Two checks on every HTTP and WebSocket request (runs in the server's child process):

* the ``Host`` header must name the address the server bound (``127.0.0.1``, ``[::1]``,
  or the host given) or, for a loopback address, ``localhost``, with the server's port:
  a page of another site that had its name re-pointed at 127.0.0.1 (DNS rebinding)
  sends its own name and gets 403;
* the path must start with the session's random token: ``/<token>/static/`` serves
  meshcat's viewer (its page rewritten to open the WebSocket at ``/<token>/ws``),
  anything else gets 403. The token is in the URL the server prints, nowhere else.

ZeroMQ cannot carry a header; the parent sends the token as the first frame of every
command instead (see :mod:`.server`).
"""

from __future__ import annotations

import ipaddress
import json
import re

#: The meshcat page's WebSocket connection, as written in meshcat's ``index.html``.
_CONNECT = "viewer.connect();"


def url_host(host: str) -> str:
    """``host`` as written in a URL (an IPv6 address in brackets)."""
    try:
        return f"[{host}]" if ipaddress.ip_address(host).version == 6 else host
    except ValueError:
        return host


def allowed_hosts(host: str) -> set[str]:
    """The host names a request may send for a server bound to ``host`` (no port)."""
    names = {url_host(host).lower()}
    try:
        loopback = ipaddress.ip_address(host).is_loopback
    except ValueError:
        loopback = host.lower() == "localhost"
    if loopback:
        names.add("localhost")
    return names


def host_ok(header: str | None, names: set[str], port: int) -> bool:
    """Whether a ``Host`` header names one of ``names`` at ``port``."""
    if not header:
        return False
    header = header.strip().lower()
    if header.startswith("["):
        name, _, rest = header.partition("]")
        name += "]"
        port_text = rest[1:] if rest.startswith(":") else ""
    else:
        name, _, port_text = header.rpartition(":")
        if not name:
            name, port_text = port_text, ""
    return name in names and port_text == str(port)


def make_app(bridge, token: str, names: set[str]):
    """The tornado application of meshcat's ``bridge`` behind the two checks.

    Args:
        bridge: meshcat's ``ZMQWebSocketBridge`` (its ``fileserver_port`` is read at
            request time).
        token: The session token.
        names: :func:`allowed_hosts` of the bound address.
    """
    import tornado.web
    from meshcat.servers import zmqserver

    with open(f"{zmqserver.VIEWER_ROOT}/{zmqserver.VIEWER_HTML}", encoding="utf-8") as fh:
        html = fh.read()
    if _CONNECT not in html:
        raise RuntimeError(f"meshcat's viewer page no longer calls {_CONNECT!r}")
    ws = (
        "viewer.connect((location.protocol == 'https:' ? 'wss://' : 'ws://') "
        f"+ location.host + {json.dumps('/' + token + '/ws')});"
    )
    html = html.replace(_CONNECT, ws)

    class Guard:
        def prepare(self):
            port = getattr(bridge, "fileserver_port", None)
            if not host_ok(self.request.headers.get("Host"), names, port):
                raise tornado.web.HTTPError(403, "Host not allowed")

    class Page(Guard, tornado.web.RequestHandler):
        def get(self, *_):
            self.set_header("Content-Type", "text/html; charset=utf-8")
            self.set_header("Cache-Control", "no-store")
            self.finish(html)

    class Static(Guard, zmqserver.StaticFileHandlerNoCache):
        pass

    class Socket(Guard, zmqserver.WebSocketHandler):
        pass

    class Refuse(tornado.web.RequestHandler):
        def prepare(self):
            raise tornado.web.HTTPError(403, "no valid session token in the path")

    prefix = "/" + re.escape(token)
    return tornado.web.Application(
        [
            (prefix + r"/static/(index\.html)?", Page),
            (
                prefix + r"/static/(.*)",
                Static,
                {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML},
            ),
            (prefix + r"/ws", Socket, {"bridge": bridge}),
            (r".*", Refuse),
        ]
    )
