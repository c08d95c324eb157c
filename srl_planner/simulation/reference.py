"""The plan on the controller's grid, and the disturbances on the integrator's grid.

**Segment simulated**: the contact of a planned trajectory, from the knot before its first
``press``/``hold``/``stroke`` knot (the end of the reach: at rest on the wall, zero force)
to its last knot that still pushes (the ``release`` ramp included while its planned normal
force is positive). The arm's state at the start is the plan's.

**Measured window** (rule): the ``hold`` samples from ``SETTLE_S`` = 0.5 s after the hold
begins to its end. 0.5 s is more than four times the slowest closed-loop time constant of
the arm in contact (0.120 s, load-cell PI at its arm-tuned gains on the coupled linearisation
of the panel task, :mod:`~srl_planner.simulation.linear`; 0.100 s pressure PI, 0.094 s open
loop), so the press
transient's envelope has decayed below 2 % (e^-4) when the window opens; the press and its
transient are outside the window and reported separately (``transient_band_N``).

**Mount motion**: the task's sway, :class:`~srl_planner.planning.problem.MountMotion`
(position, velocity, acceleration in closed form); without it, the trajectory's own samples
of the mount offset and acceleration, interpolated (velocity by central differences).
**Drilling**: :class:`~srl_planner.simulation.contact.DrillingVibration` during the ``hold``
phases, from each hold's start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError
from ..model.geometry import MountMotion
from .contact import DrillingVibration

__all__ = ["ContactReference", "CONTACT_PHASES", "SETTLE_S", "environment"]

CONTACT_PHASES = ("press", "hold", "stroke")
SETTLE_S = 0.5  # [s] measured window starts this long after each hold begins (module docstring)
_WALL_NORMAL = np.array([1.0, 0.0])


def _readonly(a) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class ContactReference:
    """The contact segment of a plan sampled every ``dt_s``.

    Attributes:
        t_s: (N,) task time [s].
        dt_s: controller period [s].
        q: (N, 2), v: (N, 2): planned joint angles [rad] and velocities [rad/s].
        tau_Nm: (N, 2) planned joint torques [N·m].
        force_N: (N,) planned normal force on the wall [N] (the reference).
        phase: (N,) phase label.
        hold: (N,) in a ``hold`` phase; window: (N,) in the measured window (module docstring).
        hold_start_s: (N,) start time of the current hold [s] (nan outside holds).

    """

    t_s: np.ndarray
    dt_s: float
    q: np.ndarray
    v: np.ndarray
    tau_Nm: np.ndarray
    force_N: np.ndarray
    phase: np.ndarray
    hold: np.ndarray
    window: np.ndarray
    hold_start_s: np.ndarray

    @classmethod
    def from_trajectory(cls, trajectory, dt_s: float, settle_s: float = SETTLE_S) -> ContactReference:
        """The contact segment of ``trajectory`` (module docstring) on a ``dt_s`` grid.

        Raises:
            InputError: no contact phase.

        """
        t = np.asarray(trajectory.t, dtype=float)
        phase = np.asarray(trajectory.phase).astype(str)
        normal = np.asarray(trajectory.force_on_env) @ _WALL_NORMAL
        pushing = np.isin(phase, CONTACT_PHASES) | ((phase == "release") & (normal > 1e-9))
        if not np.any(np.isin(phase, CONTACT_PHASES)):
            raise InputError(f"the trajectory has no contact phase ({', '.join(CONTACT_PHASES)})")
        idx = np.flatnonzero(pushing)
        first = max(int(idx[0]) - 1, 0)
        last = int(idx[-1])
        grid = np.arange(t[first], t[last] + 0.5 * dt_s, dt_s)
        knot = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, t.size - 1)
        label = phase[knot]
        hold = label == "hold"
        begins = hold & ~np.r_[False, hold[:-1]]
        start = np.maximum.accumulate(np.where(begins, grid, -np.inf))
        start = np.where(hold, start, np.nan)
        window = hold & (grid >= start + settle_s)

        def interp(a: np.ndarray) -> np.ndarray:
            return np.column_stack([np.interp(grid, t, a[:, j]) for j in range(a.shape[1])])

        return cls(
            t_s=_readonly(grid),
            dt_s=float(dt_s),
            q=_readonly(interp(np.asarray(trajectory.q))),
            v=_readonly(interp(np.asarray(trajectory.v))),
            tau_Nm=_readonly(interp(np.asarray(trajectory.tau))),
            force_N=_readonly(np.interp(grid, t, normal)),
            phase=_readonly(label.astype(object)),
            hold=_readonly(hold),
            window=_readonly(window),
            hold_start_s=_readonly(start),
        )

    def __len__(self) -> int:
        return int(self.t_s.size)


def environment(
    reference: ContactReference,
    substeps: int,
    *,
    mount_motion: MountMotion | None = None,
    trajectory=None,
    drilling: DrillingVibration | None = None,
    sway: bool = True,
) -> np.ndarray:
    """(N, substeps, 9) environment rows (:data:`~srl_planner.simulation.plant.ENV_COLUMNS`) at each sub-step start.

    The mount from ``mount_motion`` if given, else from ``trajectory``'s samples; ``sway=False``
    keeps the mount still. Drilling during holds only.
    """
    n = len(reference)
    h = reference.dt_s / substeps
    t = (reference.t_s[:, None] + h * np.arange(substeps)[None, :]).reshape(-1)
    env = np.zeros((t.size, 9))
    if sway:
        if mount_motion is not None:
            env[:, 0:2] = mount_motion.position(t)
            env[:, 2:4] = mount_motion.velocity(t)
            env[:, 4:6] = mount_motion.acceleration(t)
        elif trajectory is not None:
            tk = np.asarray(trajectory.t, dtype=float)
            off = np.asarray(trajectory.mount_offset, dtype=float)
            acc = np.asarray(trajectory.mount_acceleration, dtype=float)
            vel = np.gradient(off, tk, axis=0)
            for j in range(2):
                env[:, j] = np.interp(t, tk, off[:, j])
                env[:, 2 + j] = np.interp(t, tk, vel[:, j])
                env[:, 4 + j] = np.interp(t, tk, acc[:, j])
    if drilling is not None:
        start = np.repeat(reference.hold_start_s, substeps)
        since = t - start
        active = np.isfinite(start) & (since >= 0.0)
        since = np.where(active, since, 0.0)
        env[:, 6] = np.where(active, drilling.displacement(since), 0.0)
        env[:, 7] = np.where(active, drilling.velocity(since), 0.0)
        env[:, 8] = np.where(active, drilling.acceleration(since), 0.0)
    return env.reshape(n, substeps, 9)
