"""Two ways to look at a plan: a live loopback server (:func:`show`) and a static page (:func:`export_html`)."""

from __future__ import annotations

import re
import webbrowser
from pathlib import Path

from ..core.errors import InputError
from ..model.wearer import Wearer
from .overlay import scene_overlay
from .scene import SceneStyle, animate, meshcat_module
from .server import OVERLAY_COMMAND, MeshcatServer, ServerError
from .source import resolve_source

__all__ = ["LiveView", "connect", "show", "export_html", "static_page", "external_urls", "set_overlay"]

_RECV_TIMEOUT_MS = 60_000  # [ms] a meshcat command that gets no answer within this fails instead of hanging


def connect(server: MeshcatServer):
    """Open a ``meshcat.Visualizer`` on ``server`` (a :class:`MeshcatServer`)."""
    import zmq

    meshcat = meshcat_module()
    from meshcat.visualizer import ViewerWindow

    class _Window(ViewerWindow):
        """meshcat's window on an already running server, with a receive timeout and a close()."""

        def __init__(self, zmq_url: str, web_url: str):
            self.server_proc = None
            self.zmq_url = zmq_url
            self.web_url = web_url
            self.connect_zmq()

        def connect_zmq(self):
            super().connect_zmq()
            self.zmq_socket.setsockopt(zmq.RCVTIMEO, _RECV_TIMEOUT_MS)
            self.zmq_socket.setsockopt(zmq.LINGER, 0)

        def close(self):
            self.zmq_socket.close(linger=0)

    return meshcat.Visualizer(window=_Window(server.zmq_url, server.web_url))


def set_overlay(vis, html: str) -> None:
    """Make ``html`` the overlay of the pages served from here on by the server ``vis`` is connected to.

    ``vis`` must come from :func:`connect` (the loopback server of :mod:`.server` keeps the overlay;
    meshcat's own server does not know the command).
    """
    socket = vis.window.zmq_socket
    socket.send_multipart([OVERLAY_COMMAND, html.encode("utf-8")])
    answer = socket.recv()
    if answer != b"ok":
        raise ServerError(f"the meshcat server refused the overlay: {answer.decode('utf-8', errors='replace')}")


def _draw(vis, source, wearer, wall_forward_world_m, play, style) -> None:
    """Animate the plan in ``vis`` and give the server its overlay (time, phase, colour legend)."""
    src = resolve_source(source, wearer, wall_forward_world_m)
    animate(vis, src.trajectory, src.wearer, wall_forward_world_m=src.wall_forward_world_m, play=play, style=style)
    set_overlay(vis, scene_overlay(src.trajectory, src.wearer, style))


class LiveView:
    """A scene served on 127.0.0.1; close it (or use ``with``) to stop the server.

    Attributes:
        url: the page to open, ``http://127.0.0.1:PORT/static/``.
        vis: the ``meshcat.Visualizer`` (to draw more).
        server: the :class:`MeshcatServer`.

    """

    def __init__(self, server: MeshcatServer, vis):
        self.server = server
        self.vis = vis
        self.url = server.web_url

    def close(self) -> None:
        """Disconnect and stop the server; idempotent."""
        self.vis.close()
        self.server.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def show(
    source,
    *,
    wearer: Wearer | None = None,
    wall_forward_world_m: float | None = None,
    port: int | None = None,
    open_browser: bool = False,
    play: bool = True,
    style: SceneStyle | None = None,
    quiet: bool = False,
) -> LiveView:
    """Serve an animated plan on 127.0.0.1 and print its URL.

    Args:
        source: a ``Trajectory`` or a result with ``.trajectory`` (``PlanResult``).
        wearer: the wearer (taken from ``source.wearer`` when omitted).
        wall_forward_world_m: world x [m] of the wall plane (see :func:`srl_planner.viz.animate`).
        play: start playing when a browser opens the page.
        style: sizes and colours.
        port: web server TCP port; ``None`` takes the first free one from 7000.
        open_browser: also open the page in the default browser.
        quiet: do not print the URL.

    Returns:
        The :class:`LiveView`; call ``close()`` when done.

    """
    server = MeshcatServer(web_port=port)
    try:
        vis = connect(server)
        _draw(vis, source, wearer, wall_forward_world_m, play, style)
    except BaseException:
        server.close()
        raise
    view = LiveView(server, vis)
    if not quiet:
        print(f"meshcat viewer: {view.url}", flush=True)
    if open_browser:
        webbrowser.open(view.url, new=2)
    return view


