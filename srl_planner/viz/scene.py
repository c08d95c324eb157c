"""The meshcat scene: the wearer, the arm, the mount, the wall, the contact and its force.

Scene tree (under the visualizer's root, ``/meshcat``)::

    srl/wearer              rigid motion of the human's base (the pelvis offset)
    srl/wearer/<geometry>   each human mesh at its standing placement (mesh scale included)
    srl/wearer/mount        the arm's mount bracket at frame ``srl_mount``
    srl/arm/shoulder        world placement of the shoulder joint frame (link 1 along its x)
    srl/arm/elbow           world placement of the elbow joint frame (link 2 along its x)
    srl/arm/<joint>/link    the link tube, coloured by its joint's torque ratio
    srl/wall                a thin box whose front face is the wall plane
    srl/contact             a small sphere at the end-effector while it pushes
    srl/force               an arrow (cylinder + cone) along the force on the environment,
                            its tip at the contact, its length proportional to the force

Every placement comes from Pinocchio's forward kinematics of ``wearer.model``
at ``wearer.configuration(q_arm, pelvis_offset_m)``, so the picture is the
model. The same :func:`scene_pose` feeds the static scene and every animation
frame.

Colours: link i goes green -> yellow -> red as |tau_i| / tau_limit_i goes
0 -> 0.5 -> 1; ratios above 1 are drawn red (the colour saturates; the ratio
itself is reported unchanged by :func:`scene_pose`). In the animation the
link colour is a ``material.color`` track on the link mesh (three.js animates
material properties), and the contact and arrow appear and disappear with
``visible`` tracks.
"""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin

from ..core.errors import InputError
from ..model.wearer import Wearer
from .pose import ARM_JOINTS, SceneKinematics, ScenePose, scene_pose, translation_matrix
from .source import pelvis_forward_world_m, resolve_source
from .style import SceneStyle, rgb_to_int, torque_ratio_rgb

__all__ = [
    "SceneStyle",
    "ScenePose",
    "torque_ratio_rgb",
    "rgb_to_int",
    "scene_pose",
    "build_scene",
    "set_pose",
    "animate",
    "resolve_source",
    "pelvis_forward_world_m",
    "ROOT",
    "ARM_JOINTS",
]

ROOT = "srl"


