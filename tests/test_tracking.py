"""Force tracking on the coupled arm: exactness, a one-line cross-check, the contact, margins (the panel task's
tracking, on the library's plan: ``tests/test_regression.py``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import still_hold
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from srl_planner.actuation.allocation import Allocator, TickAllocator
from srl_planner.actuation.force_control import Controller, PIGains
from srl_planner.actuation.line_model import LineModel, LoadImpedance, Signal
from srl_planner.core import forked
from srl_planner.model.arm import Arm
from srl_planner.simulation.contact import (
    DRILL_FREQUENCY_HZ,
    PAD_ACCELERATION_M_S2,
    DrillingVibration,
    WallContact,
    hand_arm_weighting,
    normal_force,
)
from srl_planner.simulation.linear import ArmLoops, tune_arm_pi
from srl_planner.simulation.plant import CoupledArm, PlantOptions
from srl_planner.simulation.reference import ContactReference
from srl_planner.wearer import bench_gains, gain_cache, tracking
from srl_planner.wearer.tracking import TrackingSetup, arm_gains

FORCE_N = 23.0  # [N] the paper's panel holding force
RELIN = 0.0001


@pytest.fixture(scope="module")
def arm():
    return Arm.default()


@pytest.fixture(scope="module")
def q_panel(arm):
    return arm.inverse_kinematics((0.43, 0.144))[0].q


def _hold(arm, q, force_N, duration_s=0.6, dt=0.01):
    """A still hold at ``q`` pushing ``force_N`` into the wall."""
    return still_hold(arm, q, force_N, duration_s, dt)


@pytest.fixture(scope="module")
def hold_gains(arm, q_panel):
    """The arm's PI gains at the panel posture (tuned on the arm from the bench gains, 6 dB)."""
    pad, _ = CoupledArm(arm, wall_forward_m=0.0).kinematics(q_panel)
    plant = CoupledArm(arm, wall_forward_m=pad[0])
    return arm_gains(ArmLoops(plant, q_panel, arm.static_torques(q_panel, (FORCE_N, 0.0))), arm.params)


@pytest.mark.parametrize("ideal", [True, False])
@pytest.mark.parametrize("controller", list(Controller))
def test_still_hold_delivers_the_reference_exactly(arm, q_panel, hold_gains, controller, ideal):
    """From equilibrium on the wall, without disturbance, every controller holds 23 N to 1e-6 N."""
    contact = WallContact()
    pad, _ = CoupledArm(arm, wall_forward_m=0.0).kinematics(q_panel)
    # the wall where the pad sits FORCE_N / k deep
    plant = CoupledArm(
        arm, contact=contact, wall_forward_m=pad[0] - FORCE_N / contact.k_N_m, options=PlantOptions(ideal_lines=ideal)
    )
    traj = _hold(arm, q_panel, FORCE_N)
    setup = TrackingSetup(arm, arm.params, plant, ContactReference.from_trajectory(traj, plant.dt_s), None, hold_gains)
    run = setup.run(controller, setup.environment())
    assert np.max(np.abs(run.force_N - FORCE_N)) < 1e-6
    assert run.contact_lost_s is None and run.stable


def test_step_objective_by_lyapunov_matches_the_simulated_step(arm, q_panel):
    """The tuner's infinite-horizon step ISE (discrete Lyapunov) equals the summed simulated step error."""
    pad, _ = CoupledArm(arm, wall_forward_m=0.0).kinematics(q_panel)
    loops = ArmLoops(CoupledArm(arm, wall_forward_m=pad[0]), q_panel, arm.static_torques(q_panel, (FORCE_N, 0.0)))
    for loop, gains in (("force", PIGains(0.05, 30.0)), ("pressure", PIGains(0.5, 50.0))):
        e = loops.step_error(loop, gains, duration_s=4.0)
        assert abs(e[-1]) < 1e-6  # settled: the tail beyond 4 s is negligible
        assert loops.step_ise(loop, gains) == pytest.approx(float(np.sum(e * e)) * loops.dt, rel=1e-8)


