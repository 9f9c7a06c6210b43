"""Meshcat's ZMQ/WebSocket bridge, listening on the loopback interface by default (internal).

meshcat 0.3.2's own server (``python -m meshcat.servers.zmqserver``) binds its
ZMQ socket to 127.0.0.1 but serves the web page and the WebSocket on every
network interface. This module runs the same bridge with the HTTP listener
restricted to 127.0.0.1, so the scene is visible from this machine only. Like
meshcat's server it takes the first free ports from 6000 (ZMQ) and 7000 (web)
upwards.

It reports where it listens as one JSON line, ``{"zmq_url": ..., "web_url": ...}``,
written on the file descriptor ``--ready-fd`` (a pipe its parent made), which
it then closes; without one, on stdout. Its stdout is the parent's log of it,
so nothing else it or its libraries print can be taken for that line.

``--host``/``--port`` move the web page and WebSocket elsewhere (e.g. ``0.0.0.0``
for every interface; the caller warns about that); the ZMQ socket stays on
127.0.0.1, so only this machine can change the scene.

With ``--parent-pid`` it stops by itself when that process is gone, so a viewer
whose Python process was killed leaves no server behind.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

__all__ = ["main"]

_LOOPBACK = "127.0.0.1"
_PARENT_POLL_MS = 500


def _bridge_class(web_host: str = _LOOPBACK):
    import tornado.web
    from meshcat.servers import zmqserver

    class LoopbackApplication(tornado.web.Application):
        def listen(self, port, address=web_host, **kwargs):  # meshcat calls listen(port)
            return super().listen(port, address=address, **kwargs)

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self):
            # The handlers of meshcat's own make_app, on a loopback-only application.
            return LoopbackApplication(
                [
                    (
                        r"/static/(.*)",
                        zmqserver.StaticFileHandlerNoCache,
                        {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML},
                    ),
                    (r"/", zmqserver.WebSocketHandler, {"bridge": self}),
                ]
            )

    return LoopbackBridge


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parent-pid", type=int, default=None, help="stop when this process exits")
    parser.add_argument("--host", default=_LOOPBACK, help="address of the web page (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=None, help="web port (default: first free from 7000)")
    parser.add_argument(
        "--ready-fd",
        type=int,
        default=None,
        help="file descriptor to write the addresses on (default stdout)",
    )
    args = parser.parse_args(argv)

    import tornado.ioloop

    bridge = _bridge_class(args.host)(host=_LOOPBACK, port=args.port)
    web_url = bridge.web_url.replace(f"//{_LOOPBACK}:", f"//{args.host}:", 1)
    ready = json.dumps({"zmq_url": bridge.zmq_url, "web_url": web_url}) + "\n"
    if args.ready_fd is None:
        sys.stdout.write(ready)
        sys.stdout.flush()
    else:
        with os.fdopen(args.ready_fd, "w", encoding="utf-8") as pipe:
            pipe.write(ready)

    if args.parent_pid is not None:

        def stop_if_orphaned() -> None:
            # Re-parenting (getppid changes) means the parent died.
            if os.getppid() != args.parent_pid:
                bridge.ioloop.stop()

        tornado.ioloop.PeriodicCallback(stop_if_orphaned, _PARENT_POLL_MS).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