def meshcat_module():
    """Import meshcat quietly (its server module imports a pyzmq module deprecated since pyzmq 17)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.animation
        import meshcat.geometry
    return meshcat


def _material(color: int, **kwargs):
    g = meshcat_module().geometry

    return g.MeshLambertMaterial(color=color, **kwargs)


def _link_objects(vis, wearer: Wearer, style: SceneStyle, link_rgb) -> None:
    g = meshcat_module().geometry

    chain, r = wearer.arm.chain, wearer.arm.params.arm.link_radius_m
    # meshcat's cylinder runs along its local y; turn it onto the link's x and centre it on the link.
    to_x = np.array([[0.0, 1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    for name, length, rgb in zip(ARM_JOINTS, (chain.l1, chain.l2), link_rgb, strict=True):
        node = vis[f"{ROOT}/arm/{name}"]
        node["link"].set_object(g.Cylinder(length, r), _material(rgb_to_int(rgb)))
        place = to_x.copy()
        place[0, 3] = length / 2.0
        node["link"].set_transform(place)
        # joint axis (-y): a short, wider cylinder along y
        node["axis"].set_object(g.Cylinder(4.0 * r, 1.6 * r), _material(style.hardware_color))
    vis[f"{ROOT}/arm/elbow/ee"].set_object(g.Sphere(1.3 * r), _material(style.hardware_color))
    vis[f"{ROOT}/arm/elbow/ee"].set_transform(translation_matrix([chain.l2, 0.0, 0.0]))


def build_scene(
    vis,
    wearer: Wearer,
    *,
    q_arm=(0.0, 0.0),
    pelvis_offset_m=(0.0, 0.0),
    force_on_env_N=(0.0, 0.0),
    tau_Nm=None,
    wall_forward_world_m: float | None = None,
    style: SceneStyle | None = None,
) -> ScenePose:
    """Draw the wearer, the arm, the mount, the wall and the force in ``vis`` (a ``meshcat.Visualizer``).

    Args:
        vis: the visualizer (its root path; the scene goes under ``srl/``).
        wearer: the wearer carrying the arm.
        q_arm: joint angles (q1, q2) [rad].
        pelvis_offset_m: pelvis (= mount) displacement (forward, up) [m] from standing.
        force_on_env_N: force the end-effector exerts on the environment (forward, up) [N].
        tau_Nm: joint torques [N·m] for the colours; ``None`` takes the static torques.
        wall_forward_world_m: world x [m] of the wall plane (the face the end-effector touches);
            ``None`` draws no wall.
        style: sizes and colours.

    Returns:
        The :class:`ScenePose` drawn.

    """
    g = meshcat_module().geometry

    style = style or SceneStyle()
    if wall_forward_world_m is not None and not np.isfinite(wall_forward_world_m):
        raise InputError(f"wall_forward_world_m = {wall_forward_world_m!r} must be a finite world x [m]")
    kin = SceneKinematics(wearer)
    pose = kin.pose(q_arm, pelvis_offset_m, force_on_env_N, tau_Nm, style)
    vis[ROOT].delete()

    # Viewer: white background, camera from the wearer's right (the arm's side), behind the wall plane.
    vis["/Background"].set_property("visible", bool(style.gradient_background))
    cx, cy, cz = style.camera_offset_m
    vis["/Cameras/default"].set_transform(np.eye(4))
    # The camera sits in meshcat's y-up "rotated" frame: world (x, y, z) is (x, z, -y) there.
    vis["/Cameras/default/rotated/<object>"].set_property("position", [cx, cz, -cy])

    human = wearer.human_model
    data = wearer.model.createData()
    pin.forwardKinematics(wearer.model, data, wearer.q_standing)
    wearer_material = _material(style.wearer_color)
    for geom in wearer.human_visual_model.geometryObjects:
        joint = wearer.model.getJointId(human.names[geom.parentJoint])
        placement = (data.oMi[joint] * geom.placement).homogeneous @ np.diag([*geom.meshScale, 1.0])
        node = vis[f"{ROOT}/wearer/{geom.name}"]
        node.set_object(g.StlMeshGeometry.from_file(geom.meshPath), wearer_material)
        node.set_transform(placement)
    mount = vis[f"{ROOT}/wearer/mount"]
    mount.set_object(g.Box([0.06, 0.08, 0.06]), _material(style.hardware_color))
    mount.set_transform(kin.mount_standing.homogeneous)

    _link_objects(vis, wearer, style, pose.link_rgb)
    vis[f"{ROOT}/contact"].set_object(g.Sphere(style.contact_radius_m), _material(style.contact_color))
    vis[f"{ROOT}/force/shaft"].set_object(g.Cylinder(1.0, style.arrow_radius_m), _material(style.force_color))
    head = g.Cylinder(style.arrow_head_m, radiusTop=0.0, radiusBottom=2.5 * style.arrow_radius_m)
    vis[f"{ROOT}/force/head"].set_object(head, _material(style.force_color))

    if wall_forward_world_m is not None:
        wall_y = float(kin.mount_standing.translation[1])
        box = g.Box([style.wall_thickness_m, style.wall_width_m, style.wall_height_m])
        vis[f"{ROOT}/wall"].set_object(box, _material(style.wall_color, opacity=style.wall_opacity, transparent=True))
        centre = [wall_forward_world_m + style.wall_thickness_m / 2.0, wall_y, style.wall_height_m / 2.0]
        vis[f"{ROOT}/wall"].set_transform(translation_matrix(centre))
    _apply_pose(vis, pose, style, recolour=None)
    return pose


def _arrow_parts(pose: ScenePose, style: SceneStyle) -> tuple[np.ndarray, np.ndarray]:
    shaft = np.diag([1.0, pose.arrow_shaft_m, 1.0, 1.0])
    shaft[1, 3] = pose.arrow_shaft_m / 2.0
    head = np.diag([1.0, pose.arrow_head_m / style.arrow_head_m, 1.0, 1.0])
    head[1, 3] = pose.arrow_shaft_m + pose.arrow_head_m / 2.0
    return shaft, head


def _apply_pose(vis, pose: ScenePose, style: SceneStyle, recolour: Wearer | None) -> None:
    vis[f"{ROOT}/wearer"].set_transform(pose.wearer)
    for name, T in pose.joints.items():
        vis[f"{ROOT}/arm/{name}"].set_transform(T)
    if recolour is not None:
        _link_objects(vis, recolour, style, pose.link_rgb)
    vis[f"{ROOT}/contact"].set_transform(translation_matrix(pose.ee_world_m))
    vis[f"{ROOT}/force"].set_transform(pose.arrow_base)
    shaft, head = _arrow_parts(pose, style)
    vis[f"{ROOT}/force/shaft"].set_transform(shaft)
    vis[f"{ROOT}/force/head"].set_transform(head)
    vis[f"{ROOT}/contact"].set_property("visible", pose.force_visible)
    vis[f"{ROOT}/force"].set_property("visible", pose.force_visible)


def set_pose(
    vis,
    wearer: Wearer,
    *,
    q_arm=(0.0, 0.0),
    pelvis_offset_m=(0.0, 0.0),
    force_on_env_N=(0.0, 0.0),
    tau_Nm=None,
    style: SceneStyle | None = None,
) -> ScenePose:
    """Move a scene made by :func:`build_scene` to a new state (same arguments as :func:`scene_pose`)."""
    style = style or SceneStyle()
    pose = scene_pose(wearer, q_arm, pelvis_offset_m, force_on_env_N, tau_Nm, style)
    _apply_pose(vis, pose, style, recolour=wearer)
    return pose


def _position_quaternion(T: np.ndarray) -> tuple[list[float], list[float]]:
    q = pin.Quaternion(T[:3, :3])  # (x, y, z, w) as three.js wants it
    return [float(v) for v in T[:3, 3]], [float(q.x), float(q.y), float(q.z), float(q.w)]


def animate(
    vis,
    source,
    wearer: Wearer | None = None,
    *,
    wall_forward_world_m: float | None = None,
    play: bool = True,
    style: SceneStyle | None = None,
    fps: int = 30,
):
    """Draw the scene and load the whole trajectory into meshcat's animation player.

    The static scene shows the first knot; the animation moves the wearer's
    body with ``mount_offset``, the arm with ``q``, recolours the links with
    ``tau``, and moves/scales/hides the force arrow with ``force_on_env``.
    Knots keep their own times (the player interpolates between them).

    Args:
        vis: a ``meshcat.Visualizer``.
        source: a :class:`Trajectory` or a result with ``.trajectory`` (``PlanResult``).
        wearer: the wearer (taken from ``source.wearer`` when omitted).
        wall_forward_world_m: world x [m] of the wall plane; from the task's wall distance
            (measured from the pelvis frame, see :func:`resolve_source`) when omitted; no wall if neither.
        play: start playing when a browser opens the scene.
        style: sizes and colours.
        fps: the player's frame rate [1/s] (key times are ``t * fps`` frames, not rounded).

    Returns:
        The ``meshcat.animation.Animation`` sent.

    """
    Animation = meshcat_module().animation.Animation

    if not (isinstance(fps, int) and fps > 0):
        raise InputError(f"fps = {fps!r} must be a positive integer [1/s]")
    src = resolve_source(source, wearer, wall_forward_world_m)
    style = style or SceneStyle()
    traj, wearer = src.trajectory, src.wearer
    build_scene(
        vis,
        wearer,
        q_arm=traj.q[0],
        pelvis_offset_m=traj.mount_offset[0],
        force_on_env_N=traj.force_on_env[0],
        tau_Nm=traj.tau[0],
        wall_forward_world_m=src.wall_forward_world_m,
        style=style,
    )
    kin = SceneKinematics(wearer)
    anim = Animation(default_framerate=fps)
    clips = {}

    def track(path: str, prop: str, jstype: str, frame: float, value) -> None:
        at = clips.get(path)
        if at is None:
            at = clips[path] = anim.at_frame(vis, 0)[path].get_clip()
        at.set_property(frame, prop, jstype, value)

    for k in range(len(traj)):
        pose = kin.pose(traj.q[k], traj.mount_offset[k], traj.force_on_env[k], traj.tau[k], style)
        frame = float((traj.t[k] - traj.t[0]) * fps)
        for path, T in [(f"{ROOT}/wearer", pose.wearer)] + [(f"{ROOT}/arm/{n}", T) for n, T in pose.joints.items()]:
            position, quaternion = _position_quaternion(T)
            track(path, "position", "vector3", frame, position)
            track(path, "quaternion", "quaternion", frame, quaternion)
        for name, rgb in zip(ARM_JOINTS, pose.link_rgb, strict=True):
            track(f"{ROOT}/arm/{name}/link/<object>", "material.color", "color", frame, [float(c) for c in rgb])
        track(f"{ROOT}/contact", "position", "vector3", frame, [float(v) for v in pose.ee_world_m])
        track(f"{ROOT}/contact", "visible", "bool", frame, pose.force_visible)
        position, quaternion = _position_quaternion(pose.arrow_base)
        track(f"{ROOT}/force", "position", "vector3", frame, position)
        track(f"{ROOT}/force", "quaternion", "quaternion", frame, quaternion)
        track(f"{ROOT}/force", "visible", "bool", frame, pose.force_visible)
        shaft, head = _arrow_parts(pose, style)
        track(f"{ROOT}/force/shaft", "position", "vector3", frame, [float(v) for v in shaft[:3, 3]])
        track(f"{ROOT}/force/shaft", "scale", "vector3", frame, [1.0, pose.arrow_shaft_m, 1.0])
        track(f"{ROOT}/force/head", "position", "vector3", frame, [float(v) for v in head[:3, 3]])
        track(f"{ROOT}/force/head", "scale", "vector3", frame, [1.0, float(head[1, 1]), 1.0])
    vis.set_animation(anim, play=play, repetitions=1)
    return anim
