"""Meshcat's ZMQ/WebSocket bridge, listening on the loopback interface only (internal).

meshcat 0.3.2's own server (``python -m meshcat.servers.zmqserver``) binds its
ZMQ socket to 127.0.0.1 but serves the web page and the WebSocket on every
network interface. This module runs the same bridge with the HTTP listener
restricted to 127.0.0.1, so the scene is visible from this machine only. Like
meshcat's server it takes the first free ports from 6000 (ZMQ) and 7000 (web)
upwards and prints ``zmq_url=...`` and ``web_url=...`` on stdout.

With ``--parent-pid`` it stops by itself when that process is gone, so a viewer
whose Python process was killed leaves no server behind.
"""

from __future__ import annotations

import argparse
import os
import sys

__all__ = ["LOOPBACK", "main"]

LOOPBACK = "127.0.0.1"
_PARENT_POLL_MS = 500


def _bridge_class():
    import tornado.web
    from meshcat.servers import zmqserver

    class LoopbackApplication(tornado.web.Application):
        def listen(self, port, address=LOOPBACK, **kwargs):  # meshcat calls listen(port)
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
    args = parser.parse_args(argv)

    import tornado.ioloop

    bridge = _bridge_class()(host=LOOPBACK)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)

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
