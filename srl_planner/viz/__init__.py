"""meshcat visualisation of a plan: the wearer, the arm, the wall and the forces.

- :func:`build_scene` / :func:`set_pose`: draw one state in a ``meshcat.Visualizer``.
- :func:`animate`: load a ``Trajectory`` (or a ``PlanResult``) into meshcat's animation player.
- :func:`show`: serve it live on 127.0.0.1 (returns a :class:`LiveView` to close).
- :func:`export_html`: write it as a self-contained static page.
- :func:`scene_overlay`: the pages' overlay (|τ|/τ_max colour legend, time and phase while it plays).

meshcat and its server (tornado, zmq) are imported only when a scene is drawn.
"""

from .api import LiveView, connect, export_html, external_urls, set_overlay, show, static_page
from .overlay import overlay_data, scene_overlay
from .scene import (
    ScenePose,
    SceneStyle,
    animate,
    build_scene,
    pelvis_forward_world_m,
    resolve_source,
    rgb_to_int,
    scene_pose,
    set_pose,
    torque_ratio_rgb,
)
from .server import LOOPBACK_HOST, MeshcatServer, ServerError

__all__ = [
    "LiveView",
    "connect",
    "export_html",
    "external_urls",
    "show",
    "static_page",
    "set_overlay",
    "scene_overlay",
    "overlay_data",
    "SceneStyle",
    "ScenePose",
    "animate",
    "build_scene",
    "pelvis_forward_world_m",
    "resolve_source",
    "rgb_to_int",
    "scene_pose",
    "set_pose",
    "torque_ratio_rgb",
    "LOOPBACK_HOST",
    "MeshcatServer",
    "ServerError",
]
