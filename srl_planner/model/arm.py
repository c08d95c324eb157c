"""The 2-DOF planar arm as a Pinocchio model, with the statics a script needs.

Arm-plane coordinates are (forward, up) [m] from the shoulder axis, in the mount
frame ``srl_mount`` (x forward, z up when the wearer stands upright). Joint
angles [rad]: q1 shoulder from the horizontal forward axis, positive upward;
q2 elbow relative to link 1, positive upward. ``force_on_env`` is the force
[N] the end-effector exerts on the environment, as (forward, up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..core.errors import InputError, JointRangeError, ReachError, as_finite_vector
from ..core.params import SrlParams
from ..core.resources import robots_dir
from .dynamics import ArmDynamics
from .statics import PlanarChain, max_force_batch
from .urdf import build_urdf

__all__ = ["Arm", "IKSolution", "PlanarChain", "JOINT_NAMES", "RANGE_TOLERANCE_RAD"]

JOINT_NAMES = ("shoulder", "elbow")
RANGE_TOLERANCE_RAD = 1e-9  # [rad] slack on range checks for round-off
DEFAULT_URDF_FILE = "srl_2dof.urdf"


@dataclass(frozen=True)
class IKSolution:
    """One inverse-kinematics branch.

    Attributes:
        q: joint angles (q1, q2) [rad].
        branch: ``"elbow_down"`` (q2 >= 0) or ``"elbow_up"`` (q2 < 0).
        within_range: whether ``q`` lies inside both joint ranges.
    """

    q: np.ndarray
    branch: str
    within_range: bool


def _vector(value, name: str, size: int = 2) -> np.ndarray:
    return as_finite_vector(value, name, size)


class Arm:
    """Pinocchio model of the user-mounted 2-DOF arm.

    Build with :meth:`default` (the packaged parameters and URDF) or
    :meth:`from_params` (a modified design; the URDF is generated).
    """

    def __init__(self, params: SrlParams, urdf_xml: str):
        self.params = params
        self.urdf_xml = urdf_xml
        self.model = pin.buildModelFromXML(urdf_xml)
        self.data = self.model.createData()
        self.mount_frame_id = self.model.getFrameId("srl_mount")
        self.ee_frame_id = self.model.getFrameId("srl_ee")
        lim = params.limits
        self.torque_limit = np.array(lim.torque_Nm)  # [N·m]
        self.lower = np.array(lim.lower_rad)  # [rad]
        self.upper = np.array(lim.upper_rad)  # [rad]
        self.velocity_limit = np.array(lim.velocity_rad_s)  # [rad/s]
        for a in (self.torque_limit, self.lower, self.upper, self.velocity_limit):
            a.setflags(write=False)
        self.chain = self._planar_chain()
        self.dynamics = ArmDynamics(self.model)

    @classmethod
    def default(cls) -> Arm:
        """The arm of the paper: ``robots/srl_2dof.toml`` and ``robots/srl_2dof.urdf``."""
        folder = robots_dir()
        params = SrlParams.default()
        return cls(params, (folder / DEFAULT_URDF_FILE).read_text())

    @classmethod
    def from_params(cls, params: SrlParams) -> Arm:
        """An arm for any parameter set (URDF generated from ``params``)."""
        return cls(params, build_urdf(params))

    def __repr__(self) -> str:
        c = self.chain
        return f"Arm(l1={c.l1:g} m, l2={c.l2:g} m, m1={c.m1:g} kg, m2={c.m2:g} kg)"

    # -- model facts -------------------------------------------------------
    def _planar_chain(self) -> PlanarChain:
        m = self.model
        j_sh, j_el = m.getJointId("shoulder"), m.getJointId("elbow")
        ee = m.frames[self.ee_frame_id]
        elbow_in_link1 = m.jointPlacements[j_el].translation
        ee_in_link2 = ee.placement.translation
        for vec, what in ((elbow_in_link1, "elbow joint"), (ee_in_link2, "srl_ee frame")):
            if abs(vec[1]) > 1e-12 or abs(vec[2]) > 1e-12:
                raise InputError(f"the URDF {what} is not on its link's x axis: {vec.tolist()}")
        return PlanarChain(
            l1=float(elbow_in_link1[0]),
            l2=float(ee_in_link2[0]),
            m1=float(m.inertias[j_sh].mass),
            m2=float(m.inertias[j_el].mass),
            c1=float(m.inertias[j_sh].lever[0]),
            c2=float(m.inertias[j_el].lever[0]),
            g=float(-m.gravity.linear[2]),
            m0=float(m.inertias[0].mass),
            c0=float(m.inertias[0].lever[0]),
        )

    @property
    def mass_kg(self) -> float:
        """Total arm mass [kg], including the part fixed at the mount."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    @property
    def reach_m(self) -> tuple[float, float]:
        """(inner, outer) radius [m] of the workspace annulus around the shoulder axis."""
        c = self.chain
        return (abs(c.l1 - c.l2), c.l1 + c.l2)

    # -- checks ------------------------------------------------------------
    def check_configuration(self, q) -> np.ndarray:
        """``q`` as an array after checking shape, finiteness and joint ranges.

        Raises:
            InputError: wrong shape or not finite.
            JointRangeError: an angle outside its range (value and range in degrees).
        """
        q = _vector(q, "q [rad]")
        for i, name in enumerate(JOINT_NAMES):
            if not (self.lower[i] - RANGE_TOLERANCE_RAD <= q[i] <= self.upper[i] + RANGE_TOLERANCE_RAD):
                raise JointRangeError(
                    f"{name} angle q{i + 1} = {math.degrees(q[i]):.2f} deg is outside the allowed range"
                    f" [{math.degrees(self.lower[i]):g}, {math.degrees(self.upper[i]):g}] deg"
                )
        return q

    def in_range(self, q) -> bool:
        """Whether ``q`` [rad] is inside both joint ranges."""
        q = np.asarray(q, dtype=float)
        if q.shape == (2,):  # one configuration, the common case (each IK branch): in floats
            (q0, q1), (lo0, lo1), (hi0, hi1) = q.tolist(), self.lower.tolist(), self.upper.tolist()
            tol = RANGE_TOLERANCE_RAD
            return lo0 - tol <= q0 <= hi0 + tol and lo1 - tol <= q1 <= hi1 + tol
        return bool(np.all(q >= self.lower - RANGE_TOLERANCE_RAD) and np.all(q <= self.upper + RANGE_TOLERANCE_RAD))

    # -- kinematics --------------------------------------------------------
    def _frame(self, q: np.ndarray) -> pin.SE3:
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.ee_frame_id]

    def forward_kinematics(self, q) -> np.ndarray:
        """End-effector (forward, up) [m] from the shoulder axis for ``q`` [rad]."""
        q = self.check_configuration(q)
        p = self._frame(q).translation
        return np.array([p[0], p[2]])

    def jacobian(self, q) -> np.ndarray:
        """2x2 planar Jacobian [m/rad]: d(forward, up)/d(q1, q2) of ``srl_ee``."""
        q = self.check_configuration(q)
        J6 = pin.computeFrameJacobian(self.model, self.data, q, self.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
        return J6[[0, 2], :].copy()

    def inverse_kinematics(self, point) -> tuple[IKSolution, IKSolution]:
        """Both elbow branches reaching ``point`` = (forward, up) [m] from the shoulder axis.

        Returns ``(elbow_down, elbow_up)``; each says whether it is within range.
        At the workspace boundary the two coincide.

        Raises:
            ReachError: the point is outside the annulus [|l1 - l2|, l1 + l2].
        """
        x, y = _vector(point, "point (forward, up) [m]")
        c = self.chain
        r = math.hypot(x, y)
        inner, outer = self.reach_m
        tol = 1e-12
        if r > outer + tol or r < inner - tol:
            raise ReachError(
                f"point ({x:.4f}, {y:.4f}) m is {r:.4f} m from the shoulder axis; reachable distances are"
                f" [{inner:.4f}, {outer:.4f}] m"
            )
        cos_q2 = (r * r - c.l1**2 - c.l2**2) / (2 * c.l1 * c.l2)
        cos_q2 = min(1.0, max(-1.0, cos_q2))
        solutions = []
        for sign, branch in ((1.0, "elbow_down"), (-1.0, "elbow_up")):
            q2 = sign * math.acos(cos_q2)
            q1 = math.atan2(y, x) - math.atan2(c.l2 * math.sin(q2), c.l1 + c.l2 * math.cos(q2))
            q1 = math.remainder(q1, 2 * math.pi)
            q = np.array([q1, q2])
            solutions.append(IKSolution(q=q, branch=branch, within_range=self.in_range(q)))
        return tuple(solutions)  # type: ignore[return-value]

    # -- statics and dynamics ---------------------------------------------
    def gravity_torques(self, q) -> np.ndarray:
        """Joint torques [N·m] that hold the arm still against gravity at ``q``."""
        q = self.check_configuration(q)
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def static_torques(self, q, force_on_env) -> np.ndarray:
        """Joint torques [N·m] to hold ``q`` while pushing ``force_on_env`` (forward, up) [N].

        ``tau = g(q) + J(q)^T force_on_env``.
        """
        f = _vector(force_on_env, "force_on_env (forward, up) [N]")
        return self.gravity_torques(q) + self.jacobian(q).T @ f

    def inverse_dynamics(self, q, v, a, force_on_env=(0.0, 0.0), mount_acceleration=(0.0, 0.0)) -> np.ndarray:
        """Joint torques [N·m] by Pinocchio RNEA with the contact force and a translating mount.

        Args:
            q: angles [rad].
            v: velocities [rad/s].
            a: accelerations [rad/s²].
            force_on_env: force the end-effector exerts on the environment (forward, up) [N].
            mount_acceleration: the mount's linear acceleration (forward, up) [m/s²].

        The formula lives in :class:`~srl_planner.model.dynamics.ArmDynamics`.
        """
        q = self.check_configuration(q)
        v, a = _vector(v, "v [rad/s]"), _vector(a, "a [rad/s²]")
        f = _vector(force_on_env, "force_on_env (forward, up) [N]")
        a0 = _vector(mount_acceleration, "mount_acceleration (forward, up) [m/s²]")
        return self.dynamics.inverse_dynamics(q, v, a, f, a0)

    def max_force(self, q, direction) -> float:
        """Largest force [N] the end-effector can push along ``direction`` (forward, up) at ``q``.

        The largest ``lambda >= 0`` with ``|g(q) + J(q)^T d lambda| <= tau_max`` per joint,
        ``d`` the unit direction. ``nan`` when gravity alone already breaks a torque limit
        and no non-negative force brings it back (the posture cannot be held).
        """
        q = self.check_configuration(q)
        d = _vector(direction, "direction (forward, up)")
        if np.linalg.norm(d) == 0.0:
            raise InputError("direction must be non-zero")
        return float(max_force_batch(self, q[None, :], d)[0])