def _panel_loops(arm, q_panel, params=None):
    pad, _ = CoupledArm(arm, wall_forward_m=0.0).kinematics(q_panel)
    plant = CoupledArm(arm, params=params, wall_forward_m=pad[0])
    return ArmLoops(plant, q_panel, arm.static_torques(q_panel, (FORCE_N, 0.0)))


def test_the_two_loops_tuned_side_by_side_equal_the_two_tuned_in_turn(arm, q_panel, monkeypatch):
    loops, bench = _panel_loops(arm, q_panel), LineModel.from_params(arm.params)
    monkeypatch.setenv("SRL_WORKERS", "2")
    side_by_side = tracking._tuned_json(loops, bench, 0.5)
    monkeypatch.setenv("SRL_WORKERS", "1")
    assert side_by_side == tracking._tuned_json(loops, bench, 0.5)  # to the last bit of every gain and margin


def test_stored_gains_are_the_fresh_ones_and_a_corrupted_file_is_retuned(
    arm, q_panel, hold_gains, tmp_path, monkeypatch
):
    """With $SRL_CACHE the arm's gains come back from disk exactly; a damaged file is tuned again and rewritten."""
    monkeypatch.setenv("SRL_CACHE", str(tmp_path))
    loops = _panel_loops(arm, q_panel)
    assert arm_gains(loops, arm.params) == hold_gains  # tuned (no file yet) and stored
    (stored,) = tmp_path.glob("*.gains.json")

    with monkeypatch.context() as m:
        m.setattr(tracking, "tune_arm_pi", _no_tuning)
        assert arm_gains(loops, arm.params) == hold_gains  # from the file, bit for bit
    calls = []
    real = tracking.tune_arm_pi
    monkeypatch.setattr(tracking, "tune_arm_pi", lambda *a, **k: calls.append(1) or real(*a, **k))
    monkeypatch.setenv("SRL_WORKERS", "1")  # both loops tuned in this process, where the calls are counted
    raw = bytearray(stored.read_bytes())
    raw[-5] ^= 0x01  # one flipped bit in the payload: the checksum no longer matches
    stored.write_bytes(bytes(raw))
    assert arm_gains(loops, arm.params) == hold_gains
    assert len(calls) == 2  # both loops tuned again
    assert gain_cache.load(stored.name.split(".")[0]) is not None  # and the file rewritten whole


def test_a_plan_moved_by_the_solvers_tolerance_reads_the_stored_gains(arm, q_panel, hold_gains, tmp_path, monkeypatch):
    """The loops' posture is rounded (``operating_point``): a hold whose posture and torques moved by the
    solver's tolerance (another horizon, a warm start) keys the same stored gains; a real move does not."""
    monkeypatch.setenv("SRL_CACHE", str(tmp_path))
    monkeypatch.setenv("SRL_WORKERS", "1")
    traj = _hold(arm, q_panel, FORCE_N)
    first = TrackingSetup.build(arm, traj)
    moved = replace(traj, q=traj.q + 3e-13, tau=traj.tau - 7e-11)  # as another horizon's re-solve moves them
    with monkeypatch.context() as m:
        m.setattr(tracking, "tune_arm_pi", _no_tuning)
        again = TrackingSetup.build(arm, moved)
    assert again.gains == first.gains and again.loops.digest() == first.loops.digest()
    near = tracking.operating_point(traj.q[0])
    far = tracking.operating_point(traj.q[0] + np.array([2e-3, -1e-3]))  # 2 mrad away: its own loops
    assert np.abs(far - near).max() > 9e-4


def test_the_operating_point_is_on_its_grid_and_never_a_negative_zero():
    q = tracking.operating_point(np.array([0.1234567891, -4e-8]))
    np.testing.assert_allclose(q, [0.123457, 0.0], rtol=0, atol=1e-15)
    assert not np.signbit(q[1])
    assert np.all(np.abs(q - np.round(q / tracking.OPERATING_POINT_RAD) * tracking.OPERATING_POINT_RAD) == 0)


def _no_tuning(*args, **kwargs):
    raise AssertionError("tuned again although the gains are stored")


