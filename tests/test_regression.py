"""Feasibility regression: every task in tasks/ gets its expected verdict, the feasible tasks'
peak joint torques, line pressures and clutch torques stay at their golden values, and their
joint torques equal an independent closed-form computation (so the golden file is not its own oracle).

Golden tolerance: |new - old| <= abs + 1e-3 |old| with abs = 1e-3 N·m (joint torque),
100 Pa (pressure), 1e-4 N·m (clutch torque); see srl_planner.commands.check.compare_with_golden.
Regenerate after a deliberate model change with
``srl-plan check --write-golden tests/golden/peaks.json``.

The task library is planned once per session (the ``library`` fixture of conftest.py); every
test that needs it lives in this file so that ``pytest -n 2 --dist loadfile`` plans it once: the
panel task's force tracking on the coupled arm too (at the end).
"""

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from srl_planner.actuation.force_control import Controller
from srl_planner.commands.check import CheckRow, compare_with_golden
from srl_planner.core.phases import PhaseKind
from srl_planner.core.resources import tasks_dir
from srl_planner.design.sweep import Evaluator, evaluate_design
from srl_planner.pipeline import problem_from_task
from srl_planner.planning.trajectory import Trajectory
from srl_planner.report import limit_names
from srl_planner.report.tracking_plot import plot_force_tracking
from srl_planner.simulation.contact import DrillingVibration, WallContact
from srl_planner.simulation.controllers import ForceController, LineLoopController, LoadCellPI, Measurement
from srl_planner.simulation.plant import PlantOptions
from srl_planner.simulation.run import simulate
from srl_planner.tasks import task_files
from srl_planner.wearer.tracking import TrackingSetup, tracking_report

PAPER_BAND_TEST_N = 2.5  # [N] the load-cell loop's drilling band must stay within ±2.5 N (the paper: about ±2 N)


