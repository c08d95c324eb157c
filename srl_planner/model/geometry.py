"""Where the task is in the arm's plane, and how the mount moves.

A task gives the wall's horizontal distance from the wearer's pelvis frame and the
contact height above the ground; the arm works in its own plane from the shoulder
axis (``srl_mount``: forward, up) [m]. With the shoulder axis ``mount.forward_m``
ahead of the pelvis frame and ``mount_height_m`` above the ground (the wearer model
standing, :attr:`srl_planner.model.wearer.Wearer.mount_height_m`)::

    wall_forward_m = wall_distance_m - mount.forward_m
    contact_up_m   = height_m - mount_height_m

The mount (pelvis) sways sinusoidally over the whole task (:class:`MountMotion`),
``offset(t) = (A_f, A_u) sin(2 pi f t)`` from its standing place.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import finite_in_range

__all__ = ["ArmPlane", "MountMotion", "arm_plane", "arm_plane_point", "gravity_m_s2"]


@dataclass(frozen=True)
class ArmPlane:
    """The shoulder axis's place on the standing wearer.

    Attributes:
        mount_forward_m: shoulder axis ahead of the pelvis frame [m] (``mount.forward_m``).
        mount_height_m: shoulder axis above the ground [m].
    """

    mount_forward_m: float
    mount_height_m: float

    def wall_forward_m(self, wall_distance_m: float) -> float:
        """The wall plane's forward coordinate [m] from the shoulder axis."""
        return wall_distance_m - self.mount_forward_m

    def up_m(self, height_m: float) -> float:
        """A height above the ground [m] as arm-plane up from the shoulder axis [m]."""
        return height_m - self.mount_height_m

    def point(self, wall_distance_m: float, height_m: float) -> np.ndarray:
        """(forward, up) [m] of the wall contact at ``height_m``, from the shoulder axis."""
        return np.array([self.wall_forward_m(wall_distance_m), self.up_m(height_m)])


def arm_plane(wearer) -> ArmPlane:
    """The :class:`ArmPlane` of a :class:`~srl_planner.model.wearer.Wearer` (its arm's mount)."""
    return ArmPlane(mount_forward_m=float(wearer.arm.params.mount.forward_m), mount_height_m=wearer.mount_height_m)


def arm_plane_point(wearer, wall_distance_m: float, height_m: float) -> np.ndarray:
    """(forward, up) [m] from the shoulder axis of a contact ``height_m`` up a wall ``wall_distance_m`` ahead."""
    return arm_plane(wearer).point(wall_distance_m, height_m)


def gravity_m_s2(arm) -> float:
    """Gravity magnitude [m/s²] of the arm's Pinocchio model (acting along -up)."""
    return float(-arm.model.gravity.linear[2])


@dataclass(frozen=True)
class MountMotion:
    """Prescribed sinusoidal sway of the mount (pelvis) over the whole task.

    ``offset(t) = (A_f, A_u) sin(2 pi f t)`` [m], starting at the standing place.

    Attributes:
        forward_amplitude_m: forward amplitude A_f [m], in [0, 0.2].
        up_amplitude_m: up amplitude A_u [m], in [0, 0.2].
        frequency_Hz: sway frequency f [Hz], in [0, 5].
    """

    forward_amplitude_m: float = 0.0
    up_amplitude_m: float = 0.0
    frequency_Hz: float = 0.0

    def __post_init__(self) -> None:
        for name, hi in (("forward_amplitude_m", 0.2), ("up_amplitude_m", 0.2), ("frequency_Hz", 5.0)):
            object.__setattr__(self, name, finite_in_range(f"mount_motion.{name}", getattr(self, name), 0.0, hi))

    @classmethod
    def from_task(cls, task) -> MountMotion:
        """The sway of a :class:`~srl_planner.tasks.Task` (its ``[wearer]`` table)."""
        w = task.wearer
        return cls(
            forward_amplitude_m=w.sway_amplitude_m,
            up_amplitude_m=w.sway_vertical_amplitude_m,
            frequency_Hz=w.sway_frequency_Hz,
        )

    @property
    def amplitude_m(self) -> np.ndarray:
        """(forward, up) amplitudes [m]."""
        return np.array([self.forward_amplitude_m, self.up_amplitude_m])

    @property
    def omega_rad_s(self) -> float:
        """Angular frequency [rad/s]."""
        return 2.0 * math.pi * self.frequency_Hz

    def position(self, t) -> np.ndarray:
        """Mount offset (forward, up) [m] at times ``t`` [s] -> shape (..., 2)."""
        t = np.asarray(t, dtype=float)[..., None]
        return self.amplitude_m * np.sin(self.omega_rad_s * t)

    def velocity(self, t) -> np.ndarray:
        """Mount velocity (forward, up) [m/s] at ``t`` [s]."""
        t = np.asarray(t, dtype=float)[..., None]
        return self.amplitude_m * self.omega_rad_s * np.cos(self.omega_rad_s * t)

    def acceleration(self, t) -> np.ndarray:
        """Mount acceleration (forward, up) [m/s²] at ``t`` [s]."""
        t = np.asarray(t, dtype=float)[..., None]
        return -self.amplitude_m * self.omega_rad_s**2 * np.sin(self.omega_rad_s * t)
