"""The arm in contact, with its lines, linearised around the plan with Pinocchio's derivatives and discretised exactly.

Math block (symbols are local to this module): arm state ``x = (q, v)`` [rad, rad/s], the
joint torques the lines deliver ``tau`` [N·m], disturbance ``d = (m, mdot, mddot, b, r)``: the
unplanned mount offset, velocity, acceleration (forward, up) [m, m/s, m/s²], a normal-force
bias ``b`` [N] (measured minus modelled contact force) and an acceleration residual ``r``.
Arm in the mount frame, wall fixed in the world, the rigid lines' inertia ``M_l`` and damping
``D_l`` on the joints (:mod:`~srl_planner.mpc.actuator`)::

    (M(q) + M_l) a + n(q, v) = tau - D_l v + tau_m(q, mddot) - J(q)^T f
    tau_m(q, mddot) = -(sum_i m_i J_ci(q))^T mddot          (the mount's pseudo-force)
    f = f* + K (J dq + dm) + D (J dv + d(J v)/dq dq + dmdot) + (b, 0)

with ``f`` the force the end effector exerts on the wall (forward, up), ``K = diag(k_n, k_t)``,
``D = diag(b_n, b_t)`` the contact (:class:`~srl_planner.mpc.options.ContactModel`). Without
the lines (``M_l = D_l = 0``) this is the planner's inverse dynamics (``tau = rnea(q, v, a;
gravity - a_mount) + J^T f``, :func:`srl_planner.model.dynamics.rnea_with_base_acceleration`)
solved for ``a``. Around a reference ``(q*, v*, tau*, f*, mddot*)`` the forward dynamics'
derivatives are ``d a / d(q, v) = -(M + M_l)^-1 d ID / d(q, v)`` at ``a* = FD(q*, v*, tau*)``
(Pinocchio's ``computeRNEADerivatives`` on the model with ``M_l`` as armature, plus ``D_l``),
plus the contact and pseudo-force terms, whose geometric parts (``d(J^T f)/dq`` at constant
``f``, ``d(J v)/dq``, ``d(J_com^T)/dq``) come from central differences of Pinocchio's frame and
centre-of-mass Jacobians.

The clutch lag closes the model (:func:`discretise`): the line torque is ``tau = B F_c`` with
the four clutch forces ``F_c`` [N] as states, ``tau_c F_c' = F_cmd - F_c``, the commands
``F_cmd`` the inputs (lines without lag: ``tau = B F_cmd``). The continuous model is
discretised exactly (matrix exponential; the 40 Hz contact mode makes explicit Euler unusable
at 10 ms), the command held, the disturbance linear over each interval.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg import expm

from ..actuation.line_equations import output_force_row, stretch_matrix
from ..core.errors import InputError
from ..model.arm import Arm
from .actuator import ArmWithLines, LineActuator
from .options import ContactModel

__all__ = ["KnotLinearisation", "LinearisedPlan", "linearise_knot", "discretise", "nonlinear_residual", "state_size"]
__all__ += ["NX", "ND"]

NX = 4  # arm state: q (2), v (2)
ND = 9  # disturbance: mount offset (2), velocity (2), acceleration (2), normal-force bias (1),
# and the linearisation's acceleration residual at the measured state (2)
_FD_STEP_RAD = 1e-6  # [rad] central-difference step of the geometric Jacobian derivatives
_PLANE = [0, 2]  # arm-plane rows (forward, up) of a 3-D world vector


@dataclass(frozen=True)
class KnotLinearisation:
    """Continuous linear model of the arm (with the rigid lines) at one reference point (module docstring).

    Attributes:
        A: (4, 4) d xdot / d x.
        B: (4, 2) d xdot / d tau [1/(kg·m²)] (tau: the joint torques the lines deliver).
        E: (4, 7) d xdot / d d.
        force_x: (2, 4) d f / d x (forward, up) [N/rad, N·s/rad].
        force_d: (2, 7) d f / d d.
        jacobian: (2, 2) end-effector Jacobian [m/rad].
        acceleration: (2,) reference joint acceleration ``FD(q*, v*, tau*)`` [rad/s²].
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    force_x: np.ndarray
    force_d: np.ndarray
    jacobian: np.ndarray
    acceleration: np.ndarray