@pytest.fixture(scope="module", autouse=True)
def _library_cache(run_cache):
    """The library's cache folder (the run's) while this module's tests plan with its pipeline."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SRL_CACHE", run_cache)
        yield


GOLDEN = json.loads((Path(__file__).parent / "golden" / "peaks.json").read_text())
TASKS = [p.stem for p in task_files()]
G_M_S2 = 9.81  # [m/s²] gravity of the arm's Pinocchio model (Pinocchio's default; the URDF sets none)


@pytest.fixture(scope="module")
def rows(library):
    """The library as `srl-plan check` rows."""
    out = {}
    for name, result in library.results.items():
        expected = tuple(x.value for x in result.task.expect.limits)
        got = limit_names(result)
        out[name] = CheckRow(
            file=str(library.files[name]),
            task=name,
            expected="feasible" if result.task.expect.feasible else "infeasible",
            got="feasible" if result.feasible else "infeasible(" + ",".join(got) + ")",
            limits=tuple(got),
            match=result.feasible == result.task.expect.feasible and set(expected) <= set(got),
            error=None,
            time_s=result.solve_time_s,
            peaks=result.to_json()["peaks"],
        )
    return out


@pytest.mark.parametrize("task", TASKS)
def test_task_matches_its_expectation(rows, task):
    row = rows[task]
    assert row.match, f"{task}: expected {row.expected}, got {row.got}"


def test_peaks_match_golden_values(rows):
    problems = compare_with_golden(list(rows.values()), GOLDEN)
    assert not problems, "\n".join(problems)
    assert set(GOLDEN) == {t for t, r in rows.items() if r.got == "feasible"}


def test_a_moved_peak_is_reported_with_task_and_number(rows):
    row = rows["panel_hold_drilling"]
    moved = dict(row.peaks)
    moved["joint_torque_Nm"] = {**row.peaks["joint_torque_Nm"], "elbow": row.peaks["joint_torque_Nm"]["elbow"] * 1.01}
    problems = compare_with_golden([replace(row, peaks=moved)], GOLDEN)
    assert len(problems) == 1
    assert problems[0].startswith("panel_hold_drilling: joint_torque_Nm.elbow = ")


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf"), None, "12.0", True, 10**400])
def test_a_golden_value_that_is_not_a_finite_number_matches_nothing(rows, bad):
    row = rows["panel_hold_drilling"]
    golden = {row.task: {**GOLDEN[row.task], "clutch_torque_Nm": [bad, *GOLDEN[row.task]["clutch_torque_Nm"][1:]]}}
    problems = compare_with_golden([row], golden)
    assert problems == [f"{row.task}: clutch_torque_Nm[0] = {row.peaks['clutch_torque_Nm'][0]:.6g}, golden {bad!r}"]


# -- an independent oracle: the 2-link planar arm written out by hand -----------------------------
def _hand_model(params):
    """Link lengths, masses, centres of mass (mid-link) and inertias (thin rod m L²/12) from the parameters."""
    arm = params.arm
    l1, l2, m1, m2 = arm.link1_length_m, arm.link2_length_m, arm.link1_mass_kg, arm.link2_mass_kg
    return l1, l2, m1, m2, l1 / 2, l2 / 2, m1 * l1**2 / 12, m2 * l2**2 / 12


def _statics_by_hand(params, q, f):
    """tau = g(q) + J(q)^T f for the planar 2-link arm (forward, up), angles from the forward axis."""
    l1, l2, m1, m2, c1, c2, _, _ = _hand_model(params)
    q1, q12 = q[0], q[0] + q[1]
    g = (
        G_M_S2 * (m1 * c1 * math.cos(q1) + m2 * (l1 * math.cos(q1) + c2 * math.cos(q12))),
        G_M_S2 * m2 * c2 * math.cos(q12),
    )
    J = np.array(
        [
            [-l1 * math.sin(q1) - l2 * math.sin(q12), -l2 * math.sin(q12)],
            [l1 * math.cos(q1) + l2 * math.cos(q12), l2 * math.cos(q12)],
        ]
    )
    return np.array(g) + J.T @ np.asarray(f)


def _dynamics_by_hand(params, q, v, a, f, a_base):
    """M(q) a + C(q, v) v + the weights under gravity minus the mount's acceleration + J^T f."""
    l1, l2, m1, m2, c1, c2, i1, i2 = _hand_model(params)
    cos2, sin2 = math.cos(q[1]), math.sin(q[1])
    M = np.array(
        [
            [m1 * c1**2 + i1 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * cos2) + i2, m2 * (c2**2 + l1 * c2 * cos2) + i2],
            [m2 * (c2**2 + l1 * c2 * cos2) + i2, m2 * c2**2 + i2],
        ]
    )
    h = m2 * l1 * c2 * sin2
    coriolis = np.array([-h * (2 * v[0] * v[1] + v[1] ** 2), h * v[0] ** 2])
    field = np.array([-a_base[0], -G_M_S2 - a_base[1]])  # gravity seen from the accelerating mount
    q1, q12 = q[0], q[0] + q[1]
    Jc1 = np.array([[-c1 * math.sin(q1), 0.0], [c1 * math.cos(q1), 0.0]])
    Jc2 = np.array(
        [
            [-l1 * math.sin(q1) - c2 * math.sin(q12), -c2 * math.sin(q12)],
            [l1 * math.cos(q1) + c2 * math.cos(q12), c2 * math.cos(q12)],
        ]
    )
    weights = -(m1 * Jc1.T @ field + m2 * Jc2.T @ field)
    return M @ np.asarray(a) + coriolis + weights + _statics_by_hand(params, q, f) - _statics_by_hand(params, q, (0, 0))


def test_hand_formulas_agree_with_each_other():
    from srl_planner.core.params import SrlParams

    params = SrlParams.default()
    q, f = np.array([0.3, 0.9]), np.array([20.0, -4.0])
    np.testing.assert_allclose(_dynamics_by_hand(params, q, (0, 0), (0, 0), f, (0, 0)), _statics_by_hand(params, q, f))


FEASIBLE = sorted(GOLDEN)


@pytest.mark.parametrize("task", FEASIBLE)
def test_planned_torques_equal_the_closed_form(library, task):
    """Every knot of a feasible plan; the hold knots of a still wearer also by pure statics."""
    result = library.results[task]
    params = library.pipeline.params
    traj = result.trajectory
    for k in range(len(traj)):
        expected = _dynamics_by_hand(
            params, traj.q[k], traj.v[k], traj.a[k], traj.force_on_env[k], traj.mount_acceleration[k]
        )
        np.testing.assert_allclose(traj.tau[k], expected, rtol=0, atol=1e-6, err_msg=f"{task} knot {k}")
    hold = np.array([p is PhaseKind.HOLD for p in traj.phase])
    if result.task.wearer.motion == "still" and hold.any():
        assert np.abs(traj.v[hold]).max() < 1e-6 and np.abs(traj.a[hold]).max() < 1e-5  # held still on the wall
        for k in np.flatnonzero(hold):
            static = _statics_by_hand(params, traj.q[k], traj.force_on_env[k])
            np.testing.assert_allclose(traj.tau[k], static, rtol=0, atol=1e-5, err_msg=f"{task} hold knot {k}")


