"""The load the wearer carries: the wrench at the mount and the extra joint torques of the body.

Two steps, each a small linear map once the wearer stands still:

1. **Mount wrench** (:func:`mount_wrench`). Recursive Newton-Euler on the arm with
   its base at ``srl_mount``: the spatial force the mount transmits to the shoulder
   joint, plus the weight and inertial reaction of the part fixed at the mount
   (1.1 kg). A translating mount with acceleration ``a0`` is the same as gravity
   ``g - a0`` on a fixed base (the mount does not rotate: the pelvis only
   translates in this model). The result is the wrench the arm applies **to the
   wearer**, force [N] and moment [N·m] about the shoulder-axis point, in world
   axes (the mount frame is aligned with the world when standing).

2. **Added joint torques** (:func:`wearer_joint_torques`). The human model
   (free-flyer base at the pelvis) standing on both feet. Its inverse dynamics
   with the mount wrench as an external force on the pelvis body gives the
   generalised forces ``tau0`` (6 base rows + 36 joints). The feet are fixed to
   the ground and each carries a 6-D contact wrench ``lambda_k`` at its foot frame,
   so ``tau = tau0 - Jc^T lambda``. Double support is statically indeterminate (12
   unknowns, 6 base equations), so the support wrenches are chosen as the wearer
   would: the ones that **minimise the effort-normalised joint torques**
   ``sum_j (tau_j / effortLimit_j)^2`` subject to a free base (the 6 base rows of
   ``tau`` vanish). This is a linear least-squares problem with equality
   constraints, so ``tau = P tau0`` with a constant projection ``P``; the added
   torques (with the arm minus without it) are ``P`` applied to the mount wrench's
   own contribution. Foot contacts are bilateral (no unilateral or friction check
   on the feet) and the legs do not bend when the pelvis sways: the whole body
   translates with ``mount_offset`` (valid for the centimetre sways of the task
   library).

Because the mount is on the pelvis, which is the root of the human tree, the load
path runs pelvis -> legs -> feet: the lumbar joints above the pelvis carry no added
torque in this rigid-pelvis model (reported, and zero to round-off).

Math names inside functions: ``tau`` generalised forces, ``J`` Jacobians, ``P``
projection, ``S`` the map from mount wrench to added joint torques.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..core.errors import InputError, as_finite_vector
from ..model.arm import Arm
from ..model.dynamics import MountWrench
from ..model.wearer import PELVIS_FRAME, Wearer

__all__ = [
    "MountWrench",
    "WearerLoad",
    "SupportModel",
    "REPORTED_JOINTS",
    "FOOT_FRAMES",
    "mount_wrench",
    "wearer_joint_torques",
    "wearer_load",
    "trajectory_wearer_load",
]

FOOT_FRAMES = ("left_foot", "right_foot")
# Joints reported (hips, knees, ankles, lumbar spine), names of example-robot-data's human.
# Z is flexion/extension (the human's lateral axis), X abduction/adduction or
# lateral bending, Y internal/external rotation.
REPORTED_JOINTS = (
    "right_hip_Z",
    "right_hip_X",
    "right_hip_Y",
    "left_hip_Z",
    "left_hip_X",
    "left_hip_Y",
    "right_knee_Z",
    "left_knee_Z",
    "right_ankle_Z",
    "right_ankle_X",
    "left_ankle_Z",
    "left_ankle_X",
    "middle_lumbar_Z",
    "middle_lumbar_X",
)


def mount_wrench(arm: Arm, q, v=(0.0, 0.0), a=(0.0, 0.0), force_on_env=(0.0, 0.0), mount_acceleration=(0.0, 0.0)):
    """Wrench the arm applies to the wearer at the mount.

    Args:
        arm: the arm model (its fixed part, ``model.inertias[0]``, is the mount mass).
        q: joint angles [rad].
        v: joint velocities [rad/s].
        a: joint accelerations [rad/s²].
        force_on_env: force the end-effector exerts on the environment, (forward, up) [N].
        mount_acceleration: acceleration of the mount, (forward, up) [m/s²].

    Returns:
        :class:`MountWrench`, force [N] and moment about the shoulder axis [N·m], world axes.

    """
    q = arm.check_configuration(q)
    v = as_finite_vector(v, "v [rad/s]", 2)
    a = as_finite_vector(a, "a [rad/s²]", 2)
    f = as_finite_vector(force_on_env, "force_on_env (forward, up) [N]", 2)
    a0 = as_finite_vector(mount_acceleration, "mount_acceleration (forward, up) [m/s²]", 2)
    return arm.dynamics.mount_wrench(q, v, a, f, a0)


class SupportModel:
    """The wearer standing on both feet: the map from a mount wrench to added joint torques.

    Attributes:
        wearer: the :class:`Wearer`.
        joint_names: the human model's actuated joints (36), in velocity order.
        effort_limit_Nm: their effort limits [N·m] (``human_model.effortLimit``).
        P: (nv, nv) projection from ``tau0`` (human inverse dynamics) to joint torques with
            the effort-optimal foot support (base rows zero).
        S: (36, 6) map from the mount wrench ``[force_N, moment_Nm]`` (world axes, about the
            shoulder axis) to the added joint torques [N·m].

    """

    def __init__(self, wearer: Wearer):
        self.wearer = wearer
        human = wearer.human_model
        self.model = human
        self.data = human.createData()
        self.q = np.array(wearer.q_standing[: human.nq])
        names, index = [], []
        for j in range(2, human.njoints):
            names.append(human.names[j])
            index.append(human.joints[j].idx_v)
        self.joint_names = tuple(names)
        self._index = np.array(index)
        self.effort_limit_Nm = np.array(human.effortLimit[self._index])
        self.effort_limit_Nm.setflags(write=False)
        self.pelvis_joint = human.frames[human.getFrameId(PELVIS_FRAME)].parentJoint
        self.P = self._projection()
        self.P.setflags(write=False)
        self.S = self._mount_map()
        self.S.setflags(write=False)

    def _foot_jacobians(self) -> np.ndarray:
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, self.q)
        pin.updateFramePlacements(model, data)
        blocks = [pin.getFrameJacobian(model, data, model.getFrameId(n), pin.LOCAL) for n in FOOT_FRAMES]
        return np.vstack(blocks)  # (12, nv)

    def _projection(self) -> np.ndarray:
        Jc = self._foot_jacobians()
        nv = self.model.nv
        W = np.zeros(nv)
        W[self._index] = 1.0 / self.effort_limit_Nm
        # minimise ||W (tau0 - Jc^T lam)||^2  s.t.  (tau0 - Jc^T lam)[:6] = 0
        A = W[:, None] * Jc.T  # (nv, 12)
        B = Jc.T[:6]  # (6, 12)
        K = np.block([[A.T @ A, B.T], [B, np.zeros((6, 6))]])
        rhs = np.vstack([A.T @ np.diag(W), np.eye(nv)[:6]])  # lam, mu linear in tau0
        if np.linalg.matrix_rank(K) < K.shape[0]:
            raise InputError("the foot support problem is singular for this standing configuration")
        sol = np.linalg.solve(K, rhs)
        L = sol[:12]  # lam = L tau0
        self._support_map = L
        return np.eye(nv) - Jc.T @ L

    def _rnea(self, fext_pelvis: pin.Force | None) -> np.ndarray:
        model, data = self.model, self.data
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        if fext_pelvis is not None:
            fext[self.pelvis_joint] = fext_pelvis
        zero = np.zeros(model.nv)
        return pin.rnea(model, data, self.q, zero, zero, fext).copy()

    def _mount_map(self) -> np.ndarray:
        transform_mount_to_world = self.wearer.transform_mount_to_world()
        pin.forwardKinematics(self.model, self.data, self.q)
        oMpelvis = pin.SE3(self.data.oMi[self.pelvis_joint])
        at_mount = pin.SE3(np.eye(3), transform_mount_to_world.translation)
        base = self._rnea(None)
        columns = []
        for k in range(6):
            e = np.zeros(6)
            e[k] = 1.0
            in_pelvis = oMpelvis.actInv(at_mount.act(pin.Force(e[:3], e[3:])))
            columns.append(self.P @ (self._rnea(in_pelvis) - base))
        return np.array(columns).T[self._index]

    def joint_torques(self, tau0: np.ndarray) -> np.ndarray:
        """Actuated joint torques [N·m] (36,) from human generalised forces ``tau0`` (nv,)."""
        return (self.P @ np.asarray(tau0, dtype=float))[self._index]

    def foot_wrenches(self, tau0: np.ndarray) -> np.ndarray:
        """(2, 6) support wrenches (left, right) in the foot frames [N, N·m] for ``tau0``."""
        return (self._support_map @ np.asarray(tau0, dtype=float)).reshape(2, 6)

    def added_torques(self, wrench: MountWrench) -> np.ndarray:
        """Return the added joint torques [N·m] (36,) for the arm's wrench on the wearer."""
        return self.S @ wrench.vector

    def index_of(self, names) -> np.ndarray:
        """Positions of joint ``names`` in :attr:`joint_names`."""
        lookup = {n: i for i, n in enumerate(self.joint_names)}
        try:
            return np.array([lookup[n] for n in names])
        except KeyError as exc:
            raise InputError(f"unknown human joint {exc.args[0]!r}; known: {', '.join(self.joint_names)}") from None