def test_a_prefetch_tunes_each_bench_loop_once_and_its_user_waits_for_it(arm, monkeypatch):
    """The background tuning and the tracking asking for the same gains meanwhile share one tuning per loop."""
    import threading
    import time

    from srl_planner.actuation import pi_tuning

    calls = []

    class Tuned:
        def __init__(self, controller):
            self.gains = PIGains(1.0 + (controller is Controller.PRESSURE_PI), 10.0)

    def slow_tune(bench, controller, *args, **kwargs):
        calls.append((controller, threading.current_thread().name))
        time.sleep(0.2)  # [s] long enough for the caller below to ask while the prefetch tunes
        return Tuned(controller)

    monkeypatch.setattr(pi_tuning, "tune_pi", slow_tune)
    bench_gains._MEMORY.clear()
    params = arm.params.with_overrides({"line.b2_Ns_m": 97.0})
    try:
        thread = bench_gains.prefetch_bench_gains(params)
        bench = LineModel.from_params(params)
        time.sleep(0.05)  # [s] the prefetch is tuning the load-cell loop
        assert bench_gains.bench_gains(bench, Controller.FORCE_PI) == PIGains(1.0, 10.0)  # waits, not tunes
        thread.join(timeout=5.0)
        assert not thread.is_alive()
        assert bench_gains.bench_gains(bench, Controller.PRESSURE_PI) == PIGains(2.0, 10.0)
        assert sorted(c for c, _ in calls) == sorted([Controller.FORCE_PI, Controller.PRESSURE_PI])  # once each
        assert calls[0] == (Controller.FORCE_PI, "srl-bench-gains")  # the prefetch's, waited for
    finally:
        bench_gains._MEMORY.clear()


_SHORT_HOLD = """
name = "short_hold"
[wearer]
wall_distance_m = 0.55
motion = "sway"
sway_amplitude_m = 0.01
sway_frequency_Hz = 0.4
[contact]
height_m = 1.30
friction = 0.6
[[phase]]
kind = "reach"
duration_s = 0.6
[[phase]]
kind = "press"
duration_s = 0.3
force_N = 23.0
[[phase]]
kind = "hold"
duration_s = 0.6
force_N = 23.0
"""