def test_pipeline_peaks_and_planner_verification_read_one_table(library):
    for name, result in library.results.items():
        if result.planner.verification is None:
            continue
        verified = {(p.limit, p.where): p for p in result.planner.verification.peaks}
        for p in result.peaks:
            if (p.limit, p.where) in verified:
                assert p == verified[(p.limit, p.where)], name


def test_pipeline_evaluator_row_agrees_with_check(library):
    """The pipeline evaluator's default row is the check's verdict, task by task."""
    subset = [tasks_dir() / "wall_out_of_reach.toml", tasks_dir() / "light_panel_hold.toml"]
    row = evaluate_design({}, subset, Evaluator.PIPELINE, pipeline=library.pipeline)
    assert list(row.tasks) == [p.stem for p in subset]
    assert list(row.feasible) == [library.results[p.stem].feasible for p in subset]


def test_an_infeasible_verdict_lists_every_limit_its_relaxed_plan_exceeds(rows):
    # 120 N at chest height: the elbow torque, and on the relaxed plan the elbow- line's pressure
    # (5.65 MPa vs 3.1), its clutch (28 vs 14 N·m) and the motor (33 vs 30 N·m).
    assert {"joint_torque", "line_pressure", "clutch_torque", "motor_torque"} <= set(rows["too_much_force"].limits)


def _link_points_by_pinocchio(arm, q):
    """(M, 2) forward [m] of the elbow joint and the end-effector frame in the mount frame (Pinocchio placements)."""
    import pinocchio as pin

    model, data = arm.model, arm.model.createData()
    elbow = model.getJointId("elbow")
    out = np.empty((len(q), 2))
    for i, qi in enumerate(q):
        pin.framesForwardKinematics(model, data, qi)
        out[i] = data.oMi[elbow].translation[0], data.oMf[arm.ee_frame_id].translation[0]
    return out


@pytest.mark.parametrize("task", FEASIBLE)
def test_feasible_plans_keep_every_link_point_behind_the_wall(library, task):
    """Ten samples per interval of the whole motion, on the cubic the plan's knots define.

    The jerk of each interval follows from its position gap (q_{k+1} = q_k + h v_k + h²/2 a_k + h³/6 j_k);
    the mount is interpolated linearly (its sway bends by under 1e-7 m within a 10 ms interval). The
    links are segments from the shoulder (behind the wall) to the elbow and the end-effector, so those
    bound every point; the end-effector is excepted where it is the contact point (a loaded knot, and
    between two knots on the wall).
    """
    result = library.results[task]
    traj, arm = result.trajectory, library.pipeline.arm
    wall = problem_from_task(result.task, library.pipeline.wearer).wall_forward_m
    t, q, v, a = traj.t, traj.q, traj.v, traj.a
    h = np.diff(t)[:, None]
    jerk = 6 * (q[1:] - q[:-1] - h * v[:-1] - h**2 / 2 * a[:-1]) / h**3
    s = np.linspace(0.0, 1.0, 11)[:, None, None]  # (11, 1, 1): both ends of every interval and 9 inside
    dt = s * h[None]
    qs = (q[:-1] + dt * v[:-1] + dt**2 / 2 * a[:-1] + dt**3 / 6 * jerk).reshape(-1, 2)
    mount = (traj.mount_offset[:-1, 0] + s[:, :, 0] * np.diff(traj.mount_offset[:, 0])).reshape(-1)
    depth = _link_points_by_pinocchio(arm, qs) + mount[:, None] - wall
    # On the wall: an interval whose both knots are on the wall point (the end-effector within 1 µm of it).
    on_wall = np.abs(_link_points_by_pinocchio(arm, q)[:, 1] + traj.mount_offset[:, 0] - wall) <= 1e-6
    contact_interval = np.tile(on_wall[:-1] & on_wall[1:], (11, 1)).reshape(-1)
    assert np.max(depth[:, 0]) <= 1e-6, f"{task}: elbow {np.max(depth[:, 0]):.3g} m past the wall"
    free_ee = np.where(contact_interval, -np.inf, depth[:, 1])
    assert np.max(free_ee) <= 1e-6, f"{task}: end-effector {np.max(free_ee):.3g} m past the wall"
    assert np.any(~contact_interval)  # the free reach is checked
    speed = np.abs(v[:-1] + dt * a[:-1] + dt**2 / 2 * jerk).reshape(-1, 2)  # the same cubic's velocity
    assert np.all(speed.max(axis=0) <= np.asarray(arm.velocity_limit) * (1 + 1e-6))


