"""Symbolic (CasADi) arm dynamics built from the Pinocchio model's own data.

No second copy of the geometry: the expressions are a recursive Newton-Euler
pass over ``arm.model``'s kinematic tree (joint placements, joint axes, body
inertias, gravity), so a design change in the URDF reaches the planner
unchanged. Only revolute joints (Pinocchio ``JointModelR*`` and
``JointModelRevoluteUnaligned``) are supported; any other joint raises
:class:`~srl_planner.errors.InputError`.

Math names inside functions: ``q`` [rad], ``v`` [rad/s], ``a`` [rad/s²],
``a_base`` the mount's linear acceleration (forward, up) [m/s²] (the mount
translates with the pelvis and does not rotate), ``f`` the force the
end-effector exerts on the environment (forward, up) [N], ``tau`` [N·m].

    tau = rnea(q, v, a; gravity - a_base) + J(q)^T f

where ``J`` is the planar translational Jacobian of ``srl_ee`` in the mount
frame (rows forward, up). The mount acceleration enters exactly as Pinocchio's
RNEA treats gravity: as a base acceleration ``a_0 = a_base - gravity``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import InputError
from ..model.arm import Arm
from ..model.dynamics import rnea_with_base_acceleration  # noqa: F401  (the numeric home)

__all__ = ["SymbolicArm", "rnea_with_base_acceleration"]

_AXES = {"RX": (1.0, 0.0, 0.0), "RY": (0.0, 1.0, 0.0), "RZ": (0.0, 0.0, 1.0)}


def _joint_axis(joint) -> np.ndarray:
    name = joint.shortname()
    if name == "JointModelRevoluteUnaligned":
        return np.asarray(joint.extract().axis, dtype=float)
    for key, axis in _AXES.items():
        if name == f"JointModel{key}":
            return np.array(axis)
    raise InputError(f"symbolic dynamics support revolute joints only, got {name}")


def _rotation(axis: np.ndarray, angle) -> ca.SX:
    """Rodrigues rotation matrix about the unit ``axis`` by ``angle`` [rad]."""
    k = ca.DM(axis)
    K = ca.skew(k)
    return ca.SX.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


@dataclass(frozen=True)
class _Body:
    parent: int
    placement_R: np.ndarray
    placement_p: np.ndarray
    axis: np.ndarray
    mass: float
    lever: np.ndarray
    inertia_com: np.ndarray


class SymbolicArm:
    """CasADi functions of the arm's kinematics and dynamics (SX, exact derivatives).

    Attributes (CasADi ``Function`` objects, all numeric in and out):
        ee_position(q) -> (2,) end-effector (forward, up) [m] in the mount frame.
        ee_jacobian(q) -> (2, 2) d(forward, up)/dq [m/rad].
        ee_acceleration(q, v, a) -> (2,) end-effector acceleration J a + dJ/dt v [m/s²] in the mount frame.
        inverse_dynamics(q, v, a, f, a_base) -> (2,) tau [N·m].
        mass_matrix(q) -> (2, 2) [kg·m²].
        bias(q, v, a_base) -> (2,) Coriolis, centrifugal, gravity and mount terms [N·m].
        forward_dynamics(q, v, tau, f, a_base) -> (2,) a [rad/s²].
    """

    def __init__(self, arm: Arm):
        model = arm.model
        self.nv = model.nv
        if model.nq != model.nv:
            raise InputError(f"symbolic dynamics need nq == nv, got nq={model.nq}, nv={model.nv}")
        self._bodies: list[_Body] = []
        for i in range(1, model.njoints):
            M = model.jointPlacements[i]
            inertia = model.inertias[i]
            self._bodies.append(
                _Body(
                    parent=int(model.parents[i]),
                    placement_R=np.array(M.rotation),
                    placement_p=np.array(M.translation),
                    axis=_joint_axis(model.joints[i]),
                    mass=float(inertia.mass),
                    lever=np.array(inertia.lever),
                    inertia_com=np.array(inertia.inertia),
                )
            )
        self._gravity = np.array(model.gravity.linear)
        frame = model.frames[arm.ee_frame_id]
        self._ee_joint = int(frame.parentJoint)
        self._ee_R = np.array(frame.placement.rotation)
        self._ee_p = np.array(frame.placement.translation)

        q = ca.SX.sym("q", self.nv)
        v = ca.SX.sym("v", self.nv)
        a = ca.SX.sym("a", self.nv)
        f = ca.SX.sym("f", 2)
        a_base = ca.SX.sym("a_base", 2)
        p = self.ee_position_expr(q)
        J = ca.jacobian(p, q)
        tau = self.inverse_dynamics_expr(q, v, a, f, a_base)
        M = ca.jacobian(self.rnea_expr(q, ca.SX.zeros(self.nv), a, ca.SX.zeros(3), use_gravity=False), a)
        h = self.inverse_dynamics_expr(q, v, ca.SX.zeros(self.nv), ca.SX.zeros(2), a_base)
        tau_in = ca.SX.sym("tau", self.nv)
        a_fd = ca.solve(M, tau_in - h - J.T @ f)
        self.ee_position = ca.Function("ee_position", [q], [p])
        self.ee_jacobian = ca.Function("ee_jacobian", [q], [J])
        self.ee_acceleration = ca.Function("ee_acceleration", [q, v, a], [J @ a + ca.jacobian(J @ v, q) @ v])
        self.inverse_dynamics = ca.Function("inverse_dynamics", [q, v, a, f, a_base], [tau])
        self.mass_matrix = ca.Function("mass_matrix", [q], [M])
        self.bias = ca.Function("bias", [q, v, a_base], [h])
        self.forward_dynamics = ca.Function("forward_dynamics", [q, v, tau_in, f, a_base], [a_fd])

    # -- expressions --------------------------------------------------------
    def _placements(self, q):
        """World (mount-frame) rotation and position of each joint frame."""
        R_world, p_world = [np.eye(3)], [np.zeros(3)]
        for i, body in enumerate(self._bodies):
            R_rel = body.placement_R @ _rotation(body.axis, q[i])
            R_parent, p_parent = R_world[body.parent], p_world[body.parent]
            R_world.append(R_parent @ R_rel)
            p_world.append(p_parent + R_parent @ body.placement_p)
        return R_world, p_world

    def ee_position_expr(self, q) -> ca.SX:
        """(forward, up) [m] of ``srl_ee`` in the mount frame."""
        R_world, p_world = self._placements(q)
        p = p_world[self._ee_joint] + R_world[self._ee_joint] @ self._ee_p
        return ca.vertcat(p[0], p[2])

    def rnea_expr(self, q, v, a, a_base_3d, use_gravity: bool = True) -> ca.SX:
        """Joint torques [N·m] of the free arm; base linear acceleration ``a_base_3d`` (3,) [m/s²].

        Classical Newton-Euler in body coordinates, base acceleration
        ``a_0 = a_base - gravity`` (zero angular velocity and acceleration at the mount).
        """
        n = len(self._bodies)
        a0 = a_base_3d - (ca.DM(self._gravity) if use_gravity else 0)
        omega, alpha, acc = [ca.SX.zeros(3)], [ca.SX.zeros(3)], [a0]
        R_rel_all = []
        for i, body in enumerate(self._bodies):
            R_rel = body.placement_R @ _rotation(body.axis, q[i])
            R_rel_all.append(R_rel)
            Rt = R_rel.T
            u = ca.DM(body.axis)
            w_p, al_p, a_p = omega[body.parent], alpha[body.parent], acc[body.parent]
            pp = ca.DM(body.placement_p)
            w_in = Rt @ w_p
            omega.append(w_in + u * v[i])
            alpha.append(Rt @ al_p + u * a[i] + ca.cross(w_in, u * v[i]))
            acc.append(Rt @ (a_p + ca.cross(al_p, pp) + ca.cross(w_p, ca.cross(w_p, pp))))
        force = [ca.SX.zeros(3) for _ in range(n + 1)]
        moment = [ca.SX.zeros(3) for _ in range(n + 1)]
        for i in range(n):
            body = self._bodies[i]
            c = ca.DM(body.lever)
            I_c = ca.DM(body.inertia_com)
            w, al, ac = omega[i + 1], alpha[i + 1], acc[i + 1]
            a_com = ac + ca.cross(al, c) + ca.cross(w, ca.cross(w, c))
            F = body.mass * a_com
            force[i + 1] = F
            moment[i + 1] = I_c @ al + ca.cross(w, I_c @ w) + ca.cross(c, F)
        tau = [None] * n
        for i in reversed(range(n)):
            body = self._bodies[i]
            tau[i] = ca.dot(ca.DM(body.axis), moment[i + 1])
            if body.parent > 0:
                R_rel = R_rel_all[i]
                pp = ca.DM(body.placement_p)
                f_parent = R_rel @ force[i + 1]
                force[body.parent] = force[body.parent] + f_parent
                moment[body.parent] = moment[body.parent] + R_rel @ moment[i + 1] + ca.cross(pp, f_parent)
        return ca.vertcat(*tau)

    def inverse_dynamics_expr(self, q, v, a, f, a_base) -> ca.SX:
        """``tau = rnea(q, v, a; a_base) + J(q)^T f`` [N·m]; ``f``, ``a_base`` planar (forward, up)."""
        a_base_3d = ca.vertcat(a_base[0], 0, a_base[1])
        J = ca.jacobian(self.ee_position_expr(q), q)
        return self.rnea_expr(q, v, a, a_base_3d) + J.T @ f
