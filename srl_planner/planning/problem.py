"""A wall-force task as the planner sees it, independently of task files.

Coordinates are arm-plane (forward, up) [m] from the shoulder axis when the
wearer stands still. The wall is the plane ``forward = wall_forward_m``, fixed
in the world and facing the wearer; the arm pushes on it along +forward. When
the mount sways (:class:`MountMotion`), the wall moves relative to the mount.

Phase sequence: ``REACH`` first (free motion from rest at ``q_rest`` to the
contact point, ending at rest on the wall with zero force), then optionally
``PRESS`` (normal force ramped from 0 to ``force_N``), any number of ``HOLD``
(force held) and ``STROKE`` (slide to ``to_up_m`` at constant normal force,
paying Coulomb friction), and optionally a final ``RELEASE`` (force ramped to
zero in the first half, free return to ``q_rest`` at rest in the second half).

A task may instead start in contact (``initial_force_N`` set): at rest on the
contact point, already pushing ``initial_force_N``; its first phase is then a
``HOLD``, ``STROKE`` or ``RELEASE`` at that force (a receding-horizon window,
the reference contact-hold problem).

Panel (``panel_mass_kg > 0``): the end-effector pad presses a panel onto the
wall. The panel's weight is carried by the pad's contact alone (the wall is
taken as carrying only the normal force, the conservative case), so in the
sticking phases the arm pushes the panel up with its weight ``m g`` and the
pad's friction cone must hold it: ``m g <= friction * F_n``. The wearer hands
the panel over while the force ramps up: the carried weight ramps in
proportion to the normal force during ``PRESS`` (and out during ``RELEASE``).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["PhaseKind", "Phase", "MountMotion", "PlanningProblem", "MAX_FORCE_N", "MAX_DURATION_S"]

MAX_FORCE_N = 1000.0  # [N] input sanity bound on normal forces (far above the arm's capability)
MAX_DURATION_S = 60.0  # [s] longest phase accepted
MIN_DURATION_S = 0.01  # [s] shortest phase accepted


class PhaseKind(enum.Enum):
    """What the arm does during a phase."""

    REACH = "reach"
    PRESS = "press"
    HOLD = "hold"
    STROKE = "stroke"
    RELEASE = "release"


def _finite(name: str, value, lo: float = -math.inf, hi: float = math.inf) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x) or not (lo <= x <= hi):
        raise InputError(f"{name} = {value!r} is outside the allowed range [{lo:g}, {hi:g}]")
    return x


@dataclass(frozen=True)
class Phase:
    """One phase of a task.

    Attributes:
        kind: the phase kind.
        duration_s: duration [s], in [0.01, 60].
        force_N: normal force [N] pushed into the wall: the ramp target of
            ``PRESS``, the held force of ``HOLD`` and ``STROKE`` (each equal to the
            force at the end of the phase before); ignored by ``REACH`` and ``RELEASE``.
        to_up_m: ``STROKE`` only: target contact height [m], arm-plane up from the shoulder axis.

    """

    kind: PhaseKind
    duration_s: float
    force_N: float = 0.0
    to_up_m: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.kind, PhaseKind):
            raise InputError(f"Phase.kind must be a PhaseKind, got {self.kind!r}")
        name = self.kind.value
        object.__setattr__(
            self, "duration_s", _finite(f"{name}.duration_s", self.duration_s, MIN_DURATION_S, MAX_DURATION_S)
        )
        object.__setattr__(self, "force_N", _finite(f"{name}.force_N", self.force_N, 0.0, MAX_FORCE_N))
        if self.kind in (PhaseKind.PRESS, PhaseKind.HOLD, PhaseKind.STROKE) and self.force_N <= 0.0:
            raise InputError(f"{name}.force_N = {self.force_N:g} N must be positive (0, {MAX_FORCE_N:g}] N")
        if self.kind is PhaseKind.STROKE:
            if self.to_up_m is None:
                raise InputError("stroke.to_up_m is required: the target contact height [m]")
            object.__setattr__(self, "to_up_m", _finite("stroke.to_up_m", self.to_up_m, -5.0, 5.0))
        elif self.to_up_m is not None:
            raise InputError(f"{name}.to_up_m is only allowed for a stroke phase, got {self.to_up_m!r}")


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
            object.__setattr__(self, name, _finite(f"mount_motion.{name}", getattr(self, name), 0.0, hi))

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


_CONTACT_AFTER = {
    PhaseKind.PRESS: (PhaseKind.REACH,),
    PhaseKind.HOLD: (PhaseKind.PRESS, PhaseKind.HOLD, PhaseKind.STROKE),
    PhaseKind.STROKE: (PhaseKind.PRESS, PhaseKind.HOLD, PhaseKind.STROKE),
    PhaseKind.RELEASE: (PhaseKind.PRESS, PhaseKind.HOLD, PhaseKind.STROKE),
}


@dataclass(frozen=True)
class PlanningProblem:
    """A wall-force task for :class:`~srl_planner.planning.ocp.Planner`.

    Attributes:
        phases: the phase sequence (see the module docstring for the allowed order).
        wall_forward_m: forward coordinate [m] of the wall plane, in (0, 5].
        contact_up_m: contact height [m] (arm-plane up from the shoulder axis), in [-5, 5].
        friction: Coulomb friction coefficient of the pad's contact, in [0, 5].
        panel_mass_kg: mass of a panel the contact carries [kg], in [0, 50]; not with a stroke.
        mount_motion: prescribed mount sway.
        q_rest: rest posture (q1, q2) [rad] the task starts (and a release ends) at;
            ``None``: the planner's default rest posture.
        initial_force_N: ``None`` (the task starts at rest at ``q_rest``), or the normal force [N],
            in (0, 1000], the task starts pushing with, at rest on the contact point.

    """

    phases: tuple[Phase, ...]
    wall_forward_m: float
    contact_up_m: float
    friction: float
    panel_mass_kg: float = 0.0
    mount_motion: MountMotion = MountMotion()
    q_rest: tuple[float, float] | None = None
    initial_force_N: float | None = None

    def __post_init__(self) -> None:
        phases = tuple(self.phases)
        object.__setattr__(self, "phases", phases)
        if not phases:
            raise InputError("phases must contain at least one phase (a reach)")
        for i, phase in enumerate(phases):
            if not isinstance(phase, Phase):
                raise InputError(f"phases[{i}] must be a Phase, got {phase!r}")
        force = 0.0
        if self.initial_force_N is not None:
            force = _finite("initial_force_N", self.initial_force_N, 0.0, MAX_FORCE_N)
            if force <= 0.0:
                raise InputError(f"initial_force_N = {force:g} N must be positive (0, {MAX_FORCE_N:g}] N")
            object.__setattr__(self, "initial_force_N", force)
            if phases[0].kind not in (PhaseKind.HOLD, PhaseKind.STROKE, PhaseKind.RELEASE):
                raise InputError(
                    f"phases[0] of a task starting in contact must be a hold, stroke or release, "
                    f"got {phases[0].kind.value}"
                )
            if phases[0].kind is not PhaseKind.RELEASE and abs(phases[0].force_N - force) > 1e-9:
                raise InputError(
                    f"phases[0].force_N = {phases[0].force_N:g} N must equal initial_force_N ({force:g} N)"
                )
        elif phases[0].kind is not PhaseKind.REACH:
            raise InputError(f"phases[0] must be a reach (free motion from rest), got {phases[0].kind.value}")
        for i, phase in enumerate(phases[1:], start=1):
            before = phases[i - 1].kind
            if phase.kind is PhaseKind.REACH:
                raise InputError(f"phases[{i}]: a reach is only allowed as the first phase")
            if before is PhaseKind.RELEASE:
                raise InputError(f"phases[{i}]: nothing may follow a release (it ends at rest off the wall)")
            if before not in _CONTACT_AFTER[phase.kind]:
                allowed = ", ".join(k.value for k in _CONTACT_AFTER[phase.kind])
                raise InputError(f"phases[{i}]: a {phase.kind.value} must follow one of: {allowed}; got {before.value}")
            if phase.kind is PhaseKind.PRESS:
                force = phase.force_N
            elif phase.kind in (PhaseKind.HOLD, PhaseKind.STROKE) and abs(phase.force_N - force) > 1e-9:
                raise InputError(
                    f"phases[{i}].force_N = {phase.force_N:g} N must equal the force reached before it ({force:g} N)"
                )
        object.__setattr__(self, "wall_forward_m", _finite("wall_forward_m", self.wall_forward_m, 1e-3, 5.0))
        object.__setattr__(self, "contact_up_m", _finite("contact_up_m", self.contact_up_m, -5.0, 5.0))
        object.__setattr__(self, "friction", _finite("friction", self.friction, 0.0, 5.0))
        object.__setattr__(self, "panel_mass_kg", _finite("panel_mass_kg", self.panel_mass_kg, 0.0, 50.0))
        if not isinstance(self.mount_motion, MountMotion):
            raise InputError(f"mount_motion must be a MountMotion, got {self.mount_motion!r}")
        if self.panel_mass_kg > 0.0 and any(p.kind is PhaseKind.STROKE for p in phases):
            raise InputError("panel_mass_kg must be 0 for a task with a stroke (a carried panel is not slid)")
        if self.q_rest is not None:
            q = np.asarray(self.q_rest, dtype=float)
            if q.shape != (2,) or not np.all(np.isfinite(q)):
                raise InputError(f"q_rest must be two finite angles [rad], got {self.q_rest!r}")
            object.__setattr__(self, "q_rest", (float(q[0]), float(q[1])))

    @property
    def duration_s(self) -> float:
        """Total duration [s]."""
        return float(sum(p.duration_s for p in self.phases))

    @property
    def structure(self) -> tuple[PhaseKind, ...]:
        """Phase kinds in order."""
        return tuple(p.kind for p in self.phases)