def test_a_new_designs_tracking_is_prepared_in_a_child_and_equals_the_one_in_process(tmp_path, monkeypatch):
    """Bench gains unknown: a child forked before the solve tunes them and tracks; the same report as here.

    The tunings are stubbed (the plumbing is under test; the real ones: the library's plans). The
    bench gains come back and are kept here; an infeasible plan leaves its child to the next plan,
    which takes the gains from it; a plan that fails stops its child unused.
    """
    import os

    from srl_planner import pipeline as pipeline_module
    from srl_planner.actuation import pi_tuning
    from srl_planner.pipeline import Pipeline
    from srl_planner.tasks import load_task

    tuned_here = []  # this process's memory: a child's calls are not seen here

    class Tuned:
        def __init__(self, controller):
            self.gains = PIGains(1.0 + (controller is Controller.PRESSURE_PI), 10.0)

    def stub_tune(bench, controller, *args, **kwargs):
        tuned_here.append(os.getpid())
        return Tuned(controller)

    def stub_arm(loops, bench, sway_Hz):
        row = {"bench": [1.0, 10.0], "gains": [1e-3, 10.0], "margins": [6.0, 60.0, 5.0, 2.0], "how": "stub"}
        return {"force_pi": row, "pressure_pi": row}

    cancelled = []
    real_cancel = forked.Standby.cancel

    def cancel(self):
        cancelled.append(self._pid)
        real_cancel(self)

    monkeypatch.setattr(pi_tuning, "tune_pi", stub_tune)
    monkeypatch.setattr(tracking, "_tuned_json", stub_arm)
    monkeypatch.setattr(forked.Standby, "cancel", cancel)
    path = tmp_path / "short_hold.toml"
    path.write_text(_SHORT_HOLD)
    task = load_task(path)
    pipeline = Pipeline(planner_options={"warm_start": False})  # the same plan twice
    bench = LineModel.from_params(pipeline.params)
    try:
        bench_gains._MEMORY.clear()
        monkeypatch.setenv("SRL_WORKERS", "2")
        in_child = pipeline.plan(task)
        assert in_child.feasible and in_child.tracking is not None
        if forked._can_fork():
            assert tuned_here == [] and cancelled == []  # tuned in the child, which tracked
        assert bench_gains._MEMORY[(bench, Controller.PRESSURE_PI)] == PIGains(2.0, 10.0)  # kept here
        bench_gains._MEMORY.clear()
        monkeypatch.setenv("SRL_WORKERS", "1")  # in this process: a thread tunes meanwhile
        here = pipeline.plan(task)
        assert tuned_here == [os.getpid()] * 2
        assert np.array_equal(here.trajectory.q, in_child.trajectory.q)
        assert here.tracking.to_json() == in_child.tracking.to_json()
        for a, b in zip(here.tracking.results, in_child.tracking.results, strict=True):
            for name in ("force_N", "q", "v", "pressure_Pa", "command_N"):
                assert np.array_equal(getattr(a.run, name), getattr(b.run, name)), (a.name, name)
        bench_gains._MEMORY.clear()
        monkeypatch.setenv("SRL_WORKERS", "2")
        far = tmp_path / "out_of_reach.toml"
        far.write_text(_SHORT_HOLD.replace("wall_distance_m = 0.55", "wall_distance_m = 1.5"))
        out_of_reach = load_task(far)
        forks = []
        real_standby = pipeline_module.standby

        def counted(*args):
            forks.append(args)
            return real_standby(*args)

        monkeypatch.setattr(pipeline_module, "standby", counted)
        assert not pipeline.plan(out_of_reach).feasible  # screened: nothing tracked, nothing waited for
        assert (bench, Controller.FORCE_PI) not in bench_gains._MEMORY and pipeline._pending is not None
        assert not pipeline.plan(out_of_reach).feasible  # takes the bench gains from the pending child
        assert len(forks) == (1 if forked._can_fork() else 0) and pipeline._pending is None
        assert tuned_here == [os.getpid()] * 2 and cancelled == []
        assert bench_gains._MEMORY[(bench, Controller.FORCE_PI)] == PIGains(1.0, 10.0)  # the child's, not lost
        bench_gains._MEMORY.clear()
        cancelled.clear()

        def crash(problem):
            raise RuntimeError("the solver crashed")

        monkeypatch.setattr(pipeline.planner, "solve", crash)
        with pytest.raises(RuntimeError, match="the solver crashed"):
            pipeline.plan(task)
        if forked._can_fork():
            assert len(cancelled) == 1 and cancelled[0] is not None  # the unused child, stopped
    finally:
        bench_gains._MEMORY.clear()


@pytest.mark.skipif(not forked._can_fork(), reason="no fork here: nothing is forked")
def test_a_child_forked_while_another_thread_tunes_has_a_lock_of_its_own():
    """A thread of the parent holds the bench lock at the fork: the child's tuning does not wait for it forever."""
    import threading

    held, release = threading.Event(), threading.Event()

    def hold():
        with bench_gains._LOCK:
            held.set()
            release.wait(10.0)

    thread = threading.Thread(target=hold)
    thread.start()
    held.wait(5.0)
    try:
        child = forked.Standby(lambda: None, lambda _: bench_gains._LOCK.acquire(timeout=5.0))
        assert child.result(0) is True
    finally:
        release.set()
        thread.join()


def test_a_changed_design_never_reuses_stored_gains(arm, q_panel, tmp_path, monkeypatch):
    """A line parameter or a stiffer wall changes the key: the tuner runs (here stubbed) instead of reading a file."""
    monkeypatch.setenv("SRL_CACHE", str(tmp_path))
    computed = []

    def stub(loops, bench, sway_Hz):
        computed.append(loops.digest())
        gains = [1e-3, 10.0]
        row = {"bench": gains, "gains": gains, "margins": [6.0, 60.0, 5.0, 2.0], "how": "stub"}
        return {"force_pi": row, "pressure_pi": row}

    monkeypatch.setattr(tracking, "_tuned_json", stub)
    stiffer = arm.params.with_overrides({"line.k2_N_m": arm.params.line.k2_N_m * 1.01})
    for params in (arm.params, arm.params, stiffer):
        arm_gains(_panel_loops(arm, q_panel, params), params)
    assert len(computed) == 2 and computed[0] != computed[1]  # the repeat came from disk, the new design did not
    assert len(list(tmp_path.glob("*.gains.json"))) == 2


