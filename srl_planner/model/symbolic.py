"""Symbolic (CasADi) arm kinematics and dynamics built from the Pinocchio model's own data.

The PyPI ``pin`` wheel ships no ``pinocchio.casadi`` (the CasADi scalar bindings
are only in conda/source builds), so the symbolic Newton-Euler is written here:
a recursive pass over ``arm.model``'s kinematic tree (joint placements, joint
axes, body inertias, gravity). No second copy of the geometry: a design change
in the URDF reaches the planner unchanged. The numeric twin is Pinocchio's own
RNEA (:func:`srl_planner.model.dynamics.rnea_with_base_acceleration`), which
the planner's verification compares against. Only revolute joints (Pinocchio
``JointModelR*`` and ``JointModelRevoluteUnaligned``) are supported; any other
joint raises :class:`~srl_planner.core.errors.InputError`.

Design as data: the numeric values of the tree (joint offsets, masses, centres
of mass, inertias, the end-effector offset, gravity) form the *design vector*
``theta`` (:meth:`SymbolicArm.design_vector`, layout :attr:`SymbolicArm.design_names`).
Every ``*_expr`` method takes an optional symbolic ``theta``; with it, one
built function serves every design of the same *structure* (joint types, axes,
placement rotations, tree, and which design values are exactly zero — those
stay constants so the expressions keep their sparsity:
:meth:`SymbolicArm.structure_signature`).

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

import functools
import hashlib
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..core.errors import InputError
from .arm import Arm

__all__ = ["SymbolicArm"]

_AXES = {"RX": (1.0, 0.0, 0.0), "RY": (0.0, 1.0, 0.0), "RZ": (0.0, 0.0, 1.0)}
_SYM = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))  # the six entries of a symmetric 3x3 inertia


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
    K = ca.skew(ca.DM(axis))
    return ca.SX.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


@dataclass(frozen=True)
class _Body:
    """Structure of one body (never a design value: those live in the design vector)."""

    parent: int
    placement_R: np.ndarray
    axis: np.ndarray


@dataclass(frozen=True)
class _BodyValues:
    placement_p: object  # (3,) joint offset in the parent [m]
    mass: object  # [kg]
    lever: object  # (3,) centre of mass in the body [m]
    inertia: object  # (3, 3) about the centre of mass [kg·m²]


class SymbolicArm:
    """CasADi functions of the arm's kinematics and dynamics (SX, exact derivatives).

    Attributes (CasADi ``Function`` objects of this arm's own design, numeric in and out):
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
        values = []
        for i in range(1, model.njoints):
            M = model.jointPlacements[i]
            inertia = model.inertias[i]
            self._bodies.append(_Body(int(model.parents[i]), np.array(M.rotation), _joint_axis(model.joints[i])))
            I_c = np.array(inertia.inertia)
            values.append(np.concatenate([M.translation, [inertia.mass], inertia.lever, [I_c[r, c] for r, c in _SYM]]))
        frame = model.frames[arm.ee_frame_id]
        self._ee_joint = int(frame.parentJoint)
        self._ee_R = np.array(frame.placement.rotation)
        full = np.concatenate([*values, frame.placement.translation, model.gravity.linear]).astype(float)
        self._full = full
        self._free = np.flatnonzero(full != 0.0)  # structural zeros stay constants
        self._theta = full[self._free]
        self._theta.setflags(write=False)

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

    # -- design vector -------------------------------------------------------
    @property
    def design_size(self) -> int:
        """Length of the design vector."""
        return int(self._theta.size)

    def design_vector(self) -> np.ndarray:
        """The arm's design values (read-only), in the order of :attr:`design_names`."""
        return self._theta

    @property
    def design_names(self) -> tuple[str, ...]:
        """Name and unit of each entry of the design vector."""
        return tuple(self._all_names()[i] for i in self._free)

    def _all_names(self) -> tuple[str, ...]:
        names = []
        for i in range(len(self._bodies)):
            b = f"body{i + 1}"
            names += [f"{b}.offset_{c}_m" for c in "xyz"] + [f"{b}.mass_kg"]
            names += [f"{b}.com_{c}_m" for c in "xyz"] + [f"{b}.inertia_{r}{c}_kgm2" for r, c in _SYM]
        return (*names, *(f"ee.offset_{c}_m" for c in "xyz"), *(f"gravity_{c}_m_s2" for c in "xyz"))

    def structure_signature(self) -> str:
        """Hash of what the design vector does not carry: tree, joint axes, placement rotations."""
        h = hashlib.sha256()
        for body in self._bodies:
            h.update(np.array([body.parent], dtype=np.int64).tobytes())
            h.update(np.round(body.placement_R, 12).tobytes() + np.round(body.axis, 12).tobytes())
        h.update(np.array([self._ee_joint], dtype=np.int64).tobytes() + np.round(self._ee_R, 12).tobytes())
        h.update(self._free.astype(np.int64).tobytes())
        return h.hexdigest()

    def _values(self, theta):
        """Per-body values, the end-effector offset and gravity: numeric or slices of a symbolic ``theta``."""
        if theta is None:
            theta = ca.DM(self._full)
        else:
            parts, free = [], set(self._free.tolist())
            index = {j: i for i, j in enumerate(self._free.tolist())}
            for j in range(self._full.size):
                parts.append(theta[index[j]] if j in free else ca.DM(0.0))
            theta = ca.vertcat(*parts)
        out, k = [], 0
        for _ in self._bodies:
            I6 = theta[k + 7 : k + 13]
            inertia = ca.vertcat(
                ca.horzcat(I6[0], I6[3], I6[4]), ca.horzcat(I6[3], I6[1], I6[5]), ca.horzcat(I6[4], I6[5], I6[2])
            )
            out.append(_BodyValues(theta[k : k + 3], theta[k + 3], theta[k + 4 : k + 7], inertia))
            k += 13
        return out, theta[k : k + 3], theta[k + 3 : k + 6]

    # -- expressions --------------------------------------------------------
    def joint_positions_expr(self, q, theta=None) -> list:
        """(forward, up) [m] of every joint origin after the first, then ``srl_ee``, in the mount frame."""
        values, ee_p, _ = self._values(theta)
        R_world, p_world = self._placements(q, values)
        ee = p_world[self._ee_joint] + R_world[self._ee_joint] @ ee_p
        return [ca.vertcat(p[0], p[2]) for p in p_world[2:]] + [ca.vertcat(ee[0], ee[2])]

    def _placements(self, q, values):
        """World (mount-frame) rotation and position of each joint frame."""
        R_world, p_world = [np.eye(3)], [ca.DM.zeros(3)]
        for i, body in enumerate(self._bodies):
            R_rel = body.placement_R @ _rotation(body.axis, q[i])
            R_parent, p_parent = R_world[body.parent], p_world[body.parent]
            R_world.append(R_parent @ R_rel)
            p_world.append(p_parent + R_parent @ values[i].placement_p)
        return R_world, p_world

    @functools.cached_property
    def link_forward(self) -> ca.Function:
        """``link_forward(q, theta)``: the forward coordinate [m] of each point of :meth:`joint_positions_expr`.

        ``q`` (2, M) [rad], one configuration per column; returns (points, M) in the mount frame.
        """
        q, theta = ca.SX.sym("q", self.nv), ca.SX.sym("theta", self.design_size)
        forward = ca.vertcat(*(p[0] for p in self.joint_positions_expr(q, theta)))
        return ca.Function("link_forward", [q, theta], [forward])

    def ee_position_expr(self, q, theta=None) -> ca.SX:
        """(forward, up) [m] of ``srl_ee`` in the mount frame."""
        return self.joint_positions_expr(q, theta)[-1]

    def rnea_expr(self, q, v, a, a_base_3d, use_gravity: bool = True, theta=None) -> ca.SX:
        """Joint torques [N·m] of the free arm; base linear acceleration ``a_base_3d`` (3,) [m/s²].

        Classical Newton-Euler in body coordinates, base acceleration
        ``a_0 = a_base - gravity`` (zero angular velocity and acceleration at the mount).
        """
        values, _, gravity = self._values(theta)
        n = len(self._bodies)
        a0 = a_base_3d - gravity if use_gravity else a_base_3d
        omega, alpha, acc = [ca.SX.zeros(3)], [ca.SX.zeros(3)], [a0]
        R_rel_all = []
        for i, body in enumerate(self._bodies):
            R_rel = body.placement_R @ _rotation(body.axis, q[i])
            R_rel_all.append(R_rel)
            Rt = R_rel.T
            u = ca.DM(body.axis)
            w_p, al_p, a_p = omega[body.parent], alpha[body.parent], acc[body.parent]
            pp = values[i].placement_p
            w_in = Rt @ w_p
            omega.append(w_in + u * v[i])
            alpha.append(Rt @ al_p + u * a[i] + ca.cross(w_in, u * v[i]))
            acc.append(Rt @ (a_p + ca.cross(al_p, pp) + ca.cross(w_p, ca.cross(w_p, pp))))
        force = [ca.SX.zeros(3) for _ in range(n + 1)]
        moment = [ca.SX.zeros(3) for _ in range(n + 1)]
        for i in range(n):
            c, I_c, mass = values[i].lever, values[i].inertia, values[i].mass
            w, al, ac = omega[i + 1], alpha[i + 1], acc[i + 1]
            a_com = ac + ca.cross(al, c) + ca.cross(w, ca.cross(w, c))
            F = mass * a_com
            force[i + 1] = F
            moment[i + 1] = I_c @ al + ca.cross(w, I_c @ w) + ca.cross(c, F)
        tau = [None] * n
        for i in reversed(range(n)):
            body = self._bodies[i]
            tau[i] = ca.dot(ca.DM(body.axis), moment[i + 1])
            if body.parent > 0:
                R_rel = R_rel_all[i]
                pp = values[i].placement_p
                f_parent = R_rel @ force[i + 1]
                force[body.parent] = force[body.parent] + f_parent
                moment[body.parent] = moment[body.parent] + R_rel @ moment[i + 1] + ca.cross(pp, f_parent)
        return ca.vertcat(*tau)

    def inverse_dynamics_expr(self, q, v, a, f, a_base, theta=None) -> ca.SX:
        """``tau = rnea(q, v, a; a_base) + J(q)^T f`` [N·m]; ``f``, ``a_base`` planar (forward, up)."""
        a_base_3d = ca.vertcat(a_base[0], 0, a_base[1])
        J = ca.jacobian(self.ee_position_expr(q, theta), q)
        return self.rnea_expr(q, v, a, a_base_3d, theta=theta) + J.T @ f
