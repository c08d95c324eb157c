"""A small plant for testing the MPC (tests and benchmarks only; the product's simulator is
``srl_planner.simulation``): the rigid 2-link arm (Pinocchio ``aba``) on a moving mount,
pushing on a unilateral spring-damper wall with a sticking, Coulomb-limited pad, the
four-clutch allocation called every tick on the controller's demand, at 1.5 kHz
(semi-implicit Euler).

Written independently of ``srl_planner.mpc.linearise`` (its own contact law, its own
mount pseudo-force), so a test through it cross-checks the MPC's model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from srl_planner.actuation.allocation import Allocator, closed_form_forces
from srl_planner.actuation.hydraulics import HydraulicChain

DT_S = 1.0 / 1500.0


@dataclass(frozen=True)
class Measurement:
    """The coupled simulation's measurement (OWNERS.md), mirrored for the tests."""

    t_s: float
    q: np.ndarray
    v: np.ndarray
    force_N: float
    pressure_Pa: np.ndarray
    mount_offset_m: np.ndarray
    mount_velocity_m_s: np.ndarray
    mount_acceleration_m_s2: np.ndarray


class PlanOpenLoop:
    """Plan + open loop: the planned torques, interpolated."""

    name = "open_loop"

    def __init__(self, trajectory):
        self.trajectory = trajectory

    def reset(self) -> None:
        pass

    def joint_torque_demand(self, m: Measurement) -> np.ndarray:
        tr = self.trajectory
        return np.array([np.interp(m.t_s, tr.t, tr.tau[:, j]) for j in range(2)])


class PlanForcePi(PlanOpenLoop):
    """Plan + load-cell PI on the normal force, mapped through J^T (a stand-in for the coupled PI)."""

    name = "force_pi"

    def __init__(self, trajectory, arm, kp: float = 0.5, ki_per_s: float = 20.0):
        super().__init__(trajectory)
        self.arm, self.kp, self.ki = arm, kp, ki_per_s
        self.reset()

    def reset(self) -> None:
        self.integral, self.last_t = 0.0, None

    def joint_torque_demand(self, m: Measurement) -> np.ndarray:
        tau = super().joint_torque_demand(m)
        error = float(np.interp(m.t_s, self.trajectory.t, self.trajectory.force_on_env[:, 0])) - m.force_N
        if self.last_t is not None:
            self.integral += error * (m.t_s - self.last_t)
        self.last_t = m.t_s
        J = self.arm.jacobian(np.clip(m.q, self.arm.lower, self.arm.upper))
        return tau + J[0] * (self.kp * error + self.ki * self.integral)