def _ee_jacobian(arm: Arm, q: np.ndarray) -> np.ndarray:
    J6 = pin.computeFrameJacobian(arm.model, arm.data, q, arm.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    return J6[_PLANE, :]


def _mass_weighted_com_jacobian(arm: Arm, q: np.ndarray) -> np.ndarray:
    """(2, 2) ``sum_i m_i J_ci`` in the arm plane [kg·m/rad]."""
    Jcom = pin.jacobianCenterOfMass(arm.model, arm.data, q)
    return arm.data.mass[0] * Jcom[_PLANE, :]


def _central_difference(function, q: np.ndarray) -> np.ndarray:
    """(m, 2) derivative of ``function(q) -> (m,)`` by central differences."""
    columns = []
    for i in range(q.size):
        step = np.zeros_like(q)
        step[i] = _FD_STEP_RAD
        columns.append((function(q + step) - function(q - step)) / (2.0 * _FD_STEP_RAD))
    return np.column_stack(columns)


def linearise_knot(
    arm: Arm | ArmWithLines,
    contact: ContactModel,
    q: np.ndarray,
    v: np.ndarray,
    tau: np.ndarray,
    force_on_env: np.ndarray,
    mount_acceleration: np.ndarray,
    in_contact: bool = True,
) -> KnotLinearisation:
    """Linearise the arm in contact at one reference point (module docstring).

    With ``in_contact`` false (a reference point the plan has off the wall) the contact
    terms are left out: the free arm, ``f = 0`` whatever the state.

    Args:
        arm: the arm alone (:class:`~srl_planner.model.arm.Arm`) or with its rigid lines
            (:class:`~srl_planner.mpc.actuator.ArmWithLines`: armature and damping).
        contact: the contact law.
        q: reference joint angles [rad].
        v: reference joint velocities [rad/s].
        tau: reference joint torques the lines deliver [N·m].
        force_on_env: reference force on the wall (forward, up) [N].
        mount_acceleration: reference mount acceleration (forward, up) [m/s²].
        in_contact: whether the plan pushes on the wall here.
    """
    q, v, tau, f, acc = (np.asarray(x, dtype=float) for x in (q, v, tau, force_on_env, mount_acceleration))
    model, data = arm.model, arm.data
    damping = _damping(arm)
    J = _ee_jacobian(arm, q)
    Jm = _mass_weighted_com_jacobian(arm, q)
    drive = tau - damping @ v - J.T @ f - Jm.T @ acc  # joint torques besides the arm's own dynamics [N·m]
    a = pin.aba(model, data, q, v, drive).copy()
    pin.computeRNEADerivatives(model, data, q, v, a)
    dID_dq, dID_dv = data.dtau_dq.copy(), data.dtau_dv.copy() + damping
    M = data.M.copy()  # with the lines' armature
    M = np.triu(M) + np.triu(M, 1).T
    Minv = np.linalg.inv(M)
    on = 1.0 if in_contact else 0.0
    K = on * np.diag([contact.normal_stiffness_N_m, contact.tangential_stiffness_N_m])
    D = on * np.diag([contact.normal_damping_Ns_m, contact.tangential_damping_Ns_m])
    dJTf_dq = _central_difference(lambda x: _ee_jacobian(arm, x).T @ f, q)  # at constant f
    dJv_dq = _central_difference(lambda x: _ee_jacobian(arm, x) @ v, q)
    dJmTa_dq = _central_difference(lambda x: _mass_weighted_com_jacobian(arm, x).T @ acc, q)
    # contact force deviation: df = Fx dx + Fd dd
    Fx = np.hstack([K @ J + D @ dJv_dq, D @ J])
    Fd = np.hstack([K, D, np.zeros((2, 2)), np.array([[on], [0.0]]), np.zeros((2, 2))])
    # generalised force deviation besides tau: -d(J^T f) - d(Jm^T acc) - dID
    gq = -dID_dq - dJTf_dq - dJmTa_dq - J.T @ Fx[:, :2]
    gv = -dID_dv - J.T @ Fx[:, 2:]
    gd = -J.T @ Fd
    gd[:, 4:6] -= Jm.T
    gd[:, 7:9] = M  # the acceleration residual enters as M r (so that Minv gd gives r)
    A = np.zeros((4, 4))
    A[0:2, 2:4] = np.eye(2)
    A[2:4, 0:2] = Minv @ gq
    A[2:4, 2:4] = Minv @ gv
    B = np.vstack([np.zeros((2, 2)), Minv])
    E = np.vstack([np.zeros((2, ND)), Minv @ gd])
    return KnotLinearisation(A=A, B=B, E=E, force_x=Fx, force_d=Fd, jacobian=J, acceleration=a)


def _damping(arm: Arm | ArmWithLines) -> np.ndarray:
    """(2, 2) the lines' viscous damping on the joints [N·m·s/rad] (none for the arm alone)."""
    return getattr(arm, "damping", np.zeros((2, 2)))


def state_size(lines: LineActuator) -> int:
    """The MPC's state per knot: the arm's (4), the lines' (8, ``COMPLIANT``), the lags (4)."""
    return NX + lines.line_states + 4


def discretise(
    lin: KnotLinearisation, dt_s: float, lines: LineActuator, tau_ref: np.ndarray, v_ref: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation over ``dt_s`` [s] of the arm behind its lines: ``(Ad, Bu, c, Ed0, Ed1)``.

    State ``s = (dx, [L], F_c)`` (:func:`state_size`; the lines' differential stretches [m] and
    velocities [m/s] ``L`` and the clutch forces ``F_c`` [N] absolute), the arm
    ``dx' = A dx + B (tau - tau*) + E d`` driven by ``tau = lines.B F_c`` (``RIGID``),
    ``tau = r k2 D e2`` (``COMPLIANT``, :mod:`~srl_planner.mpc.actuator`) or ``tau = lines.B F_cmd``
    (``IDEAL``), ``tau_c F_c' = F_cmd - F_c``. Zero-order hold
    on the commands ``F_cmd``, first-order hold on ``d``::

        s+ = Ad s + Bu F_cmd + c + Ed0 d_k + Ed1 (d_{k+1} - d_k)

    ``c`` the reference's constant part (``-B tau*`` and the lines' ``-D x3'*``), the
    disturbance running linearly from ``d_k`` to ``d_{k+1}`` over the interval (a mount offset
    that grows with its velocity is then exact, where a held midpoint value is not: the 40 Hz
    contact mode sees the ramp). From one ``expm`` of the block matrix of ``[s, F_cmd, 1, d_k,
    (d_{k+1} - d_k)/dt]``. ``IDEAL``: ``F_c+ = F_cmd`` (the force now applied).
    """
    return _split(expm(_hold_block(lin, dt_s, lines, tau_ref, v_ref)), lines)


def _hold_block(
    lin: KnotLinearisation, dt_s: float, lines: LineActuator, tau_ref: np.ndarray, v_ref: np.ndarray
) -> np.ndarray:
    """The block matrix of :func:`discretise`, times ``dt_s``."""
    n, m = NX, state_size(lines)
    lag = slice(m - 4, m)
    cmd, one, dis = m, m + 4, m + 5  # column starts of F_cmd, the constant 1, d
    size = dis + 2 * ND
    block = np.zeros((size, size))
    block[:n, :n] = lin.A
    block[:n, one] = -lin.B @ np.asarray(tau_ref, dtype=float)
    block[:n, dis : dis + ND] = lin.E
    block[dis : dis + ND, dis + ND :] = np.eye(ND) / dt_s
    B = lines.B
    if lines.ideal:
        block[:n, cmd : cmd + 4] = lin.B @ B
    else:
        rate = 1.0 / lines.clutch_time_constant_s
        block[lag, lag] = -rate * np.eye(4)
        block[lag, cmd : cmd + 4] = rate * np.eye(4)
    if lines.compliant:
        # the lines' differential states (D e1, D e2, D w1, D w2, 2 each) from the one line's matrix
        D = lines.difference
        radius = np.diag(np.abs(B).max(axis=1))
        line = stretch_matrix(lines.line)
        x3_dot = D @ B.T  # (D x3)' per joint velocity
        rows = [slice(n + 2 * i, n + 2 * i + 2) for i in range(4)]
        for r in range(1, 5):
            row = rows[r - 1]
            block[row, lag] += line[r, 0] * D
            for c in range(1, 5):
                block[row, rows[c - 1]] += line[r, c] * np.eye(2)
            block[row, 2:4] += line[r, 6] * x3_dot
            block[row, one] += line[r, 6] * x3_dot @ np.asarray(v_ref, dtype=float)
        block[:n, rows[1]] = lin.B @ radius * output_force_row(lines.line)[2]  # tau = r k2 D e2
    elif not lines.ideal:
        block[:n, lag] = lin.B @ B
    return block * dt_s


def _split(phi: np.ndarray, lines: LineActuator):
    """``(Ad, Bu, c, Ed0, Ed1)`` of ``expm`` of :func:`_hold_block` (stacked over a leading axis or not)."""
    m = state_size(lines)
    lag = slice(m - 4, m)
    cmd, one, dis = m, m + 4, m + 5
    Ad, Bu, c = phi[..., :m, :m].copy(), phi[..., :m, cmd : cmd + 4].copy(), phi[..., :m, one].copy()
    Ed0, Ed1 = phi[..., :m, dis : dis + ND].copy(), phi[..., :m, dis + ND :].copy()
    if lines.ideal:  # the force now applied: F_c+ = F_cmd
        Ad[..., lag, :], Bu[..., lag, :], c[..., lag] = 0.0, np.eye(4), 0.0
    return Ad, Bu, c, Ed0, Ed1


def _interpolate(t_query: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t_query, t, values[:, j]) for j in range(values.shape[1])])


class LinearisedPlan:
    """The plan on the MPC's knot grid, with the discrete model at every knot (built once per plan).

    The grid covers ``span_s`` (default: the whole plan), spaced ``dt_s`` [s], and runs past
    its end by ``tail_s`` (past the plan's end, its last state held) so a horizon never runs
    off it.
    The reference is the plan interpolated linearly at the grid times; the model at a grid
    point is the linearisation there (:func:`linearise_knot`, the arm with ``lines``' rigid
    inertia and damping), discretised over ``dt_s`` behind ``lines``' clutch lag
    (:func:`discretise`). ``lines`` defaults to the Table 1 lines of ``arm.params``.

    Attributes (arrays over the grid, first axis the knot):
        t: (K,) [s]; q, v, a: (K, 2); tau: (K, 2) the plan's joint torques; line_torque: (K, 2)
        ``B F_c`` the clutches must deliver for them (:meth:`LineActuator.line_torque_Nm`);
        arm_torque: (K, 2) the torque the linearised arm is driven with (the rigid lines' share added);
        force: (K, 2) force on the wall (forward, up);
        mount_offset, mount_velocity, mount_acceleration: (K, 2) the plan's mount motion;
        Ad (K, S, S), Bu (K, S, 4), c (K, S), Ed (K, S, ND), Ed1 (K, S, ND) (:func:`discretise`,
        ``S = state_size(lines)``);
        A (K, 4, 4), E (K, 4, ND) the continuous arm; force_x (K, 2, 4), force_d (K, 2, ND);
        jacobian (K, 2, 2); in_contact (K,) the plan pushes on the wall there (normal force > 0);
        dynamics: the :class:`~srl_planner.mpc.actuator.ArmWithLines` linearised.
    """

    def __init__(
        self,
        arm: Arm,
        trajectory,
        contact: ContactModel,
        dt_s: float,
        tail_s: float = 0.0,
        span_s: tuple[float, float] | None = None,
        lines: LineActuator | None = None,
    ):
        t_plan = np.asarray(trajectory.t, dtype=float)
        if t_plan.size < 2:
            raise InputError("the plan needs at least 2 knots for the MPC")
        if not (np.isfinite(dt_s) and dt_s > 0.0):
            raise InputError(f"dt_s = {dt_s!r} must be finite and > 0 [s]")
        self.arm = arm
        self.lines = lines or LineActuator.from_params(arm.params)
        self.dynamics = ArmWithLines(arm, self.lines)
        self.contact = contact
        self.dt_s = float(dt_s)
        first, last = (t_plan[0], t_plan[-1]) if span_s is None else (float(span_s[0]), float(span_s[1]))
        if not (t_plan[0] <= first < last):
            raise InputError(f"span_s = {span_s!r} must start inside the plan [{t_plan[0]:g}, {t_plan[-1]:g}] s")
        count = int(np.floor((last + tail_s - first) / dt_s + 1e-9)) + 1
        self.t = first + dt_s * np.arange(count)
        t_clip = np.minimum(self.t, t_plan[-1])
        self.q = _interpolate(t_clip, t_plan, trajectory.q)
        inside = (self.t <= t_plan[-1])[:, None]
        self.v = _interpolate(t_clip, t_plan, trajectory.v) * inside
        self.a = _interpolate(t_clip, t_plan, trajectory.a) * inside
        self.tau = _interpolate(t_clip, t_plan, trajectory.tau)
        self.line_torque = self.lines.line_torque_Nm(self.tau, self.v, self.a)
        self.arm_torque = self.lines.line_torque_Nm(self.tau, self.v, self.a, on_joints_only=True)
        size = state_size(self.lines)
        self.force = _interpolate(t_clip, t_plan, trajectory.force_on_env)
        self.mount_offset = _interpolate(t_clip, t_plan, trajectory.mount_offset)
        self.mount_acceleration = _interpolate(t_clip, t_plan, trajectory.mount_acceleration)
        self.mount_velocity = _interpolate(t_clip, t_plan, np.gradient(trajectory.mount_offset, t_plan, axis=0))
        self.Ad = np.empty((count, size, size))
        self.Bu = np.empty((count, size, 4))
        self.c = np.empty((count, size))
        self.Ed = np.empty((count, size, ND))
        self.Ed1 = np.empty((count, size, ND))
        self.force_x = np.empty((count, 2, NX))
        self.force_d = np.empty((count, 2, ND))
        self.jacobian = np.empty((count, 2, 2))
        self.acceleration = np.empty((count, 2))
        self.A = np.empty((count, NX, NX))
        self.E = np.empty((count, NX, ND))
        self.in_contact = self.force[:, 0] > 0.0
        blocks = []
        for k in range(count):
            lin = linearise_knot(
                self.dynamics,
                contact,
                self.q[k],
                self.v[k],
                self.arm_torque[k],
                self.force[k],
                self.mount_acceleration[k],
                in_contact=bool(self.in_contact[k]),
            )
            blocks.append(_hold_block(lin, dt_s, self.lines, self.arm_torque[k], self.v[k]))
            self.force_x[k], self.force_d[k], self.jacobian[k] = lin.force_x, lin.force_d, lin.jacobian
            self.acceleration[k], self.A[k], self.E[k] = lin.acceleration, lin.A, lin.E
        # :func:`discretise` of every knot in one call (scipy's expm of a stack: the same matrices)
        self.Ad[:], self.Bu[:], self.c[:], self.Ed[:], self.Ed1[:] = _split(expm(np.stack(blocks)), self.lines)
        for name in ("t", "q", "v", "a", "tau", "line_torque", "arm_torque", "force", "mount_offset"):
            getattr(self, name).setflags(write=False)
        self.mount_velocity.setflags(write=False)
        self.mount_acceleration.setflags(write=False)

    def __len__(self) -> int:
        return int(self.t.size)

    def index(self, t_s: float) -> int:
        """Grid index whose time is nearest ``t_s`` [s], clipped to the grid."""
        return int(np.clip(np.rint((t_s - self.t[0]) / self.dt_s), 0, self.t.size - 1))

    def reference_at(self, t_s: np.ndarray) -> dict[str, np.ndarray]:
        """The plan interpolated at times ``t_s`` [s] (clipped to the grid): q, v, tau, line_torque, force, mount_*."""
        t_s = np.clip(np.asarray(t_s, dtype=float), self.t[0], self.t[-1])
        names = ("q", "v", "tau", "line_torque", "force", "mount_offset", "mount_velocity", "mount_acceleration")
        return {name: _interpolate(np.atleast_1d(t_s), self.t, getattr(self, name)) for name in names}


def nonlinear_residual(
    plan: LinearisedPlan, index: int, dx: np.ndarray, d: np.ndarray, *, force_only: bool = False
) -> tuple[np.ndarray | None, np.ndarray]:
    """What the linear model misses at a measured state: (acceleration [rad/s²], force [N]) residuals.

    The exact arm-in-contact dynamics (with the rigid lines) and contact force at ``x* + dx``
    with disturbance ``d`` (the first 6 channels; the plan's line torques), minus their linearisation at grid point
    ``index``. Added to the prediction as constant channels, they make the QP exact at the
    measured state (the plan's linearisation points can be 10 mrad away under the wearer's motion).
    ``force_only``: skip the dynamics (the acceleration residual is ``None``).
    """
    arm, contact = plan.dynamics, plan.contact
    q_ref, v_ref = plan.q[index], plan.v[index]
    q, v = q_ref + dx[:2], v_ref + dx[2:]
    on = 1.0 if plan.in_contact[index] else 0.0
    K = on * np.diag([contact.normal_stiffness_N_m, contact.tangential_stiffness_N_m])
    D = on * np.diag([contact.normal_damping_Ns_m, contact.tangential_damping_Ns_m])
    pin.framesForwardKinematics(arm.model, arm.data, q)
    p = arm.data.oMf[arm.ee_frame_id].translation[_PLANE].copy()
    J = _ee_jacobian(arm, q)
    pin.framesForwardKinematics(arm.model, arm.data, q_ref)
    p_ref = arm.data.oMf[arm.ee_frame_id].translation[_PLANE].copy()
    J_ref = _ee_jacobian(arm, q_ref)
    force = plan.force[index] + K @ (p - p_ref + d[0:2]) + D @ (J @ v - J_ref @ v_ref + d[2:4])
    d_lin = np.zeros(ND)
    d_lin[:6] = d[:6]
    linear_force = plan.force[index] + plan.force_x[index] @ dx + plan.force_d[index] @ d_lin
    if force_only:
        return None, force - linear_force
    Jm = _mass_weighted_com_jacobian(arm, q)
    drive = plan.arm_torque[index] - arm.damping @ v - J.T @ force - Jm.T @ (plan.mount_acceleration[index] + d[4:6])
    acceleration = pin.aba(arm.model, arm.data, q, v, drive)
    linear_acc = plan.acceleration[index] + (plan.A[index] @ dx + plan.E[index] @ d_lin)[2:]
    return acceleration - linear_acc, force - linear_force
