"""The arm's numeric dynamics (Pinocchio): inverse dynamics and the mount wrench.

Inverse dynamics with the wall force and a translating mount, and the wrench the arm
puts on the wearer at the mount.

One recursive Newton-Euler pass serves both. Math names: ``q`` [rad], ``v`` [rad/s],
``a`` [rad/s²], ``f`` the force the end-effector exerts on the environment
(forward, up) [N], applied to the arm as ``-f`` at ``srl_ee``; ``a_base`` the
mount's linear acceleration (forward, up) [m/s²]. The mount translates with the
pelvis and does not rotate, so a moving mount is a fixed base under the effective
gravity ``g - a_base`` (Pinocchio's RNEA takes gravity as a base acceleration):

    tau = rnea(q, v, a; gravity - a_base) + J(q)^T f

The symbolic (CasADi) twin of this walk over the model tree is
:class:`srl_planner.model.symbolic.SymbolicArm` (the PyPI ``pin`` wheel has no
``pinocchio.casadi``, so it is written from the model's joint placements and
inertias); a test checks the two equal at random states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..core.errors import as_finite_vector

__all__ = ["ArmDynamics", "MountWrench", "rnea_with_base_acceleration"]


@dataclass(frozen=True)
class MountWrench:
    """Wrench the arm applies to the wearer at the mount, world axes.

    Attributes:
        force_N: (3,) force on the wearer [N], world (x forward, y left, z up).
        moment_Nm: (3,) moment on the wearer about the shoulder-axis point [N·m], world axes.
    """

    force_N: np.ndarray
    moment_Nm: np.ndarray

    def __post_init__(self) -> None:
        for name in ("force_N", "moment_Nm"):
            arr = as_finite_vector(getattr(self, name), f"MountWrench.{name}", 3).copy()
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def vector(self) -> np.ndarray:
        """(6,) ``[force_N, moment_Nm]``."""
        return np.concatenate([self.force_N, self.moment_Nm])

    def to_json(self) -> dict:
        """``{"force_N": [x, y, z], "moment_Nm": [x, y, z], "point": "shoulder axis, world axes"}``."""
        return {
            "force_N": [float(x) for x in self.force_N],
            "moment_Nm": [float(x) for x in self.moment_Nm],
            "point": "shoulder axis, world axes",
        }


def _planar_to_3d(x) -> np.ndarray:
    """(forward, up) -> (x forward, y, z up) in the mount frame."""
    return np.array([x[0], 0.0, x[1]], dtype=float)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two 3-vectors: ``np.cross``'s products and differences, without its 30 us of overhead."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


class ArmDynamics:
    """Inverse dynamics and mount wrench of one arm model.

    Holds a private copy of the model (built once) whose gravity is set to
    ``g - a_base`` on each call, so no model is copied per call. Inputs are not
    validated here (the hot path of the planner's verification);
    :meth:`srl_planner.model.arm.Arm.inverse_dynamics` and
    :func:`srl_planner.wearer.load.mount_wrench` check them.

    Args:
        model: the arm's Pinocchio model (joint ``shoulder`` at the mount, frame ``srl_ee``).
    """

    def __init__(self, model: pin.Model):
        self.model = pin.Model(model)
        self.data = self.model.createData()
        self.gravity = np.array(model.gravity.linear)  # [m/s²]
        self.ee_frame_id = self.model.getFrameId("srl_ee")
        self.ee_joint = int(self.model.frames[self.ee_frame_id].parentJoint)
        self.shoulder = self.model.getJointId("shoulder")
        self.fixed = model.inertias[0]  # the part fixed at the mount
        self._fixed_mass, self._fixed_lever = float(self.fixed.mass), np.array(self.fixed.lever)
        # Reused each pass (the objects' construction cost more than the pass itself).
        self._fext = pin.StdVec_Force()
        for _ in range(self.model.njoints):
            self._fext.append(pin.Force.Zero())
        self._gravity_motion = pin.Motion.Zero()
        self._force_on_arm = pin.Force.Zero()
        self._at_ee = pin.SE3.Identity()

    def _rnea(self, q, v, a, force_on_env, a_base) -> np.ndarray:
        """One RNEA pass with gravity ``g - a_base`` and ``-f`` at ``srl_ee``; returns ``g - a_base``."""
        g_eff = self.gravity - _planar_to_3d(a_base)
        model, data = self.model, self.data
        self._gravity_motion.linear = g_eff
        model.gravity = self._gravity_motion
        pin.framesForwardKinematics(model, data, q)
        self._force_on_arm.linear = -_planar_to_3d(force_on_env)
        self._at_ee.translation = data.oMf[self.ee_frame_id].translation  # the frame at the pad, world axes
        self._fext[self.ee_joint] = data.oMi[self.ee_joint].actInv(self._at_ee.act(self._force_on_arm))
        pin.rnea(model, data, q, v, a, self._fext)
        return g_eff

    def inverse_dynamics(self, q, v, a, force_on_env=(0.0, 0.0), a_base=(0.0, 0.0)) -> np.ndarray:
        """Joint torques [N·m]: ``rnea(q, v, a; g - a_base) + J(q)^T force_on_env``."""
        q, v, a = (np.asarray(x, dtype=float) for x in (q, v, a))
        self._rnea(q, v, a, force_on_env, a_base)
        return self.data.tau.copy()

    def mount_wrench(self, q, v, a, force_on_env=(0.0, 0.0), a_base=(0.0, 0.0)) -> MountWrench:
        """The wrench the arm applies to the wearer at the mount (shoulder axis, world axes).

        The force the mount supplies to the moving links (``data.f`` of the shoulder
        joint after RNEA) plus what the part fixed at the mount needs,
        ``m0 (a_base - g)`` at its centre of mass, with the sign turned: the wearer feels
        the opposite.
        """
        q, v, a = (np.asarray(x, dtype=float) for x in (q, v, a))
        g_eff = self._rnea(q, v, a, force_on_env, a_base)
        supplied = self.data.oMi[self.shoulder].act(self.data.f[self.shoulder])
        fixed_force = -self._fixed_mass * g_eff
        return MountWrench(
            force_N=-supplied.linear - fixed_force,
            moment_Nm=-supplied.angular - _cross(self._fixed_lever, fixed_force),
        )


def rnea_with_base_acceleration(arm, q, v, a, force_on_env=(0.0, 0.0), a_base=(0.0, 0.0)) -> np.ndarray:
    """Joint torques [N·m] of ``arm`` with the wall force and a translating mount.

    ``arm`` is an :class:`~srl_planner.model.arm.Arm`; this is :meth:`ArmDynamics.inverse_dynamics`
    of ``arm.dynamics``.
    """
    return arm.dynamics.inverse_dynamics(q, v, a, force_on_env, a_base)
