"""A meshcat server bound to the loopback interface only, run as a child process.

meshcat 0.3.2's own server binds its ZeroMQ socket to the host it is given
(127.0.0.1 by default) but starts its web server with ``app.listen(port)``,
which listens on every interface. The bridge built here keeps meshcat's
bridge and handlers, makes the web server listen on 127.0.0.1 too, replays
a stored scene with the animations last (see ``_scene_commands``), and keeps an
HTML overlay (:mod:`.overlay`, sent with :data:`OVERLAY_COMMAND`) that it inserts
into both pages it makes: the viewer page under ``/static/`` and the static page.

:class:`MeshcatServer` runs :func:`main` in a child process, reads the two URLs
it prints, and stops it on :meth:`MeshcatServer.close` (and at interpreter
exit); the child also stops by itself when its parent is gone, so no server
outlives its user.
"""

from __future__ import annotations

import argparse
import atexit
import base64
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

__all__ = ["LOOPBACK_HOST", "OVERLAY_COMMAND", "MeshcatServer", "ServerError", "insert_overlay", "main"]

from ..core.errors import SrlError

LOOPBACK_HOST = "127.0.0.1"
_START_TIMEOUT_S = 30.0  # [s] for the child to print its URLs (it imports tornado and zmq first)
_STOP_TIMEOUT_S = 5.0  # [s] after SIGTERM before SIGKILL
_PARENT_POLL_S = 1.0  # [s] how often the child checks that its parent still lives
OVERLAY_COMMAND = b"srl_overlay"  # ZeroMQ frames [OVERLAY_COMMAND, html]: the pages' overlay from now on
_CHILD_CODE = "import sys; from srl_planner.viz.server import main; sys.exit(main(sys.argv[1:]))"


class ServerError(SrlError, RuntimeError):
    """The meshcat server could not be started (port in use, child exited)."""


def insert_overlay(page: str, overlay: str) -> str:
    """``page`` with the HTML fragment ``overlay`` inserted before its last ``</body>`` (appended if none)."""
    at = page.rfind("</body>")
    return page + overlay if at < 0 else page[:at] + overlay + page[at:]


def _bridge_class():
    """Build the loopback bridge class (tornado and zmq are imported only when a server runs)."""
    import tornado.web
    from meshcat.servers import zmqserver

    class _LoopbackApplication(tornado.web.Application):
        """A tornado application that can only listen on 127.0.0.1."""

        def listen(self, port, address=None, **kwargs):
            return super().listen(port, address=LOOPBACK_HOST, **kwargs)

    class _ViewerPage(tornado.web.RequestHandler):
        """meshcat's viewer page (``/static/``, ``/static/index.html``) with the bridge's overlay, never cached."""

        def initialize(self, bridge):
            self.bridge = bridge

        def get(self):
            with open(os.path.join(zmqserver.VIEWER_ROOT, zmqserver.VIEWER_HTML), encoding="utf-8") as f:
                page = insert_overlay(f.read(), self.bridge.overlay)
            self.set_header("Content-Type", "text/html; charset=utf-8")
            self.set_header("Cache-Control", "no-store, no-cache, must-revalidate, max-age=0")
            self.finish(page)

    class _LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        """meshcat's ZeroMQ-to-websocket bridge with both sockets on 127.0.0.1."""

        def __init__(self, web_port: int | None = None):
            self.overlay = ""  # HTML fragment inserted into the pages (set by OVERLAY_COMMAND)
            super().__init__(zmq_url=None, host=LOOPBACK_HOST, port=web_port)

        def make_app(self):
            return _LoopbackApplication(
                [
                    (rf"/static/(?:{re.escape(zmqserver.VIEWER_HTML)})?", _ViewerPage, {"bridge": self}),
                    (
                        r"/static/(.*)",
                        zmqserver.StaticFileHandlerNoCache,
                        {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML},
                    ),
                    (r"/", zmqserver.WebSocketHandler, {"bridge": self}),
                ]
            )

        def _scene_commands(self):
            """Yield the stored scene as meshcat commands: objects, properties, transforms, then animations.

            meshcat's own replay walks the tree from the root, where the animation is
            stored, so a late browser (or the static page) would bind the animation
            before the objects exist and lose the tracks of replaced objects (a link's
            colour). Animations go last here.
            """
            nodes = list(zmqserver.walk(self.tree))
            for node in nodes:
                if node.object is not None:
                    yield node.object
                yield from node.properties
                if node.transform is not None:
                    yield node.transform
            for node in nodes:
                if node.animation is not None:
                    yield node.animation

        def send_scene(self, websocket):
            for data in self._scene_commands():
                websocket.write_message(data, binary=True)

        def handle_zmq(self, frames):
            if frames[0] == OVERLAY_COMMAND:
                if len(frames) != 2:
                    self.zmq_socket.send(b"error: expected 2 frames")
                    return
                self.overlay = frames[1].decode("utf-8")
                self.zmq_socket.send(b"ok")
                return
            if frames[0] != b"get_scene":
                return super().handle_zmq(frames)
            commands = ",\n".join(f'"{base64.b64encode(data).decode("ascii")}"' for data in self._scene_commands())
            with open(os.path.join(zmqserver.VIEWER_ROOT, "main.min.js"), encoding="utf-8") as f:
                script = f.read()
            page = insert_overlay(_STATIC_PAGE.format(mainminjs=script, commands=commands), self.overlay)
            self.zmq_socket.send(page.encode("utf-8"))

    return _LoopbackBridge