def wearer_joint_torques(wearer: Wearer, wrench: MountWrench, *, support: SupportModel | None = None) -> np.ndarray:
    """Extra joint torques [N·m] the wearer's body supplies to carry ``wrench``.

    All 36 human joints in :attr:`SupportModel.joint_names` order; with the arm minus
    without it, feet on the ground with effort-optimal support (module docstring).
    """
    support = support or SupportModel(wearer)
    return support.added_torques(wrench)


@dataclass(frozen=True)
class WearerLoad:
    """The wearer's added load over time (one or more instants).

    Attributes:
        t: (N,) time [s].
        joint_names: reported joints (:data:`REPORTED_JOINTS`).
        added_torque_Nm: (N, J) added joint torques [N·m].
        effort_limit_Nm: (J,) the human model's effort limits [N·m].
        mount_force_N: (N, 3) force on the wearer at the mount, world axes [N].
        mount_moment_Nm: (N, 3) moment on the wearer about the shoulder axis, world axes [N·m].

    """

    t: np.ndarray
    joint_names: tuple[str, ...]
    added_torque_Nm: np.ndarray
    effort_limit_Nm: np.ndarray
    mount_force_N: np.ndarray
    mount_moment_Nm: np.ndarray
    _peak_index: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("t", "added_torque_Nm", "effort_limit_Nm", "mount_force_N", "mount_moment_Nm"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        n, j = self.t.shape[0], len(self.joint_names)
        if self.added_torque_Nm.shape != (n, j) or self.mount_force_N.shape != (n, 3):
            raise InputError("WearerLoad arrays do not match the time grid and joint list")
        object.__setattr__(self, "_peak_index", np.argmax(np.abs(self.added_torque_Nm), axis=0))

    @property
    def fraction_of_limit(self) -> np.ndarray:
        """(N, J) |added torque| / effort limit."""
        return np.abs(self.added_torque_Nm) / self.effort_limit_Nm

    @property
    def peak_torque_Nm(self) -> np.ndarray:
        """(J,) signed added torque at the instant of its largest magnitude [N·m]."""
        return self.added_torque_Nm[self._peak_index, np.arange(len(self.joint_names))]

    @property
    def peak_time_s(self) -> np.ndarray:
        """(J,) time of each joint's peak [s]."""
        return self.t[self._peak_index]

    @property
    def peak_fraction(self) -> np.ndarray:
        """(J,) peak |added torque| / effort limit."""
        return np.abs(self.peak_torque_Nm) / self.effort_limit_Nm

    @property
    def effort(self) -> float:
        """Largest over time of the root-mean-square effort fraction over the reported joints."""
        return float(np.max(np.sqrt(np.mean(self.fraction_of_limit**2, axis=1))))

    def to_json(self) -> dict:
        """JSON-ready dict for ``"wearer_load": {...}``: peaks per joint and the mount wrench peak."""
        worst = int(np.argmax(self.peak_fraction))
        k = int(np.argmax(np.linalg.norm(self.mount_force_N, axis=1)))
        return {
            "joints": {
                name: {
                    "added_torque_Nm": float(self.peak_torque_Nm[i]),
                    "effort_limit_Nm": float(self.effort_limit_Nm[i]),
                    "fraction_of_limit": float(self.peak_fraction[i]),
                    "time_s": float(self.peak_time_s[i]),
                }
                for i, name in enumerate(self.joint_names)
            },
            "worst_joint": self.joint_names[worst],
            "worst_fraction_of_limit": float(self.peak_fraction[worst]),
            "rms_fraction_of_limit": self.effort,
            "mount_wrench_at_peak_force": {
                "force_N": [float(x) for x in self.mount_force_N[k]],
                "moment_Nm": [float(x) for x in self.mount_moment_Nm[k]],
                "time_s": float(self.t[k]),
                "point": "shoulder axis, world axes",
            },
        }


def wearer_load(
    wearer: Wearer,
    q,
    v=(0.0, 0.0),
    a=(0.0, 0.0),
    force_on_env=(0.0, 0.0),
    mount_acceleration=(0.0, 0.0),
    *,
    support: SupportModel | None = None,
) -> WearerLoad:
    """Compute the wearer's added load at one instant (arguments as in :func:`mount_wrench`)."""
    support = support or SupportModel(wearer)
    w = mount_wrench(wearer.arm, q, v, a, force_on_env, mount_acceleration)
    idx = support.index_of(REPORTED_JOINTS)
    return WearerLoad(
        t=np.zeros(1),
        joint_names=REPORTED_JOINTS,
        added_torque_Nm=support.added_torques(w)[idx][None, :],
        effort_limit_Nm=support.effort_limit_Nm[idx],
        mount_force_N=w.force_N[None, :],
        mount_moment_Nm=w.moment_Nm[None, :],
    )


def trajectory_wearer_load(wearer: Wearer, trajectory, *, support: SupportModel | None = None) -> WearerLoad:
    """Compute the wearer's added load at every knot of a :class:`Trajectory`."""
    support = support or SupportModel(wearer)
    dyn = wearer.arm.dynamics
    idx = support.index_of(REPORTED_JOINTS)
    forces, moments, torques = [], [], []
    for k in range(len(trajectory)):
        w = dyn.mount_wrench(
            trajectory.q[k],
            trajectory.v[k],
            trajectory.a[k],
            trajectory.force_on_env[k],
            trajectory.mount_acceleration[k],
        )
        forces.append(w.force_N)
        moments.append(w.moment_Nm)
        torques.append(support.added_torques(w)[idx])
    return WearerLoad(
        t=trajectory.t,
        joint_names=REPORTED_JOINTS,
        added_torque_Nm=np.array(torques),
        effort_limit_Nm=support.effort_limit_Nm[idx],
        mount_force_N=np.array(forces),
        mount_moment_Nm=np.array(moments),
    )