def test_a_transit_too_fast_for_a_joint_is_proven_before_any_solve(library):
    """grind_knee_height: the release's return from the contact posture to the folded rest takes 0.4 s.

    The elbow must turn |q2(contact) - q2(rest)| in that time (inverse kinematics of the wall point from
    the mount, the in-range branch): its mean speed is a lower bound of its peak; above the 4 rad/s
    limit, no motion exists and no solver runs."""
    from srl_planner.planning import DEFAULT_Q_REST

    result = library.results["grind_knee_height"]
    (viol,) = result.verdict.violations
    problem = problem_from_task(result.task, library.pipeline.wearer)
    arm = library.pipeline.arm
    t_contact_end, t_end = 5.0, 5.4  # reach 1.2 + press 0.4 + hold 3.0, then the release's 0.4 s halves
    mount = np.asarray(problem.mount_motion.position(np.array([t_contact_end]))).reshape(-1, 2)[0]
    target = np.array([problem.wall_forward_m, problem.contact_up_m]) - mount
    branches = [s.q for s in arm.inverse_kinematics(target) if s.within_range]
    mean = min(abs(q[1] - DEFAULT_Q_REST[1]) for q in branches) / (t_end - t_contact_end)
    assert viol.limit.value == "joint_velocity" and viol.where == "elbow" and viol.bound == 4.0
    assert viol.time_span_s == pytest.approx((t_contact_end, t_end), abs=1e-9)
    assert viol.value == pytest.approx(mean, rel=1e-3)  # the sway moves the contact posture by < 0.1 %
    assert result.trajectory is None and result.planner.stats.iterations == 0


