"""The wearer: example-robot-data's human model standing on the ground, carrying the arm.

The human URDF is y-up (ISB: x anterior, y superior, z to the right). We turn
it to the world convention (z up, x forward, y to the left)
with a +90° rotation about x on its free-flyer base, and lift it so that the
lowest point of the foot meshes touches the ground plane z = 0. The arm is
appended at the pelvis frame through the mount transform: the shoulder axis is
``mount.forward_m`` forward, ``mount.right_m`` to the right and ``mount.up_m``
above the pelvis frame, its frame aligned with the world when standing.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..core.resources import example_robot_data_dir, human_urdf_path
from .arm import Arm

__all__ = ["Wearer", "read_stl_vertices", "ROTATION_HUMAN_TO_WORLD", "PELVIS_FRAME"]

PELVIS_FRAME = "middle_pelvis"
# Columns: the human model's axes (x anterior, y superior, z right) in the world (x fwd, y left, z up).
ROTATION_HUMAN_TO_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
ROTATION_HUMAN_TO_WORLD.setflags(write=False)


def read_stl_vertices(path: str | Path) -> np.ndarray:
    """Vertices (3N, 3) [mesh units] of a binary or ASCII STL file."""
    raw = Path(path).read_bytes()
    if raw[:5] == b"solid" and b"facet" in raw[:512]:
        words = raw.decode("ascii", errors="replace").split()
        rows = [words[i + 1 : i + 4] for i in range(len(words)) if words[i] == "vertex"]
        return np.asarray(rows, dtype=float)
    count = int(np.frombuffer(raw, dtype="<u4", count=1, offset=80)[0])
    record = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    tris = np.frombuffer(raw, dtype=record, count=count, offset=84)
    return tris["v"].reshape(-1, 3).astype(float)


@functools.cache
def _human_model() -> pin.Model:
    return pin.buildModelFromUrdf(str(human_urdf_path()), pin.JointModelFreeFlyer())


def _package_dirs() -> list[str]:
    return [str(example_robot_data_dir().parents[1])]


@functools.cache
def _human_visual_model() -> pin.GeometryModel:
    """Every visual mesh of the human (loading them all costs ~0.4 s: only the viewer and the mounts need it)."""
    path = str(human_urdf_path())
    return pin.buildGeomFromUrdf(_human_model(), path, pin.GeometryType.VISUAL, package_dirs=_package_dirs())


@functools.cache
def _foot_visual_model() -> pin.GeometryModel:
    """The foot meshes alone, from the same URDF with every other link's ``<visual>`` removed.

    Pinocchio's own parser places them, so each object equals its namesake in :func:`_human_visual_model`.
    """
    import xml.etree.ElementTree as ET

    root = ET.parse(human_urdf_path()).getroot()
    for link in root.iter("link"):
        if "foot" not in link.get("name", ""):
            for visual in link.findall("visual"):
                link.remove(visual)
    text = ET.tostring(root, encoding="unicode")
    return pin.buildGeomFromUrdfString(_human_model(), text, pin.GeometryType.VISUAL, package_dirs=_package_dirs())


@dataclass(frozen=True)
class _Standing:
    pelvis_height_m: float
    q: np.ndarray


class Wearer:
    """Human + arm, standing. ``model`` is the combined Pinocchio model.

    Attributes:
        arm: the :class:`Arm` carried.
        human_model: the human alone (free-flyer base), y-up turned z-up by its base.
        human_visual_model: its visual geometry (STL meshes).
        model: human with the arm appended at the pelvis.
        pelvis_height_m: pelvis frame height above the ground when standing [m].
        q_standing: configuration of ``model`` standing upright, arm at q = 0.
        transform_mount_to_pelvis: placement of the arm's mount in the pelvis frame.
    """

    def __init__(self, arm: Arm):
        self.arm = arm
        human = _human_model()
        self.human_model = human
        mount = arm.params.mount
        # In the pelvis frame's (human) axes: x forward, y up, z right.
        translation = np.array([mount.forward_m, mount.up_m, mount.right_m])
        self.transform_mount_to_pelvis = pin.SE3(ROTATION_HUMAN_TO_WORLD.T.copy(), translation)
        pelvis = human.getFrameId(PELVIS_FRAME)
        self.model = pin.appendModel(human, arm.model, pelvis, self.transform_mount_to_pelvis)
        self._add_mount_inertia(pelvis)
        self.data = self.model.createData()
        standing = self._standing()
        self.pelvis_height_m = standing.pelvis_height_m
        self.q_standing = standing.q
        self.q_standing.setflags(write=False)
        self.mount_frame_id = self.model.getFrameId("srl_mount")
        self.ee_frame_id = self.model.getFrameId("srl_ee")
        self.arm_q_index = np.array([self.model.joints[self.model.getJointId(n)].idx_q for n in ("shoulder", "elbow")])
        self.arm_v_index = np.array([self.model.joints[self.model.getJointId(n)].idx_v for n in ("shoulder", "elbow")])

    @property
    def human_visual_model(self) -> pin.GeometryModel:
        """The human's visual geometry (STL meshes), loaded on first use."""
        return _human_visual_model()

    def _add_mount_inertia(self, pelvis_frame: int) -> None:
        """Put the arm's fixed mount mass on the pelvis body if appendModel left it out."""
        expected = pin.computeTotalMass(self.human_model) + self.arm.mass_kg
        if abs(pin.computeTotalMass(self.model) - expected) < 1e-9:
            return
        frame = self.human_model.frames[pelvis_frame]
        placement = frame.placement * self.transform_mount_to_pelvis
        self.model.inertias[frame.parentJoint] = self.model.inertias[frame.parentJoint] + placement.act(
            self.arm.model.inertias[0]
        )

    def _standing(self) -> _Standing:
        q = pin.neutral(self.model)
        q[3:7] = pin.Quaternion(ROTATION_HUMAN_TO_WORLD).coeffs()
        data = self.model.createData()
        pin.forwardKinematics(self.model, data, q)
        lowest = np.inf
        for geom in _foot_visual_model().geometryObjects:
            if "foot" not in geom.name:
                continue
            joint = self.model.getJointId(self.human_model.names[geom.parentJoint])
            vertices = read_stl_vertices(geom.meshPath) * np.asarray(geom.meshScale)
            placement = data.oMi[joint] * geom.placement
            world = placement.rotation @ vertices.T + placement.translation[:, None]
            lowest = min(lowest, float(world[2].min()))
        q[2] = -lowest
        return _Standing(pelvis_height_m=-lowest, q=q)

    @classmethod
    def default(cls) -> Wearer:
        """The human model carrying :meth:`Arm.default`."""
        return cls(Arm.default())

    @property
    def mass_kg(self) -> float:
        """Combined mass [kg] of the human and the arm."""
        return float(pin.computeTotalMass(self.model))

    @property
    def human_mass_kg(self) -> float:
        """Mass [kg] of the human model alone (74.7 kg for example-robot-data's)."""
        return float(pin.computeTotalMass(self.human_model))

    def configuration(self, q_arm=(0.0, 0.0), pelvis_offset_m=(0.0, 0.0)) -> np.ndarray:
        """Full configuration: standing, pelvis moved by (forward, up) [m], arm at ``q_arm`` [rad]."""
        q = self.q_standing.copy()
        q[0] += pelvis_offset_m[0]
        q[2] += pelvis_offset_m[1]
        q[self.arm_q_index] = np.asarray(q_arm, dtype=float)
        return q

    def transform_mount_to_world(self, pelvis_offset_m=(0.0, 0.0)) -> pin.SE3:
        """Placement of ``srl_mount`` in the world when standing (pelvis offset (forward, up) [m])."""
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, self.configuration(pelvis_offset_m=pelvis_offset_m))
        return pin.SE3(data.oMf[self.mount_frame_id])

    @property
    def mount_height_m(self) -> float:
        """Height of the shoulder axis above the ground when standing [m]."""
        return float(self.transform_mount_to_world().translation[2])
