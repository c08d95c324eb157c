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

from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError
from ..core.errors import finite_in_range as _finite
from ..core.phases import FORCE_PHASES, MAX_DURATION_S, MAX_FORCE_N, MIN_DURATION_S, PhaseKind, phase_sequence_problem
from ..model.geometry import MountMotion

__all__ = ["PhaseKind", "Phase", "MountMotion", "PlanningProblem", "MAX_FORCE_N", "MAX_DURATION_S"]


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
        if self.kind in FORCE_PHASES and self.force_N <= 0.0:
            raise InputError(f"{name}.force_N = {self.force_N:g} N must be positive (0, {MAX_FORCE_N:g}] N")
        if self.kind is PhaseKind.STROKE:
            if self.to_up_m is None:
                raise InputError("stroke.to_up_m is required: the target contact height [m]")
            object.__setattr__(self, "to_up_m", _finite("stroke.to_up_m", self.to_up_m, -5.0, 5.0))
        elif self.to_up_m is not None:
            raise InputError(f"{name}.to_up_m is only allowed for a stroke phase, got {self.to_up_m!r}")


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
        if self.initial_force_N is not None:
            force = _finite("initial_force_N", self.initial_force_N, 0.0, MAX_FORCE_N)
            if force <= 0.0:
                raise InputError(f"initial_force_N = {force:g} N must be positive (0, {MAX_FORCE_N:g}] N")
            object.__setattr__(self, "initial_force_N", force)
        problem = phase_sequence_problem(
            [p.kind for p in phases], [p.force_N for p in phases], initial_force_N=self.initial_force_N
        )
        if problem is not None:
            i, key, message = problem
            raise InputError(f"phases[{i}]{'.force_N' if key == 'force_N' else ''}: {message}")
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