def test_arm_tuning_improves_on_the_bench_start_and_keeps_6_dB(arm, q_panel, hold_gains):
    """The arm's gains beat the (scaled) bench gains on the arm's objective, within the 6 dB margin."""
    pad, _ = CoupledArm(arm, wall_forward_m=0.0).kinematics(q_panel)
    loops = ArmLoops(CoupledArm(arm, wall_forward_m=pad[0]), q_panel, arm.static_torques(q_panel, (FORCE_N, 0.0)))
    for c, loop, margins_of in (
        (Controller.FORCE_PI, "force", loops.force_margins),
        (Controller.PRESSURE_PI, "pressure", loops.pressure_margins),
    ):
        bench = hold_gains[c][0]
        start = bench.scaled(min(1.0, 0.999 * margins_of(bench).max_gain_factor / 2.0))
        tuned = tune_arm_pi(loops, loop, start, sway_Hz=0.5 if loop == "force" else None)
        assert tuned.cost < tuned.start_cost
        assert margins_of(tuned.gains).eigen_gain_margin_dB >= 6.0 - 1e-6


def test_hand_arm_weighting_is_the_iso_filter():
    """|W_h| against the same filter built from polynomials by scipy (band limits x a-v transition)."""
    w1, w2, w4 = 2 * np.pi * 10**0.8, 2 * np.pi * 10**3.1, 100.0
    num = np.polymul(np.polymul([1.0, 0.0, 0.0], [w2 * w2]), np.array([1.0 / w4, 1.0]))
    den = np.polymul(
        np.polymul([1.0, np.sqrt(2) * w1, w1 * w1], [1.0, np.sqrt(2) * w2, w2 * w2]), [1 / w4**2, 1 / (0.64 * w4), 1.0]
    )
    f = np.array([4.0, 16.0, 30.0, 31.5, 63.0, 500.0])
    _, h = signal.freqs(num, den, worN=2 * np.pi * f)
    np.testing.assert_allclose(hand_arm_weighting(f), np.abs(h), rtol=1e-10)
    assert hand_arm_weighting(31.5) == pytest.approx(0.52, abs=0.01)


def test_drilling_source_follows_its_rationale():
    d = DrillingVibration()
    assert d.frequency_Hz == pytest.approx(1800.0 / 60.0) == DRILL_FREQUENCY_HZ
    assert d.acceleration_m_s2 == pytest.approx(np.sqrt(2) * 2.5 / hand_arm_weighting(30.0))
    again = DrillingVibration.from_acceleration(PAD_ACCELERATION_M_S2, DRILL_FREQUENCY_HZ)
    assert again.amplitude_m == pytest.approx(d.amplitude_m, rel=1e-12) and again.frequency_Hz == d.frequency_Hz
    t = np.linspace(0.0, 0.1, 7)
    np.testing.assert_allclose(d.acceleration(t), -((2 * np.pi * d.frequency_Hz) ** 2) * d.displacement(t))


def _on_the_wall(arm, q_panel, hold_gains, phase: str = "hold"):
    """``(contact, plant, setup)``: a still 23 N hold at the panel posture, the wall where the pad sits; its knots in
    ``phase``."""
    contact = WallContact()
    pad, _ = CoupledArm(arm, wall_forward_m=0.0).kinematics(q_panel)
    plant = CoupledArm(arm, contact=contact, wall_forward_m=pad[0] - FORCE_N / contact.k_N_m)
    traj = _hold(arm, q_panel, FORCE_N)
    traj = replace(traj, phase=np.array([phase] * len(traj), dtype=object))
    setup = TrackingSetup(arm, arm.params, plant, ContactReference.from_trajectory(traj, plant.dt_s), None, hold_gains)
    return contact, plant, setup


