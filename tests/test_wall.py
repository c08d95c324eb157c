"""Links out of the wall over the whole motion: the free-space pre-check against closed forms, and its verdicts.

Nothing here builds a solver: a task no motion can do outside the wall is answered before any build.
"""

import math

import numpy as np
import pytest

from srl_planner.core.limits import Limit, Violation
from srl_planner.planning import DEFAULT_Q_REST, Phase, PhaseKind, Planner, PlanningProblem
from srl_planner.planning.clearance import GRID_STEP_RAD, least_crossing
from srl_planner.planning.verify import WALL_WHERE

R, P, H, RE = PhaseKind.REACH, PhaseKind.PRESS, PhaseKind.HOLD, PhaseKind.RELEASE
WALL_M = 0.43  # [m] the shipped panel tasks' wall: 0.55 m from the pelvis, the shoulder axis 0.12 m ahead of it


def _high_contact(arm, q1_rad: float) -> float:
    """Contact height [m] on the 0.43 m wall whose elbow-down posture has the shoulder at ``q1_rad``."""
    l1, l2 = arm.chain.l1, arm.chain.l2
    # The forearm closes the gap to the wall: l1 cos q1 + l2 cos(phi) = wall, phi the forearm's angle.
    phi = math.acos((WALL_M - l1 * math.cos(q1_rad)) / l2)
    return l1 * math.sin(q1_rad) + l2 * math.sin(phi)


def test_a_contact_above_the_wall_band_is_unreachable_through_free_space(arm):
    """Shoulder at +33° on the contact, at rest below the hip: every motion passes q1 = 0.

    The elbow is l1 cos q1 forward of the shoulder, past the 0.43 m wall for |q1| < acos(0.43 / 0.45)
    = 17.1°; the least-deep crossing is at q1 = 0 with the forearm folded back: l1 - wall = 0.02 m.
    """
    up = _high_contact(arm, math.radians(33.0))
    down, _ = arm.inverse_kinematics([WALL_M, up])
    assert down.within_range and math.degrees(down.q[0]) == pytest.approx(33.0, abs=1e-6)
    phases = (Phase(R, 1.2), Phase(P, 0.3, 20.0), Phase(H, 1.0, 20.0), Phase(RE, 1.0))
    problem = PlanningProblem(phases, WALL_M, up, 0.5)
    out = Planner(arm, knots_per_second=20.0).solve(problem)
    assert not out.feasible and out.trajectory is None and not out.stats.cached
    (wall,) = out.violations
    assert wall.limit is Limit.WALL_COLLISION and wall.where == WALL_WHERE[0] and wall.unit == "m"
    assert wall.value == pytest.approx(arm.chain.l1 - WALL_M, abs=1e-5) and wall.bound == 0.0
    assert wall.time_s is None and wall.time_span_s == pytest.approx((0.0, 1.2))  # during the reach
    assert "upper and lower link at the elbow wall_collision would need 0.02 m during t = 0.00-1.20 s" in wall.message()
    assert "q = (0.0," in out.notes[0] or "q = (-0.0," in out.notes[0]


def test_the_least_crossing_of_the_end_effector_matches_its_closed_form(arm):
    """From the forearm hanging down to a contact with the forearm up, the forearm must point forward once.

    Its angle q1 + q2 lies in [q1 - 30°, q1 + 150°] (the elbow's range), so it cannot turn round
    backwards: with the forearm horizontal the end-effector is l1 cos q1 + l2 forward, least at the
    shoulder's lower stop. The least-deep crossing is ``l1 cos(lower) + l2 - wall`` = 0.174 m, there.
    """
    lower = float(arm.lower[0])
    expected = arm.chain.l1 * math.cos(lower) + arm.chain.l2 - WALL_M
    hanging = np.array([-1.15, -0.4])  # the forearm pointing down (q1 + q2 = -88.8°)
    q_contact = arm.inverse_kinematics([WALL_M, 0.25])[0]
    assert q_contact.within_range and q_contact.q.sum() > 0.5  # the forearm up
    crossing = least_crossing(arm, WALL_M, hanging, q_contact.q)
    assert crossing is not None and crossing.where == WALL_WHERE[1]
    assert crossing.depth_m == pytest.approx(expected, abs=1e-4)
    assert crossing.q[0] == pytest.approx(lower, abs=GRID_STEP_RAD) and crossing.q.sum() == pytest.approx(0, abs=0.02)
    # The folded rest posture (forearm up) reaches the same contact without entering the wall.
    assert least_crossing(arm, WALL_M, np.array(DEFAULT_Q_REST), q_contact.q) is None