# An address a browser would fetch: a URL in a src/href/url(...)/import/fetch position, or any
# http(s) URL outside the XML namespace strings three.js and dat.gui keep in their code.
# The exported page is ~9 MB, mostly base64: each pattern starts with a literal the regular expression
# engine (or str.find) can skip to, instead of trying every position (0.85 s -> 0.1 s on that page).
_NAMESPACES = ("http://www.w3.org/",)
_URL = re.compile(r"""https?://[A-Za-z0-9.-]+\.[A-Za-z]{2,}[^\s"'`<>()]*""")
_ATTRIBUTES = ("src", "href")  # matched in any case
# an attribute's value after its name (data:, #fragment and javascript: skipped, in any case)
_FETCH_VALUE = re.compile(r"""\s*=\s*["'](?!data:|#|javascript:)([^"']+)["']""", re.IGNORECASE)
_FETCH_SITE = re.compile(f"(?:{'|'.join(_ATTRIBUTES)}){_FETCH_VALUE.pattern}", re.IGNORECASE)  # the whole page's
_LONG_S = "\u017f"  # matches "s" under re.IGNORECASE, but is its own lower case


def _fetch_sites(html: str) -> list[str]:
    """The targets of ``src=``/``href=`` attributes (any case) that are not data:, #fragment or javascript:.

    Everything :data:`_FETCH_SITE` finds over the whole page (and also an attribute inside another's value).
    """
    low = html.lower()
    if len(low) != len(html) or _LONG_S in html:  # offsets would move, or a match str.find cannot see
        return _FETCH_SITE.findall(html)
    found = []
    for name in _ATTRIBUTES:
        i = low.find(name)
        while i >= 0:
            value = _FETCH_VALUE.match(html, i + len(name))
            if value:
                found.append(value.group(1))
            i = low.find(name, i + 1)
    return found


def external_urls(html: str) -> list[str]:
    """Network addresses a page's source could load: http(s) URLs (except XML namespaces) and src/href targets."""
    found = [u for u in _URL.findall(html) if not u.startswith(_NAMESPACES)]
    found += [u for u in _fetch_sites(html) if not u.startswith(_NAMESPACES)]
    return sorted(set(found))


def static_page(
    source,
    *,
    wearer: Wearer | None = None,
    wall_forward_world_m: float | None = None,
    play: bool = True,
    style: SceneStyle | None = None,
) -> str:
    """Render the animated plan as one self-contained HTML page (meshcat's viewer script and data inlined)."""
    with MeshcatServer() as server:
        vis = connect(server)
        try:
            _draw(vis, source, wearer, wall_forward_world_m, play, style)
            html = vis.static_html()
        finally:
            vis.close()
    urls = external_urls(html)
    if urls:
        raise ServerError(f"the exported page would load {len(urls)} network resource(s), e.g. {urls[0]}")
    return html


def export_html(
    source,
    path,
    *,
    wearer: Wearer | None = None,
    wall_forward_world_m: float | None = None,
    play: bool = True,
    style: SceneStyle | None = None,
) -> Path:
    """Write the animated plan as one self-contained HTML file that opens offline; returns its path.

    Arguments as :func:`show`; ``path`` is the file to write (its folder must exist).
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"export_html path = {str(path)!r}: folder {str(path.parent)!r} does not exist")
    html = static_page(source, wearer=wearer, wall_forward_world_m=wall_forward_world_m, play=play, style=style)
    path.write_text(html, encoding="utf-8")
    return path