def test_contact_loss_is_detected_with_its_time(arm, q_panel, hold_gains):
    """The wall jumps 5 mm away at 0.2 s: the pad, pushing 23 N (1.9 mm deep), leaves it there."""
    contact, plant, setup = _on_the_wall(arm, q_panel, hold_gains)
    env = np.array(setup.environment())
    jump = setup.reference.t_s >= 0.2
    env[jump, :, 0] = -5e-3  # the mount 5 mm back: the wall 5 mm further from the shoulder
    for controller in Controller:
        run = setup.run(controller, env)
        first = float(setup.reference.t_s[jump][0])
        assert run.contact_lost_s == pytest.approx(first, abs=1.5 * plant.dt_s)
        assert np.all(run.force_N >= 0.0)


def test_a_state_that_stops_being_finite_ends_the_run_as_diverged(arm, q_panel, hold_gains):
    """A mount acceleration that is not finite from 0.2 s on (as a 10 Hz controller's run blows up): the state
    turns NaN, the run stops there as diverged (not a traceback), and its figures are null in the JSON, never NaN."""
    import json

    contact, plant, setup = _on_the_wall(arm, q_panel, hold_gains)
    env = np.array(setup.environment())
    env[setup.reference.t_s >= 0.2, :, 4] = np.nan  # the mount's forward acceleration
    run = setup.run(Controller.FORCE_PI, env)
    assert run.diverged and not run.stable
    stop = run.reference.t_s[np.flatnonzero(np.isfinite(run.force_N))[-1]]
    assert 0.2 - 1.5 * plant.dt_s <= stop < 0.2 + 64 * plant.dt_s
    result = tracking.ControllerResult("force_pi", run, None, None, None, "test")
    text = json.dumps(result.to_json(), allow_nan=False)  # raises on a NaN
    assert json.loads(text)["diverged"] is True


def test_a_contact_with_no_hold_that_loses_the_wall_is_not_stable(arm, q_panel, hold_gains):
    """A press with no hold phase (a stroke is judged so too): the wall jumps 5 mm away at 0.45 s and the pad
    leaves it. With next to no hold samples a contact loss makes the run unstable (before, fewer than 8 hold
    samples always counted as stable); the window is named."""
    contact, plant, setup = _on_the_wall(arm, q_panel, hold_gains, phase="press")
    assert not np.any(setup.reference.hold)
    steady = setup.run(Controller.FORCE_PI, setup.environment())
    assert steady.stable and steady.contact_lost_s is None
    env = np.array(setup.environment())
    env[setup.reference.t_s >= 0.45, :, 0] = -5e-3
    run = setup.run(Controller.FORCE_PI, env)
    assert run.contact_lost_s == pytest.approx(0.45, abs=1.5 * plant.dt_s) and not run.stable
    result = tracking.ControllerResult("force_pi", run, None, None, None, "test")
    report = tracking.TrackingReport((result,), None, contact)
    assert report.to_json()["window"]["rule"] == "the whole run (no hold phase)"