class Plant:
    """Arm + wall + mount + allocation (module docstring).

    Args:
        arm: the arm.
        wall_forward_m: rest position of the wall surface, forward, in the world (nominal mount frame) [m].
        k_n, b_n, k_t, b_t: normal and tangential stiffness [N/m] and damping [N·s/m].
        friction: Coulomb coefficient of the pad.
        mount: function t -> (offset, velocity, acceleration) of the mount (forward, up).
    """

    def __init__(self, arm, wall_forward_m, k_n, b_n, k_t, b_t, friction, mount, params=None):
        self.arm, self.wall = arm, wall_forward_m
        self.k_n, self.b_n, self.k_t, self.b_t, self.mu = k_n, b_n, k_t, b_t, friction
        self.mount = mount
        self.params = params or arm.params
        self.chain = HydraulicChain.from_params(self.params)
        self.allocator = Allocator(self.params, dt_s=DT_S)
        self.data = arm.model.createData()

    def ee(self, q, v):
        model, data = self.arm.model, self.data
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        p = data.oMf[self.arm.ee_frame_id].translation[[0, 2]].copy()
        J = pin.computeFrameJacobian(model, data, q, self.arm.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[[0, 2]]
        return p, J

    def contact_force(self, t, q, v):
        """Force on the wall (forward, up) [N]; updates the pad's sticking point."""
        m, md, _ = self.mount(t)
        p, J = self.ee(q, v)
        pw, vw = p + m, J @ v + md
        pen = pw[0] - self.wall
        if pen <= 0.0:
            self.anchor = None
            return np.zeros(2), J
        normal = max(self.k_n * pen + self.b_n * vw[0], 0.0)
        if self.anchor is None:
            self.anchor = pw[1]
        tangential = self.k_t * (pw[1] - self.anchor) + self.b_t * vw[1]
        if abs(tangential) > self.mu * normal:  # slip: the pad slides, the spring keeps the cone's force
            tangential = np.sign(tangential) * self.mu * normal
            self.anchor = pw[1] - (tangential - self.b_t * vw[1]) / self.k_t
        return np.array([normal, tangential]), J

    def run(self, controller, t0, t1, q0, v0, anchor_up_m=None, force0=None):
        """Simulate ``[t0, t1]``; returns a dict of arrays per tick."""
        controller.reset()
        q, v = np.array(q0, dtype=float), np.array(v0, dtype=float)
        self.anchor = anchor_up_m
        self.allocator.reset(force0)
        force_cyl = force0 if force0 is not None else np.full(4, self.chain.force_min_N)
        n = int(round((t1 - t0) / DT_S)) + 1
        out = {k: np.zeros((n, w)) for k, w in (("q", 2), ("v", 2), ("f", 2), ("tau_demand", 2), ("tau", 2), ("F", 4))}
        out["t"] = t0 + DT_S * np.arange(n)
        model = self.arm.model
        for i, t in enumerate(out["t"]):
            f, J = self.contact_force(t, q, v)
            m, md, ma = self.mount(t)
            meas = Measurement(t, q.copy(), v.copy(), float(f[0]), self.chain.pressure_Pa(force_cyl), m, md, ma)
            demand = np.asarray(controller.joint_torque_demand(meas), dtype=float)
            alloc = self.allocator.allocate(demand)
            force_cyl = alloc.force_N
            tau = alloc.tau_Nm
            Jc = pin.jacobianCenterOfMass(model, self.data, q)[[0, 2]] * self.data.mass[0]
            a = pin.aba(model, self.data, q, v, tau - J.T @ f - Jc.T @ ma)
            for key, value in (("q", q), ("v", v), ("f", f), ("tau_demand", demand), ("tau", tau), ("F", force_cyl)):
                out[key][i] = value
            v = v + DT_S * a
            q = q + DT_S * v
        return out


def hold_setup(arm, trajectory, contact, t0):
    """Wall and pad placed so the plan is an exact trajectory of the plant from ``t0`` (its hold).

    The plan keeps the end effector at the wall (rigid); the compliant wall's rest surface
    sits ``F_n / k_n`` behind it and the pad's sticking point ``F_t / k_t`` below it, so the
    planned force needs exactly the planned posture.
    """
    tr = trajectory
    q0 = np.array([np.interp(t0, tr.t, tr.q[:, j]) for j in range(2)])
    v0 = np.array([np.interp(t0, tr.t, tr.v[:, j]) for j in range(2)])
    f0 = np.array([np.interp(t0, tr.t, tr.force_on_env[:, j]) for j in range(2)])
    m0 = np.array([np.interp(t0, tr.t, tr.mount_offset[:, j]) for j in range(2)])
    p = arm.forward_kinematics(q0) + m0
    wall = p[0] - f0[0] / contact.normal_stiffness_N_m
    anchor = p[1] - f0[1] / contact.tangential_stiffness_N_m
    return q0, v0, wall, anchor


def planned_mount(trajectory, extra=None):
    """Mount motion: the plan's (interpolated; velocity by differences) plus ``extra`` samples."""
    tr = trajectory
    vel = np.gradient(tr.mount_offset, tr.t, axis=0)

    def mount(t):
        m = np.array([np.interp(t, tr.t, tr.mount_offset[:, j]) for j in range(2)])
        md = np.array([np.interp(t, tr.t, vel[:, j]) for j in range(2)])
        ma = np.array([np.interp(t, tr.t, tr.mount_acceleration[:, j]) for j in range(2)])
        if extra is not None:
            dm, dmd, dma = extra.at(t)
            m, md, ma = m + dm, md + dmd, ma + dma
        return m, md, ma

    return mount


def planned_forces(params, tau):
    """Exact allocation (no rate limit) of one torque pair [N]: the allocator's start."""
    chain = HydraulicChain.from_params(params)
    lo, hi = np.full(4, chain.force_min_N), np.full(4, chain.force_max_N)
    return closed_form_forces(np.asarray(tau), np.asarray(chain.joint_pulley_radius_m), lo, hi, np.zeros(2))


def hold_trajectory(arm, q, *, force_N: float, press_s: float = 0.3, hold_s: float = 2.0, knot_dt_s: float = 0.01):
    """A contact-only plan at a fixed configuration ``q`` [rad]: press (force ramp over ``press_s`` [s]) then hold.

    Static torques at ``q`` for a normal force ramping to ``force_N`` [N]; the mount stays still.
    """
    from srl_planner.planning.trajectory import Trajectory

    t = np.arange(0.0, press_s + hold_s + 0.5 * knot_dt_s, knot_dt_s)
    ramp = np.clip(t / press_s, 0.0, 1.0) if press_s > 0 else np.ones_like(t)
    force = np.outer(force_N * ramp, (1.0, 0.0))
    n = t.size
    return Trajectory(
        t=t,
        q=np.tile(np.asarray(q, dtype=float), (n, 1)),
        v=np.zeros((n, 2)),
        a=np.zeros((n, 2)),
        tau=np.array([arm.static_torques(q, f) for f in force]),
        force_on_env=force,
        phase=np.where(t < press_s, "press", "hold").astype(object),
        mount_offset=np.zeros((n, 2)),
        mount_acceleration=np.zeros((n, 2)),
    )