def test_the_only_in_range_contact_posture_in_the_wall_is_named_with_its_time(arm):
    """Wall 0.43 m, elbow-down posture with the elbow 2 cm past it while holding: exact, at the contact's first knot."""
    q1 = math.radians(-8.0)  # elbow at 0.4456 m: 0.0156 m past the wall
    up = _high_contact(arm, q1)
    problem = PlanningProblem((Phase(R, 1.0), Phase(P, 0.3, 10.0), Phase(H, 0.5, 10.0)), WALL_M, up, 0.5)
    out = Planner(arm, knots_per_second=20.0).solve(problem)
    assert not out.feasible and out.trajectory is None
    (wall,) = out.violations
    assert wall.where == WALL_WHERE[0] and wall.time_s == pytest.approx(1.0)
    assert wall.value == pytest.approx(arm.chain.l1 * math.cos(q1) - WALL_M, abs=1e-9)


def test_the_default_rest_posture_is_behind_every_shipped_panel_wall(arm):
    ee = arm.forward_kinematics(DEFAULT_Q_REST)
    elbow = arm.chain.l1 * math.cos(DEFAULT_Q_REST[0])
    assert max(ee[0], elbow) < WALL_M - 0.1  # 0.148 m behind, more than the shipped sways (1 cm)
    assert arm.in_range(DEFAULT_Q_REST)


def test_a_time_span_violation_says_when_and_serialises():
    v = Violation(Limit.WALL_COLLISION, WALL_WHERE[0], 0.02, 0.0, None, "m", time_span_s=(0.0, 1.2))
    assert v.message().endswith("would need 0.02 m during t = 0.00-1.20 s (limit 0 m)")
    assert v.to_json()["time_span_s"] == [0.0, 1.2] and v.to_json()["time_s"] is None
    assert "time_span_s" not in Violation(Limit.REACH, "contact", 1.0, 0.9, 1.0, "m").to_json()


def test_a_free_staircase_means_connected_as_the_labelling_says():
    """The clearance screen's shortcut (a free 4-connected staircase) never calls connected what labelling would not."""
    from scipy import ndimage

    from srl_planner.planning.clearance import _connected, _staircase_free

    rng = np.random.default_rng(11)
    shortcut = 0
    for trial in range(300):
        shape = tuple(rng.integers(2, 40, size=2))
        free = rng.random(shape) < rng.uniform(0.4, 0.95)
        a = tuple(int(rng.integers(0, n)) for n in shape)
        b = tuple(int(rng.integers(0, n)) for n in shape)
        labels, _ = ndimage.label(free)
        truth = bool(free[a] and free[b] and labels[a] == labels[b])
        assert _connected(free, a, b) == truth, (trial, a, b)
        if free[a] and free[b] and _staircase_free(free, a, b):
            shortcut += 1
            assert truth, (trial, a, b)
    assert shortcut > 30  # the shortcut was taken often enough to be tested
    diagonal = np.eye(12, dtype=bool)  # joined only corner to corner: not 4-connected
    assert not _staircase_free(diagonal, (0, 0), (11, 11)) and not _connected(diagonal, (0, 0), (11, 11))
    diagonal[1:, :-1] |= np.eye(11, dtype=bool)  # the staircase below the diagonal opened
    assert _staircase_free(diagonal, (0, 0), (11, 11)) and _connected(diagonal, (0, 0), (11, 11))
