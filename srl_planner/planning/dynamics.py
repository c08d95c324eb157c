"""Numeric inverse dynamics the planner verifies against (Pinocchio, independent of :mod:`..model.symbolic`).

This is the verification's one import of numeric dynamics; it is meant to be
re-pointed at the shared numeric dynamics of :mod:`srl_planner.model` when
that lands.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..model.arm import Arm

__all__ = ["rnea_with_base_acceleration"]


def rnea_with_base_acceleration(arm: Arm, q, v, a, force_on_env=(0.0, 0.0), a_base=(0.0, 0.0)) -> np.ndarray:
    """Pinocchio RNEA [N·m] with the contact force and a translating mount.

    The mount's linear acceleration ``a_base`` (forward, up) [m/s²] is folded into
    gravity (``gravity - a_base``) of a copy of ``arm.model``; the contact force
    ``force_on_env`` (forward, up) [N] enters as an external force at ``srl_ee``,
    as :meth:`Arm.inverse_dynamics` does (which this equals for ``a_base = 0``).
    """
    q, v, a = (np.asarray(x, dtype=float) for x in (q, v, a))
    f = np.asarray(force_on_env, dtype=float)
    ab = np.asarray(a_base, dtype=float)
    model = pin.Model(arm.model)
    model.gravity = pin.Motion(arm.model.gravity.linear - np.array([ab[0], 0.0, ab[1]]), np.zeros(3))
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    frame = model.frames[arm.ee_frame_id]
    joint = frame.parentJoint
    force_on_arm_world = pin.Force(np.array([-f[0], 0.0, -f[1]]), np.zeros(3))
    ee_point_world = pin.SE3(np.eye(3), data.oMf[arm.ee_frame_id].translation)
    fext[joint] = data.oMi[joint].actInv(ee_point_world.act(force_on_arm_world))
    return pin.rnea(model, data, q, v, a, fext).copy()
