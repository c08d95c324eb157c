"""meshcat visualisation of a plan: the wearer, the arm, the wall and the forces.

- :func:`build_scene` / :func:`set_pose`: draw one state in a ``meshcat.Visualizer``.
- :func:`animate`: load a ``Trajectory`` (or a ``PlanResult``) into meshcat's animation player.
- :func:`show`: serve it live on 127.0.0.1 (returns a :class:`LiveView` to close).
- :func:`export_html`: write it as a self-contained static page.
- :func:`scene_overlay`: the pages' overlay (|τ|/τ_max colour legend, time and phase while it plays).

meshcat and its server (tornado, zmq) are imported only when a scene is drawn; each name here is
imported from its submodule at first use.
"""

import importlib

_HOME = {  # each public name and the submodule that defines it (imported at first use)
    **dict.fromkeys(
        ("LiveView", "connect", "export_html", "external_urls", "set_overlay", "show", "static_page"), "api"
    ),
    **dict.fromkeys(("overlay_data", "scene_overlay"), "overlay"),
    **dict.fromkeys(
        (
            "ScenePose",
            "SceneStyle",
            "animate",
            "build_scene",
            "pelvis_forward_world_m",
            "resolve_source",
            "rgb_to_int",
            "scene_pose",
            "set_pose",
            "torque_ratio_rgb",
        ),
        "scene",
    ),
    **dict.fromkeys(("LOOPBACK_HOST", "MeshcatServer", "ServerError"), "server"),
}

__all__ = list(_HOME)


def __getattr__(name: str):
    """A public name, from its submodule at first use (PEP 562).

    The meshcat server's child process imports :mod:`.server` alone, without the arm and wearer
    models (Pinocchio) that the scene needs.
    """
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{home}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