# meshcat 0.3.2's static page, with its viewer script and every command inlined. The commands
# are decoded and applied one after the other, in order (meshcat's page fetches each from a
# data: URL, and those promises may settle out of order).
_STATIC_PAGE = """<!DOCTYPE html>
<html>
    <head> <meta charset=utf-8> <title>MeshCat</title> </head>
    <body>
        <div id="meshcat-pane">
        </div>
        <script>
            {mainminjs}
        </script>
        <script>
            var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
            var commands = [
{commands}
            ];
            for (const text of commands) {{
                const bytes = atob(text);
                const buffer = new Uint8Array(bytes.length);
                for (let i = 0; i < bytes.length; i++) {{
                    buffer[i] = bytes.charCodeAt(i);
                }}
                viewer.handle_command_bytearray(buffer);
            }}
        </script>
        <style>
            body {{margin: 0; }}
            #meshcat-pane {{
                width: 100vw;
                height: 100vh;
                overflow: hidden;
            }}
        </style>
        <script id="embedded-json"></script>
    </body>
</html>
"""


class MeshcatServer:
    """A loopback meshcat server in a child process.

    Attributes:
        web_url: the viewer page, ``http://127.0.0.1:PORT/static/``.
        zmq_url: the ZeroMQ endpoint, ``tcp://127.0.0.1:PORT``.
        web_port: the web server's TCP port.
        zmq_port: the ZeroMQ socket's TCP port.
        pid: the child's process id.

    Args:
        web_port: TCP port for the web server; ``None`` takes the first free
            one from 7000 up (meshcat's default).

    """

    def __init__(self, web_port: int | None = None):
        if web_port is not None and not (isinstance(web_port, int) and 1 <= web_port <= 65535):
            raise ServerError(f"web_port = {web_port!r} is not a TCP port: give an integer in [1, 65535]")
        args = [sys.executable, "-u", "-c", _CHILD_CODE, "--parent-pid", str(os.getpid())]
        if web_port is not None:
            args += ["--web-port", str(web_port)]
        # The child's output goes to a file: a pipe nobody reads would fill up and block it.
        self._log = tempfile.TemporaryFile()
        self._proc = subprocess.Popen(
            args, stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True
        )
        atexit.register(self.close)
        urls: dict[str, str] = {}
        deadline = time.monotonic() + _START_TIMEOUT_S
        while len(urls) < 2:
            text = self._output()
            urls = dict(line.split("=", 1) for line in text.splitlines() if line.startswith(("zmq_url=", "web_url=")))
            if len(urls) == 2:
                break
            if self._proc.poll() is not None or time.monotonic() >= deadline:
                self.close()
                lines = text.strip().splitlines()
                detail = lines[-1] if lines else "no output"
                raise ServerError(f"the meshcat server did not start (web_port = {web_port!r}): {detail}")
            time.sleep(0.02)
        self.zmq_url = urls["zmq_url"]
        self.web_url = urls["web_url"]
        self.zmq_port = int(self.zmq_url.rsplit(":", 1)[1])
        self.web_port = int(self.web_url.split(":")[2].split("/")[0])
        self.pid = self._proc.pid

    def _output(self) -> str:
        """Everything the child has printed so far."""
        self._log.seek(0)
        return self._log.read().decode("utf-8", errors="replace")

    @property
    def running(self) -> bool:
        """Whether the child process is still alive."""
        return self._proc.poll() is None

    def close(self) -> None:
        """Stop the server (SIGTERM, then SIGKILL after 5 s) and reap it; idempotent."""
        proc = self._proc
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=_STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if not self._log.closed:
            self._log.close()
        atexit.unregister(self.close)

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def main(argv: list[str] | None = None) -> int:
    """Run a loopback meshcat server until SIGTERM/SIGINT; prints ``zmq_url=`` and ``web_url=`` lines."""
    parser = argparse.ArgumentParser(description="meshcat server bound to 127.0.0.1")
    parser.add_argument("--web-port", type=int, default=None, help="web server port (default: first free from 7000)")
    parser.add_argument("--parent-pid", type=int, default=None, help="stop when this process is gone")
    args = parser.parse_args(argv)
    bridge = _bridge_class()(web_port=args.web_port)
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}")
    sys.stdout.flush()

    def stop(signum, frame):
        bridge.ioloop.add_callback_from_signal(bridge.ioloop.stop)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    if args.parent_pid is not None:
        import tornado.ioloop

        def check_parent():  # a parent killed outright runs no atexit: do not outlive it
            if os.getppid() != args.parent_pid:
                bridge.ioloop.stop()

        tornado.ioloop.PeriodicCallback(check_parent, _PARENT_POLL_S * 1000.0).start()
    bridge.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
