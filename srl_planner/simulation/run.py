"""One closed-loop run of the coupled arm: measure, control, allocate, integrate, every 1.5 kHz tick.

Tick ``k`` (time ``t_k``): the plant's state gives the :class:`Measurement` (load-cell force,
joint state, line pressures, mount); the controller returns its joint torque demand; the
four-clutch allocation (:class:`~srl_planner.actuation.allocation.Allocator`, exact backend,
rate limit of the clutch lag, motor budget) turns it into cylinder forces; they are the
clutch force commands (or the references of a line loop, :class:`LineLoopController`), held
over ``[t_k, t_k+1)`` while the plant integrates.

The allocation runs through :class:`~srl_planner.actuation.allocation.TickAllocator`, the
allocator's float fast path (no ``Allocation`` record per tick), checked against
``Allocator.allocate`` tick by tick in the tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..actuation.allocation import Allocator, TickAllocator
from .controllers import ForceController, Measurement
from .plant import CoupledArm
from .reference import ContactReference

__all__ = ["Run", "simulate", "DIVERGED_N", "CONTACT_MADE_N"]

CONTACT_MADE_N = 1.0  # [N] contact counts as made once the load cell first reads this much
DIVERGED_N = 1e4  # [N] a normal force this large ends the run as diverged
_GROWTH = 3.0  # RMS error of the last quarter of the hold over its second quarter that marks divergence


@dataclass(frozen=True)
class Run:
    """Time series of one run on the reference's grid (read-only arrays, N samples).

    Attributes:
        controller: the controller's name.
        reference: the plan on the grid.
        force_N: load-cell normal force [N]; q, v: joint state; pressure_Pa: (N, 4) line pressures;
        tau_demand_Nm: (N, 2) controller demand; allocated_N: (N, 4) cylinder forces of the
        allocation; command_N: (N, 4) clutch force commands; line_force_N: (N, 4) line forces on
        the pulleys [N]; diverged: the run stopped early (force beyond :data:`DIVERGED_N` or not finite).

    """

    controller: str
    reference: ContactReference
    force_N: np.ndarray
    q: np.ndarray
    v: np.ndarray
    pressure_Pa: np.ndarray
    tau_demand_Nm: np.ndarray
    allocated_N: np.ndarray
    command_N: np.ndarray
    line_force_N: np.ndarray
    diverged: bool

    @property
    def error_N(self) -> np.ndarray:
        """Load-cell force minus reference [N]."""
        return self.force_N - self.reference.force_N

    def band_N(self, mask: np.ndarray | None = None) -> tuple[float, float]:
        """(below, above): min and max of the error over ``mask`` (default: the measured window) [N]."""
        e = self.error_N[self._mask(mask)]
        return float(np.min(e)), float(np.max(e))

    def rms_N(self, mask: np.ndarray | None = None) -> float:
        """RMS error over ``mask`` (default: the measured window) [N]."""
        e = self.error_N[self._mask(mask)]
        return float(np.sqrt(np.mean(e * e)))

    def min_force_N(self, mask: np.ndarray | None = None) -> float:
        """Least load-cell force over ``mask`` (default: the measured window) [N]."""
        return float(np.min(self.force_N[self._mask(mask)]))

    @property
    def contact_lost_s(self) -> float | None:
        """First time [s] the force drops to zero after reaching :data:`CONTACT_MADE_N`, or ``None``.

        Counted while the plan pushes at least :data:`CONTACT_MADE_N` (not at the end of a release).
        """
        f, ref = self.force_N, self.reference.force_N
        made = np.flatnonzero(f >= CONTACT_MADE_N)
        if made.size == 0:
            return None
        lost = np.flatnonzero((f[made[0] :] <= 0.0) & (ref[made[0] :] >= CONTACT_MADE_N))
        return None if lost.size == 0 else float(self.reference.t_s[made[0] + lost[0]])

    @property
    def stable(self) -> bool:
        """Not diverged, no contact loss in the second half of the holds, no growing error over the holds.

        A task with next to no hold (fewer than 8 samples: a stroke, a press and release), whose reference
        moves all along, has no settled error to compare: it is stable unless it loses the contact while the
        plan pushes (:attr:`contact_lost_s`).
        """
        if self.diverged or not np.all(np.isfinite(self.force_N)):
            return False
        idx = np.flatnonzero(self.reference.hold)
        if idx.size < 8:
            return self.contact_lost_s is None
        n = idx.size
        late = idx[n // 2 :]
        if np.any((self.force_N[late] <= 0.0) & (self.reference.force_N[late] > 0.0)):
            return False
        e = self.error_N
        second = math.sqrt(float(np.mean(e[idx[n // 4 : n // 2]] ** 2)))
        last = math.sqrt(float(np.mean(e[idx[3 * n // 4 :]] ** 2)))
        return last <= _GROWTH * max(second, 1e-6)

    def _mask(self, mask: np.ndarray | None) -> np.ndarray:
        m = self.reference.window if mask is None else np.asarray(mask, dtype=bool)
        if not np.any(m):
            m = self.reference.hold if np.any(self.reference.hold) else np.ones_like(m)
        return m


def simulate(
    plant: CoupledArm,
    controller: ForceController,
    reference: ContactReference,
    env: np.ndarray,
    *,
    allocator: Allocator | None = None,
) -> Run:
    """Run ``controller`` on ``plant`` over ``reference`` with the environment rows ``env`` (N, substeps, 8).

    The run starts from the plan's state at the first sample, every line in static
    equilibrium at the allocation of the first planned torques.
    """
    n = len(reference)
    if env.shape != (n, plant.options.substeps, 9):
        raise ValueError(f"env must have shape {(n, plant.options.substeps, 9)}, got {env.shape}")
    env = np.array(env)
    env.setflags(write=False)
    env_list = env.tolist()
    fast = TickAllocator(allocator or Allocator(plant.params, dt_s=plant.dt_s))
    start = fast.allocate(float(reference.tau_Nm[0, 0]), float(reference.tau_Nm[0, 1]))
    z = plant.initial_state(reference.q[0], reference.v[0], np.array(start))
    pos, _ = plant.kinematics(z[0:2])
    anchor = float(pos[1] + env[0, 0, 1])
    F = np.zeros(n)
    P, TAU, ALLOC, CMD = np.zeros((n, 4)), np.zeros((n, 2)), np.zeros((n, 4)), np.zeros((n, 4))
    Z = np.zeros((n, plant.n))
    controller.reset()
    line_loop = getattr(controller, "clutch_force_command_N", None)
    t = reference.t_s.tolist()
    mount = [np.ascontiguousarray(env[:, 0, c : c + 2]) for c in (0, 2, 4)]  # offset, velocity, acceleration
    offset, velocity, acceleration = mount
    for a in mount:
        a.setflags(write=False)
    command = np.array(start)
    diverged = False
    last = n
    for k in range(n):
        rows = env_list[k]
        try:
            forces = plant.contact_forces(z, rows[0], anchor)
            outputs = plant.outputs(z, forces)  # its pressures here, its torques for the step
        except (ValueError, OverflowError):  # a state no longer finite (its posture indexes the step matrices)
            if np.all(np.isfinite(z)):
                raise
            diverged, last = True, k  # this tick has no figures
            break
        f_n = forces[0]
        Z[k], F[k] = z, f_n
        P[k] = plant.pressure_Pa(z, command) if plant.ideal else outputs[1][4:8]
        m = Measurement(t[k], Z[k, 0:2], Z[k, 2:4], f_n, P[k], offset[k], velocity[k], acceleration[k])
        tau = controller.joint_torque_demand(m)
        TAU[k] = tau
        alloc = fast.allocate(float(tau[0]), float(tau[1]))
        ALLOC[k] = alloc
        command = alloc if line_loop is None else line_loop(m, alloc)
        CMD[k] = command
        z, anchor = plant.advance(z, command, rows, anchor, forces, outputs)
        if not abs(f_n) < DIVERGED_N or (k % 64 == 0 and not np.all(np.isfinite(z))):
            diverged, last = True, k + 1
            break
    LINE = Z @ plant.K2.T if not plant.ideal else CMD.copy()
    Q, V = Z[:, 0:2].copy(), Z[:, 2:4].copy()
    if diverged:
        for a in (Q, V, P, TAU, ALLOC, CMD, LINE):
            a[last:] = np.nan
        F[last:] = np.nan
    arrays = {}
    for name, a in (("q", Q), ("v", V), ("force_N", F), ("pressure_Pa", P), ("tau_demand_Nm", TAU)):
        a.setflags(write=False)
        arrays[name] = a
    for name, a in (("allocated_N", ALLOC), ("command_N", CMD), ("line_force_N", LINE)):
        a.setflags(write=False)
        arrays[name] = a
    return Run(controller=controller.name, reference=reference, diverged=diverged, **arrays)
