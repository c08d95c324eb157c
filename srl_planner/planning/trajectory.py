"""The planned motion of the arm: the one result object every later layer reads."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError
from ..core.phases import PhaseKind

__all__ = ["Trajectory"]


@dataclass(frozen=True)
class Trajectory:
    """Arm motion on a time grid (N knots), in the arm plane.

    Attributes:
        t: (N,) time [s].
        q: (N, 2) joint angles [rad].
        v: (N, 2) joint velocities [rad/s].
        a: (N, 2) joint accelerations [rad/s²].
        tau: (N, 2) joint torques [N·m].
        force_on_env: (N, 2) force the end-effector exerts on the environment, (forward, up) [N].
        phase: (N,) object array of each knot's :class:`~srl_planner.core.phases.PhaseKind`
            (a ``StrEnum``: ``traj.phase == "hold"`` compares with the task files' spelling).
        mount_offset: (N, 2) mount displacement from its standing place, (forward, up) [m].
        mount_acceleration: (N, 2) mount acceleration, (forward, up) [m/s²].
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    force_on_env: np.ndarray
    phase: np.ndarray
    mount_offset: np.ndarray
    mount_acceleration: np.ndarray

    def __post_init__(self) -> None:
        n = np.asarray(self.t).shape[0]
        for name in ("t", "q", "v", "a", "tau", "force_on_env", "phase", "mount_offset", "mount_acceleration"):
            if name == "phase":
                labels = np.asarray(self.phase, dtype=object).ravel()
                known = {k.value for k in PhaseKind}
                if not all(str(p) in known for p in labels):
                    raise InputError(f"Trajectory.phase holds labels outside {sorted(known)}")
                arr = np.array([PhaseKind(str(p)) for p in labels], dtype=object)
            else:
                arr = np.array(getattr(self, name), dtype=float, copy=True)
            expected = (n,) if name in ("t", "phase") else (n, 2)
            if arr.shape != expected:
                raise InputError(f"Trajectory.{name} must have shape {expected}, got {arr.shape}")
            if name != "phase" and not np.all(np.isfinite(arr)):
                raise InputError(f"Trajectory.{name} has non-finite values")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def duration_s(self) -> float:
        """Total duration [s]."""
        return float(self.t[-1] - self.t[0])

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def velocity_peaks(self) -> tuple[np.ndarray, np.ndarray]:
        """(2,) largest ``|v|`` over the whole motion per joint [rad/s], and (2,) when [s].

        Between knots the planned angles are cubic, so the velocity is the quadratic
        ``v_k + a_k dt + j_k dt²/2`` whose jerk ``j_k = 2 (v_{k+1} - v_k - h a_k) / h²`` meets the next
        knot's velocity; its extreme inside the interval is at ``dt = -a_k / j_k``. The knots alone
        would miss a plan that keeps its knots at the limit and exceeds it in between.
        """
        t, v, a = self.t, self.v, self.a
        h = np.diff(t)[:, None]
        jerk = 2.0 * (v[1:] - v[:-1] - h * a[:-1]) / h**2
        with np.errstate(divide="ignore", invalid="ignore"):
            dt = np.where(jerk != 0.0, -a[:-1] / jerk, -1.0)
        inside = (dt > 0.0) & (dt < h)
        vertex = np.where(inside, np.abs(v[:-1] + a[:-1] * dt + jerk * dt**2 / 2), -np.inf)
        at_knots = np.abs(v)
        peaks, times = np.empty(2), np.empty(2)
        for j in range(2):
            k, i = int(np.argmax(at_knots[:, j])), int(np.argmax(vertex[:, j])) if len(t) > 1 else 0
            if len(t) > 1 and vertex[i, j] > at_knots[k, j]:
                peaks[j], times[j] = vertex[i, j], t[i] + dt[i, j]
            else:
                peaks[j], times[j] = at_knots[k, j], t[k]
        return peaks, times
