"""The wearer: human model standing z-up, arm appended at the pelvis."""

import numpy as np
import pinocchio as pin
import pytest

from srl_planner.core.resources import human_urdf_path
from srl_planner.model.wearer import PELVIS_FRAME, read_stl_vertices


def test_human_found_through_installed_package():
    path = human_urdf_path()
    assert path.is_file() and path.name == "human.urdf"
    assert "example-robot-data" in str(path)


def test_human_found_with_and_without_the_record_file(monkeypatch):
    """The RECORD read as CSV and, for an install without one, the distribution's own file list: one folder."""
    from importlib import metadata

    from srl_planner.core import resources

    real = metadata.distribution("example-robot-data")

    class WithoutRecord:
        files = real.files

        def read_text(self, name):
            return None if name == "RECORD" else real.read_text(name)

        def locate_file(self, path):
            return real.locate_file(path)

    resources.example_robot_data_dir.cache_clear()
    try:
        found = resources.example_robot_data_dir()
        resources.example_robot_data_dir.cache_clear()
        monkeypatch.setattr(resources.metadata, "distribution", lambda name: WithoutRecord())
        assert resources.example_robot_data_dir() == found
        assert (found / "human_description" / "robots" / "human.urdf").is_file()
    finally:
        resources.example_robot_data_dir.cache_clear()


def test_combined_mass(wearer, arm):
    assert wearer.human_mass_kg == pytest.approx(74.7, abs=0.05)
    assert wearer.mass_kg == pytest.approx(wearer.human_mass_kg + arm.mass_kg, abs=1e-9)
    assert wearer.mass_kg == pytest.approx(77.4, abs=0.05)


def test_standing_z_up_on_the_ground(wearer):
    model, data = wearer.model, wearer.model.createData()
    pin.framesForwardKinematics(model, data, wearer.q_standing)
    head = data.oMf[model.getFrameId("middle_head")].translation
    pelvis = data.oMf[model.getFrameId(PELVIS_FRAME)].translation
    left_foot = data.oMf[model.getFrameId("left_foot")].translation
    right_foot = data.oMf[model.getFrameId("right_foot")].translation
    assert head[2] > pelvis[2] > left_foot[2] > 0
    assert left_foot[1] > 0 > right_foot[1], "y points to the wearer's left"
    assert pelvis[2] == pytest.approx(wearer.pelvis_height_m)
    # The lowest foot-mesh vertex touches z = 0.
    lowest = np.inf
    for geom in wearer.human_visual_model.geometryObjects:
        if "foot" in geom.name:
            joint = model.getJointId(wearer.human_model.names[geom.parentJoint])
            M = data.oMi[joint] * geom.placement
            v = read_stl_vertices(geom.meshPath) * geom.meshScale
            lowest = min(lowest, (M.rotation @ v.T + M.translation[:, None])[2].min())
    assert lowest == pytest.approx(0.0, abs=1e-12)
    # Whole-body centre of mass above the feet, between them.
    com = pin.centerOfMass(model, data, wearer.q_standing)
    assert right_foot[1] < com[1] < left_foot[1]


def test_mount_where_the_parameters_put_it(wearer, arm):
    model, data = wearer.model, wearer.model.createData()
    pin.framesForwardKinematics(model, data, wearer.q_standing)
    pelvis = data.oMf[model.getFrameId(PELVIS_FRAME)]
    mount = wearer.transform_mount_to_world()
    m = arm.params.mount
    np.testing.assert_allclose(mount.translation - pelvis.translation, [m.forward_m, -m.right_m, m.up_m], atol=1e-12)
    np.testing.assert_allclose(mount.rotation, np.eye(3), atol=1e-12)
    assert wearer.mount_height_m == pytest.approx(wearer.pelvis_height_m + m.up_m)


def test_arm_kinematics_agree_inside_the_wearer(wearer, arm, rng):
    model, data = wearer.model, wearer.model.createData()
    for _ in range(10):
        q_arm = rng.uniform(arm.lower, arm.upper)
        offset = rng.uniform(-0.05, 0.05, 2)
        pin.framesForwardKinematics(model, data, wearer.configuration(q_arm, offset))
        ee = data.oMf[wearer.ee_frame_id].translation
        mount = wearer.transform_mount_to_world(offset).translation
        fwd_up = arm.forward_kinematics(q_arm)
        np.testing.assert_allclose(ee - mount, [fwd_up[0], 0.0, fwd_up[1]], atol=1e-12)
