"""``strongarm serve``: start the web designer on a local port."""

from __future__ import annotations

import socket
import sys

from ..errors import ConfigError, NotSupportedError

__all__ = ["add_parser", "run", "host_warning", "listen_socket"]

_LOOPBACK = ("127.0.0.1", "localhost", "::1")


def host_warning(host: str) -> str | None:
    """The warning printed when the server listens beyond this machine."""
    if host in _LOOPBACK:
        return None
    return f"strongarm: warning: listening on {host}: the designer is reachable from other machines"


def listen_socket(host: str, port: int) -> socket.socket:
    """The server's listening TCP socket on ``host:port`` (port 0: a free one), listening already, so
    that a page opened as soon as the URL is printed waits in the backlog for uvicorn.

    It is made with the protocol number ``getaddrinfo`` gives (``IPPROTO_TCP``), not 0, and with
    ``TCP_NODELAY``: asyncio turns Nagle's algorithm off only on accepted sockets whose ``proto``
    is ``IPPROTO_TCP``, and accepted sockets inherit it from the listener.  With it on, a small
    reply written right after a large one (the final part after the simulation's) waited for the
    page's delayed ACK, 40 ms on Linux (the cause of uvicorn issue 3149, which a pre-bound socket
    has)."""
    try:
        family, kind, proto, _, addr = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM,
                                                          proto=socket.IPPROTO_TCP)[0]
        sock = socket.socket(family, kind, proto)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.bind(addr)
    except OSError as e:
        raise ConfigError(f"cannot listen on {host}:{port}: {e.strerror or e}", "--host") from None
    sock.listen(128)
    return sock


def add_parser(sub, config_arg) -> None:
    s = sub.add_parser("serve", help="the designer in the browser: every analysis live under the sliders",
                       description="Start a local web server for one config and print its URL on the first "
                                   "line. Needs the serve extra: pip install 'strongarm[serve]'.")
    config_arg(s, optional=True)
    s.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1; anything else is reachable from other machines)")
    s.add_argument("--port", type=int, default=0, help="port (default 0: a free one)")
    s.add_argument("--open", action="store_true", help="open the page in the default browser")


def run(args, default_example: str) -> int:
    try:
        import uvicorn

        from .app import create_app
    except ImportError as e:
        raise NotSupportedError(f"the web designer needs the serve extra (pip install 'strongarm[serve]'): "
                                f"{e.name} is missing", "serve") from None
    if args.sets:
        raise ConfigError("the designer starts from the config as given; move the sliders instead", "--set")
    if not 0 <= args.port <= 65535:
        raise ConfigError(f"must be between 0 and 65535, got {args.port}", "--port")
    app = create_app(args.config or default_example, args.variant)
    sock = listen_socket(args.host, args.port)
    host, port = sock.getsockname()[:2]
    shown = f"[{host}]" if ":" in host else host
    url = f"http://{shown}:{port}/"
    print(url, flush=True)
    warning = host_warning(args.host)
    if warning:
        print(warning, file=sys.stderr, flush=True)
    if args.open:
        import webbrowser

        webbrowser.open(url)
    # no per-message deflate: on a local socket compressing each reply (~100 kB of JSON per slider
    # event) only costs the event loop time, under the GIL the panels need
    config = uvicorn.Config(app, log_level="warning", ws="auto", lifespan="on", ws_per_message_deflate=False)
    uvicorn.Server(config).run(sockets=[sock])
    return 0
