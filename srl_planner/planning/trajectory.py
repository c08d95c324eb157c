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