def test_elbow_locked_reproduces_the_one_line_model(arm, q_panel):
    """Elbow locked, one shoulder line attached, no gravity: the coupled plant is the Table-1 line with the
    shoulder's reflected inertia as m3 and the wall reflected through the pulley (LineModel, built independently)."""
    p = arm.params
    contact = WallContact(friction=0.0)
    probe = CoupledArm(arm, wall_forward_m=0.0)
    pad, J = probe.kinematics(q_panel)
    M = probe.mass_matrix(q_panel)
    r = p.joint_pulley_radius_m[0]
    # the shoulder cylinder that pushes the pad into the wall
    cyl = 0 if J[0, 0] > 0 else 1
    attached = tuple(i == cyl for i in range(4))
    f0 = 0.2  # small preload: its geometric stiffness f0 dJ/dq (absent from a one-line model) stays < 0.1 %
    plant = CoupledArm(
        arm,
        contact=contact,
        wall_forward_m=pad[0] - f0 / contact.k_N_m,
        options=PlantOptions(locked=(False, True), attached=attached),
    )
    env = np.zeros((1, 9))
    env[0, 5] = -plant.g  # mount in free fall: no gravity, so the one-line model (no gravity) applies
    F0 = f0 * abs(J[0, 0]) / r  # line force that holds f0 on the wall
    forces = np.full(4, 0.0)
    forces[cyl] = F0
    z = plant.initial_state(q_panel, np.zeros(2), forces)
    step_N = 0.5  # small: the linear regime of the wall (the one-line model is linear)
    command = forces.copy()
    command[cyl] += step_N
    n = 450  # 0.3 s
    coupled = np.empty(n)
    anchor = 0.0
    for k in range(n):
        first = plant.contact_forces(z, env[0], anchor)
        coupled[k] = first[0] - f0
        z, anchor = plant.advance(z, command, env, anchor, first)
    # the one-line model, from line_model.py
    g = abs(J[0, 0]) / r
    load = LoadImpedance(
        m3_kg=M[0, 0] / r**2,
        b3_Ns_m=contact.b_Ns_m * g * g,
        k3_N_m=contact.k_N_m * g * g,
        mass_before_load_cell_kg=M[0, 0] / r**2,
    )
    line = LineModel.from_params(p).with_load(load)
    ss = line.discrete()
    c, _ = ss.output_row(Signal.LOAD_CELL_FORCE)
    x = np.zeros(ss.A.shape[0])
    one_line = np.empty(n)
    for k in range(n):
        one_line[k] = (c @ x) / g  # load-cell force of the line = g x contact force
        x = ss.A @ x + ss.B[:, 0] * step_N
    peak = np.max(np.abs(one_line))
    assert peak > 0.3 * step_N / g  # a real response, not two zeros
    np.testing.assert_allclose(coupled, one_line, atol=5e-3 * peak)


@settings(max_examples=200, deadline=None)
@given(
    delta=st.floats(-0.05, 0.05),
    rate=st.floats(-5.0, 5.0),
    k=st.floats(1.0, 1e6),
    b=st.floats(0.0, 1e4),
)
def test_the_contact_law_never_pulls(delta, rate, k, b):
    f = normal_force(k, b, delta, rate)
    assert f >= 0.0
    if delta <= 0.0:
        assert f == 0.0
    elif k * delta + b * rate > 0.0:
        assert f == pytest.approx(k * delta + b * rate)


@settings(max_examples=100, deadline=None)
@given(
    dq=st.tuples(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05)),
    v=st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)),
    mount=st.tuples(st.floats(-0.02, 0.02), st.floats(-0.5, 0.5)),
)
def test_the_plant_never_pulls_on_the_wall(dq, v, mount):
    arm = Arm.default()
    q = arm.inverse_kinematics((0.43, 0.144))[0].q + np.array(dq)
    plant = CoupledArm(arm, wall_forward_m=0.43)
    z = plant.initial_state(q, np.array(v), np.full(4, 40.0))
    env = np.zeros(9)
    env[0], env[2] = mount
    f_n, f_t, delta, _, _, _, _ = plant.contact_forces(z, env, 0.144)
    assert f_n >= 0.0
    assert abs(f_t) <= plant.contact.friction * f_n + 1e-12
    if delta <= 0.0:
        assert f_n == 0.0 and f_t == 0.0


def test_tick_allocator_is_the_allocator(arm):
    """The float fast path returns the Allocator's forces tick by tick (rate limit and motor budget included)."""
    rng = np.random.default_rng(3)
    slow, fast = Allocator(arm.params), TickAllocator(Allocator(arm.params))
    coupled_ticks = 0
    for tau in np.cumsum(rng.normal(0.0, 4.0, (600, 2)), axis=0):
        a = slow.allocate(tau)
        f = fast.allocate(float(tau[0]), float(tau[1]))
        np.testing.assert_allclose(f, a.force_N, atol=1e-9)
        coupled_ticks += a.method.value == "active_set"
    assert fast.coupled_ticks == coupled_ticks
