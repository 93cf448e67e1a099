"""A meshcat server that listens on 127.0.0.1 only.

meshcat-python 0.3.2's ``meshcat-server`` binds its ZMQ socket to ``tcp://127.0.0.1``,
but its HTTP/websocket port with ``tornado.web.Application.listen(port)``, i.e. on every
interface, and it has no option to change that. This module runs the same bridge
(``meshcat.servers.zmqserver.ZMQWebSocketBridge``) with the web application bound to
loopback, and prints the same two ``zmq_url=`` / ``web_url=`` lines, so
:func:`start_loopback_server` can start it as a subprocess the way
``meshcat.servers.zmqserver.start_zmq_server_as_subprocess`` starts meshcat's own.

Run it by hand with ``python -m conesim.viz.meshcat_server``.
"""

from __future__ import annotations

import select
import subprocess
import sys
import time
from dataclasses import dataclass

LOOPBACK = "127.0.0.1"


def _bridge_class():
    import tornado.web
    from meshcat.servers import zmqserver

    class LoopbackApplication(tornado.web.Application):
        """``listen`` binds 127.0.0.1 unless told otherwise."""

        def listen(self, port, address=LOOPBACK, **kwargs):
            return super().listen(port, address=address, **kwargs)

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self):
            # The handlers of ZMQWebSocketBridge.make_app, on a loopback application.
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


def main() -> None:
    """Serves meshcat on loopback; prints ``zmq_url=...`` and ``web_url=...``."""
    bridge = _bridge_class()(host=LOOPBACK)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


@dataclass
class LoopbackServer:
    """A running loopback meshcat server subprocess."""

    proc: subprocess.Popen
    zmq_url: str
    web_url: str

    @property
    def ports(self) -> tuple[int, int]:
        """(zmq port, web port)."""
        zmq_port = int(self.zmq_url.rsplit(":", 1)[1])
        web_port = int(self.web_url.split("//", 1)[1].split("/", 1)[0].rsplit(":", 1)[1])
        return zmq_port, web_port

    def close(self) -> None:
        """Stops the server (idempotent)."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for f in (self.proc.stdout, self.proc.stderr):
            if f is not None:
                f.close()


def start_loopback_server(timeout_s: float = 20.0) -> LoopbackServer:
    """Starts :func:`main` as a subprocess and waits for its URLs.

    Raises:
        RuntimeError: the server exited or printed nothing usable.
    """
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "conesim.viz.meshcat_server"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        bufsize=0,  # unbuffered: select() below sees every line
        start_new_session=True,
    )
    server = LoopbackServer(proc, "", "")
    urls: dict[str, str] = {}
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout_s
    while len(urls) < 2:
        ready, _, _ = select.select([proc.stdout], [], [], max(deadline - time.monotonic(), 0))
        line = proc.stdout.readline().decode("utf-8").strip() if ready else ""
        if not ready or (not line and proc.poll() is not None):
            server.close()
            why = "timed out" if not ready else f"exited with code {proc.returncode}"
            raise RuntimeError(f"meshcat server {why} before printing its URLs")
        key, _, value = line.partition("=")
        if key in ("zmq_url", "web_url"):
            urls[key] = value
    server.zmq_url, server.web_url = urls["zmq_url"], urls["web_url"]
    return server


if __name__ == "__main__":
    main()
