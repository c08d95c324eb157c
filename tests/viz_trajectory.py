"""A panel-holding trajectory built by hand for the visualisation tests (no planner needed).

Reach (1 s, smoothstep in joint space from rest to the contact configuration),
press (0.3 s, force ramp 0 -> F), hold (5 s, force F while the pelvis sways
forward ±1 cm at 0.5 Hz and the arm keeps the end-effector on the wall point by
inverse kinematics), release (1 s: force ramp down over 0.3 s, then back to
rest). Torques are the static torques ``g(q) + J^T f`` of the arm model.
"""

from __future__ import annotations

import numpy as np

from srl_planner.model.wearer import Wearer
from srl_planner.planning.trajectory import Trajectory

WALL_DISTANCE_M = 0.55  # [m] from the pelvis frame (tasks/panel_hold_drilling.toml)
CONTACT_HEIGHT_M = 1.20  # [m] above the ground (tasks/panel_hold_drilling.toml)
FORCE_N = 23.0  # [N] (paper, Section IV-D)
Q_REST = (-1.2, 0.6)  # [rad] arm hanging forward-down


def _smoothstep(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def panel_trajectory(
    wearer: Wearer,
    rate_Hz: float = 50.0,
    force_N: float = FORCE_N,
    sway_amplitude_m: float = 0.01,
    hold_s: float = 5.0,
) -> Trajectory:
    """The hand-made panel-holding motion (see the module docstring); contact pushes +forward."""
    arm = wearer.arm
    mount = wearer.transform_mount_to_world().translation
    contact = np.array([WALL_DISTANCE_M - arm.params.mount.forward_m, CONTACT_HEIGHT_M - mount[2]])
    durations = {"reach": 1.0, "press": 0.3, "hold": hold_s, "release": 1.0}
    total = sum(durations.values())
    t = np.arange(int(round(total * rate_Hz)) + 1) / rate_Hz
    t_press, t_hold, t_release = 1.0, 1.3, 1.3 + hold_s
    phase = np.where(t < t_press, "reach", np.where(t < t_hold, "press", np.where(t < t_release, "hold", "release")))
    sway = np.where(phase == "hold", sway_amplitude_m * np.sin(2 * np.pi * 0.5 * (t - t_hold)), 0.0)
    mount_offset = np.c_[sway, np.zeros_like(t)]

    def ik(point: np.ndarray) -> np.ndarray:
        sols = [s for s in arm.inverse_kinematics(point) if s.within_range]
        return sols[0].q

    q_contact = ik(contact)
    q = np.empty((t.size, 2))
    f = np.zeros((t.size, 2))
    for k, tk in enumerate(t):
        if phase[k] == "reach":
            s = _smoothstep(np.array(tk / t_press))
            q[k] = (1 - s) * np.asarray(Q_REST) + s * q_contact
        elif phase[k] in ("press", "hold"):
            q[k] = ik(contact - mount_offset[k])
            f[k, 0] = force_N * (_smoothstep(np.array((tk - t_press) / 0.3)) if phase[k] == "press" else 1.0)
        else:
            s = (tk - t_release) / 1.0
            f[k, 0] = force_N * (1.0 - _smoothstep(np.array(s / 0.3)))
            back = _smoothstep(np.array((s - 0.3) / 0.7))
            q[k] = (1 - back) * q_contact + back * np.asarray(Q_REST)
    v = np.gradient(q, t, axis=0)
    a = np.gradient(v, t, axis=0)
    tau = np.array([arm.static_torques(q[k], f[k]) for k in range(t.size)])
    mount_acceleration = np.gradient(np.gradient(mount_offset, t, axis=0), t, axis=0)
    return Trajectory(
        t=t,
        q=q,
        v=v,
        a=a,
        tau=tau,
        force_on_env=f,
        phase=phase,
        mount_offset=mount_offset,
        mount_acceleration=mount_acceleration,
    )