@pytest.mark.parametrize("task", FEASIBLE)
def test_the_end_effector_arrives_at_and_leaves_the_wall_point_braking(library, task):
    """At rest in the world on the wall point, the end-effector's depth is a_n dt²/2 to leading order: on
    arrival (the acceleration the free interval ends with) and departure (the one it starts with) the
    normal acceleration (Pinocchio's classical frame acceleration plus the mount's) must point away."""
    import pinocchio as pin

    result = library.results[task]
    traj, arm = result.trajectory, library.pipeline.arm
    wall = problem_from_task(result.task, library.pipeline.wearer).wall_forward_m
    model, data = arm.model, arm.model.createData()
    t, q, v, a = traj.t, traj.q, traj.v, traj.a
    h = np.diff(t)[:, None]
    jerk = 2 * (v[1:] - v[:-1] - h * a[:-1]) / h**2
    a_end = a[:-1] + h * jerk  # the acceleration each interval ends with
    on_wall = np.abs(_link_points_by_pinocchio(arm, q)[:, 1] + traj.mount_offset[:, 0] - wall) <= 1e-6
    free = ~(on_wall[:-1] & on_wall[1:])
    checked = 0
    for k in np.flatnonzero(on_wall):
        arrival = (a_end[k - 1] if k > 0 else None, k > 0 and free[k - 1])
        for acc, adjacent in (arrival, (a[k], k < len(free) and free[k])):
            if not adjacent:
                continue
            pin.forwardKinematics(model, data, q[k], v[k], acc)
            frame = pin.getFrameClassicalAcceleration(model, data, arm.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
            assert frame.linear[0] + traj.mount_acceleration[k, 0] <= 1e-6, f"{task}: t = {t[k]:.2f} s"
            checked += 1
    assert checked >= 2  # the reach's arrival and the release's departure


def test_a_plan_without_the_tracking_simulation_has_the_same_verdict_and_peaks(library):
    """`check` and `explore` plan with ``track=False``: the verdict and every peak are the tracked plan's.

    The library's plan of this task started from the initial guess (no other library task has its
    structure); so does this one (no warm start), so they are the same solve and agree to the last bit.
    """
    from srl_planner.pipeline import Pipeline

    tracked = library.results["light_panel_hold"]
    bare = Pipeline(planner_options={"warm_start": False}).plan(tracked.task, track=False)  # the built solver
    assert tracked.tracking is not None and bare.tracking is None
    assert bare.feasible == tracked.feasible and bare.verdict == tracked.verdict
    assert np.array_equal(bare.trajectory.tau, tracked.trajectory.tau)
    for a, b in zip(bare.peaks, tracked.peaks, strict=True):
        assert (a.limit, a.where, a.unit, a.peak) == (b.limit, b.where, b.unit, b.peak)


def test_the_holding_torque_of_the_shortcut_is_the_planned_torque(library):
    """panel_hold_drilling: on the pinned loaded knots, the torque the static-overload shortcut computes
    (Pinocchio RNEA at the inverse-kinematics posture, with the joint motion that cancels the mount's
    sway) equals the planner's solution, which reaches it by its own transcription."""
    from srl_planner.planning.config import knot_values
    from srl_planner.planning.screens import _holding_torques

    result = library.results["panel_hold_drilling"]
    problem = problem_from_task(result.task, library.pipeline.wearer)
    knots = knot_values(library.pipeline.planner.config_for(problem), problem, G_M_S2)
    rows = np.flatnonzero(knots.contact_mask.all(axis=1) & (np.abs(knots.force_on_env).sum(axis=1) > 0))
    assert rows.size > 100
    traj = result.trajectory
    holding = _holding_torques(library.pipeline.arm, traj.q[rows], knots, rows)
    np.testing.assert_allclose(holding, traj.tau[rows], atol=1e-5)


# -- the panel task's force tracking on the coupled arm (the library's plan) ---------------------


@pytest.fixture(scope="module")
def panel(library):
    """The library's plan of the panel task (tracked, as ``srl-plan plan`` tracks it)."""
    result = library.results["panel_hold_drilling"]
    assert result.feasible
    problem = problem_from_task(result.task, library.pipeline.wearer)
    return library.pipeline.arm, result, problem.mount_motion, result.task


def _until(traj, t_end_s):
    """The trajectory's knots up to ``t_end_s`` [s] (shorter runs for the integrator and stability tests)."""
    keep = traj.t <= t_end_s + 1e-9
    return Trajectory(**{name: getattr(traj, name)[keep] for name in Trajectory.__dataclass_fields__})


SHORT_S = 3.0  # [s] task time the integrator and stability tests simulate to (press + 1.7 s of hold)


@pytest.fixture(scope="module")
def panel_setup(panel):
    """The panel plan's contact up to SHORT_S on the coupled arm."""
    arm, result, motion, task = panel
    return TrackingSetup.build(
        arm,
        _until(result.trajectory, SHORT_S),
        contact=WallContact(friction=task.contact.friction),
        mount_motion=motion,
    )


def test_controllers_follow_the_interface(panel_setup):
    for c in Controller:
        controller = panel_setup.controller(c)
        assert isinstance(controller, ForceController) and controller.name == c.value
    assert isinstance(panel_setup.controller(Controller.PRESSURE_PI), LineLoopController)
    assert not isinstance(panel_setup.controller(Controller.FORCE_PI), LineLoopController)
    assert set(Measurement._fields) >= {
        "t_s", "q", "v", "force_N", "pressure_Pa", "mount_offset_m", "mount_velocity_m_s", "mount_acceleration_m_s2"
    }  # fmt: skip


def test_margins_agree_with_the_eigenvalues_and_the_tuned_loops_keep_6_dB(panel_setup):
    for c in (Controller.FORCE_PI, Controller.PRESSURE_PI):
        _, gains, margins, _ = panel_setup.gains[c]
        # python-control's margin on the frequency response vs the closed-loop eigenvalues
        assert margins.gain_margin_dB == pytest.approx(margins.eigen_gain_margin_dB, abs=0.1)
        assert margins.eigen_gain_margin_dB >= 6.0 - 1e-6
        assert margins.phase_margin_deg >= 45.0


def test_runs_side_by_side_are_the_runs_one_after_the_other(panel, panel_setup, monkeypatch):
    """The three controllers in forked processes give the in-process runs to the last bit, read-only."""
    _, _, motion, _ = panel
    env = panel_setup.environment(mount_motion=motion, drilling=DrillingVibration())
    monkeypatch.setenv("SRL_WORKERS", "3")
    side_by_side = panel_setup.runs(tuple(Controller), env)
    monkeypatch.setenv("SRL_WORKERS", "1")
    one_by_one = panel_setup.runs(tuple(Controller), env)
    for a, b in zip(side_by_side, one_by_one, strict=True):
        assert a.controller == b.controller and a.diverged == b.diverged
        assert a.reference is panel_setup.reference and b.reference is panel_setup.reference
        for name in ("force_N", "q", "v", "pressure_Pa", "tau_demand_Nm", "allocated_N", "command_N"):
            x, y = getattr(a, name), getattr(b, name)
            assert np.array_equal(x, y, equal_nan=True) and not x.flags.writeable, name


def test_integrator_converges(panel, panel_setup):
    """Halving the integration step changes the band by less than 0.03 N with drilling (0.005 N sway only)."""
    arm, result, motion, task = panel
    fine = TrackingSetup.build(
        arm,
        _until(result.trajectory, SHORT_S),
        contact=WallContact(friction=task.contact.friction),
        mount_motion=motion,
        options=PlantOptions(substeps=2),
    )
    for drilling, tol in ((None, 0.005), (DrillingVibration(), 0.03)):
        coarse_run = panel_setup.run(
            Controller.OPEN_LOOP, panel_setup.environment(mount_motion=motion, drilling=drilling)
        )
        fine_run = fine.run(Controller.OPEN_LOOP, fine.environment(mount_motion=motion, drilling=drilling))
        np.testing.assert_allclose(coarse_run.band_N(), fine_run.band_N(), atol=tol)
        assert abs(coarse_run.rms_N() - fine_run.rms_N()) < tol


def test_a_gain_beyond_the_margin_is_unstable_in_simulation(panel, panel_setup):
    arm, result, motion, task = panel
    _, gains, margins, _ = panel_setup.gains[Controller.FORCE_PI]
    env = panel_setup.environment(mount_motion=motion)
    limit = margins.max_gain_factor
    inside = simulate(
        panel_setup.plant, LoadCellPI(panel_setup.reference, arm, gains.scaled(0.8 * limit)), panel_setup.reference, env
    )
    beyond = simulate(
        panel_setup.plant, LoadCellPI(panel_setup.reference, arm, gains.scaled(1.3 * limit)), panel_setup.reference, env
    )
    assert inside.stable
    assert not beyond.stable


@pytest.fixture(scope="module")
def panel_reports(panel):
    arm, result, motion, task = panel
    drilled = result.extras["tracking"]
    sway_only = tracking_report(
        arm, result.trajectory, drilling=None, mount_motion=motion, friction=task.contact.friction
    )
    return drilled, sway_only


def test_panel_task_json(panel, panel_reports, tmp_path):
    drilled, _ = panel_reports
    doc = json.loads(json.dumps(drilled.to_json()))
    assert doc["model"] == "coupled"
    assert set(doc["controllers"]) == {"open_loop", "force_pi", "pressure_pi"}
    for c in doc["controllers"].values():
        lo, hi = c["band_N"]
        assert lo <= 0.0 <= hi
        assert c["rms_N"] >= 0.0 and math.isfinite(c["min_force_N"])
        assert c["contact_lost_s"] is None or c["contact_lost_s"] > 0.0
    assert plot_force_tracking(drilled, tmp_path / "tracking.png").stat().st_size > 1000


def test_sway_alone_load_cell_band_no_wider_than_open_loop(panel_reports):
    _, sway = panel_reports
    lo_f, hi_f = sway.result(Controller.FORCE_PI).run.band_N()
    lo_o, hi_o = sway.result(Controller.OPEN_LOOP).run.band_N()
    assert hi_f - lo_f <= hi_o - lo_o
    assert max(abs(lo_f), abs(hi_f)) <= max(abs(lo_o), abs(hi_o))


def test_drilling_load_cell_band_no_wider_than_open_loop(panel_reports):
    drilled, _ = panel_reports
    lo_f, hi_f = drilled.result(Controller.FORCE_PI).run.band_N()
    lo_o, hi_o = drilled.result(Controller.OPEN_LOOP).run.band_N()
    assert hi_f - lo_f <= hi_o - lo_o


def test_drilling_load_cell_band_within_the_paper(panel_reports):
    """With the drilling source of ``simulation/contact.py`` (30 Hz, 6.5 m/s² at the pad, its rationale there)."""
    drilled, _ = panel_reports
    assert drilled.drilling == DrillingVibration()
    lo, hi = drilled.result(Controller.FORCE_PI).run.band_N()
    assert -PAPER_BAND_TEST_N <= lo and hi <= PAPER_BAND_TEST_N
