"""Force tracking under the wearer's motion: reflection, ideal tracking, divergence detection."""

from __future__ import annotations

import json

import numpy as np
import pytest

from srl_planner.actuation.force_control import Controller, PIGains, max_stable_gain, tune_pi
from srl_planner.errors import InputError
from srl_planner.model.arm import Arm
from srl_planner.planning.trajectory import Trajectory
from srl_planner.tracking import (
    DrillingVibration,
    hold_trajectory,
    joint_lines,
    track_contact_force,
    tracking_report,
)

FORCE_N = 23.0  # [N] paper's panel holding


@pytest.fixture(scope="module")
def arm():
    return Arm.default()


@pytest.fixture(scope="module")
def q_panel(arm):
    return arm.inverse_kinematics((0.43, 0.144))[0].q


def test_reflection_through_the_pulley(arm, q_panel):
    J = arm.jacobian(q_panel)
    lines = joint_lines(arm, q_panel)
    assert [line.joint for line in lines] == ["shoulder", "elbow"]
    for i, line in enumerate(lines):
        # contact motion per metre of cylinder = |a_i| / r_i; joint torque = r_i F_line = |a_i| F_contact
        assert line.ratio * line.pulley_radius_m == pytest.approx(abs(J[0, i]), rel=1e-12)
        assert line.pulley_radius_m == pytest.approx(arm.params.joint_pulley_radius_m[i])
        load = line.model.load
        assert load.k3_N_m == pytest.approx(arm.params.test_load.k3_N_m * line.ratio**2)
        assert load.m3_kg - load.mass_before_load_cell_kg == pytest.approx(arm.params.test_load.m3_kg * line.ratio**2)


@pytest.mark.parametrize("controller", list(Controller))
def test_still_wearer_constant_reference_is_delivered_exactly(arm, q_panel, controller):
    traj = hold_trajectory(arm, q_panel, force_N=FORCE_N, press_s=0.0, hold_s=1.2)
    r = track_contact_force(arm, traj, controller, wearer_motion=True)
    np.testing.assert_allclose(r.force_N, FORCE_N, atol=1e-9)
    assert r.rms_error_N < 1e-9 and r.stable


def test_open_loop_is_a_force_source_against_a_moved_wall(arm, q_panel):
    """A wall moved 2 mm and held: the backdrivable line returns to the commanded force."""
    n = 401
    t = np.linspace(0.0, 4.0, n)
    offset = np.outer(np.where(t > 0.5, 2e-3, 0.0), [1.0, 0.0])
    traj = Trajectory(
        t=t,
        q=np.tile(q_panel, (n, 1)),
        v=np.zeros((n, 2)),
        a=np.zeros((n, 2)),
        tau=np.zeros((n, 2)),
        force_on_env=np.outer(np.full(n, FORCE_N), [1.0, 0.0]),
        phase=np.array(["hold"] * n, dtype=object),
        mount_offset=offset,
        mount_acceleration=np.zeros((n, 2)),
    )
    r = track_contact_force(arm, traj, Controller.OPEN_LOOP)
    moved = r.t_s > 0.5
    assert np.max(r.force_N[moved]) > FORCE_N + 1.0  # the wall pushed into the pad: force rises...
    assert abs(r.force_N[-1] - FORCE_N) < 0.05 * abs(np.max(r.force_N[moved]) - FORCE_N)  # ...then decays back


def test_force_loop_beyond_its_margin_is_detected_unstable(arm, q_panel):
    traj = hold_trajectory(arm, q_panel, force_N=FORCE_N, press_s=0.2, hold_s=2.0)
    lines = {line.joint: line for line in joint_lines(arm, q_panel)}
    base = {j: tune_pi(line.model, Controller.FORCE_PI).gains for j, line in lines.items()}
    limit = {j: max_stable_gain(line.model, Controller.FORCE_PI, base[j]) for j, line in lines.items()}
    inside = {j: base[j].scaled(0.9 * limit[j]) for j in lines}
    beyond = {j: base[j].scaled(1.5 * limit[j]) for j in lines}
    just_beyond = {j: base[j].scaled(1.1 * limit[j]) for j in lines}
    ok = track_contact_force(arm, traj, Controller.FORCE_PI, gains=inside, limit_current=False)
    bad = track_contact_force(arm, traj, Controller.FORCE_PI, gains=beyond, limit_current=False)
    assert ok.stable
    assert not bad.stable
    assert not track_contact_force(arm, traj, Controller.FORCE_PI, gains=just_beyond, limit_current=False).stable
    # With the hardware's current limits the diverging loop saturates instead of blowing up. (At 1.5x the
    # limit the clutch's zero floor clips the PI tuned on the bench into a bounded +-80 N oscillation that
    # this module's divergence test does not flag; 3x drives it into the limits.)
    far_beyond = {j: base[j].scaled(3.0 * limit[j]) for j in lines}
    sat = track_contact_force(arm, traj, Controller.FORCE_PI, gains=far_beyond, limit_current=True)
    assert not sat.stable and sat.saturated_fraction > 0.05


def test_sway_and_drilling_widen_the_band(arm, q_panel, tmp_path):
    still = hold_trajectory(arm, q_panel, force_N=FORCE_N, press_s=0.0, hold_s=2.0)
    sway = hold_trajectory(arm, q_panel, force_N=FORCE_N, press_s=0.0, hold_s=2.0, sway_amplitude_m=0.01)
    drill = DrillingVibration()
    a = track_contact_force(arm, sway, Controller.PRESSURE_PI)
    b = track_contact_force(arm, sway, Controller.PRESSURE_PI, drilling=drill)
    c = track_contact_force(arm, still, Controller.PRESSURE_PI, drilling=drill)
    assert a.rms_error_N > 1e-3
    assert b.rms_error_N > a.rms_error_N
    # Drilling alone: the 40 Hz wall vibration cannot exceed the contact spring times its amplitude.
    assert 0.05 < max(abs(x) for x in c.band_N) < 2.0 * arm.params.test_load.k3_N_m * drill.amplitude_m
    report = tracking_report(arm, sway, drilling=drill, controllers=(Controller.OPEN_LOOP, Controller.PRESSURE_PI))
    doc = json.loads(json.dumps(report.to_json()))
    assert set(doc["controllers"]) == {"open_loop", "pressure_pi"}
    assert report.plot(tmp_path / "tracking.png").stat().st_size > 1000


def test_bad_input(arm, q_panel):
    traj = hold_trajectory(arm, q_panel, force_N=FORCE_N, press_s=0.0, hold_s=0.2)
    free = Trajectory(
        t=traj.t,
        q=traj.q,
        v=traj.v,
        a=traj.a,
        tau=traj.tau,
        force_on_env=traj.force_on_env,
        phase=np.array(["reach"] * len(traj), dtype=object),
        mount_offset=traj.mount_offset,
        mount_acceleration=traj.mount_acceleration,
    )
    with pytest.raises(InputError, match="no contact phase"):
        track_contact_force(arm, free, Controller.OPEN_LOOP)
    with pytest.raises(InputError, match="drilling.amplitude_m"):
        DrillingVibration(amplitude_m=-1.0)
    with pytest.raises(InputError, match="PIGains.kp"):
        PIGains(kp=0.0, ki_per_s=1.0)
