"""The arm as one coupled system: two links, four lines, clutch lags and the wall.

**State** ``z`` (n = 24; 4 with ideal lines): ``q`` (2) [rad], ``v`` (2) [rad/s], then per
cylinder ``i`` in the order shoulder+, shoulder-, elbow+, elbow- the Table 1 line states
``x1, x2`` [m], ``v1, v2`` [m/s], ``F_c`` [N] (clutch force after the magnetic lag), all
reflected to the slave cylinder's output, positive in the direction the cylinder pulls.

**Lines** (paper Fig. 6, Table 1; the equations' matrices from
:mod:`~srl_planner.actuation.line_equations`, their one home). Cylinder ``i`` of joint ``j``
with sign ``s_i`` (+1 for ``+``, -1 for ``-``) has its output rigidly on the joint pulley:
``x3_i = s_i r_j q_j`` with ``r_j`` = stroke / range (21.9 mm shoulder, 14.0 mm elbow;
``SrlParams.joint_pulley_radius_m``)::

    m1 v1' = F_c - k1 (x1 - x2) - b1 v1
    m2 v2' = k1 (x1 - x2) - k2 (x2 - x3) - b2 v2
    tau_c F_c' = F_cmd - F_c                     (10 ms clutch lag)

and the joint torque ``tau_j = sum_i s_i r_j k2 (x2_i - x3_i)`` (``tau = B F_k2``). The output
assembly and slave piston move with the link; their mass is taken as part of the link
inertia (assumption: a slave piston of ~50 g on a 22 mm pulley adds 2e-5 kg·m²).

**Arm** (Pinocchio): ``M(q) a + nle(q, v) = tau - J_f^T f_n - J_u^T f_t`` with the mount
accelerating with the pelvis: in the mount frame the base acceleration ``a_m`` enters like
gravity, ``g_eff = g - a_m`` (the sway is a translation). ``M = pin.crba``, ``nle =
pin.nonLinearEffects`` with ``model.gravity = g_eff``, evaluated at the current state.

**Integrator** (exponential integrator, exact for the linear part). ``z' = A z + E_F F_cmd + E_N N(z, t)``
with ``A`` the system linearised at a reference configuration ``q_ref`` (lines, link inertia
``M(q_ref)``, the wall's spring and damper when in contact) and ``N = a(z, t) - A_v z`` the
exact remainder of the joint accelerations (Pinocchio dynamics, unilateral contact, friction,
gravity, sway, drilling, the mass matrix at ``q``). Over a step ``N`` is taken as
``N0 + N1 t``: ``N0`` evaluated at the step's start, ``N1`` the rate at which the mount's and
the panel's motion change it (first-order hold of the disturbances). The step matrices come
from one matrix exponential of the augmented system ``[z, F_cmd, N0, N1]`` per reference and
contact mode, so the stiff line modes (k1, k2 of Table 1) are integrated exactly whatever the
step. ``q_ref`` is the point nearest ``q`` on a grid of pitch ``relinearise_rad`` (the matrices
are cached on the plant and shared by every run on it). ``substeps`` divides the 1.5 kHz tick
(the controller and allocation still run once a tick, zero-order hold); halving the step
changes the panel task's band by < 0.02 N (``tests/test_tracking.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy import linalg

from ..actuation import line_equations
from ..actuation.hydraulics import HydraulicChain
from ..core.errors import InputError
from ..core.params import SrlParams
from ..model.arm import Arm
from .contact import WallContact

__all__ = ["PlantOptions", "CoupledArm", "LINE_STATES", "SIGN", "JOINT_OF", "ENV_COLUMNS"]

LINE_STATES = ("x1", "x2", "v1", "v2", "F_c")
SIGN = (1.0, -1.0, 1.0, -1.0)  # cylinder i pulls joint JOINT_OF[i] toward SIGN[i] * q
JOINT_OF = (0, 0, 1, 1)
ENV_COLUMNS = (
    "mount_forward_m",
    "mount_up_m",
    "mount_forward_m_s",
    "mount_up_m_s",
    "mount_forward_m_s2",
    "mount_up_m_s2",
    "drilling_m",
    "drilling_m_s",
    "drilling_m_s2",
)
"""Environment row: mount offset, velocity, acceleration (forward, up); panel displacement, rate, acceleration."""


@dataclass(frozen=True)
class PlantOptions:
    """Model variants (defaults: the physical arm).

    Attributes:
        ideal_lines: infinitely stiff lines without lag: ``tau = B F_cmd`` at once.
        locked: per joint, held still at its initial angle (cross-checks).
        attached: per cylinder, whether its line drives the joint (cross-checks).
        substeps: integrator steps per 1.5 kHz tick, >= 1.
        relinearise_rad: re-linearise when ``|q - q_ref|`` exceeds this [rad], > 0.

    """

    ideal_lines: bool = False
    locked: tuple[bool, bool] = (False, False)
    attached: tuple[bool, bool, bool, bool] = (True, True, True, True)
    substeps: int = 1
    relinearise_rad: float = 0.01

    def __post_init__(self) -> None:
        if not isinstance(self.substeps, int) or not 1 <= self.substeps <= 64:
            raise InputError(f"substeps = {self.substeps!r} must be an integer in [1, 64]")
        if not (math.isfinite(self.relinearise_rad) and self.relinearise_rad > 0.0):
            raise InputError(f"relinearise_rad = {self.relinearise_rad!r} must be finite and > 0 [rad]")
        if all(self.locked):
            raise InputError("locked: at least one joint must be free")


class CoupledArm:
    """Arm + four lines + wall, stepped at the controller rate (module docstring).

    Args:
        arm: the Pinocchio arm (its model is copied; gravity is set per step on the copy).
        params: line (Table 1), hydraulics and pulley radii (default ``arm.params``).
        contact: the wall's impedance and friction.
        wall_forward_m: wall plane, forward from the shoulder axis at the mount's nominal place [m].
        options: :class:`PlantOptions`.

    """

    def __init__(
        self,
        arm: Arm,
        *,
        params: SrlParams | None = None,
        contact: WallContact | None = None,
        wall_forward_m: float,
        options: PlantOptions | None = None,
    ):
        self.arm = arm
        self.params = params or arm.params
        self.contact = contact or WallContact.from_params(self.params)
        self.options = options or PlantOptions()
        if not math.isfinite(wall_forward_m):
            raise InputError(f"wall_forward_m = {wall_forward_m!r} must be finite [m]")
        self.wall_forward_m = float(wall_forward_m)
        self.model = pin.Model(arm.model)
        self.data = self.model.createData()
        self.ee = arm.ee_frame_id
        self.g = float(-arm.model.gravity.linear[2])
        p = self.params.line
        self.line = p
        self.dt_s = 1.0 / p.controller_rate_Hz
        self.h_s = self.dt_s / self.options.substeps
        self.radius = tuple(float(r) for r in self.params.joint_pulley_radius_m)
        self.slave_area_m2 = self.params.hydraulics.slave_area_m2
        self.ideal = bool(self.options.ideal_lines)
        self.n = 4 if self.ideal else 24
        self.free = tuple(j for j in (0, 1) if not self.options.locked[j])
        n = self.n
        self.B = HydraulicChain.from_params(self.params).B  # tau = B F (sign convention of hydraulics)
        # F_k2 = K2 z (force of each line on its pulley), tau_lines = T z = B K2 z, pressure = P z
        self.K2 = np.zeros((4, n))
        self.P = np.zeros((4, n))
        if not self.ideal:
            pressure = line_equations.master_force_row(p) @ line_equations.TO_STRETCH / self.slave_area_m2
            output = line_equations.output_force_row(p) @ line_equations.TO_STRETCH  # per [x1, x2, v1, v2, F_c, x3]
            for i in range(4):
                j, s, r, o = JOINT_OF[i], SIGN[i], self.radius[JOINT_OF[i]], 4 + 5 * i
                self.P[i, o : o + 5] = pressure[:5]
                if self.options.attached[i]:  # x3 = s r q_j
                    self.K2[i, o : o + 5], self.K2[i, j] = output[:5], output[5] * s * r
        self.T = self.B @ self.K2
        # Pad position from the shoulder column of the Jacobian: for a revolute joint about -y at the
        # origin, J_1 = (-y) x p, i.e. forward = dup/dq1 and up = -dforward/dq1 (checked here).
        q_probe = np.array([0.3, 0.7])
        pos, J = self.kinematics(q_probe)
        self._position_from_jacobian = bool(np.allclose(pos, [J[1, 0], -J[0, 0]], atol=1e-12, rtol=0.0))
        self._gravity = self.model.gravity  # held reference: its linear part is set every step (g - a_mount)
        self._steps: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self._gravity_buffer = np.zeros(3)
        c = self.contact  # frozen: its numbers, read once for the steps
        self._wall = (c.k_N_m, c.b_Ns_m, c.sticks, c.tangential_k_N_m, c.tangential_b_Ns_m, c.friction)
        self._w = np.zeros(self.n + 8)  # [z, F_cmd, N0, N1] of one step

    # -- kinematics and dynamics at a state ----------------------------------------
    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """End-effector (forward, up) [m] and the 2x2 Jacobian [m/rad] at ``q``."""
        J6 = pin.computeFrameJacobian(self.model, self.data, q, self.ee, pin.LOCAL_WORLD_ALIGNED)
        pos = self.data.oMf[self.ee].translation
        return np.array([pos[0], pos[2]]), J6[[0, 2], :]

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia ``M(q)`` [kg·m²] (``pin.crba``, symmetrised)."""
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    # -- linearisation -------------------------------------------------------------
    def linear_matrix(self, q_ref: np.ndarray, in_contact: bool) -> np.ndarray:
        """``A`` of the module docstring at ``q_ref`` [rad] (v = 0), with or without the wall."""
        n, p, c = self.n, self.line, self.contact
        A = np.zeros((n, n))
        _, J = self.kinematics(np.asarray(q_ref, dtype=float))
        M = self.mass_matrix(np.asarray(q_ref, dtype=float))
        rows = np.array(self.T)  # joint torque per state [N·m per unit]
        if in_contact:
            K = np.diag([c.k_N_m, c.tangential_k_N_m if c.sticks else 0.0])
            C = np.diag([c.b_Ns_m, c.tangential_b_Ns_m if c.sticks else 0.0])
            rows[:, 0:2] -= J.T @ K @ J
            rows[:, 2:4] -= J.T @ C @ J
        free = list(self.free)
        Minv = np.linalg.inv(M[np.ix_(free, free)])
        for a, j in enumerate(free):
            A[j, 2 + j] = 1.0
            A[2 + j] = Minv[a] @ rows[free]
        if not self.ideal:
            line, output = line_equations.absolute_matrices(p)  # the line's own states; its output x3
            for i in range(4):
                j, s, r, o = JOINT_OF[i], SIGN[i], self.radius[JOINT_OF[i]], 4 + 5 * i
                A[o : o + 5, o : o + 5] = line
                if self.options.attached[i]:  # x3 = s r q_j
                    A[o : o + 5, j] += output[:, 1] * s * r
        return A

    def input_matrix(self) -> np.ndarray:
        """``[E_F, E_N]`` (n, 6): clutch commands into the lags, remainder into the accelerations."""
        E = np.zeros((self.n, 6))
        if not self.ideal:
            command = line_equations.absolute_matrices(self.line)[1][:, 0]  # into the clutch lag
            for i in range(4):
                E[4 + 5 * i : 9 + 5 * i, i] = command
        for j in self.free:
            E[2 + j, 4 + j] = 1.0
        return E

    def _step_matrices(self, q: np.ndarray, in_contact: bool) -> tuple[np.ndarray, np.ndarray]:
        """``([Phi, G], [T; A_v; P])`` at the grid point nearest ``q`` (pitch ``relinearise_rad``, cached).

        The second matrix gives, from one state, the line torques, the linear part of the joint
        accelerations and the line pressures (:meth:`outputs`).
        """
        step = self.options.relinearise_rad
        q0, q1 = q[0:2].tolist()
        key = (math.floor(q0 / step + 0.5), math.floor(q1 / step + 0.5), in_contact)
        cached = self._steps.get(key)
        if cached is None:
            q_ref = np.array([key[0] * step, key[1] * step])
            A = self.linear_matrix(q_ref, in_contact)
            n = self.n
            # [z, F_cmd, N0, N1]: F_cmd and N0 held, N0' = N1 (the remainder's first-order hold)
            aug = np.zeros((n + 8, n + 8))
            aug[:n, :n], aug[:n, n : n + 6] = A, self.input_matrix()
            aug[n + 4 : n + 6, n + 6 : n + 8] = np.eye(2)
            X = linalg.expm(aug * self.h_s)
            cached = (np.ascontiguousarray(X[:n, :]), np.vstack([self.T, A[2:4], self.P]))
            self._steps[key] = cached
        return cached

    # -- state ---------------------------------------------------------------------
    def initial_state(self, q: np.ndarray, v: np.ndarray, force_N: np.ndarray) -> np.ndarray:
        """State at ``q``, ``v`` with every line in static equilibrium at cylinder forces ``force_N`` (4,) [N]."""
        z = np.zeros(self.n)
        z[0:2], z[2:4] = q, v
        if not self.ideal:
            e1, e2 = line_equations.settled_stretches_m(self.line, np.asarray(force_N, dtype=float))
            for i in range(4):
                j, s, r, o = JOINT_OF[i], SIGN[i], self.radius[JOINT_OF[i]], 4 + 5 * i
                x3 = s * r * q[j] if self.options.attached[i] else 0.0
                z[o + 1] = x3 + e2[i]
                z[o] = z[o + 1] + e1[i]
                z[o + 2] = z[o + 3] = s * r * v[j] if self.options.attached[i] else 0.0
                z[o + 4] = force_N[i]
        return z

    def line_force_N(self, z: np.ndarray, command_N: np.ndarray) -> np.ndarray:
        """(4,) force each line applies to its joint pulley [N] (``F_cmd`` for ideal lines)."""
        return np.asarray(command_N, dtype=float).copy() if self.ideal else self.K2 @ z

    def pressure_Pa(self, z: np.ndarray, command_N: np.ndarray) -> np.ndarray:
        """(4,) line pressure near the master cylinder [Pa]: ``k1 (x1 - x2) / A_slave``."""
        if self.ideal:
            return np.asarray(command_N, dtype=float) / self.slave_area_m2
        return self.P @ z

    # -- one step ------------------------------------------------------------------
    def outputs(self, z: np.ndarray, forces: tuple) -> tuple[np.ndarray, list[float]]:
        """The step matrix of ``z`` and ``[tau_1, tau_2, l_1, l_2, p_1 .. p_4]`` at ``z`` (floats).

        ``forces``: the :meth:`contact_forces` of ``z`` (their penetration picks the contact mode).
        Line torques [N·m], the linear part of the joint accelerations [rad/s²] and the line
        pressures [Pa] (``P z``; zero for ideal lines) in one product: :func:`~.run.simulate` reads
        the pressures for the measurement and hands the rest to :meth:`advance`.
        """
        step, rows = self._step_matrices(z, forces[2] > 0.0)
        return step, (rows @ z).tolist()

    def contact_forces(self, z: np.ndarray, env: np.ndarray, anchor_m: float) -> tuple:
        """Wall forces at state ``z`` and environment row ``env`` (see :data:`ENV_COLUMNS`).

        Returns ``(f_n, f_t, penetration, J, anchor, df_n, df_t)``: normal force [N] (>= 0),
        tangential force along +up on the wall [N], penetration [m], the Jacobian rows
        ``(dforward/dq1, dforward/dq2, dup/dq1, dup/dq2)`` [m/rad], the stick point
        (world up [m]) after a slip, and the rates [N/s] at which the mount and the drilling
        change the two forces at a still arm (the first-order hold of the remainder).
        """
        k, b, sticks, kt, bt, mu = self._wall
        J6 = pin.computeFrameJacobian(self.model, self.data, z[0:2], self.ee, pin.LOCAL_WORLD_ALIGNED)
        (jf0, jf1), _, (ju0, ju1) = J6[0:3].tolist()
        if self._position_from_jacobian:
            pf, pu = ju0, -jf0
        else:
            pf, _, pu = self.data.oMf[self.ee].translation.tolist()
        J6 = (jf0, jf1, ju0, ju1)
        v0, v1 = z[2:4].tolist()
        vf = jf0 * v0 + jf1 * v1
        vu = ju0 * v0 + ju1 * v1
        delta = pf - self.wall_forward_m + env[0] + env[6]
        f_n = df_n = df_t = 0.0
        if delta > 0.0:
            f_n = k * delta + b * (vf + env[2] + env[7])
            if f_n < 0.0:
                f_n = 0.0
            else:
                df_n = k * (env[2] + env[7]) + b * (env[4] + env[8])
        up = pu + env[1]  # pad height in the world (relative to the standing mount)
        f_t = 0.0
        if f_n > 0.0 and sticks:
            rate = vu + env[3]
            f_t = kt * (up - anchor_m) + bt * rate
            limit = mu * f_n
            if abs(f_t) > limit:
                f_t = math.copysign(limit, f_t)
                anchor_m = up - (f_t - bt * rate) / kt
            else:
                df_t = kt * env[3] + bt * env[5]
        else:
            anchor_m = up
        return f_n, f_t, delta, J6, anchor_m, df_n, df_t

    def acceleration(self, z: np.ndarray, tau_lines, env, f_n: float, f_t: float, J) -> tuple:
        """Joint accelerations [rad/s²] (Pinocchio, mount acceleration as gravity), as two floats.

        Also sets ``self._M`` (the mass matrix at ``q``) for :meth:`_solve`.
        """
        g = self._gravity_buffer
        g[0], g[2] = -env[4], -self.g - env[5]
        self._gravity.linear = g
        q, v = z[0:2], z[2:4]
        h0, h1 = pin.nonLinearEffects(self.model, self.data, q, v).tolist()
        (m00, m01), (_, m11) = pin.crba(self.model, self.data, q).tolist()
        r0 = tau_lines[0] - h0 - J[0] * f_n - J[2] * f_t
        r1 = tau_lines[1] - h1 - J[1] * f_n - J[3] * f_t
        self._M = (m00, m01, m11)
        return self._solve(r0, r1)

    def _solve(self, r0: float, r1: float) -> tuple[float, float]:
        """``M^-1 r`` on the free joints with the mass matrix of the last :meth:`acceleration`."""
        m00, m01, m11 = self._M
        if len(self.free) == 2:
            det = m00 * m11 - m01 * m01
            return (m11 * r0 - m01 * r1) / det, (m00 * r1 - m01 * r0) / det
        if self.free == (0,):
            return r0 / m00, 0.0
        return 0.0, r1 / m11

    def advance(self, z: np.ndarray, command_N, env_rows, anchor_m: float, first: tuple, outputs: tuple | None = None):
        """Integrate one controller tick with the clutch commands ``command_N`` (4,) [N] held.

        ``env_rows`` (substeps, 9) the environment at each sub-step start; ``first`` the
        :meth:`contact_forces` of ``z`` (already computed for the measurement), ``outputs`` its
        :meth:`outputs` if already computed. Returns ``(z_next, anchor_m)``.
        """
        n = self.n
        w = self._w
        w[n : n + 4] = command_N
        forces = first
        ideal = self.ideal
        for m in range(self.options.substeps):
            env = env_rows[m]
            if m > 0:
                forces = self.contact_forces(z, env, anchor_m)
                outputs = None
            f_n, f_t, delta, J, anchor_m, df_n, df_t = forces
            step, y = self.outputs(z, forces) if outputs is None else outputs
            t0, t1, l0, l1 = y[0:4]  # line torques and the linear part of the accelerations
            if ideal:
                t0, t1 = (self.B @ command_N).tolist()
            a0, a1 = self.acceleration(z, (t0, t1), env, f_n, f_t, J)
            w[:n] = z
            w[n + 4] = a0 - l0
            w[n + 5] = a1 - l1
            w[n + 6], w[n + 7] = self._solve(-J[0] * df_n - J[2] * df_t, -J[1] * df_n - J[3] * df_t)
            z = step @ w
        return z, anchor_m
